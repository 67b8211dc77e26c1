// Placement and EP scatter against brute force: grid counts from the spacing, Poisson-disk
// minimum distance (all pairs) and maximality (random probes of the volume), culling against
// exact point-triangle distances, scatter uniformity (chi-square), and the walkable band checked
// with vertical rays cast by brute force over the triangles.
#include <cmath>
#include <algorithm>
#include <cstdio>
#include <map>
#include <random>
#include <vector>

#include <gtest/gtest.h>
#include <glm/geometric.hpp>

#include "brute_force.hpp"
#include "probeplace/bake/embree_scene.hpp"
#include "probeplace/core/delaunay_connectivity.hpp"
#include "probeplace/core/placement.hpp"
#include "probeplace/scene/builtin.hpp"
#include "probeplace/vdb/placement.hpp"

using namespace probeplace;

namespace {

double distance_to_scene(const Scene& s, const glm::dvec3& q) {  // brute force over all triangles
    double best = 1e300;
    for (const auto& t : s.triangles) {
        const glm::dvec3 a(s.vertices[t[0]]), b(s.vertices[t[1]]), c(s.vertices[t[2]]);
        double w[3];
        best = std::min(best, std::sqrt(detail::closest_on_triangle(&a.x, &b.x, &c.x, &q.x, w)));
    }
    return best;
}

/// Distance down to the first triangle below q and whether it faces up (brute force).
bool first_below(const Scene& s, const glm::dvec3& q, double& gap, bool& up) {
    const test::RayHit h = test::first_hit(s, q, {0, -1, 0});
    gap = h.t;
    if (std::isfinite(h.t)) up = glm::normalize(glm::dvec3(s.normal(h.triangle))).y > 0.7;
    return std::isfinite(h.t);
}

std::vector<PlacementBox> boxes_of(const Scene& s) {
    std::vector<PlacementBox> out;
    for (const auto& b : s.probe_volumes) out.push_back({b.min, b.max});
    return out;
}

}  // namespace

TEST(Placement, GridCountsAndPositionsFollowFromSpacing) {
    // x: extent 1.0 / 0.25 -> 5 points from 0; y: 2.1 / 0.25 = 8.4 -> 9 points, margin 0.05 each side.
    const auto p = place_grid({{{0, 0, 0}, {1.0f, 2.1f, 0.5f}}}, 0.25);
    ASSERT_EQ(p.size(), 5u * 9u * 3u);
    for (std::size_t n = 0; n < p.size(); ++n) {
        const std::size_t i = n / 27, j = (n / 3) % 9, k = n % 3;
        EXPECT_NEAR(p[n].x, 0.25 * i, 1e-6);
        EXPECT_NEAR(p[n].y, 0.05 + 0.25 * j, 1e-6);
        EXPECT_NEAR(p[n].z, 0.25 * k, 1e-6);
    }
    EXPECT_EQ(place_grid({{{0, 0, 0}, {0.1f, 0.1f, 0.1f}}}, 1.0).size(), 1u);  // a box smaller than the spacing: its centre
    EXPECT_THROW(place_grid({{{0, 0, 0}, {1, 1, 1}}}, 0.0), InputError);
    EXPECT_THROW(place_grid({{{0, 0, 0}, {1, 1, 1}}}, -1.0), InputError);
    EXPECT_THROW(place_grid({}, 1.0), InputError);
    EXPECT_THROW(place_grid({{{0, 0, 0}, {0, 1, 1}}}, 0.5), InputError);
}

TEST(Placement, JitteredGridStaysInItsCellsAndIsDeterministic) {
    const std::vector<PlacementBox> box = {{{0, 0, 0}, {2, 1, 1}}};
    const auto grid = place_grid(box, 0.2);
    const auto a = place_jittered_grid(box, 0.2, 1.0, 5), b = place_jittered_grid(box, 0.2, 1.0, 5);
    ASSERT_EQ(a.size(), grid.size());
    EXPECT_EQ(a, b);
    EXPECT_NE(a, place_jittered_grid(box, 0.2, 1.0, 6));
    double moved = 0.0;
    for (std::size_t i = 0; i < a.size(); ++i)
        for (int k = 0; k < 3; ++k) {
            EXPECT_LE(std::fabs(a[i][k] - grid[i][k]), 0.1f + 1e-6f);
            moved += std::fabs(a[i][k] - grid[i][k]) / (3.0 * a.size());
        }
    EXPECT_NEAR(moved, 0.05, 0.01);  // mean |U(-0.1, 0.1)| = 0.05 (clamping at the faces lowers it a little)
}

