// Compiled by check_core_only.cmake with -H: runtime.hpp alone, as an engine includes it.
#include "probeplace/runtime.hpp"

int main() {
    const probeplace::runtime::Weights w;
    return static_cast<int>(w.probes[0]);
}
