// libFuzzer: the probes@1 JSON reader.
#include "fuzz_common.hpp"
#include "probeplace/io/probe_set.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    return probeplace_fuzz::run([&] { probeplace::parse_probe_set(probeplace_fuzz::as_text(data, size), "fuzz.json"); });
}