TEST(Placement, PoissonDiskKeepsTheMinimumDistanceAndIsMaximal) {
    const std::vector<PlacementBox> boxes = {{{0, 0, 0}, {1.5f, 1, 1}}, {{1.5f, 0, 0}, {2, 0.5f, 0.5f}}};
    const double r = 0.2;
    const auto p = place_poisson_disk(boxes, r, 11);
    ASSERT_GT(p.size(), 100u);
    for (std::size_t i = 0; i < p.size(); ++i)
        for (std::size_t j = i + 1; j < p.size(); ++j)
            ASSERT_GE(glm::distance(glm::dvec3(p[i]), glm::dvec3(p[j])), r * (1.0 - 1e-6)) << i << " " << j;
    // Maximal: no random point of the volume is r away from every sample (it would fit).
    std::mt19937 random(3);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    int fits = 0;
    for (int n = 0; n < 20000; ++n) {
        const auto& b = boxes[n % 2];
        const glm::dvec3 q(b.min.x + u(random) * (b.max.x - b.min.x), b.min.y + u(random) * (b.max.y - b.min.y),
                           b.min.z + u(random) * (b.max.z - b.min.z));
        double nearest = 1e300;
        for (const auto& s : p) nearest = std::min(nearest, glm::distance(q, glm::dvec3(s)));
        fits += nearest >= r;
    }
    EXPECT_EQ(fits, 0);
    EXPECT_EQ(p, place_poisson_disk(boxes, r, 11));
}

TEST(Placement, CullingKeepsOnlyProbesFarFromEveryTriangle) {
    const Scene s = builtin_scene("cornell-box");
    const auto dense = place_grid(boxes_of(s), 0.1);
    const double min_distance = 0.08;
    const DistanceField field = scene_distance_field(s, 0.02, 0.2);
    CullReport report;
    const auto kept = cull_probes(dense, field, min_distance, false, report);
    EXPECT_EQ(report.input, dense.size());
    EXPECT_EQ(report.kept + report.dropped_near_surface, dense.size());
    EXPECT_GT(report.dropped_near_surface, 0u);
    EXPECT_EQ(kept.size(), report.kept_indices.size());
    std::size_t brute_force_far = 0;
    for (const auto& q : dense) brute_force_far += distance_to_scene(s, glm::dvec3(q)) >= min_distance;
    for (const auto& q : kept) ASSERT_GE(distance_to_scene(s, glm::dvec3(q)), min_distance);
    // The lower bound is conservative by at most about two voxel diagonals: few far probes are lost.
    EXPECT_GE(kept.size(), brute_force_far * 9 / 10);
    CullReport moved_report;
    const auto volumes = boxes_of(s);
    const auto moved = cull_probes(dense, field, min_distance, true, moved_report, &volumes);
    EXPECT_GT(moved_report.moved, 0u);
    EXPECT_GE(moved.size(), kept.size());
    for (const auto& q : moved) ASSERT_GE(distance_to_scene(s, glm::dvec3(q)), min_distance);
}

