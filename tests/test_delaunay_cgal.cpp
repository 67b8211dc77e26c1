// Our tetrahedralization against CGAL's Delaunay_triangulation_3 (a test-only, GPL oracle).
// CGAL's symbolic perturbation also uses lexicographic order, so even on degenerate grids the
// two triangulations must be the same set of tetrahedra.
#include <gtest/gtest.h>

#include <CGAL/Delaunay_triangulation_3.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Triangulation_vertex_base_with_info_3.h>

#include <random>

#include "probeplace/core.hpp"
#include "validity.hpp"

namespace {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Vb = CGAL::Triangulation_vertex_base_with_info_3<std::uint32_t, K>;
using Tds = CGAL::Triangulation_data_structure_3<Vb>;
using CgalDelaunay = CGAL::Delaunay_triangulation_3<K, Tds>;

std::vector<test::Tet> cgal_tets(const std::vector<glm::dvec3>& p) {
    std::vector<std::pair<K::Point_3, std::uint32_t>> pts;
    for (std::uint32_t i = 0; i < p.size(); ++i) pts.push_back({K::Point_3(p[i].x, p[i].y, p[i].z), i});
    CgalDelaunay dt(pts.begin(), pts.end());
    std::vector<test::Tet> out;
    for (auto c = dt.finite_cells_begin(); c != dt.finite_cells_end(); ++c)
        out.push_back({c->vertex(0)->info(), c->vertex(1)->info(), c->vertex(2)->info(), c->vertex(3)->info()});
    return test::canonical(out);
}

void compare(const std::vector<glm::dvec3>& input, const char* name) {
    probeplace::DelaunayTriangulation ours;
    ours.build(input.data(), input.size());
    std::vector<glm::dvec3> snapped(input.size());
    for (std::uint32_t i = 0; i < input.size(); ++i) snapped[i] = ours.position(i);
    EXPECT_EQ(test::canonical(ours.tetrahedra()), cgal_tets(snapped)) << name << " (" << input.size() << " points)";
}

}  // namespace

TEST(DelaunayVsCgal, RandomPointSets) {
    for (const std::size_t n : {10u, 100u, 1000u, 10000u, 100000u}) {
        std::mt19937_64 rng(n);
        std::uniform_real_distribution<double> u(-3, 5);
        std::vector<glm::dvec3> p(n);
        for (auto& x : p) x = {u(rng), u(rng), u(rng)};
        compare(p, "random");
    }
}

TEST(DelaunayVsCgal, DegenerateGrids) {
    for (const int n : {3, 8, 15}) {
        std::vector<glm::dvec3> p;
        for (int i = 0; i < n; ++i)
            for (int j = 0; j < n + 1; ++j)
                for (int k = 0; k < n + 2; ++k) p.push_back({i * 0.5, j * 0.5, k * 0.5});
        compare(p, "grid");
    }
}

TEST(DelaunayVsCgal, AfterRemovals) {
    std::mt19937_64 rng(12);
    std::uniform_real_distribution<double> u(0, 1);
    std::vector<glm::dvec3> p(2000);
    for (auto& x : p) x = {u(rng), u(rng), u(rng)};
    probeplace::DelaunayTriangulation ours;
    ours.build(p.data(), p.size());
    std::vector<glm::dvec3> kept;
    std::vector<std::uint32_t> ids;
    for (std::uint32_t i = 0; i < p.size(); ++i) {
        if (i % 3 != 0 && !ours.is_extreme(i)) {
            ours.remove(i);
        } else {
            kept.push_back(ours.position(i));
            ids.push_back(i);
        }
    }
    auto theirs = cgal_tets(kept);
    for (auto& t : theirs)
        for (auto& v : t) v = ids[v];
    EXPECT_EQ(test::canonical(ours.tetrahedra()), test::canonical(theirs));
}
