// libFuzzer: the .vdb probe-field reader (our checks, then OpenVDB's decoding).
#include "fuzz_common.hpp"
#include "probeplace/vdb/probe_field.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    const std::string path = probeplace_fuzz::file_with("fuzz.vdb", data, size);
    return probeplace_fuzz::run([&] { probeplace::read_probe_set_vdb(path); });
}
