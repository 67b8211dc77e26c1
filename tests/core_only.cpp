// Compiled by check_core_only.cmake with -H: every header it pulls in must be ours, GLM's or
// the standard library's.
#include "probeplace/core.hpp"
#include "probeplace/runtime.hpp"

int main() {
    probeplace::SH3::Coefficients c{};
    return static_cast<int>(probeplace::mean<probeplace::SH3>(c).x);
}
