// The report pictures (probeplace/pictures): the scene section against its closed form, text
// boxes against the pixels drawn, no label overlapping another or leaving the image, every
// probe drawn in exactly one layer, the axes' mapping recomputed from the pixels, slices of a
// field the interpolation reproduces exactly, and the same bytes from the same input.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "probeplace/core.hpp"
#include "probeplace/pictures/figures.hpp"

using namespace probeplace;
using namespace probeplace::pictures;

namespace {

/// The 12 triangles of the box [lo, hi].
void add_box(std::vector<glm::vec3>& v, std::vector<glm::uvec3>& t, glm::vec3 lo, glm::vec3 hi) {
    const auto base = static_cast<unsigned>(v.size());
    for (int i = 0; i < 8; ++i) v.push_back({(i & 1) ? hi.x : lo.x, (i & 2) ? hi.y : lo.y, (i & 4) ? hi.z : lo.z});
    const unsigned q[6][4] = {{0, 1, 3, 2}, {4, 6, 7, 5}, {0, 4, 5, 1}, {2, 3, 7, 6}, {0, 2, 6, 4}, {1, 5, 7, 3}};
    for (const auto& f : q) {
        t.push_back({base + f[0], base + f[1], base + f[2]});
        t.push_back({base + f[0], base + f[2], base + f[3]});
    }
}

double length(const std::vector<Segment>& s) {
    double sum = 0;
    for (const auto& e : s) sum += std::hypot(e.b.x - e.a.x, e.b.y - e.a.y);
    return sum;
}

/// Every recorded label lies inside the image and overlaps no other.
void expect_clean_layout(const Image& image, const std::string& what) {
    ASSERT_FALSE(image.labels.empty()) << what;
    for (std::size_t i = 0; i < image.labels.size(); ++i) {
        const Rect& a = image.labels[i];
        EXPECT_TRUE(a.inside(image.bounds())) << what << ": label " << i << " at " << a.x0 << "," << a.y0 << " leaves the image";
        for (std::size_t j = i + 1; j < image.labels.size(); ++j)
            EXPECT_FALSE(a.overlaps(image.labels[j])) << what << ": labels " << i << " (" << a.x0 << "," << a.y0 << ") and " << j
                                                      << " (" << image.labels[j].x0 << "," << image.labels[j].y0 << ") overlap";
    }
}

bool near_colour(const Colour& a, const Colour& b, float tol = 1.5f / 255.0f) {
    return std::fabs(a.x - b.x) <= tol && std::fabs(a.y - b.y) <= tol && std::fabs(a.z - b.z) <= tol;
}

/// Whether some pixel within `r` pixels of (x, y) has colour c.
bool colour_near(const Image& image, double x, double y, const Colour& c, int r = 1) {
    for (int dy = -r; dy <= r; ++dy)
        for (int dx = -r; dx <= r; ++dx) {
            const int px = int(std::lround(x)) + dx, py = int(std::lround(y)) + dy;
            if (px >= 0 && py >= 0 && px < image.width && py < image.height && near_colour(image.get(px, py), c)) return true;
        }
    return false;
}

RemovalRecord rising_record(std::size_t dense, std::size_t removed, double last) {
    RemovalRecord r;
    for (std::size_t i = 0; i < removed; ++i) {
        r.order.push_back(static_cast<std::uint32_t>(i));
        const double f = double(i + 1) / double(removed);
        r.error_after.push_back(last * f * f);
    }
    (void)dense;
    return r;
}

}  // namespace