namespace {
/// `s` with every vertex and volume mapped by p -> sign * p + shift (sign per axis); a mirror
/// (an odd number of negative signs) reverses the triangles' winding so that faces keep facing
/// the same side.
Scene transformed(const Scene& s, const glm::dvec3& sign, const glm::dvec3& shift) {
    Scene out = s;
    const auto map = [&](const glm::vec3& p) { return glm::vec3(sign * glm::dvec3(p) + shift); };
    for (auto& v : out.vertices) v = map(v);
    if (sign.x * sign.y * sign.z < 0)
        for (auto& t : out.triangles) std::swap(t.y, t.z);
    for (auto& b : out.probe_volumes) {
        const glm::vec3 a = map(b.min), c = map(b.max);
        b = {glm::min(a, c), glm::max(a, c)};
    }
    return out;
}

/// Two mirror-image rooms: room A is [0, 4] x [0, 3] x [0, 3] (inward faces, a table), room B its
/// mirror image across x = 4.05 (so a 0.1 thick dividing wall), as one scene.
Scene mirror_rooms() {
    Scene a;
    const auto m = a.add_material({"white", glm::vec3(0.7f), glm::vec3(0.0f)});
    const auto quad = [&](glm::vec3 p, glm::vec3 q, glm::vec3 r, glm::vec3 t) { a.add_quad(p, q, r, t, m); };
    quad({0, 0, 0}, {0, 0, 3}, {4, 0, 3}, {4, 0, 0});  // floor (up)
    quad({0, 3, 0}, {4, 3, 0}, {4, 3, 3}, {0, 3, 3});  // ceiling (down)
    quad({0, 0, 0}, {0, 3, 0}, {0, 3, 3}, {0, 0, 3});  // x = 0 (+x)
    quad({4, 0, 0}, {4, 0, 3}, {4, 3, 3}, {4, 3, 0});  // x = 4 (-x)
    quad({0, 0, 0}, {4, 0, 0}, {4, 3, 0}, {0, 3, 0});  // z = 0 (+z)
    quad({0, 0, 3}, {0, 3, 3}, {4, 3, 3}, {4, 0, 3});  // z = 3 (-z)
    quad({1.1f, 0.75f, 1.2f}, {1.1f, 0.75f, 2.05f}, {2.3f, 0.75f, 2.05f}, {2.3f, 0.75f, 1.2f});  // table top
    Scene out = a;
    const Scene b = transformed(a, {-1, 1, 1}, {8.1, 0, 0});
    const std::uint32_t base = static_cast<std::uint32_t>(out.vertices.size());
    out.vertices.insert(out.vertices.end(), b.vertices.begin(), b.vertices.end());
    for (std::size_t t = 0; t < b.triangles.size(); ++t)
        out.add_triangle(b.triangles[t].x + base, b.triangles[t].y + base, b.triangles[t].z + base, m);
    out.probe_volumes = {{{0.05f, 0.05f, 0.05f}, {8.05f, 2.95f, 2.95f}}};
    return out;
}

/// Culls `probes` in `scene` with the exact query (first) and with the field alone (second), as
/// kept flags.
using KeptFlags = std::pair<std::vector<std::uint8_t>, std::vector<std::uint8_t>>;
KeptFlags kept_flags(const Scene& scene, const std::vector<glm::vec3>& probes, double voxel, double min_distance) {
    const DistanceField field = scene_distance_field(scene, voxel, min_distance + 4.0 * voxel * std::sqrt(3.0));
    const EmbreeDevice device;
    const EmbreeScene embree(device, scene);
    const NearestSurfaceQuery query = nearest_surface_query(embree, scene);
    KeptFlags out;
    for (const bool exact : {true, false}) {
        CullReport report;
        cull_probes(probes, field, min_distance, false, report, nullptr, exact ? &query : nullptr);
        auto& flags = exact ? out.first : out.second;
        flags.assign(probes.size(), 0);
        for (const auto i : report.kept_indices) flags[i] = 1;
    }
    return out;
}
}  // namespace

TEST(Placement, EmbreeNearestSurfaceIsTheBruteForceDistance) {
    const Scene s = builtin_scene("two-rooms");
    const EmbreeDevice device;
    const EmbreeScene embree(device, s);
    const Box b = s.bounds();
    std::mt19937 random(7);
    std::uniform_real_distribution<double> u(-0.2, 1.2);
    for (int n = 0; n < 3000; ++n) {
        const glm::dvec3 q(b.min.x + u(random) * (b.max.x - b.min.x), b.min.y + u(random) * (b.max.y - b.min.y),
                           b.min.z + u(random) * (b.max.z - b.min.z));
        const double truth = distance_to_scene(s, q);
        const NearestSurface near = nearest_surface(embree, s, q, 1e30);
        ASSERT_NEAR(near.distance, truth, 1e-12 * (1.0 + truth)) << n;
        ASSERT_NEAR(glm::distance(near.point, q), truth, 1e-9) << n;
        ASSERT_LE(distance_to_scene(s, near.point), 1e-9) << n;  // the point lies on a triangle
        // A radius below the distance finds nothing; one just above finds it.
        EXPECT_TRUE(std::isinf(nearest_surface(embree, s, q, 0.999 * truth).distance)) << n;
        EXPECT_NEAR(nearest_surface(embree, s, q, 1.001 * truth + 1e-9).distance, truth, 1e-12 * (1.0 + truth)) << n;
    }
}

