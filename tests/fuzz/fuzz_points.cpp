// libFuzzer: the points@1 reader (which also reads a probes@1 file's EPs).
#include "fuzz_common.hpp"
#include "probeplace/io/points.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    return probeplace_fuzz::run([&] { probeplace::parse_points(probeplace_fuzz::as_text(data, size), "fuzz.json", "sh2"); });
}
