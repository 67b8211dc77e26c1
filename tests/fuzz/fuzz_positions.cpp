// libFuzzer: the positions reader (JSON or "x y z" lines).
#include "fuzz_common.hpp"
#include "probeplace/io/positions.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    return probeplace_fuzz::run([&] { probeplace::parse_positions(probeplace_fuzz::as_text(data, size), "fuzz.txt"); });
}