TEST(Pictures, SectionOfABoxIsItsRectangle) {
    std::vector<glm::vec3> v;
    std::vector<glm::uvec3> t;
    add_box(v, t, {0, 0, 0}, {2, 1, 3});
    for (const double h : {0.4, 0.999, 1.0}) {  // 1.0: the cut runs along the top edges
        const auto s = horizontal_section(v, t, h);
        EXPECT_NEAR(length(s), 10.0, 1e-9) << h;  // the perimeter 2 (2 + 3)
        for (const auto& e : s)
            for (const auto& p : {e.a, e.b}) {
                const bool on_x = std::fabs(p.x) < 1e-12 || std::fabs(p.x - 2) < 1e-12;
                const bool on_z = std::fabs(p.y) < 1e-12 || std::fabs(p.y - 3) < 1e-12;
                EXPECT_TRUE(on_x || on_z) << p.x << "," << p.y;
            }
    }
    EXPECT_TRUE(horizontal_section(v, t, -0.1).empty());
    EXPECT_TRUE(horizontal_section(v, t, 0.0).empty());  // the floor lies in the plane, the sides start there
    EXPECT_TRUE(horizontal_section(v, t, 1.5).empty());
    // A tilted triangle: the cut at y = 0.5 of (0,0,0), (2,1,0), (0,1,2) runs from (1, 0) to (0, 1).
    const std::vector<glm::vec3> tv = {{0, 0, 0}, {2, 1, 0}, {0, 1, 2}};
    const auto s = horizontal_section(tv, {{0, 1, 2}}, 0.5);
    ASSERT_EQ(s.size(), 1u);
    EXPECT_NEAR(length(s), std::sqrt(2.0), 1e-12);
}

TEST(Pictures, TextBoxesHoldTheirPixels) {
    for (const bool up : {false, true}) {
        Image image(200, 200);
        const Rect box = up ? image.text_up(40, 30, "Ayg|%", kInk) : image.text(40, 30, "Ayg|%", kInk);
        ASSERT_EQ(image.labels.size(), 1u);
        int x0 = 1 << 20, y0 = 1 << 20, x1 = -1, y1 = -1;
        for (int y = 0; y < image.height; ++y)
            for (int x = 0; x < image.width; ++x)
                if (!near_colour(image.get(x, y), Colour(1.0f))) {
                    x0 = std::min(x0, x);
                    y0 = std::min(y0, y);
                    x1 = std::max(x1, x + 1);
                    y1 = std::max(y1, y + 1);
                }
        EXPECT_TRUE((Rect{double(x0), double(y0), double(x1), double(y1)}.inside(box))) << up;
        // The glyphs fill the box: the long side, and the descender's depth on the short one.
        EXPECT_EQ(up ? y1 - y0 : x1 - x0, up ? box.height() : box.width()) << up;
        EXPECT_EQ(up ? x1 - x0 : y1 - y0, Image::text_height()) << up;
    }
}

TEST(Pictures, ErrorCurveLabelsDoNotOverlapAndTheCurveIsWhereItsDataSay) {
    const RemovalRecord r = rising_record(1000, 700, 3.0);
    const Figure f = error_curve(r, 1000, 3.0);
    expect_clean_layout(error_curve(r, 1000, 3.0, "luminance", 3.4).image, "with validation");
    expect_clean_layout(f.image, "error curve");
    ASSERT_EQ(f.panels.size(), 1u);
    EXPECT_EQ(f.panels[0].kept, 300u);
    // Recompute the mapping from the panel: the data range is [300 - 50, 1000] x [0, 1.05 * 3.6].
    Image image = f.image;
    Axes axes{image, f.panels[0].area, 250.0, 1000.0, 0.0, 3.0 * 1.2 * 1.05};
    const Colour blue(0.1f, 0.3f, 0.8f);
    for (const std::size_t removed : {100u, 350u, 600u}) {
        const double kept = 1000.0 - double(removed);
        EXPECT_TRUE(colour_near(f.image, axes.px(kept), axes.py(r.error_after[removed - 1]), blue)) << removed;
    }
    EXPECT_EQ(f.png(), error_curve(r, 1000, 3.0).png());  // deterministic
    // Hostile ranges still lay out: no tolerance, a tiny one, a huge error, nothing removed.
    expect_clean_layout(error_curve(r, 1000, 0.0).image, "no tolerance");
    expect_clean_layout(error_curve(r, 1000, 1e-300).image, "tolerance 1e-300");
    expect_clean_layout(error_curve(rising_record(1000, 700, 1e300), 1000, 3.0).image, "error 1e300");
    expect_clean_layout(error_curve(RemovalRecord{}, 10, 3.0).image, "nothing removed");
}