TEST(Placement, ExactCullingKeepsExactlyTheProbesFarEnough) {
    const Scene s = builtin_scene("cornell-box");
    const auto dense = place_jittered_grid(boxes_of(s), 0.05, 1.0, 3);
    for (const double min_distance : {0.02, 0.08, 0.13}) {
        const auto kept = kept_flags(s, dense, 0.03, min_distance).first;
        std::size_t far = 0;
        for (std::size_t i = 0; i < dense.size(); ++i) {
            const double d = distance_to_scene(s, glm::dvec3(dense[i]));
            if (std::fabs(d - min_distance) < 1e-9) continue;  // a tie: either answer is right
            ASSERT_EQ(kept[i], d >= min_distance ? 1 : 0) << i << " at distance " << d << " of " << min_distance;
            far += d >= min_distance;
        }
        EXPECT_GT(far, 0u);
        EXPECT_LT(far, dense.size());
    }
    // Moving by the exact nearest point: every moved probe ends just past the distance (by brute
    // force), inside the volumes, and more probes are kept than without moving.
    const double min_distance = 0.08;
    const DistanceField field = scene_distance_field(s, 0.03, min_distance + 4.0 * 0.03 * std::sqrt(3.0));
    const EmbreeDevice device;
    const EmbreeScene embree(device, s);
    const NearestSurfaceQuery exact = nearest_surface_query(embree, s);
    const auto volumes = boxes_of(s);
    CullReport kept_report, moved_report;
    const auto kept = cull_probes(dense, field, min_distance, false, kept_report, &volumes, &exact);
    const auto moved = cull_probes(dense, field, min_distance, true, moved_report, &volumes, &exact);
    EXPECT_GT(moved_report.moved, 0u);
    EXPECT_GT(moved.size(), kept.size());
    std::size_t just_past = 0;
    for (const auto& q : moved) {
        const double d = distance_to_scene(s, glm::dvec3(q));
        ASSERT_GE(d, min_distance);
        just_past += d < min_distance * 1.01;
        bool inside = false;
        for (const auto& b : volumes)
            inside |= q.x >= b.min.x && q.y >= b.min.y && q.z >= b.min.z && q.x <= b.max.x && q.y <= b.max.y && q.z <= b.max.z;
        ASSERT_TRUE(inside);
    }
    EXPECT_GE(just_past, moved_report.moved / 2);  // pushed to the distance, not beyond it
}

TEST(Placement, CullingIsInvariantUnderTranslationAndMirroring) {
    // The exact decision keeps the same probes of a translated or mirrored Cornell box (the field's
    // lattice stays anchored at the origin, so the lower bound alone would not).
    const Scene s = builtin_scene("cornell-box");
    const auto dense = place_grid(boxes_of(s), 0.07);
    const std::vector<std::pair<glm::dvec3, glm::dvec3>> maps = {
        {{1, 1, 1}, {13.37, -2.513, 7.1}}, {{-1, 1, 1}, {0, 0, 0}}, {{1, 1, -1}, {0.011, 0, 0.3}}, {{-1, -1, 1}, {5, 5, 0}}};
    std::size_t lattice_differences = 0;
    for (const double min_distance : {0.03, 0.0875, 0.14}) {
        const auto [base, base_field] = kept_flags(s, dense, 0.02, min_distance);
        for (const auto& [sign, shift] : maps) {
            const Scene t = transformed(s, sign, shift);
            std::vector<glm::vec3> moved;
            for (const auto& p : dense) moved.emplace_back(sign * glm::dvec3(p) + shift);
            const auto [exact, field_only] = kept_flags(t, moved, 0.02, min_distance);
            EXPECT_EQ(exact, base) << min_distance;
            for (std::size_t i = 0; i < dense.size(); ++i) lattice_differences += field_only[i] != base_field[i];
        }
    }
    // The oracle can see the defect: the lower bound alone keeps different probes somewhere.
    EXPECT_GT(lattice_differences, 0u);
}

TEST(Placement, MirrorImageRoomsKeepMirrorImageProbes) {
    const Scene s = mirror_rooms();
    const auto volumes = boxes_of(s);
    const auto dense = place_grid(volumes, 0.3);  // centred in the volume: symmetric about x = 4.05
    // The mirror image of each probe in the grid (nearest, within float rounding).
    std::vector<std::size_t> mirror(dense.size());
    for (std::size_t i = 0; i < dense.size(); ++i) {
        const glm::dvec3 m(8.1 - double(dense[i].x), dense[i].y, dense[i].z);
        std::size_t best = 0;
        for (std::size_t j = 1; j < dense.size(); ++j)
            if (glm::distance(glm::dvec3(dense[j]), m) < glm::distance(glm::dvec3(dense[best]), m)) best = j;
        ASSERT_LT(glm::distance(glm::dvec3(dense[best]), m), 1e-5);
        mirror[i] = best;
    }
    std::size_t asymmetric_field = 0;
    // The grid's outer rows lie 0.15 from the walls and 0.25 from the dividing wall: thresholds
    // just either side of them, where the field's lower bound (0.035 voxels) cannot decide.
    for (const double min_distance : {0.1495, 0.1499, 0.1502, 0.2497, 0.2503}) {
        const auto [kept, field] = kept_flags(s, dense, 0.035, min_distance);
        std::size_t count = 0;
        for (std::size_t i = 0; i < dense.size(); ++i) {
            ASSERT_EQ(kept[i], kept[mirror[i]]) << dense[i].x << "," << dense[i].y << "," << dense[i].z << " at " << min_distance;
            asymmetric_field += field[i] != field[mirror[i]];
            count += kept[i];
        }
        EXPECT_GT(count, 0u);
    }
    EXPECT_GT(asymmetric_field, 0u);  // what the field's lower bound alone did (the rooms)
}

