// Bake layer against analytic oracles: the furnace, a constant sky, a point light's delta, a
// rectangular area light (solid angle and Lambert's vector irradiance), occlusion, validity,
// virtual offset, determinism, and the default noise on the Cornell box.
#include <cmath>
#include <cstdio>
#include <cstring>
#include <vector>

#include <gtest/gtest.h>
#include <glm/geometric.hpp>

#include "probeplace/bake.hpp"
#include "probeplace/scene/builtin.hpp"

using namespace probeplace;

namespace {

struct Baker {
    EmbreeDevice device;
    EmbreeScene embree;
    PathTracer tracer;
    explicit Baker(const Scene& s) : device(), embree(device, s), tracer(s, embree) {}
};

template <class E>
typename E::Coefficients row(const BakeResult& r, std::size_t i) {
    typename E::Coefficients c{};
    for (int k = 0; k < E::kCount; ++k)
        for (int ch = 0; ch < 3; ++ch) c[k][ch] = r.coefficients[i * 3 * E::kCount + 3 * k + ch];
    return c;
}

/// A closed box with fronts facing inwards (a room) or outwards (a solid).
Scene closed_box(const glm::vec3& lo, const glm::vec3& hi, const Material& m, bool inward) {
    Scene s;
    const auto id = s.add_material(m);
    detail::add_box(s, lo, hi, id);
    if (inward)
        for (auto& t : s.triangles) std::swap(t[1], t[2]);
    return s;
}

const double kY0 = 0.28209479177387814347;  // the SH DC basis function, 1/(2 sqrt(pi))

}  // namespace

// Inside a closed box with albedo rho and emission Le everywhere, L = Le (1 - rho^(B+1)) / (1 - rho)
// after B bounces (a geometric series), in every direction.
TEST(Bake, FurnaceMatchesTheGeometricSeries) {
    const double rho = 0.5, le = 1.0;
    const Scene s = closed_box({-1, -1, -1}, {1, 2, 1}, {"furnace", glm::vec3(float(rho)), glm::vec3(float(le))}, true);
    Baker b(s);
    BakeSettings settings;
    settings.samples = 4096;
    settings.bounces = 24;
    const std::vector<glm::vec3> points = {{0, 0, 0}, {0.5f, 1.5f, -0.3f}, {-0.9f, -0.9f, 0.9f}};
    const BakeResult sh = bake_points<SH3>(b.tracer, points, settings);
    const BakeResult cube = bake_points<AmbientCube>(b.tracer, points, settings);
    const double expected = le * (1.0 - std::pow(rho, settings.bounces + 1)) / (1.0 - rho);
    const double dc = expected * 4.0 * kPi * kY0;
    for (std::size_t i = 0; i < points.size(); ++i) {
        const auto c = row<SH3>(sh, i);
        // 5 standard errors (the estimate's own) plus 0.5% for the spread of an 8-batch variance.
        const double tolerance = 5.0 * sh.noise[i] + 0.005;
        EXPECT_LT(sh.noise[i], 0.01) << i;
        EXPECT_NEAR(c[0].x, dc, tolerance * dc) << i;
        for (int k = 1; k < SH3::kCount; ++k) EXPECT_NEAR(c[k].y, 0.0, tolerance * dc) << i << " k=" << k;
        for (const glm::dvec3 n : {glm::dvec3(0, 1, 0), glm::dvec3(1, 0, 0), glm::dvec3(0, 0, -1)})
            EXPECT_NEAR(irradiance<SH3>(c, n).z, kPi * expected, 2.0 * tolerance * kPi * expected) << i;
        const auto a = row<AmbientCube>(cube, i);
        for (int k = 0; k < AmbientCube::kCount; ++k)
            EXPECT_NEAR(a[k].x, expected, 3.0 * (5.0 * cube.noise[i] + 0.005) * expected) << i << " k=" << k;
        EXPECT_EQ(sh.validity[i], 0.0f);  // every first hit is a front face
    }
}

