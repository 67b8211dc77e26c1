/// @file
/// @brief OutputFiles: the files of one command written as one transaction. Each output is
/// written to a temporary beside its target; only when all of them are complete are they
/// renamed into place. An error, SIGINT or SIGTERM before that leaves no temporary and no
/// replaced file; outputs that would overwrite an input or each other are refused before any
/// work. POSIX and the standard library only.
///
/// Temporaries are named `.<name>.probeplace-part.<pid>` in the target's folder. A run killed
/// with SIGKILL leaves them behind; the next OutputFiles that declares an output in that folder
/// removes those whose process is gone.
#pragma once

#include <atomic>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <string>
#include <vector>

#include <dirent.h>
#include <limits.h>
#include <sys/stat.h>
#include <unistd.h>

#include "probeplace/core/error.hpp"

namespace probeplace {
namespace detail {

/// The temporaries of uncommitted outputs, in fixed storage so that a signal handler may read
/// them (async-signal-safe: no allocation, atomics only).
struct TemporaryRegistry {
    static constexpr int kSlots = 64;
    static constexpr std::size_t kPathMax = 4096;
    char paths[kSlots][kPathMax];
    std::atomic<int> state[kSlots];  // 0 free, 1 being written, 2 holds a path
    std::atomic<bool> committing{false};
    std::atomic<int> pending_signal{0};
};
inline TemporaryRegistry& temporaries() {
    static TemporaryRegistry registry{};
    return registry;
}
inline int register_temporary(const std::string& path) {
    TemporaryRegistry& r = temporaries();
    if (path.size() >= TemporaryRegistry::kPathMax) return -1;
    for (int i = 0; i < TemporaryRegistry::kSlots; ++i) {
        int expected = 0;
        if (r.state[i].compare_exchange_strong(expected, 1)) {
            std::memcpy(r.paths[i], path.c_str(), path.size() + 1);
            r.state[i].store(2, std::memory_order_release);
            return i;
        }
    }
    return -1;  // more than kSlots live temporaries: a signal then leaves this one behind
}
inline void unregister_temporary(int slot) {
    if (slot >= 0) temporaries().state[slot].store(0, std::memory_order_release);
}

/// The folder of `path` ("." for a bare name) and its last component.
inline std::string parent_folder(const std::string& path) {
    const std::size_t slash = path.find_last_of('/');
    return slash == std::string::npos ? "." : (slash == 0 ? "/" : path.substr(0, slash));
}
inline std::string file_name(const std::string& path) {
    const std::size_t slash = path.find_last_of('/');
    return slash == std::string::npos ? path : path.substr(slash + 1);
}

inline constexpr const char* kPartTag = ".probeplace-part.";

/// The temporary a file is written to before its rename: `.<name>.probeplace-part.<pid>` in
/// the same folder (a rename across folders could cross file systems).
inline std::string temporary_name(const std::string& path) {
    return parent_folder(path) + "/." + file_name(path) + kPartTag + std::to_string(static_cast<long>(::getpid()));
}

/// A temporary registered for the signal handler while it lives.
class RegisteredTemporary {
public:
    explicit RegisteredTemporary(const std::string& path) : slot_(register_temporary(path)) {}
    ~RegisteredTemporary() { unregister_temporary(slot_); }
    RegisteredTemporary(const RegisteredTemporary&) = delete;
    RegisteredTemporary& operator=(const RegisteredTemporary&) = delete;

private:
    int slot_;
};

[[noreturn]] inline void exit_on_signal(int signal_number) {
    TemporaryRegistry& r = temporaries();
    for (int i = 0; i < TemporaryRegistry::kSlots; ++i)
        if (r.state[i].load(std::memory_order_acquire) == 2) ::unlink(r.paths[i]);
    const char* message = signal_number == SIGTERM ? "probeplace: terminated (SIGTERM); no output was written\n"
                                                   : "probeplace: interrupted (SIGINT); no output was written\n";
    const ssize_t ignored = ::write(2, message, std::strlen(message));
    (void)ignored;
    ::_exit(128 + signal_number);
}

inline void on_output_signal(int signal_number) {
    TemporaryRegistry& r = temporaries();
    // Renaming the outputs into place: finish that, then exit (OutputFiles::commit).
    if (r.committing.load()) {
        r.pending_signal.store(signal_number);
        return;
    }
    exit_on_signal(signal_number);
}

/// `path` with its folder resolved to an absolute path (as given when it does not exist).
inline std::string resolved(const std::string& path) {
    char buffer[PATH_MAX];
    if (!::realpath(parent_folder(path).c_str(), buffer)) return path;
    return std::string(buffer) + "/" + file_name(path);
}
/// Whether a and b name the same file: the same device and inode where both exist, else the
/// same resolved path.
inline bool same_file(const std::string& a, const std::string& b) {
    struct stat sa, sb;
    if (::stat(a.c_str(), &sa) == 0 && ::stat(b.c_str(), &sb) == 0)
        return sa.st_dev == sb.st_dev && sa.st_ino == sb.st_ino;
    return resolved(a) == resolved(b);
}

/// Removes `.*.probeplace-part.<pid>` files in `folder` whose process no longer exists.
inline void remove_stale_temporaries(const std::string& folder) {
    DIR* dir = ::opendir(folder.c_str());
    if (!dir) return;
    while (const dirent* entry = ::readdir(dir)) {
        const std::string name = entry->d_name;
        const std::size_t tag = name.rfind(kPartTag);
        if (name.empty() || name[0] != '.' || tag == std::string::npos) continue;
        const std::string digits = name.substr(tag + std::strlen(kPartTag));
        char* end = nullptr;
        const long pid = std::strtol(digits.c_str(), &end, 10);
        if (digits.empty() || *end != '\0' || pid <= 0) continue;
        if (pid == static_cast<long>(::getpid())) continue;
        if (::kill(static_cast<pid_t>(pid), 0) == 0 || errno == EPERM) continue;  // still running
        ::unlink((folder + "/" + name).c_str());
    }
    ::closedir(dir);
}

}  // namespace detail

/// Installs the SIGINT and SIGTERM handler of OutputFiles: the temporaries of every
/// uncommitted output are removed, a message says that nothing was written, and the process
/// exits with 128 + the signal (130, 143). A signal that arrives while a commit renames its
/// files waits for the commit to finish.
inline void install_output_signal_handlers() {
    struct sigaction action {};
    action.sa_handler = detail::on_output_signal;
    sigemptyset(&action.sa_mask);
    ::sigaction(SIGINT, &action, nullptr);
    ::sigaction(SIGTERM, &action, nullptr);
    // A file size limit (ulimit -f) then fails the write with EFBIG, an error like a full disk,
    // instead of killing the process with the temporaries in place.
    std::signal(SIGXFSZ, SIG_IGN);
}

class OutputFiles {
public:
    /// inputs: the files the command reads; no output may be one of them.
    explicit OutputFiles(std::vector<std::string> inputs = {}) : inputs_(std::move(inputs)) {}
    OutputFiles(const OutputFiles&) = delete;
    OutputFiles& operator=(const OutputFiles&) = delete;
    ~OutputFiles() { abandon(); }