namespace {
/// The two-rooms scene's grid at its default spacing, culled exactly, and its surface layer.
struct Layered {
    Scene scene = builtin_scene("two-rooms");
    double spacing = 0.46, distance = 0.115;
    std::vector<glm::vec3> grid, layer;
    SurfaceLayerReport report;
    explicit Layered(const Scene* given = nullptr) {
        if (given) scene = *given;
        const auto volumes = boxes_of(scene);
        const DistanceField field = scene_distance_field(scene, spacing / 8, distance + 4.0 * spacing / 8 * std::sqrt(3.0));
        const EmbreeDevice device;
        const EmbreeScene embree(device, scene);
        const NearestSurfaceQuery exact = nearest_surface_query(embree, scene);
        CullReport culled;
        grid = cull_probes(place_grid(volumes, spacing), field, distance, false, culled, nullptr, &exact);
        layer = surface_layer(scene, volumes, spacing, distance * (1.0 + 1.0 / 64.0), Clearance(field, distance, &exact), grid, &report);
    }
};
}  // namespace

TEST(SurfaceLayer, ProbesInFrontOfBothFacesOfTheThinWallAndNowhereTooClose) {
    const Layered l;
    ASSERT_FALSE(l.layer.empty());
    EXPECT_EQ(l.report.candidates - l.report.near_dense, l.layer.size());
    const auto volumes = boxes_of(l.scene);
    std::size_t left = 0, right = 0;
    for (const auto& q : l.layer) {
        const double d = distance_to_scene(l.scene, glm::dvec3(q));  // brute force
        ASSERT_GE(d, l.distance) << q.x << "," << q.y << "," << q.z;
        ASSERT_LE(d, l.distance * (1.0 + 1.0 / 64.0) + 1e-5) << q.x << "," << q.y << "," << q.z;  // at the layer's offset
        double nearest = 1e300;
        for (const auto& g : l.grid) nearest = std::min(nearest, glm::distance(glm::dvec3(g), glm::dvec3(q)));
        ASSERT_GE(nearest, 0.25 * l.spacing);
        // Inside the span of the grid's outer rows (the hull of the grid is not moved).
        double lo = 1e300, hi = -1e300;
        for (const auto& g : l.grid) lo = std::min(lo, double(g.y)), hi = std::max(hi, double(g.y));
        ASSERT_GE(q.y, lo - 1e-5);
        ASSERT_LE(q.y, hi + 1e-5);
        // The dividing wall is the box |x| <= 0.05: the layer faces it from both rooms.
        if (std::fabs(std::fabs(q.x) - (0.05 + l.distance * (1.0 + 1.0 / 64.0))) < 1e-4) (q.x < 0 ? left : right) += 1;
    }
    EXPECT_GT(left, 20u);
    EXPECT_EQ(left, right);  // the wall and the grid are symmetric about x = 0
    // At most one per lattice cell and facing: no two layer probes closer than the spacing
    // on the same face (the cells are a spacing wide, the choice nearest each centre).
    // Deterministic and independent of the triangles' order.
    Scene shuffled = l.scene;
    std::mt19937 random(5);
    std::vector<std::size_t> order(shuffled.triangles.size());
    for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
    std::shuffle(order.begin(), order.end(), random);
    for (std::size_t i = 0; i < order.size(); ++i) {
        shuffled.triangles[i] = l.scene.triangles[order[i]];
        shuffled.triangle_material[i] = l.scene.triangle_material[order[i]];
    }
    EXPECT_EQ(Layered(&shuffled).layer, l.layer);
}

