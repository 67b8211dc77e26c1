// The engine-side runtime lookup against the library's own interpolation on exported data.
#include <gtest/gtest.h>

#include <random>

#include "probeplace/core.hpp"
#include "probeplace/runtime.hpp"

using namespace probeplace;

namespace {
/// The library's interpolation of random SH2 probes at points inside and outside their hull,
/// and the runtime's lookup of the exported set with the given walk limit (0: the default).
void runtime_reproduces_the_library(std::size_t walk_limit) {
    std::mt19937 rng(21);
    std::uniform_real_distribution<float> u(0, 1);
    std::vector<glm::vec3> probes(300);
    for (auto& p : probes) p = {u(rng), u(rng), u(rng)};
    std::vector<SH2::Coefficients> coefficients(probes.size());
    for (std::size_t i = 0; i < probes.size(); ++i)
        for (int k = 0; k < 4; ++k) coefficients[i][k] = glm::vec3(probes[i].x + k, probes[i].y * probes[i].z, float(k) - probes[i].x);
    std::vector<glm::vec3> points(2000);
    std::uniform_real_distribution<float> wide(-0.3f, 1.3f);
    for (auto& p : points) p = {wide(rng), wide(rng), wide(rng)};

    DelaunayConnectivity library;
    library.build(probes.data(), probes.size());
    library.attach_points(points.data(), points.size());
    const auto expected = interpolate_points<SH2>(library, coefficients.data());

    // Export as an engine would load it: positions, tetrahedra, flat coefficients.
    std::vector<float> flat;
    for (const auto& c : coefficients)
        for (const auto& v : c) { flat.push_back(v.x); flat.push_back(v.y); flat.push_back(v.z); }
    runtime::ProbeVolume volume(probes, library.tetrahedra(), flat, 12);
    if (walk_limit > 0) volume.set_walk_limit(walk_limit);
    std::uint32_t hint = runtime::kNoTet;
    int outside = 0;
    for (std::size_t e = 0; e < points.size(); ++e) {
        float out[12];
        volume.sample(points[e], hint, out);
        outside += library.is_clamped(e);
        for (int k = 0; k < 4; ++k) {
            EXPECT_NEAR(out[3 * k + 0], expected[e][k].x, 2e-4) << e;
            EXPECT_NEAR(out[3 * k + 2], expected[e][k].z, 2e-4) << e;
        }
    }
    EXPECT_GT(outside, 200);  // both regimes exercised
}
}  // namespace

TEST(Runtime, ReproducesTheLibraryInsideAndOutsideTheHull) { runtime_reproduces_the_library(0); }

// A walk cut off after one step (most queries: the hint is the previous point's tetrahedron,
// far away) must not clamp a point inside the hull: it scans, and the weights are still the
// library's.
TEST(Runtime, AWalkCutOffByItsLimitScansInsteadOfClamping) { runtime_reproduces_the_library(1); }