// An unoccluded point under a constant sky L sees L everywhere: irradiance pi L for every normal.
// A sun adds E Y_k(towards the sun) (its 0.27 degree disc moves Y_k by < 1e-4 relative).
TEST(Bake, ConstantSkyAndSun) {
    Scene s;
    s.sky.type = Sky::Type::constant;
    s.sky.zenith = {0.5f, 0.7f, 1.0f};
    Baker b(s);
    BakeSettings settings;
    settings.samples = 4096;
    const BakeResult r = bake_points<SH3>(b.tracer, {{0, 0, 0}, {3, -2, 1}}, settings);
    for (std::size_t i = 0; i < 2; ++i) {
        const auto c = row<SH3>(r, i);
        for (const glm::dvec3 n : {glm::dvec3(0, 1, 0), glm::dvec3(0, -1, 0), glm::normalize(glm::dvec3(1, 1, 1))}) {
            const glm::vec3 e = irradiance<SH3>(c, n);
            // The DC of a constant is exact; bands 1-2 carry the R2 quadrature error of 512 points
            // per batch (about 1e-3, falling like 1/N), averaged over the 8 rotations.
            EXPECT_NEAR(e.x, kPi * 0.5, 3e-3 * kPi * 0.5);
            EXPECT_NEAR(e.z, kPi * 1.0, 3e-3 * kPi);
        }
        EXPECT_LT(r.noise[i], 1e-6);  // every batch sees the same constant
    }
    s.sky = Sky{};
    const glm::vec3 travel = glm::normalize(glm::vec3(-0.3f, -1.0f, -0.15f));
    s.sun_lights.push_back({travel, glm::vec3(8.0f, 7.44f, 6.56f), 0.27f});
    Baker sun(s);
    const auto c = row<SH3>(bake_points<SH3>(sun.tracer, {{0, 0, 0}}, settings), 0);
    double basis[SH3::kCount];
    SH3::basis(-glm::dvec3(travel), basis);
    for (int k = 0; k < SH3::kCount; ++k) EXPECT_NEAR(c[k].x, 8.0 * basis[k], 1e-3) << k;
}

// A point light of intensity I at distance d over a black plane: the probe's coefficients are
// exactly (I / d^2) Y_k(towards the light) and the irradiance is that delta filtered by SH3's
// clamped-cosine kernel, (I / d^2) (1/4 + cos/2 + 5/32 (3 cos^2 - 1)) (Ramamoorthi & Hanrahan 2001).
TEST(Bake, PointLightIsADeltaOfIrradianceIOverDSquared) {
    Scene s;
    const auto black = s.add_material({"black", glm::vec3(0.0f), glm::vec3(0.0f)});
    s.add_quad({-10, 0, -10}, {-10, 0, 10}, {10, 0, 10}, {10, 0, -10}, black);
    const glm::vec3 light(0.5f, 3.0f, -0.2f), probe(0.0f, 1.0f, 0.0f), intensity(10.0f, 8.0f, 6.0f);
    s.point_lights.push_back({light, intensity});
    Baker b(s);
    BakeSettings settings;
    settings.samples = 64;
    const auto c = row<SH3>(bake_points<SH3>(b.tracer, {probe}, settings), 0);
    const glm::dvec3 to = glm::dvec3(light) - glm::dvec3(probe);
    const double d2 = glm::dot(to, to);
    const glm::dvec3 w = to / std::sqrt(d2);
    double basis[SH3::kCount];
    SH3::basis(w, basis);
    for (int k = 0; k < SH3::kCount; ++k) EXPECT_NEAR(c[k].x, 10.0 / d2 * basis[k], 1e-5) << k;
    for (const glm::dvec3 n : {w, glm::dvec3(0, 1, 0), glm::dvec3(1, 0, 0)}) {
        const double cosine = glm::dot(n, w);
        const double filtered = 8.0 / d2 * (0.25 + 0.5 * cosine + 5.0 / 32.0 * (3.0 * cosine * cosine - 1.0));
        EXPECT_NEAR(irradiance<SH3>(c, n).y, filtered, 1e-5);
    }
    // Towards the light the band-limited value is I/d^2 within the 6.25% SH3 kernel excess at 0 degrees.
    EXPECT_NEAR(irradiance<SH3>(c, w).y, 8.0 / d2, 0.0625 * 8.0 / d2 + 1e-5);
}