TEST(SurfaceLayer, TetrahedraCrossTheThinWallOnlyBetweenTheLayers) {
    // Points of the unlit room past the layer (and away from the doorway) must lie in
    // tetrahedra whose four probes are all in the unlit room: no light of the lit room is blended
    // into them. Without the layer, the grid's tetrahedra across the wall reach 0.23 into it.
    const Layered l;
    const auto mixed_fraction = [&](const std::vector<glm::vec3>& probes, double from) {
        DelaunayConnectivity d;
        d.build(probes.data(), probes.size());
        const auto tets = d.tetrahedra();
        std::mt19937 random(9);
        std::uniform_real_distribution<double> ux(from, 1.0), uy(0.4, 2.6), uz(1.0, 2.3);
        std::size_t mixed = 0, located = 0;
        const auto det = [](const glm::dvec3& a, const glm::dvec3& b, const glm::dvec3& c) { return glm::dot(a, glm::cross(b, c)); };
        for (int n = 0; n < 400; ++n) {
            const glm::dvec3 q(ux(random), uy(random), (n % 2 ? 1.0 : -1.0) * uz(random));
            for (const auto& t : tets) {  // brute force over the tetrahedra
                const glm::dvec3 a(probes[t[0]]), b(probes[t[1]]), c(probes[t[2]]), e(probes[t[3]]);
                const double whole = det(b - a, c - a, e - a);
                const double w1 = det(q - a, c - a, e - a) / whole, w2 = det(b - a, q - a, e - a) / whole,
                             w3 = det(b - a, c - a, q - a) / whole;
                if (std::min({1.0 - w1 - w2 - w3, w1, w2, w3}) < -1e-12) continue;
                ++located;
                bool lit = false;
                for (int k = 0; k < 4; ++k) lit |= probes[t[k]].x < 0.0f;
                mixed += lit;
                break;
            }
        }
        EXPECT_GT(located, 300u);
        return double(mixed) / double(std::max<std::size_t>(1, located));
    };
    std::vector<glm::vec3> with_layer = l.grid;
    with_layer.insert(with_layer.end(), l.layer.begin(), l.layer.end());
    const double slab = 0.05 + l.distance * (1.0 + 1.0 / 64.0) + 1e-3;
    EXPECT_EQ(mixed_fraction(with_layer, slab), 0.0);
    EXPECT_GT(mixed_fraction(l.grid, slab), 0.2);
}

namespace {
/// The Cornell box's free-space EP occupancy at `voxel`, 0.1 clear of surfaces.
openvdb::MaskGrid::Ptr cornell_occupancy(const Scene& s, double voxel) {
    const DistanceField field = scene_distance_field(s, 0.05, 0.3);
    OccupancySettings settings;
    settings.voxel_size = voxel;
    settings.clearance = 0.1;
    return evaluation_occupancy(s, field, boxes_of(s), settings);
}
}  // namespace

TEST(Scatter, CountExactPointsInActiveVoxelsUniformDensity) {
    const Scene s = builtin_scene("cornell-box");
    const auto mask = cornell_occupancy(s, 0.1);
    ASSERT_GT(mask->activeVoxelCount(), 1000u);
    const std::size_t count = 30000;
    const auto points = scatter_points(*mask, count, 9);
    ASSERT_EQ(points.size(), count);
    EXPECT_EQ(points, scatter_points(*mask, count, 9));
    std::map<openvdb::Coord, int> per_voxel;
    auto accessor = mask->getConstAccessor();
    for (const auto& p : points) {
        const openvdb::Coord c = mask->transform().worldToIndexCellCentered(openvdb::Vec3d(p.x, p.y, p.z));
        ASSERT_TRUE(accessor.isValueOn(c));
        ++per_voxel[c];
        EXPECT_GE(distance_to_scene(s, glm::dvec3(p)), 0.1 - 0.1 * std::sqrt(3.0) / 2.0 - 1e-6);
    }
    // Pearson chi-square over all active voxels: mean dof, sd sqrt(2 dof); 5 sd is p < 1e-6.
    const double voxels = double(mask->activeVoxelCount()), expected = count / voxels;
    double chi2 = 0.0;
    for (auto it = mask->cbeginValueOn(); it; ++it) {
        const auto found = per_voxel.find(it.getCoord());
        const double o = found == per_voxel.end() ? 0.0 : found->second;
        chi2 += (o - expected) * (o - expected) / expected;
    }
    EXPECT_NEAR(chi2, voxels - 1.0, 5.0 * std::sqrt(2.0 * (voxels - 1.0)));
}