TEST(Pictures, LayerViewsDrawEveryProbeInOneLayerWithTheWallsWhereTheSceneIs) {
    std::vector<glm::vec3> v;
    std::vector<glm::uvec3> t;
    add_box(v, t, {-0.1f, -0.1f, -0.1f}, {4.1f, 3.1f, 2.1f});  // walls around the lattice
    for (const int layers_y : {4, 10}) {
        std::vector<glm::vec3> dense, kept, irradiance;
        for (int j = 0; j < layers_y; ++j)
            for (int k = 0; k < 5; ++k)
                for (int i = 0; i < 9; ++i) {
                    const glm::vec3 p(i * 0.5f, j * 3.0f / float(layers_y - 1), k * 0.5f);
                    dense.push_back(p);
                    if ((i + j + k) % 3 == 0) {
                        kept.push_back(p);
                        irradiance.push_back(glm::vec3(0.2f + 0.1f * float(i), 0.5f, 0.3f));
                    }
                }
        LayerViewInput in;
        in.vertices = &v;
        in.triangles = &t;
        in.dense = &dense;
        in.kept = &kept;
        in.kept_irradiance = &irradiance;
        in.exposure = 2.0f;
        const Figure f = layer_views(in);
        expect_clean_layout(f.image, std::to_string(layers_y) + " layers");
        ASSERT_EQ(f.panels.size(), std::size_t(std::min(layers_y, 6)));
        std::size_t k = 0, d = 0;
        for (const Panel& p : f.panels) {
            k += p.kept;
            d += p.dense;
        }
        EXPECT_EQ(k, kept.size());
        EXPECT_EQ(d, dense.size());
        if (layers_y == 4) {
            for (const Panel& p : f.panels) EXPECT_EQ(p.dense, 45u);
        }
        // The walls at x = -0.1 and x = 4.1 (the box's sides) as lines in every panel: the
        // panel spans the probes' x-z bounds padded by 8% of the longer side.
        const double pad = 0.08 * 4.0;
        for (const Panel& p : f.panels) {
            Image copy = f.image;
            Axes axes{copy, p.area, -pad, 4.0 + pad, -pad, 2.0 + pad, true};
            for (const double x : {-0.1, 4.1})
                EXPECT_TRUE(colour_near(f.image, axes.px(x), axes.py(1.25), Colour(0.3f))) << p.title << " x " << x;
            // Each kept probe of a lattice layer as a ring at its place, in its colour inside.
            if (layers_y == 4)
                for (std::size_t i = 0; i < kept.size(); ++i) {
                    if (kept[i].y != float(p.height)) continue;
                    const double x = axes.px(kept[i].x), y = axes.py(kept[i].z);
                    EXPECT_TRUE(colour_near(f.image, x, y, tonemap(irradiance[i], 2.0f))) << p.title << " probe " << i;
                    EXPECT_TRUE(colour_near(f.image, x, y, kInk, 6)) << p.title << " probe " << i;
                }
        }
        EXPECT_EQ(f.png(), layer_views(in).png());
    }
}