// A one-sided rectangle of radiance Le above the probe: the DC is Le Y0 Omega (solid angle from
// Van Oosterom & Strackee 1983) and the band-1 y coefficient is Le sqrt(3/4pi) Phi_y, with Phi the
// vector irradiance of Lambert's polygon formula, Phi = 1/2 sum_i theta_i n_i. Exercises both MIS
// strategies (light sampling and direction sampling) of the probe.
TEST(Bake, RectangularAreaLightMatchesSolidAngleAndVectorIrradiance) {
    Scene s;
    const glm::vec3 corner(-0.4f, 1.0f, -0.7f), e1(1.0f, 0.0f, 0.0f), e2(0.0f, 0.0f, 1.2f);
    s.add_quad_light(corner, e1, e2, glm::vec3(2.0f));  // e1 x e2 points down: the front faces the probe
    ASSERT_LT(s.normal(0).y, 0.0f);
    Baker b(s);
    BakeSettings settings;
    settings.samples = 4096;
    const auto r = bake_points<SH3>(b.tracer, {{0, 0, 0}}, settings);
    const auto c = row<SH3>(r, 0);
    const glm::dvec3 v[4] = {glm::dvec3(corner), glm::dvec3(corner + e1), glm::dvec3(corner + e1 + e2), glm::dvec3(corner + e2)};
    double omega = 0.0;
    for (int t = 1; t <= 2; ++t) {  // two triangles (v0, vt, vt+1)
        const glm::dvec3 a = v[0], bb = v[t], cc = v[t + 1];
        const double la = glm::length(a), lb = glm::length(bb), lc = glm::length(cc);
        const double num = glm::dot(a, glm::cross(bb, cc));
        const double den = la * lb * lc + glm::dot(a, bb) * lc + glm::dot(a, cc) * lb + glm::dot(bb, cc) * la;
        omega += 2.0 * std::fabs(std::atan2(num, den));
    }
    glm::dvec3 phi(0.0);
    for (int i = 0; i < 4; ++i) {
        const glm::dvec3 a = glm::normalize(v[i]), bb = glm::normalize(v[(i + 1) % 4]);
        phi += 0.5 * std::acos(glm::dot(a, bb)) * glm::normalize(glm::cross(a, bb));
    }
    const double dc = 2.0 * kY0 * omega;
    EXPECT_NEAR(c[0].x, dc, dc * (5.0 * r.noise[0] + 2e-3));
    const double band1 = 2.0 * 0.48860251190291992159 * std::fabs(phi.y);
    EXPECT_NEAR(c[1].x, band1, band1 * (5.0 * r.noise[0] + 5e-3));
    EXPECT_LT(r.noise[0], 0.005);
}

// A probe inside a closed box receives nothing from a point light, a sun or a sky outside it.
TEST(Bake, ClosedBoxOccludesEveryLight) {
    Scene s = closed_box({-1, -1, -1}, {1, 1, 1}, {"grey", glm::vec3(0.8f), glm::vec3(0.0f)}, true);
    s.point_lights.push_back({{0, 5, 0}, glm::vec3(100.0f)});
    s.sun_lights.push_back({{0, -1, 0}, glm::vec3(10.0f), 0.27f});
    s.sky.type = Sky::Type::constant;
    s.sky.zenith = glm::vec3(1.0f);
    Baker b(s);
    BakeSettings settings;
    settings.samples = 256;
    const BakeResult r = bake_points<SH2>(b.tracer, {{0, 0, 0}, {0.9f, 0.9f, 0.9f}}, settings);
    for (float v : r.coefficients) EXPECT_EQ(v, 0.0f);
}

