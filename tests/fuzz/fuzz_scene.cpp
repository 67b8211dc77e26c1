// libFuzzer: the scene@1 reader. Mesh paths resolve in an empty folder (mesh loading has
// harnesses of its own); built-in scenes load as given.
#include "fuzz_common.hpp"
#include "probeplace/scene/scene_file.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    return probeplace_fuzz::run(
        [&] { probeplace::parse_scene(probeplace_fuzz::as_text(data, size), "fuzz.json", "/nonexistent/"); });
}
