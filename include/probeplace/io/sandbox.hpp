/// @file
/// @brief Runs a third-party decoder on an untrusted file in a child process, under a memory
/// and a time limit, and brings back what it decoded.
///
/// OpenMesh and OpenVDB decode what a file says without bounding it: a face that claims 10^30
/// vertices, a zip block that claims 2^62 bytes, or a damaged tree can allocate until the
/// machine swaps, loop, or overrun a buffer. Our own checks (mesh_loader.hpp, probe_field.hpp)
/// catch what they can see before the decoder runs; the sandbox bounds the rest. On POSIX
/// systems the decoder runs in a forked child with RLIMIT_AS set to what the parent already
/// maps plus `DecodeLimits::memory_bytes`, and is killed after `DecodeLimits::seconds`. The
/// child sends its result through a pipe as bytes; a child that dies, runs out of memory or
/// out of time becomes an InputError naming the file and what happened, never a crash of the
/// caller. Elsewhere the decoder runs in-process.
///
/// Written here because no library in Debian offers a portable "decode in a subprocess with
/// limits" for C++; it is fork, setrlimit, pipe and poll.
#pragma once

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <new>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

#include "probeplace/core/error.hpp"

#if defined(__unix__) || defined(__APPLE__)
#define PROBEPLACE_HAS_SANDBOX 1
#include <fcntl.h>
#include <poll.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>
#else
#define PROBEPLACE_HAS_SANDBOX 0
#endif

namespace probeplace {

/// Limits for decoding one untrusted file.
struct DecodeLimits {
    /// Memory the decoder may map beyond what the process already maps.
    std::uint64_t memory_bytes = std::uint64_t(4) << 30;
    /// The memory is also bounded by 256 MB plus this many bytes per byte of the file: what the
    /// format can expand to. 0 (the default) lets each reader use its format's bound (the .vdb
    /// reader 1,100: deflate expands at most 1032:1; the mesh reader 400: a face of text becomes
    /// at most a few hundred bytes of mesh); a negative value turns the bound off. A damaged
    /// 20 kB file is refused at about 256 MB, not at the 4 GB a large valid file may need.
    double bytes_per_file_byte = 0.0;

