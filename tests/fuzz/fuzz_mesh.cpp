// libFuzzer: our mesh loader (header checks, OBJ line scan, then OpenMesh) on OBJ, PLY and OFF.
// The first byte picks the format; the rest is the file.
#include "fuzz_common.hpp"
#include "probeplace/scene/mesh_loader.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    if (size == 0) return 0;
    static const char* const kNames[3] = {"fuzz.obj", "fuzz.ply", "fuzz.off"};
    const std::string path = probeplace_fuzz::file_with(kNames[data[0] % 3], data + 1, size - 1);
    return probeplace_fuzz::run([&] {
        probeplace::Scene scene;
        probeplace::load_mesh(path, scene);
    });
}