TEST(Scatter, StratifiedFillsEveryVoxelAndEveryStratumToItsShare) {
    const Scene s = builtin_scene("cornell-box");
    const auto mask = cornell_occupancy(s, 0.05);
    const std::size_t voxels = mask->activeVoxelCount();
    ASSERT_GT(voxels, 20 * kStratumVoxels);
    // The voxels in tree order, with their stratum (kStratumVoxels consecutive voxels each).
    std::map<openvdb::Coord, std::size_t> stratum;
    for (auto it = mask->cbeginValueOn(); it; ++it) stratum[it.getCoord()] = stratum.size() / kStratumVoxels;
    ASSERT_EQ(stratum.size(), voxels);
    const std::size_t strata = (voxels + kStratumVoxels - 1) / kStratumVoxels;
    const auto count_per = [&](const std::vector<glm::vec3>& points, std::map<openvdb::Coord, int>& per_voxel,
                               std::vector<int>& per_stratum) {
        per_voxel.clear();
        per_stratum.assign(strata, 0);
        for (const auto& p : points) {
            const openvdb::Coord c = mask->transform().worldToIndexCellCentered(openvdb::Vec3d(p.x, p.y, p.z));
            const auto found = stratum.find(c);
            ASSERT_NE(found, stratum.end()) << "a point outside the active voxels";
            ++per_voxel[c];
            ++per_stratum[found->second];
        }
    };
    std::map<openvdb::Coord, int> per_voxel;
    std::vector<int> per_stratum;
    for (const double per : {0.1, 1.0, 2.5}) {
        const std::size_t count = static_cast<std::size_t>(per * double(voxels));
        const auto points = scatter_stratified(*mask, count, 4);
        ASSERT_EQ(points.size(), count) << per;
        EXPECT_EQ(points, scatter_stratified(*mask, count, 4));
        EXPECT_NE(points, scatter_stratified(*mask, count, 5));
        count_per(points, per_voxel, per_stratum);
        // Every stratum within one point of its share (the last one may be short).
        for (std::size_t j = 0; j + 1 < strata; ++j)
            EXPECT_LE(std::fabs(per_stratum[j] - per * double(kStratumVoxels)), 1.0 + 1e-9) << per << " stratum " << j;
        // Every voxel floor or ceil of the rate at and above one point per voxel.
        if (per >= 1.0) {
            EXPECT_EQ(per_voxel.size(), voxels) << per;
            for (const auto& [c, n] : per_voxel) EXPECT_LE(std::fabs(n - per), 1.0 - 1e-9) << per;
        } else {
            for (const auto& [c, n] : per_voxel) EXPECT_EQ(n, 1);  // the remainder goes to distinct voxels
        }
    }
    // The contrast: a uniform scatter of one point per voxel leaves about 1/e of them empty.
    const auto uniform = scatter_points(*mask, voxels, 4);
    count_per(uniform, per_voxel, per_stratum);
    EXPECT_NEAR(1.0 - double(per_voxel.size()) / double(voxels), std::exp(-1.0), 0.02);
    EXPECT_TRUE(scatter_stratified(*mask, 0, 1).empty());
}

TEST(Scatter, WalkableBandLiesAboveFloorsOnly) {
    for (const char* name : {"cornell-box", "two-rooms"}) {
        const Scene s = builtin_scene(name);
        const DistanceField field = scene_distance_field(s, 0.05, 0.3);
        OccupancySettings settings;
        settings.source = OccupancySettings::Source::walkable;
        settings.voxel_size = 0.1;
        settings.clearance = 0.1;
        settings.band_min = 0.2;
        settings.band_max = 0.8;
        const auto mask = evaluation_occupancy(s, field, boxes_of(s), settings);
        ASSERT_GT(mask->activeVoxelCount(), 100u) << name;
        std::size_t checked = 0;
        for (auto it = mask->cbeginValueOn(); it; ++it, ++checked) {
            const openvdb::Vec3d w = mask->transform().indexToWorld(it.getCoord());
            double gap = 0.0;
            bool up = false;
            ASSERT_TRUE(first_below(s, glm::dvec3(w.x(), w.y(), w.z()), gap, up)) << name;
            EXPECT_TRUE(up) << name << " at " << w;
            EXPECT_GE(gap, settings.band_min - settings.voxel_size) << name;
            EXPECT_LE(gap, settings.band_max + settings.voxel_size) << name;
        }
        EXPECT_GT(checked, 0u);
    }
}