    /// These limits with `bound` as the file-size bound unless the caller chose one.
    DecodeLimits with_format_bound(double bound) const {
        DecodeLimits l = *this;
        if (l.bytes_per_file_byte == 0.0) l.bytes_per_file_byte = bound;
        return l;
    }
    /// Wall time; 0 means 30 s plus one second per 2 MB of file.
    double seconds = 0.0;
    /// False runs the decoder in-process (a caller that sandboxes the whole process itself).
    bool isolate = true;
};

namespace detail {

/// Appends plain values, vectors of them and strings to a byte string.
class ByteWriter {
public:
    template <class T>
    void value(const T& v) {
        static_assert(std::is_trivially_copyable_v<T>, "plain values only");
        bytes_.append(reinterpret_cast<const char*>(&v), sizeof v);
    }
    template <class T>
    void values(const std::vector<T>& v) {
        static_assert(std::is_trivially_copyable_v<T>, "plain values only");
        value(static_cast<std::uint64_t>(v.size()));
        if (!v.empty()) bytes_.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
    }
    void text(const std::string& s) {
        value(static_cast<std::uint64_t>(s.size()));
        bytes_ += s;
    }
    std::string take() { return std::move(bytes_); }

private:
    std::string bytes_;
};

/// Reads what ByteWriter wrote, in the same order. The bytes come from our own child, so a
/// short read is an internal failure (std::logic_error), not bad input.
class ByteReader {
public:
    explicit ByteReader(const std::string& bytes) : bytes_(bytes) {}
    template <class T>
    T value() {
        T v;
        std::memcpy(&v, take(sizeof v), sizeof v);
        return v;
    }
    template <class T>
    std::vector<T> values() {
        const std::uint64_t n = value<std::uint64_t>();
        if (n > (bytes_.size() - at_) / sizeof(T)) throw std::logic_error("sandbox: a short result");
        std::vector<T> v(static_cast<std::size_t>(n));
        if (n) std::memcpy(v.data(), take(v.size() * sizeof(T)), v.size() * sizeof(T));
        return v;
    }
    std::string text() {
        const std::uint64_t n = value<std::uint64_t>();
        if (n > bytes_.size() - at_) throw std::logic_error("sandbox: a short result");
        return std::string(take(static_cast<std::size_t>(n)), static_cast<std::size_t>(n));
    }

private:
    const char* take(std::size_t n) {
        if (n > bytes_.size() - at_) throw std::logic_error("sandbox: a short result");
        const char* p = bytes_.data() + at_;
        at_ += n;
        return p;
    }
    const std::string& bytes_;
    std::size_t at_ = 0;
};

inline std::uint64_t file_bytes(const std::string& path) {
#if PROBEPLACE_HAS_SANDBOX
    struct stat st {};
    if (::stat(path.c_str(), &st) == 0 && st.st_size > 0) return static_cast<std::uint64_t>(st.st_size);
#else
    (void)path;
#endif
    return 0;
}

inline double decode_seconds(const DecodeLimits& limits, const std::string& path) {
    return limits.seconds > 0 ? limits.seconds : 30.0 + double(file_bytes(path)) / 2e6;
}

/// The memory bound for decoding `path` (see DecodeLimits::bytes_per_file_byte).
inline std::uint64_t decode_memory(const DecodeLimits& limits, const std::string& path) {
    if (!(limits.bytes_per_file_byte > 0.0)) return limits.memory_bytes;
    const double bound = double(std::uint64_t(256) << 20) + limits.bytes_per_file_byte * double(file_bytes(path));
    return bound < double(limits.memory_bytes) ? static_cast<std::uint64_t>(bound) : limits.memory_bytes;
}

inline std::string megabytes(std::uint64_t bytes) { return std::to_string((bytes + (1u << 20) - 1) >> 20) + " MB"; }

#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
inline constexpr bool kAddressSpaceLimitWorks = false;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer) || __has_feature(memory_sanitizer)
inline constexpr bool kAddressSpaceLimitWorks = false;
#else
inline constexpr bool kAddressSpaceLimitWorks = true;
#endif
#else
inline constexpr bool kAddressSpaceLimitWorks = true;
#endif

#if PROBEPLACE_HAS_SANDBOX
/// The address space this process maps now (Linux: /proc/self/statm), or 0 when unknown.
inline std::uint64_t mapped_bytes() {
    int fd = ::open("/proc/self/statm", O_RDONLY | O_CLOEXEC);
    if (fd < 0) return 0;
    char text[64] = {};
    const ssize_t n = ::read(fd, text, sizeof text - 1);
    ::close(fd);
    if (n <= 0) return 0;
    return std::strtoull(text, nullptr, 10) * static_cast<std::uint64_t>(::sysconf(_SC_PAGESIZE));
}

inline void write_all(int fd, const char* data, std::size_t size) {
    while (size > 0) {
        const ssize_t n = ::write(fd, data, size);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) return;
        data += n;
        size -= static_cast<std::size_t>(n);
    }
}
#endif

}  // namespace detail