TEST(Pictures, SlicesOfAFieldTheInterpolationReproducesShowItExactlyAndNoError) {
    // DC-only SH3 probes whose coefficient is linear in position: barycentric interpolation
    // reproduces it inside the lattice, so both sets show the field itself.
    std::vector<glm::vec3> positions;
    std::vector<SH3::Coefficients> probes;
    const auto field = [](const glm::vec3& p) { return glm::vec3(0.2f + 0.1f * p.x, 0.3f + 0.05f * p.z, 0.25f + 0.02f * p.y); };
    for (int j = 0; j < 3; ++j)
        for (int k = 0; k < 4; ++k)
            for (int i = 0; i < 5; ++i) {
                const glm::vec3 p{float(i), float(j), float(k)};
                positions.push_back(p);
                SH3::Coefficients c{};
                c[0] = field(p);
                probes.push_back(c);
            }
    std::vector<std::uint32_t> all(positions.size());
    for (std::uint32_t i = 0; i < all.size(); ++i) all[i] = i;
    SliceInput<SH3> in;
    in.box_min = {0, 0, 0};
    in.box_max = {4, 2, 3};
    in.positions = &positions;
    in.dense_probes = &probes;
    in.kept = &all;
    in.exposure = display_exposure<SH3>(probes);
    in.resolution = 40;
    const Figure f = slices<SH3, DelaunayConnectivity>(in);
    expect_clean_layout(f.image, "slices");
    ASSERT_EQ(f.panels.size(), 9u);  // 3 heights x (dense, simplified, error)
    for (int row = 0; row < 3; ++row) {
        const double y = 2.0 - 2.0 * (row + 0.5) / 3.0;
        EXPECT_NEAR(f.panels[row * 3].height, y, 1e-12);
        for (int c = 0; c < 3; ++c) {
            const Panel& p = f.panels[row * 3 + c];
            // Sample cells away from the panel's frame and the kept-probe dots.
            for (const auto& at : {glm::dvec2(0.35, 0.3), glm::dvec2(1.7, 2.2), glm::dvec2(3.1, 1.6)}) {
                Image copy = f.image;
                Axes axes{copy, p.area, 0.0, 4.0, 0.0, 3.0, true};
                const double cell = 4.0 / 40;  // the sample grid: 40 x 30 cells
                const glm::dvec2 centre((std::floor(at.x / cell) + 0.5) * cell, (std::floor(at.y / cell) + 0.5) * cell);
                const Colour seen = f.image.get(int(axes.px(centre.x)), int(axes.py(centre.y)));
                SH3::Coefficients e{};
                e[0] = field(glm::vec3(float(centre.x), float(y), float(centre.y)));
                const Colour want = c == 2 ? viridis(0.0) : tonemap(irradiance<SH3>(e, glm::dvec3(0, 1, 0)), in.exposure);
                EXPECT_TRUE(near_colour(seen, want, 2.5f / 255.0f))
                    << "row " << row << " panel " << c << " at " << at.x << "," << at.y << ": " << seen.x << " " << seen.y << " "
                    << seen.z << " vs " << want.x << " " << want.y << " " << want.z;
            }
        }
    }
    // With a quarter of the probes kept and a field that is not linear, the error shows.
    std::vector<std::uint32_t> some;
    for (std::uint32_t i = 0; i < all.size(); ++i)
        if (i % 4 == 0 || positions[i].x == 0 || positions[i].x == 4) some.push_back(i);
    std::vector<SH3::Coefficients> bumpy = probes;
    for (std::size_t i = 0; i < bumpy.size(); ++i) bumpy[i][0] *= 1.0f + 0.5f * float((i * 7) % 3);
    in.dense_probes = &bumpy;
    in.kept = &some;
    const Figure g = slices<SH3, DelaunayConnectivity>(in);
    expect_clean_layout(g.image, "slices, some kept");
    std::size_t bright = 0;
    const Panel& e = g.panels[2];
    for (int y = int(e.area.y0) + 2; y < int(e.area.y1) - 2; ++y)
        for (int x = int(e.area.x0) + 2; x < int(e.area.x1) - 2; ++x) bright += g.image.get(x, y).y > 0.6f;
    EXPECT_GT(bright, 20u);
    const std::string again = slices<SH3, DelaunayConnectivity>(in).png();
    EXPECT_EQ(g.png(), again);
    // Points the caller calls inside geometry (here x < 1) are hatched in every panel.
    in.outside_geometry = [](const std::vector<glm::vec3>& points) {
        std::vector<std::uint8_t> open;
        for (const auto& p : points) open.push_back(p.x >= 1.0f);
        return open;
    };
    const Figure h = slices<SH3, DelaunayConnectivity>(in);
    expect_clean_layout(h.image, "slices, masked");
    for (const Panel& p : h.panels) {
        Image copy = h.image;
        Axes axes{copy, p.area, 0.0, 4.0, 0.0, 3.0, true};
        std::size_t hatched = 0, other = 0;
        for (int y = int(p.area.y0) + 3; y < int(p.area.y1) - 3; ++y)
            for (int x = int(p.area.x0) + 3; x < int(axes.px(0.95)); ++x) {
                const Colour c = h.image.get(x, y);
                (near_colour(c, Colour(0.55f)) || near_colour(c, Colour(0.85f)) ? hatched : other) += 1;
            }
        EXPECT_GT(hatched, 0u) << p.title;
        EXPECT_LT(double(other), 0.05 * double(hatched)) << p.title;  // the kept-probe dots
    }
}
