// What every libFuzzer harness of ours shares: the reader under test may refuse its input with
// a probeplace::Error (that is the contract: a message naming the file); anything else escaping
// it, or a crash, is a finding. Readers that take a path get the input through a file of
// their extension in a private temporary folder.
#pragma once

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>
#include <unistd.h>

#include "probeplace/core/error.hpp"

namespace probeplace_fuzz {

inline std::string as_text(const std::uint8_t* data, std::size_t size) {
    return std::string(reinterpret_cast<const char*>(data), size);
}

/// A file `name` holding the input, in a folder of this process's own (removed at exit by
/// the fuzzing script's temporary root).
inline std::string file_with(const std::string& name, const std::uint8_t* data, std::size_t size) {
    static const std::string folder = [] {
        const char* base = std::getenv("TMPDIR");
        std::string f = std::string(base ? base : "/tmp") + "/probeplace_fuzz_" + std::to_string(::getpid());
        std::string command = "mkdir -p '" + f + "'";
        if (std::system(command.c_str()) != 0) std::abort();
        return f;
    }();
    const std::string path = folder + "/" + name;
    std::FILE* f = std::fopen(path.c_str(), "wb");
    if (!f) std::abort();
    if (size && std::fwrite(data, 1, size, f) != size) std::abort();
    std::fclose(f);
    return path;
}

/// Runs the reader: a refusal (probeplace::Error) is fine, any other exception is a finding.
template <class F>
int run(F&& reader) {
    try {
        reader();
    } catch (const probeplace::Error&) {
    } catch (const std::exception& e) {
        std::fprintf(stderr, "probeplace fuzz: not a probeplace::Error: %s\n", e.what());
        std::abort();
    }
    return 0;
}

}  // namespace probeplace_fuzz