/// Runs `decode()` (returning std::string, the result's bytes) for the file `path` under
/// `limits`, and returns what it returned. A probeplace::Error it throws is thrown again here
/// (same type and message); anything else that stops it (another exception, an allocation
/// past the limit, a signal, the time limit) becomes an InputError naming `path` and `decoder`.
template <class Decode>
std::string decode_isolated(const std::string& path, const char* decoder, const DecodeLimits& limits, Decode&& decode) {
    const auto in_process = [&]() -> std::string {
        try {
            return decode();
        } catch (const Error&) {
            throw;
        } catch (const std::bad_alloc&) {
            throw InputError(path + ": " + decoder + " ran out of memory decoding this file; it is damaged or larger than "
                             "this machine can hold");
        } catch (const std::exception& e) {
            throw InputError(path + ": " + decoder + " cannot decode this file: " + e.what());
        }
    };
#if PROBEPLACE_HAS_SANDBOX
    if (!limits.isolate) return in_process();
    const double seconds = detail::decode_seconds(limits, path);
    const std::uint64_t memory = detail::decode_memory(limits, path);
    const std::uint64_t mapped = detail::mapped_bytes();
    int fds[2];
    if (::pipe(fds) != 0) return in_process();
    const pid_t pid = ::fork();
    if (pid < 0) {
        ::close(fds[0]);
        ::close(fds[1]);
        return in_process();
    }
    if (pid == 0) {
        // The child: default signal dispositions (the parent's handlers clean up the parent's
        // outputs), the memory limit, then the decoder. It leaves with _exit: no atexit
        // handlers or static destructors of the parent's state run twice.
        ::close(fds[0]);
        for (const int s : {SIGINT, SIGTERM, SIGPIPE}) std::signal(s, SIG_DFL);
        // A decoder that crashes dies at once: no crash handler inherited from the parent (a
        // sanitizer's or a fuzzer's symbolises a stack for a second or more per crash, and
        // writes artifacts for what is a refusal), and no core file.
        for (const int s : {SIGABRT, SIGSEGV, SIGBUS, SIGFPE, SIGILL}) std::signal(s, SIG_DFL);
        {
            struct rlimit no_core {};
            ::setrlimit(RLIMIT_CORE, &no_core);
        }
        if (detail::kAddressSpaceLimitWorks && mapped > 0) {
            struct rlimit limit {};
            limit.rlim_cur = limit.rlim_max = static_cast<rlim_t>(mapped + memory);
            ::setrlimit(RLIMIT_AS, &limit);
        }
        char status = 'O';
        std::string body;
        try {
            body = decode();
        } catch (const FileError& e) {
            status = 'F';
            body = e.what();
        } catch (const Error& e) {
            status = 'I';
            body = e.what();
        } catch (const std::bad_alloc&) {
            status = 'M';
        } catch (const std::exception& e) {
            status = 'X';
            body = e.what();
        } catch (...) {
            status = 'X';
            body = "an unknown exception";
        }
        detail::write_all(fds[1], &status, 1);
        detail::write_all(fds[1], body.data(), body.size());
        ::_exit(0);
    }
    ::close(fds[1]);
    std::string received;
    bool timed_out = false, too_big = false;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    char buffer[65536];
    for (;;) {
        const double left = std::chrono::duration<double>(deadline - std::chrono::steady_clock::now()).count();
        if (left <= 0) {
            timed_out = true;
            break;
        }
        struct pollfd p {fds[0], POLLIN, 0};
        const int ready = ::poll(&p, 1, static_cast<int>(std::min(left * 1000.0 + 1.0, 1000.0)));
        if (ready < 0 && errno == EINTR) continue;
        if (ready <= 0) continue;
        const ssize_t n = ::read(fds[0], buffer, sizeof buffer);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) break;
        received.append(buffer, static_cast<std::size_t>(n));
        if (received.size() > memory) {
            too_big = true;
            break;
        }
    }
    ::close(fds[0]);
    if (timed_out || too_big) ::kill(pid, SIGKILL);
    int status = 0;
    while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
    }
    const std::string what = path + ": " + decoder;
    if (timed_out)
    {
        char limit[32];
        std::snprintf(limit, sizeof limit, "%g", seconds);
        throw InputError(what + " did not finish decoding this file within " + limit +
                         " s (the decode limit); it is damaged, or raise the limit");
    }
    if (too_big) throw InputError(what + " decoded more than " + detail::megabytes(memory) + " from this file");
    if (WIFSIGNALED(status)) {
        const int s = WTERMSIG(status);
        // A kernel that refuses memory past RLIMIT_AS can also end the child with SIGSEGV or
        // SIGKILL (an allocation that succeeds lazily); either way the file asked for it.
        throw InputError(what + " crashed decoding this file (signal " + std::to_string(s) + ", " + ::strsignal(s) +
                         "); it is damaged, or it needs more than " + detail::megabytes(memory) +
                         " of memory (the decode limit)");
    }
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0 || received.empty())
        throw InputError(what + " stopped decoding this file (exit status " +
                         std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : -1) + ")");
    const char kind = received[0];
    std::string body = received.substr(1);
    switch (kind) {
        case 'O': return body;
        case 'F': throw FileError(body);
        case 'I': throw InputError(body);
        case 'M':
            throw InputError(what + " needs more than " + detail::megabytes(memory) +
                             " of memory to decode this file (the decode limit); it is damaged, or raise the limit");
        default: throw InputError(what + " cannot decode this file: " + body);
    }
#else
    return in_process();
#endif
}

}  // namespace probeplace
