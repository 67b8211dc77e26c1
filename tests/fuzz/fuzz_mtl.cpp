// libFuzzer: the MTL Kd/Ke parser.
#include "fuzz_common.hpp"
#include "probeplace/scene/obj_materials.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    return probeplace_fuzz::run([&] { probeplace::parse_mtl(probeplace_fuzz::as_text(data, size), "fuzz.mtl"); });
}