TEST(Placement, BadInputGivesClearErrorsOrWarnings) {
    const Scene s = builtin_scene("cornell-box");
    std::vector<std::string> warnings;
    const auto inside = volumes_in_scene({{{10, 10, 10}, {11, 11, 11}}}, s.bounds(), warnings);
    EXPECT_TRUE(inside.empty());
    ASSERT_EQ(warnings.size(), 1u);
    EXPECT_NE(warnings[0].find("outside the scene"), std::string::npos);
    EXPECT_THROW(scene_distance_field(s, 0.0, 1.0), InputError);
    // A .vdb with a float grid only: no mask grid.
    openvdb::initialize();
    const std::string path = testing::TempDir() + "no_mask.vdb";
    auto density = openvdb::FloatGrid::create(0.0f);
    density->tree().setValueOn(openvdb::Coord(1, 2, 3), 1.0f);
    density->setName("density");
    openvdb::io::File(path).write({density});
    try {
        read_mask_grid(path);
        FAIL() << "no error";
    } catch (const FileError& e) {
        EXPECT_NE(std::string(e.what()).find("no mask grid"), std::string::npos);
        EXPECT_NE(std::string(e.what()).find(path), std::string::npos);
    }
    EXPECT_THROW(read_mask_grid(testing::TempDir() + "absent.vdb"), FileError);
    // A mask file that does hold a BoolGrid is accepted and filters points.
    auto mask = openvdb::BoolGrid::create(false);
    mask->setTransform(openvdb::math::Transform::createLinearTransform(0.5));
    mask->tree().setValueOn(openvdb::Coord(0, 0, 0), true);
    const std::string mask_path = testing::TempDir() + "mask.vdb";
    openvdb::io::File(mask_path).write({mask});
    const auto kept = inside_mask({{0.1f, 0.1f, 0.1f}, {2.0f, 0.0f, 0.0f}}, *read_mask_grid(mask_path));
    ASSERT_EQ(kept.size(), 1u);
    EXPECT_EQ(kept[0], glm::vec3(0.1f));
}

// The field built over a region (the probe and EP volumes) from the triangles clipped to it
// must equal, inside the region, the brute-force distance at voxel centres within the band,
// including for triangles that cross the region's boundary; and it must hold far fewer voxels
// than the field of the whole scene when the scene extends far beyond the region.
TEST(Placement, DistanceFieldOverARegionIsExactInsideItAndBoundedByIt) {
    Scene s = builtin_scene("cornell-box");
    // A large tilted plate far beyond the box, crossing the region's margin: mostly outside.
    const std::uint32_t m = s.add_material(Material{});
    const std::uint32_t a = s.add_vertex({-40.0f, -0.5f, -40.0f}), b = s.add_vertex({40.0f, 0.3f, -40.0f}),
                        c = s.add_vertex({0.0f, -0.1f, 40.0f});
    s.add_triangle(a, b, c, m);
    const std::vector<PlacementBox> region{{glm::vec3(0.1f, 0.1f, 0.1f), glm::vec3(0.6f, 0.5f, 0.7f)}};
    const double voxel = 0.04, band = 0.25;
    const DistanceField whole = scene_distance_field(s, voxel, band);
    const DistanceField clipped = scene_distance_field(s, voxel, band, &region);
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    int near = 0;
    for (int i = 0; i < 3000; ++i) {
        const glm::dvec3 lo(region[0].min), hi(region[0].max);
        const glm::dvec3 p = lo + glm::dvec3(u(rng), u(rng), u(rng)) * (hi - lo);
        const double truth = std::min(band, distance_to_scene(s, p));
        near += truth < band;
        ASSERT_NEAR(clipped.distance(p), whole.distance(p), 1e-5) << p.x << " " << p.y << " " << p.z;
        ASSERT_LE(clipped.lower_bound(p), truth + 1e-5);
        ASSERT_NEAR(clipped.lower_bound(p), whole.lower_bound(p), 1e-5);
    }
    EXPECT_GT(near, 300);  // the test looks where surfaces are
    // Voxel centres inside the region within the band are exact (mesh-to-volume's promise).
    auto accessor = clipped.grid()->getConstAccessor();
    int checked = 0;
    for (int i = 3; i <= 15; ++i)
        for (int j = 3; j <= 12; ++j)
            for (int k = 3; k <= 17; ++k) {
                const glm::dvec3 p(i * voxel, j * voxel, k * voxel);
                const double truth = distance_to_scene(s, p);
                if (truth > band - 2 * voxel) continue;
                ASSERT_NEAR(accessor.getValue(openvdb::Coord(i, j, k)), truth, 1e-4);
                ++checked;
            }
    EXPECT_GT(checked, 200);
    EXPECT_LT(clipped.grid()->activeVoxelCount() * 4, whole.grid()->activeVoxelCount());
    // The estimate the resource guard uses is within a factor of two of the real count.
    for (const auto& [estimate, actual] :
         {std::pair<double, double>{distance_field_voxels(s, voxel, band, &region), double(clipped.grid()->activeVoxelCount())},
          {distance_field_voxels(s, voxel, band), double(whole.grid()->activeVoxelCount())}}) {
        EXPECT_GE(estimate, 0.5 * actual);
        EXPECT_LE(estimate, 2.0 * actual);
    }
}