// Probes inside a solid (outward fronts) see back faces only; probes outside see none. The
// virtual offset moves an inside probe out through the nearest wall.
TEST(Bake, ValidityFlagsProbesInsideGeometryAndVirtualOffsetMovesThemOut) {
    Scene s = closed_box({-1, 0, -1}, {1, 2, 1}, {"solid", glm::vec3(0.5f), glm::vec3(0.0f)}, false);
    s.sky.type = Sky::Type::constant;
    s.sky.zenith = glm::vec3(1.0f);
    Baker b(s);
    BakeSettings settings;
    settings.samples = 256;
    const std::vector<glm::vec3> points = {{0, 1, 0}, {0.9f, 1, 0}, {3, 1, 0}, {0, 3, 0}};
    BakeResult r = bake_points<SH2>(b.tracer, points, settings);
    EXPECT_EQ(r.validity[0], 1.0f);
    EXPECT_EQ(r.validity[1], 1.0f);
    EXPECT_EQ(r.valid[0], 0);
    EXPECT_EQ(r.validity[2], 0.0f);
    EXPECT_EQ(r.validity[3], 0.0f);
    EXPECT_EQ(r.valid[2], 1);
    settings.virtual_offset = true;
    r = bake_points<SH2>(b.tracer, points, settings);
    const Box solid{{-1, 0, -1}, {1, 2, 1}};
    EXPECT_EQ(r.offset[1], 1);
    EXPECT_FALSE(solid.contains(r.positions[1]));
    EXPECT_GT(r.positions[1].x, 1.0f);  // the +x wall is the nearest and the dominant back face
    EXPECT_NEAR(r.positions[1].x, 1.0f, 0.1f);
    EXPECT_EQ(r.valid[1], 1);
    EXPECT_EQ(r.offset[2], 0);
    EXPECT_EQ(r.positions[2], points[2]);
}

// Same seed: bit-identical output with 1 and 2 threads and across runs; another seed differs.
TEST(Bake, DeterministicForAnyThreadCount) {
    const Scene s = builtin_scene("cornell-box");
    Baker b(s);
    BakeSettings settings;
    settings.samples = 128;
    std::vector<glm::vec3> points;
    for (int i = 0; i < 12; ++i) points.push_back({-0.8f + 0.14f * i, 0.2f + 0.13f * i, 0.5f - 0.07f * i});
    BakeOptions one, two;
    one.threads = 1;
    two.threads = 2;
    const BakeResult a = bake_points<SH3>(b.tracer, points, settings, one);
    const BakeResult c = bake_points<SH3>(b.tracer, points, settings, two);
    const BakeResult d = bake_points<SH3>(b.tracer, points, settings, two);
    EXPECT_EQ(0, std::memcmp(a.coefficients.data(), c.coefficients.data(), a.coefficients.size() * sizeof(float)));
    EXPECT_EQ(0, std::memcmp(c.coefficients.data(), d.coefficients.data(), c.coefficients.size() * sizeof(float)));
    EXPECT_EQ(a.noise, c.noise);
    EXPECT_EQ(a.rays, c.rays);
    settings.seed = 2;
    EXPECT_NE(bake_points<SH3>(b.tracer, points, settings, two).coefficients, a.coefficients);
}