    /// Declares an output before any work is done: refused (InputError naming `option`) when it
    /// is an input, another output, or a folder; stale temporaries in its folder are removed.
    void declare(const std::string& path, const std::string& option) {
        if (path.empty()) throw InputError(option + ": the output path is empty");
        for (const std::string& input : inputs_)
            if (detail::same_file(path, input))
                throw InputError(option + ": " + path + " is also an input (" + input + "); it would be overwritten");
        for (const Output& o : outputs_)
            if (detail::same_file(path, o.path))
                throw InputError(option + ": " + path + " is also the output of " + o.option);
        struct stat st;
        if (::stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode))
            throw InputError(option + ": " + path + " is a folder");
        detail::remove_stale_temporaries(detail::parent_folder(path));
        outputs_.push_back({path, option, "", -1, false});
    }

    /// Writes a declared output to its temporary with `writer(temporary_path)`, which must
    /// create the file or throw.
    void stage(const std::string& path, const std::function<void(const std::string&)>& writer) {
        Output& o = find(path);
        if (o.staged) throw Error("OutputFiles: " + path + " is staged twice");
        o.temporary = detail::temporary_name(path);
        o.slot = detail::register_temporary(o.temporary);
        writer(o.temporary);
        o.staged = true;
    }
    /// Writes `bytes` to a declared output's temporary.
    void stage(const std::string& path, const std::string& bytes) {
        stage(path, [&](const std::string& temporary) {
            std::FILE* f = std::fopen(temporary.c_str(), "wb");
            if (!f) throw FileError(path + ": cannot open for writing: " + std::strerror(errno));
            const bool written = std::fwrite(bytes.data(), 1, bytes.size(), f) == bytes.size();
            const bool closed = std::fclose(f) == 0;
            if (!written || !closed) throw FileError(path + ": write failed: " + std::strerror(errno));
        });
    }

    /// Renames every output into place; all must be staged. A signal meanwhile is handled once
    /// all are in place.
    void commit() {
        for (const Output& o : outputs_) {
            if (!o.staged) throw Error("OutputFiles: " + o.path + " was declared but not written");
            struct stat st;  // a folder put there since declare() would fail its rename half-way
            if (::stat(o.path.c_str(), &st) == 0 && S_ISDIR(st.st_mode))
                throw FileError(o.option + ": " + o.path + " is a folder");
        }
        detail::TemporaryRegistry& r = detail::temporaries();
        r.committing.store(true);
        std::string failed;
        for (Output& o : outputs_) {
            if (failed.empty() && std::rename(o.temporary.c_str(), o.path.c_str()) != 0)
                failed = o.path + ": cannot replace the file: " + std::strerror(errno);
            if (failed.empty()) {
                detail::unregister_temporary(o.slot);
                o.slot = -1;
                o.temporary.clear();
            }
        }
        r.committing.store(false);
        if (const int signal_number = r.pending_signal.exchange(0)) {
            if (!failed.empty()) abandon();
            detail::exit_on_signal(signal_number);
        }
        if (!failed.empty()) throw FileError(failed);
        outputs_.clear();
    }

private:
    struct Output {
        std::string path, option, temporary;
        int slot;
        bool staged;
    };
    Output& find(const std::string& path) {
        for (Output& o : outputs_)
            if (o.path == path) return o;
        throw Error("OutputFiles: " + path + " was not declared");
    }
    /// Removes every temporary not yet renamed.
    void abandon() noexcept {
        for (Output& o : outputs_) {
            if (!o.temporary.empty()) ::unlink(o.temporary.c_str());
            detail::unregister_temporary(o.slot);
            o.slot = -1;
            o.temporary.clear();
        }
    }
    std::vector<std::string> inputs_;
    std::vector<Output> outputs_;
};

}  // namespace probeplace
