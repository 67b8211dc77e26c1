// Where the real scenes of ../shared/scenes are: $PROBEPLACE_SHARED_SCENES, else the folder next
// to the source tree (PROBEPLACE_SHARED_SCENES_DIR, set by CMake). Empty when absent, so that
// callers skip with a message.
#pragma once

#include <cstdlib>
#include <fstream>
#include <string>

namespace probeplace_test {

inline std::string shared_scene(const std::string& relative) {
    std::string root;
    if (const char* env = std::getenv("PROBEPLACE_SHARED_SCENES")) root = env;
#ifdef PROBEPLACE_SHARED_SCENES_DIR
    if (root.empty()) root = PROBEPLACE_SHARED_SCENES_DIR;
#endif
    const std::string path = root + "/" + relative;
    return !root.empty() && std::ifstream(path).good() ? path : std::string();
}

}  // namespace probeplace_test