// Per-probe seeding: a point's bake depends on its position alone, so a permuted list, a
// subset (a shard) or a second bake of the stored, virtually offset position (a second stage)
// gives the same bits; visibility and the validity test likewise.
TEST(Bake, PointBitsDependOnThePositionNotOnTheListOrTheSplit) {
    const Scene s = builtin_scene("cornell-box");
    Baker b(s);
    BakeSettings settings;
    settings.samples = 128;
    settings.virtual_offset = true;
    std::vector<glm::vec3> points;
    for (int i = 0; i < 10; ++i) points.push_back({-0.8f + 0.15f * i, 0.2f + 0.13f * i, 0.5f - 0.07f * i});
    points.push_back({-0.33f, 0.2f, -0.39f});  // inside the short block: moved out by the virtual offset
    const std::size_t row = 3 * SH3::kCount;
    const BakeResult all = bake_points<SH3>(b.tracer, points, settings);
    ASSERT_EQ(all.offset.back(), 1);
    const std::vector<std::size_t> order = {10, 7, 3, 0, 9};  // another order, and a subset
    std::vector<glm::vec3> picked;
    for (const auto i : order) picked.push_back(points[i]);
    const BakeResult part = bake_points<SH3>(b.tracer, picked, settings);
    for (std::size_t j = 0; j < order.size(); ++j) {
        const std::size_t i = order[j];
        EXPECT_EQ(0, std::memcmp(&part.coefficients[j * row], &all.coefficients[i * row], row * sizeof(float))) << i;
        EXPECT_EQ(part.noise[j], all.noise[i]);
        EXPECT_EQ(part.positions[j], all.positions[i]);
        EXPECT_EQ(part.validity[j], all.validity[i]);
    }
    // The moved probe baked again where it is stored, without the offset: the same bits.
    settings.virtual_offset = false;
    const BakeResult again = bake_points<SH3>(b.tracer, {all.positions.back()}, settings);
    EXPECT_EQ(0, std::memcmp(again.coefficients.data(), &all.coefficients[10 * row], row * sizeof(float)));
    EXPECT_EQ(again.noise[0], all.noise.back());
    // Visibility and validity follow the same rule.
    const auto vis = bake_visibility(b.tracer, points, 256, 4.0, 3, 2);
    const auto vis_part = bake_visibility(b.tracer, picked, 256, 4.0, 3, 1);
    const auto valid = point_validity(b.tracer, points, 64, 5);
    const auto valid_part = point_validity(b.tracer, picked, 64, 5);
    for (std::size_t j = 0; j < order.size(); ++j) {
        EXPECT_EQ(0, std::memcmp(&vis_part[j * kVisibilityFloats], &vis[order[j] * kVisibilityFloats], kVisibilityFloats * sizeof(float)));
        EXPECT_EQ(valid_part[j], valid[order[j]]);
    }
    // Another position, however close, draws other numbers.
    EXPECT_NE(point_key(points[0]), point_key(glm::vec3(points[0].x, points[0].y, std::nextafter(points[0].z, 1.0f))));
    EXPECT_EQ(point_key(glm::vec3(0.0f, 1.0f, 2.0f)), point_key(glm::vec3(-0.0f, 1.0f, 2.0f)));
}

// Adaptive sampling: a probe stops at the minimum batch count where its noise already holds
// (a constant sky: every batch sees the same light), and elsewhere traces batches until its
// noise holds or it reaches the most samples; the stop depends on the probe's own numbers, so
// the bits are the same for any thread count, and the estimate stays unbiased (the adaptive
// Cornell bake agrees with a fixed bake of many more samples within their noise).
TEST(Bake, AdaptiveSamplingStopsAtTheNoiseTargetAndIsDeterministic) {
    Scene sky;
    sky.sky.type = Sky::Type::constant;
    sky.sky.zenith = {0.5f, 0.7f, 1.0f};
    Baker constant(sky);
    BakeSettings settings;
    settings.samples = 1024;
    settings.noise_target = 0.01;
    const BakeResult flat = bake_points<SH3>(constant.tracer, {{0, 0, 0}}, settings);
    EXPECT_EQ(flat.samples[0], 1024u);  // the 16 batches of the minimum
    // Every direction sees 0.5: the DC term is exact, L 2 sqrt(pi). The irradiance also holds the
    // band 1 and 2 terms, estimated from 1024 directions: plain Monte Carlo would err by about
    // sqrt(4 pi / 1024) 0.5 (2 pi / 3) Y10(up) = 3.6% of it (one standard deviation), the
    // rotated lattices by less.
    EXPECT_NEAR(flat.coefficients[0], 0.5 * 2.0 * std::sqrt(kPi), 1e-5);
    EXPECT_EQ(flat.noise[0], 0.0f);
    EXPECT_NEAR(irradiance<SH3>(row<SH3>(flat, 0), glm::dvec3(0, 1, 0)).x, kPi * 0.5, 0.036 * kPi * 0.5);

    const Scene s = builtin_scene("cornell-box");
    Baker b(s);
    std::vector<glm::vec3> points;
    for (int i = 0; i < 10; ++i) points.push_back({-0.8f + 0.16f * i, 0.15f + 0.17f * i, 0.6f - 0.12f * i});
    settings.samples = 512;
    settings.noise_target = 0.01;
    settings.max_samples = 16384;
    BakeOptions one, two;
    one.threads = 1;
    two.threads = 2;
    const BakeResult a = bake_points<SH3>(b.tracer, points, settings, one);
    const BakeResult c = bake_points<SH3>(b.tracer, points, settings, two);
    EXPECT_EQ(0, std::memcmp(a.coefficients.data(), c.coefficients.data(), a.coefficients.size() * sizeof(float)));
    EXPECT_EQ(a.samples, c.samples);
    bool varied = false;
    BakeSettings fixed;
    fixed.samples = 65536;
    const BakeResult reference = bake_points<SH3>(b.tracer, points, fixed, two);
    for (std::size_t i = 0; i < points.size(); ++i) {
        EXPECT_EQ(a.samples[i] % 32, 0u);  // whole batches of 512 / 16
        EXPECT_GE(a.samples[i], 512u);
        EXPECT_LE(a.samples[i], 16384u);
        EXPECT_TRUE(a.noise[i] <= 0.01 || a.samples[i] == 16384u) << i << ": noise " << a.noise[i];
        varied = varied || a.samples[i] != a.samples[0];
        // Unbiased: the mean radiance (DC) within a few of its own standard errors of the reference's.
        const double dc = a.coefficients[i * 27 + 1], truth = reference.coefficients[i * 27 + 1];
        EXPECT_NEAR(dc, truth, 5.0 * std::max(double(a.noise[i]), 1e-3) * std::fabs(truth)) << i;
    }
    EXPECT_TRUE(varied) << "every probe took the same count: the rule is not adaptive";
    settings.max_samples = -1;
    EXPECT_THROW(bake_points<SH3>(b.tracer, points, settings), InputError);
}

// The packet calls the baker uses for a probe's rays agree with the single-ray calls, lane by
// lane, for full and partial packets (Cornell box: shared edges, a light opening, closed walls).
TEST(Bake, PacketRaysAgreeWithSingleRays) {
    const Scene s = builtin_scene("cornell-box");
    Baker b(s);
    TraceContext context;
    RandomStream rng(3, 0);
    int hits = 0, mismatched = 0, blocked = 0;
    for (int trial = 0; trial < 400; ++trial) {
        const glm::dvec3 o(-0.8 + 1.6 * rng.uniform(), 0.1 + 1.7 * rng.uniform(), -0.8 + 1.6 * rng.uniform());
        const int count = 1 + trial % PathTracer::kPacket;
        glm::dvec3 d[PathTracer::kPacket];
        double tfar[PathTracer::kPacket];
        for (int k = 0; k < count; ++k) {
            d[k] = uniform_sphere({rng.uniform(), rng.uniform()});
            tfar[k] = 0.05 + 2.0 * rng.uniform();
        }
        PathTracer::Hit packet[PathTracer::kPacket];
        bool visible[PathTracer::kPacket];
        b.tracer.intersect_packet(o, d, count, packet, context);
        b.tracer.occluded_packet(o, d, tfar, count, visible, context);
        for (int k = 0; k < count; ++k) {
            const PathTracer::Hit single = b.tracer.intersect(o, d[k], context);
            ASSERT_EQ(packet[k].hit, single.hit);
            if (single.hit) {
                ++hits;
                EXPECT_NEAR(packet[k].t, single.t, 1e-5 * (1.0 + single.t));
                // on a shared edge either triangle is a correct hit
                mismatched += packet[k].triangle != single.triangle;
            }
            const bool single_visible = b.tracer.unoccluded(o, d[k], tfar[k], context);
            EXPECT_EQ(visible[k], single_visible);
            blocked += !single_visible;
        }
    }
    std::printf("%d hits, %d on the other triangle of an edge, %d blocked\n", hits, mismatched, blocked);
    EXPECT_GT(hits, 1000);
    EXPECT_LT(mismatched, 5);
    EXPECT_GT(blocked, 500);
}

// The defaults keep the mean noise under 0.5% of the mean radiance over a grid of Cornell-box
// probes, the figure BakeSettings documents.
TEST(Bake, DefaultsKeepCornellBoxNoiseUnderHalfAPercent) {
    const Scene s = builtin_scene("cornell-box");
    Baker b(s);
    std::vector<glm::vec3> points;
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            for (int k = 0; k < 3; ++k) points.push_back({-0.85f + 0.85f * i, 0.1f + 0.85f * j, -0.85f + 0.85f * k});
    const BakeResult r = bake_points<SH3>(b.tracer, points, BakeSettings{});
    double mean = 0.0;
    for (std::size_t i = 0; i < points.size(); ++i) {
        mean += r.noise[i] / points.size();
        EXPECT_LT(r.noise[i], 0.03) << i;
        EXPECT_GT(r.coefficients[i * 27 + 1], 0.0f);  // lit: green DC > 0
        EXPECT_EQ(r.valid[i], 1);
    }
    EXPECT_LT(mean, 0.005);
    std::printf("Cornell box, default bake: mean relative noise %.4f over %zu probes\n", mean, points.size());
}

TEST(Bake, ProgressReportsAndCancellationStops) {
    const Scene s = builtin_scene("cornell-box");
    Baker b(s);
    BakeSettings settings;
    settings.samples = 16;
    settings.batches = 2;
    std::vector<glm::vec3> points(40, glm::vec3(0, 1, 0));
    std::size_t last = 0;
    BakeOptions options;
    options.progress = [&](std::size_t done, std::size_t total) {
        EXPECT_EQ(total, points.size());
        last = std::max(last, done);
        return true;
    };
    bake_points<SH2>(b.tracer, points, settings, options);
    EXPECT_EQ(last, points.size());
    options.progress = [](std::size_t done, std::size_t) { return done < 5; };
    EXPECT_THROW(bake_points<SH2>(b.tracer, points, settings, options), Cancelled);
    settings.samples = 1;
    EXPECT_THROW(bake_points<SH2>(b.tracer, points, settings), InputError);
}

// Light leak geometry: a probe in the unlit room of two-rooms gets light only through the door,
// so it is much darker than one in the lit room, but not black (the doorway lets bounces in).
TEST(Bake, TwoRoomsUnlitRoomIsDarkerButNotBlack) {
    const Scene s = builtin_scene("two-rooms");
    Baker b(s);
    BakeSettings settings;
    settings.samples = 512;
    const BakeResult r = bake_points<SH2>(b.tracer, {{-2.0f, 1.5f, 0.0f}, {2.5f, 1.5f, 1.5f}}, settings);
    const float lit = r.coefficients[1], unlit = r.coefficients[12 + 1];
    EXPECT_GT(unlit, 0.0f);
    EXPECT_LT(unlit, 0.3f * lit);
}

// A spot light is a point light times smoothstep(cos outer, cos inner, cos angle): full on the
// axis, zero outside the outer cone, and the smoothstep value in between (PBRT's fall-off).
TEST(Bake, SpotLightFollowsItsCone) {
    Scene s;
    SpotLight spot;
    spot.position = {0, 2, 0};
    spot.direction = {0, -1, 0};
    spot.intensity = glm::vec3(4.0f);
    spot.inner_angle_degrees = 20.0f;
    spot.outer_angle_degrees = 40.0f;
    s.spot_lights.push_back(spot);
    Baker b(s);
    BakeSettings settings;
    settings.samples = 16;
    settings.batches = 2;
    const double angle = glm::radians(30.0);
    const std::vector<glm::vec3> points = {{0, 0, 0}, {float(2.0 * std::tan(angle)), 0, 0}, {2, 0, 0}};
    const BakeResult r = bake_points<SH2>(b.tracer, points, settings);
    const auto dc = [&](std::size_t i) { return double(r.coefficients[i * 12]) / kY0; };  // = I/d^2 x falloff
    EXPECT_NEAR(dc(0), 4.0 / 4.0, 1e-5);
    const double d2 = 4.0 + 4.0 * std::tan(angle) * std::tan(angle);
    const double t = (std::cos(angle) - std::cos(glm::radians(40.0))) / (std::cos(glm::radians(20.0)) - std::cos(glm::radians(40.0)));
    EXPECT_NEAR(dc(1), 4.0 / d2 * t * t * (3.0 - 2.0 * t), 1e-5);
    EXPECT_EQ(dc(2), 0.0);  // 45 degrees off the axis: outside the outer cone
}

// indirect_only drops exactly the light that reaches the probe without a bounce: in the furnace
// (rho = 1/2, Le = 1, B bounces) what is left is the series without its first term.
TEST(Bake, IndirectOnlyDropsUnbouncedLight) {
    const Scene s = closed_box({-1, -1, -1}, {1, 1, 1}, {"furnace", glm::vec3(0.5f), glm::vec3(1.0f)}, true);
    Baker b(s);
    BakeSettings settings;
    settings.samples = 4096;
    settings.bounces = 1;
    settings.russian_roulette_depth = 8;
    settings.indirect_only = true;
    const BakeResult r = bake_points<SH2>(b.tracer, {{0.1f, 0.2f, -0.3f}}, settings);
    const double l = double(r.coefficients[0]) / (4.0 * kPi * kY0);
    EXPECT_NEAR(l, 0.5, 0.5 * (5.0 * r.noise[0] + 0.005));  // rho Le: one bounce only
    settings.bounces = 0;
    for (float v : bake_points<SH2>(b.tracer, {{0.1f, 0.2f, -0.3f}}, settings).coefficients) EXPECT_EQ(v, 0.0f);
}

// Embree's device errors become probeplace::Error carrying Embree's message: provoke one with an
// invalid geometry type, then check.
TEST(Bake, EmbreeErrorsBecomeExceptions) {
    EmbreeDevice device;
    EXPECT_NO_THROW(device.check("nothing yet"));
    RTCGeometry geometry = rtcNewGeometry(device.get(), static_cast<RTCGeometryType>(9999));
    if (geometry) rtcReleaseGeometry(geometry);
    try {
        device.check("rtcNewGeometry");
        FAIL() << "no error";
    } catch (const Error& e) {
        EXPECT_NE(std::string(e.what()).find("embree: rtcNewGeometry: "), std::string::npos) << e.what();
    }
    EXPECT_NO_THROW(device.check("after the error was reported"));
}

// The warps' sincos against libm over [0, 2 pi]: the Taylor remainder bound is 1.8e-9.
TEST(Sampling, FastSincosMatchesLibm) {
    double worst = 0.0;
    for (int i = 0; i <= 100000; ++i) {
        const double x = 2.0 * kPi * i / 100000.0;
        double s, c;
        fast_sincos(x, s, c);
        worst = std::max({worst, std::fabs(s - std::sin(x)), std::fabs(c - std::cos(x))});
    }
    EXPECT_LT(worst, 2e-9);
}
