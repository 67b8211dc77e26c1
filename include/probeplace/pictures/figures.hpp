// The report pictures `probeplace run` writes, as library functions (each returns the image and
// the panels it drew, for tests and for callers that add to it):
//   error_curve:  the removal record's error against the kept count, the tolerance, the result;
//   layer_views:  one top view per height layer of the dense set, the scene's walls as the
//                 outline where that layer's height cuts them, removed probes as dots and kept
//                 probes in their irradiance colour, with the colour scale;
//   slices:       horizontal slices at several heights (dense, simplified, relative error), with
//                 axes, the scene outline at that height and colour bars.
// Deterministic: serial, no clocks, no hashing of addresses.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include <glm/vec2.hpp>
#include <glm/vec3.hpp>

#include "probeplace/core/encodings.hpp"
#include "probeplace/core/metric.hpp"
#include "probeplace/core/simplifier.hpp"
#include "probeplace/pictures/raster.hpp"
#include "probeplace/simplify_probe_set.hpp"

namespace probeplace::pictures {

/// A drawn panel: its plot area in pixels, its title, and the probes drawn in it.
struct Panel {
    Rect area;
    std::string title;
    double height = 0.0;          ///< the scene height the panel shows (views and slices)
    std::size_t kept = 0, dense = 0;  ///< probes drawn (views)
};

struct Figure {
    Image image;
    std::vector<Panel> panels;
    std::string png() const { return image.png(); }
};

constexpr Colour kOrange{0.95f, 0.5f, 0.05f};

/// A segment in the (x, z) plane.
struct Segment {
    glm::dvec2 a, b;
};

/// The cut of a triangle mesh by the plane y = height, as segments in (x, z). A vertex on the
/// plane counts as above it, so a cut through a shared edge or vertex is drawn once, and a
/// triangle lying in the plane gives nothing.
inline std::vector<Segment> horizontal_section(const std::vector<glm::vec3>& vertices,
                                               const std::vector<glm::uvec3>& triangles, double height) {
    std::vector<Segment> out;
    for (const glm::uvec3& t : triangles) {
        glm::dvec3 p[3];
        double d[3];
        for (int k = 0; k < 3; ++k) {
            p[k] = glm::dvec3(vertices[t[k]]);
            d[k] = p[k].y - height;
        }
        glm::dvec2 cut[2];
        int n = 0;
        for (int k = 0; k < 3; ++k) {
            const int j = (k + 1) % 3;
            if ((d[k] >= 0.0) == (d[j] >= 0.0)) continue;
            const double f = d[k] / (d[k] - d[j]);
            if (n < 2) cut[n] = {p[k].x + f * (p[j].x - p[k].x), p[k].z + f * (p[j].z - p[k].z)};
            ++n;
        }
        if (n == 2) out.push_back({cut[0], cut[1]});
    }
    return out;
}

/// A height layer of a probe set: the probes with lo <= y < hi, drawn with the scene cut at
/// `section`.
struct Layer {
    double lo, hi, section;
};

/// At most max_layers layers over the probes' heights: one per distinct height when there are
/// that few (a lattice), else equal bands.
inline std::vector<Layer> probe_layers(const std::vector<glm::vec3>& probes, int max_layers) {
    std::vector<double> ys;
    for (const auto& p : probes) ys.push_back(p.y);
    std::sort(ys.begin(), ys.end());
    std::vector<Layer> out;
    if (ys.empty()) return out;
    const double inf = std::numeric_limits<double>::infinity();
    const double lo = ys.front(), hi = ys.back(), merge = 1e-5 * std::max(hi - lo, 1e-30);
    std::vector<double> distinct;
    for (const double y : ys)
        if (distinct.empty() || y - distinct.back() > merge) distinct.push_back(y);
    max_layers = std::max(1, max_layers);
    if (distinct.size() <= std::size_t(max_layers)) {
        for (std::size_t i = 0; i < distinct.size(); ++i)
            out.push_back({i == 0 ? -inf : 0.5 * (distinct[i - 1] + distinct[i]),
                           i + 1 == distinct.size() ? inf : 0.5 * (distinct[i] + distinct[i + 1]), distinct[i]});
        return out;
    }
    for (int i = 0; i < max_layers; ++i) {
        const double a = lo + (hi - lo) * i / max_layers, b = lo + (hi - lo) * (i + 1) / max_layers;
        out.push_back({i == 0 ? -inf : a, i + 1 == max_layers ? inf : b, 0.5 * (a + b)});
    }
    return out;
}

inline std::size_t layer_of(const std::vector<Layer>& layers, double y) {
    for (std::size_t i = 0; i + 1 < layers.size(); ++i)
        if (y < layers[i].hi) return i;
    return layers.empty() ? 0 : layers.size() - 1;
}

namespace detail {
/// The plot areas of a grid of equal panels: `columns` across, each `pw` x `ph` pixels inside
/// margins for its title (above) and its axes (left, below), under a header of `top` pixels.
struct Grid {
    int columns, rows;
    double pw, ph, left, bottom, title = 34, gap = 24, top;
    double width() const { return columns * (left + pw + gap) + gap; }
    double height() const { return top + rows * (title + ph + bottom + 8) + 8; }
    Rect area(int i) const {
        const int c = i % columns, r = i / columns;
        const double x = gap + c * (left + pw + gap) + left, y = top + r * (title + ph + bottom + 8) + title;
        return {x, y, x + pw, y + ph};
    }
    double column_width() const { return left + pw + gap; }
};

/// A title that fits `width`: the first of the candidates that does, else the last.
inline std::string fitting(const std::vector<std::string>& candidates, double width) {
    for (const auto& s : candidates)
        if (Image::text_width(s) <= width) return s;
    return candidates.back();
}

inline void draw_section(Image& image, const Axes& axes, const std::vector<Segment>& section, const Colour& c) {
    for (const Segment& s : section) image.line(axes.px(s.a.x), axes.py(s.a.y), axes.px(s.b.x), axes.py(s.b.y), c);
}

/// The grey ramp of a tonemapped luminance 0..top (the irradiance colour bar).
inline std::function<Colour(double)> irradiance_ramp(double top, float exposure) {
    return [top, exposure](double t) { return tonemap(glm::vec3(float(t * top)), exposure); };
}
}  // namespace detail

/// The error of every prefix of a removal record against the kept count, the tolerance (when
/// > 0) and the result (the record's end), with a subtitle that states it.
/// validation_percent (when finite): the result's error at held-out EPs, marked beside it.
inline Figure error_curve(const RemovalRecord& record, std::size_t dense_count, double tolerance,
                          const std::string& criterion = "luminance",
                          double validation_percent = std::numeric_limits<double>::quiet_NaN()) {
    Figure f{Image(960, 600), {}};
    Image& image = f.image;
    const std::size_t removed = std::min(record.order.size(), record.error_after.size());
    const std::size_t kept = dense_count >= removed ? dense_count - removed : 0;
    const double final_error = removed ? record.error_after[removed - 1] : record.initial_error;
    // At least 0.01% high: a tolerance of 1e-300 still gives a readable axis.
    double top = std::max({tolerance > 0 ? tolerance * 1.2 : 0.0, record.initial_error, 1e-2});
    for (std::size_t i = 0; i < removed; ++i)
        if (std::isfinite(record.error_after[i])) top = std::max(top, record.error_after[i]);
    const bool validation = std::isfinite(validation_percent);
    if (validation) top = std::max(top, validation_percent);
    top *= 1.05;
    const double x0 = std::max(0.0, double(kept) - 0.05 * double(dense_count)), x1 = std::max(double(dense_count), x0 + 1.0);
    image.text(24, 16, "Error against probes kept", kInk, 3);
    char line[256];
    std::snprintf(line, sizeof line, "%zu of %zu probes kept, error %s%% (%s)", kept, dense_count,
                  format_number(final_error).c_str(), criterion.c_str());
    std::string sub = line;
    if (validation) sub += ", validation " + format_number(validation_percent) + "%";
    if (tolerance > 0) sub += ", tolerance " + format_number(tolerance) + "%";
    image.text(24, 16 + Image::text_height(3) + 10, sub, Colour(0.3f));
    const double left = 24 + Axes::left_margin(0.0, top);
    const Rect area{left, 100, image.width - 30.0, image.height - Axes::bottom_margin() - 12};
    Axes axes{image, area, x0, x1, 0.0, top};
    image.rect(area.x0, area.y0, area.x1, area.y1, Colour(1.0f));
    axes.draw("probes kept", "error % (" + criterion + ")");
    const Colour blue(0.1f, 0.3f, 0.8f), red(0.85f, 0.1f, 0.1f);
    {
        ClipScope clip(image, area);
        double x = double(dense_count), y = record.initial_error;
        for (std::size_t i = 0; i < removed; ++i) {
            const double nx = double(dense_count - i - 1), ny = record.error_after[i];
            image.line(axes.px(x), axes.py(y), axes.px(nx), axes.py(ny), blue);
            x = nx;
            y = ny;
        }
        if (tolerance > 0) image.line(area.x0, axes.py(tolerance), area.x1, axes.py(tolerance), red, 6);
        image.line(axes.px(x), axes.py(y), axes.px(x), area.y1, blue, 3);
        image.disc(axes.px(x), axes.py(y), 4.5, blue);
        if (validation) {  // a diamond: the validation EPs' error of the same set
            const double vx = axes.px(x), vy = axes.py(validation_percent);
            for (int d = -6; d <= 6; ++d) image.line(vx - (6 - std::abs(d)), vy + d, vx + (6 - std::abs(d)), vy + d, kOrange);
        }
    }
    if (validation) {  // the legend, top right inside the plot
        const double lx = area.x1 - 12 - Image::text_width("validation EPs") - 40, lyy = area.y0 + 12;
        image.line(lx, lyy + 9, lx + 24, lyy + 9, blue);
        image.text(lx + 32, lyy, "training EPs", kInk);
        const double vy = lyy + Image::text_height() + 8;
        for (int d = -6; d <= 6; ++d) image.line(lx + 12 - (6 - std::abs(d)), vy + 9 + d, lx + 12 + (6 - std::abs(d)), vy + 9 + d, kOrange);
        image.text(lx + 32, vy, "validation EPs", kInk);
    }
    // The tolerance's label at the right end, where the curve is lowest (it starts at 0).
    if (tolerance > 0)
        image.text_right(area.x1 - 8, axes.py(tolerance) - 6 - Image::text_height(), "tolerance " + format_number(tolerance) + "%", red);
    f.panels.push_back({area, "error curve", 0.0, kept, dense_count});
    return f;
}

/// What layer_views draws.
struct LayerViewInput {
    const std::vector<glm::vec3>* vertices = nullptr;
    const std::vector<glm::uvec3>* triangles = nullptr;
    const std::vector<glm::vec3>* dense = nullptr;            ///< every dense probe
    const std::vector<glm::vec3>* kept = nullptr;             ///< the kept probes
    const std::vector<glm::vec3>* kept_irradiance = nullptr;  ///< linear RGB facing +y, per kept probe
    float exposure = 1.0f;
    int max_layers = 6;
    double panel_size = 360;  ///< the longer side of each panel's plot area, pixels
};

/// Top views (x right, z down: looking down the -y axis of a right-handed, y-up scene), one per
/// height layer of the dense set.
inline Figure layer_views(const LayerViewInput& in) {
    static const std::vector<glm::vec3> none;
    static const std::vector<glm::uvec3> no_triangles;
    const auto& dense = in.dense ? *in.dense : none;
    const auto& kept = in.kept ? *in.kept : none;
    const auto& vertices = in.vertices ? *in.vertices : none;
    const auto& triangles = in.triangles ? *in.triangles : no_triangles;
    const std::vector<Layer> layers = probe_layers(dense.empty() ? kept : dense, in.max_layers);
    glm::dvec3 lo(std::numeric_limits<double>::max()), hi(std::numeric_limits<double>::lowest());
    for (const auto* set : {&dense, &kept})
        for (const auto& p : *set) {
            lo = glm::min(lo, glm::dvec3(p));
            hi = glm::max(hi, glm::dvec3(p));
        }
    if (lo.x > hi.x) lo = hi = glm::dvec3(0.0);
    const double pad = 0.08 * std::max({hi.x - lo.x, hi.z - lo.z, 1e-6});
    lo -= glm::dvec3(pad);
    hi += glm::dvec3(pad);
    const double ex = hi.x - lo.x, ez = hi.z - lo.z, longest = std::max(ex, ez);
    const int n = std::max<int>(1, static_cast<int>(layers.size()));
    detail::Grid grid{std::min(n, 3), (n + 2) / 3, std::max(140.0, std::round(in.panel_size * ex / longest)),
                      std::max(140.0, std::round(in.panel_size * ez / longest)), Axes::left_margin(lo.z, hi.z),
                      Axes::bottom_margin(), 34, 24, 165};
    // Header: title, subtitle, then the legend and the colour scale on one row.
    const double ly = 16 + Image::text_height(3) + 10 + Image::text_height() + 30;
    const double legend = 40 + Image::text_width("removed") + 34 + Image::text_width("kept, in its colour") + 54 +
                          Image::text_width("walls");
    const double bar_w = 300, bar_x = legend + 60;
    const double width = std::max(grid.width(), bar_x + bar_w + 30);
    Figure f{Image(int(width), int(grid.height()), Colour(0.97f)), {}};
    Image& image = f.image;
    image.text(24, 16, "Probes by height layer (top views, x right, z down)", kInk, 3);
    image.text(24, 16 + Image::text_height(3) + 10,
               std::to_string(kept.size()) + " kept of " + std::to_string(dense.size()) + " dense; walls: the scene cut at the layer's height",
               Colour(0.3f));
    image.disc(30, ly + 9, 2.0, Colour(0.55f));
    Rect r = image.text(40, ly + 1, "removed", kInk);
    image.disc(r.x1 + 22, ly + 9, 5.5, kInk);
    image.disc(r.x1 + 22, ly + 9, 4.2, Colour(0.85f, 0.7f, 0.4f));
    r = image.text(r.x1 + 34, ly + 1, "kept, in its colour", kInk);
    image.line(r.x1 + 16, ly + 9, r.x1 + 46, ly + 9, Colour(0.3f));
    image.text(r.x1 + 54, ly + 1, "walls", kInk);
    std::vector<float> lum;
    if (in.kept_irradiance)
        for (const auto& e : *in.kept_irradiance) lum.push_back(luminance(e));
    double top = 4.0 / std::max(in.exposure, 1e-30f);
    if (!lum.empty()) {
        std::sort(lum.begin(), lum.end());
        top = std::max<double>(lum[std::min(lum.size() - 1, lum.size() * 98 / 100)], 1e-30);
    }
    colour_bar(image, {bar_x, ly + 2, bar_x + bar_w, ly + 18}, detail::irradiance_ramp(top, in.exposure), 0.0, top,
               "kept probes' irradiance facing +y (luminance)", true);

    std::vector<std::vector<std::size_t>> kept_in(layers.size()), dense_in(layers.size());
    for (std::size_t i = 0; i < dense.size(); ++i) dense_in[layer_of(layers, dense[i].y)].push_back(i);
    for (std::size_t i = 0; i < kept.size(); ++i) kept_in[layer_of(layers, kept[i].y)].push_back(i);
    for (std::size_t l = 0; l < layers.size(); ++l) {
        const Layer& layer = layers[l];
        const Rect area = grid.area(int(l));
        Axes axes{image, area, lo.x, hi.x, lo.z, hi.z, true};
        image.rect(area.x0, area.y0, area.x1, area.y1, Colour(1.0f));
        axes.draw("x", "z", false);
        const std::string h = format_number(layer.section), k = std::to_string(kept_in[l].size()),
                          d = std::to_string(dense_in[l].size());
        const std::string range = std::isinf(layer.lo) && std::isinf(layer.hi) ? "all heights"
                                  : std::isinf(layer.lo)                         ? "y < " + format_number(layer.hi)
                                  : std::isinf(layer.hi)                         ? "y >= " + format_number(layer.lo)
                                                         : "y " + format_number(layer.lo) + " to " + format_number(layer.hi);
        const std::string title = detail::fitting({"y = " + h + " (" + range + "): " + k + " kept of " + d,
                                                   "y = " + h + ": " + k + " kept of " + d, "y=" + h + " " + k + "/" + d},
                                                  grid.column_width() - 24);
        image.text(area.x0 - grid.left + 4, area.y0 - 26, title, kInk);
        ClipScope clip(image, {area.x0 + 1, area.y0 + 1, area.x1 - 1, area.y1 - 1});
        detail::draw_section(image, axes, horizontal_section(vertices, triangles, layer.section), Colour(0.3f));
        for (const std::size_t i : dense_in[l]) image.disc(axes.px(dense[i].x), axes.py(dense[i].z), 1.6, Colour(0.6f));
        const double per = std::sqrt(area.width() * area.height() / std::max<double>(1.0, double(kept_in[l].size())));
        const double radius = std::clamp(0.3 * per, 2.0, 5.5);
        for (const std::size_t i : kept_in[l]) {
            const double x = axes.px(kept[i].x), y = axes.py(kept[i].z);
            const Colour c = in.kept_irradiance ? tonemap((*in.kept_irradiance)[i], in.exposure) : Colour(0.85f, 0.7f, 0.4f);
            image.disc(x, y, radius, kInk);
            image.disc(x, y, radius - 1.3, c);
        }
        f.panels.push_back({area, title, layer.section, kept_in[l].size(), dense_in[l].size()});
    }
    return f;
}

/// What slices draws.
template <class E>
struct SliceInput {
    const std::vector<glm::vec3>* vertices = nullptr;
    const std::vector<glm::uvec3>* triangles = nullptr;
    glm::vec3 box_min{0.0f}, box_max{0.0f};                  ///< the region sliced (the probe volumes)
    const std::vector<glm::vec3>* positions = nullptr;       ///< every dense probe
    const std::vector<typename E::Coefficients>* dense_probes = nullptr;  ///< their baked coefficients
    /// Every dense probe's row with the kept probes' written coefficients (refit ones with
    /// --refit); null: dense_probes.
    const std::vector<typename E::Coefficients>* kept_probes = nullptr;
    const std::vector<std::uint32_t>* kept = nullptr;        ///< the kept probes' dense ids
    double lattice = 0.0;                                    ///< connectivity settings (ConnectivityBuilder)
    int neighbours = 0;
    const std::vector<float>* visibility = nullptr;
    MetricSettings metric;                                   ///< the per-point error (relative, YCoCg-weighted)
    float exposure = 1.0f;
    int heights = 3;
    int resolution = 150;   ///< samples along the longer side
    /// Optional: 1 for each point outside geometry (probeplace run: the bake's validity test).
    /// Points inside are hatched and left out of the scales.
    std::function<std::vector<std::uint8_t>(const std::vector<glm::vec3>&)> outside_geometry;
    double panel_size = 300;  ///< pixels along the longer side
};

/// Horizontal slices of the interpolated irradiance (facing +y) at `heights` heights through
/// the probe volumes: the dense set, the simplified set and the metric's relative error between
/// them, one row per height, the scene cut at that height drawn over each panel, kept probes
/// within half a row's height marked on the simplified panel.
template <class E, class C>
Figure slices(const SliceInput<E>& in) {
    const auto& positions = *in.positions;
    const auto& dense_probes = *in.dense_probes;
    const auto& kept_probes = in.kept_probes ? *in.kept_probes : dense_probes;
    static const std::vector<glm::vec3> none;
    static const std::vector<glm::uvec3> no_triangles;
    const auto& vertices = in.vertices ? *in.vertices : none;
    const auto& triangles = in.triangles ? *in.triangles : no_triangles;
    const int rows = std::max(1, in.heights);
    const glm::dvec3 lo(in.box_min), hi(in.box_max);
    const double ex = std::max(hi.x - lo.x, 1e-9), ez = std::max(hi.z - lo.z, 1e-9), longest = std::max(ex, ez);
    const double step = longest / std::max(2, in.resolution);
    const int nx = std::max(2, static_cast<int>(std::ceil(ex / step - 1e-9))), nz = std::max(2, static_cast<int>(std::ceil(ez / step - 1e-9)));
    std::vector<double> heights;
    for (int r = 0; r < rows; ++r) heights.push_back(hi.y - (hi.y - lo.y) * (r + 0.5) / rows);  // top row highest
    std::vector<glm::vec3> points;
    for (const double y : heights)
        for (int j = 0; j < nz; ++j)
            for (int i = 0; i < nx; ++i)
                points.push_back(glm::vec3(glm::dvec3(lo.x + (i + 0.5) * ex / nx, y, lo.z + (j + 0.5) * ez / nz)));
    std::vector<std::uint8_t> open(points.size(), 1);
    if (in.outside_geometry) {
        open = in.outside_geometry(points);
        if (open.size() != points.size()) throw Error("slices: outside_geometry gave " + std::to_string(open.size()) + " flags for " + std::to_string(points.size()) + " points");
    }
    std::vector<std::uint32_t> all(positions.size());
    for (std::uint32_t i = 0; i < all.size(); ++i) all[i] = i;
    const auto dense = interpolate_subset<E, C>(positions, all, dense_probes, points, in.lattice, in.neighbours, in.visibility);
    const auto simple = interpolate_subset<E, C>(positions, *in.kept, kept_probes, points, in.lattice, in.neighbours, in.visibility);
    Metric<E> metric(in.metric);
    metric.set_reference(dense.data(), dense.size());
    std::vector<double> error(points.size());
    for (std::size_t i = 0; i < points.size(); ++i)
        error[i] = metric.to_percent(metric.point_error(i, simple[i])) * double(points.size());
    // Scales shared by every row: the 99th percentile of the error (an open end above it), the
    // 98th of the dense irradiance.
    const auto percentile = [](std::vector<double> v, double q) {
        if (v.empty()) return 0.0;
        const std::size_t k = std::min(v.size() - 1, static_cast<std::size_t>(q * double(v.size())));
        std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
        return v[k];
    };
    std::vector<double> lum, seen;
    for (std::size_t i = 0; i < points.size(); ++i)
        if (open[i]) {
            lum.push_back(luminance(irradiance<E>(dense[i], glm::dvec3(0, 1, 0))));
            seen.push_back(error[i]);
        }
    const double worst = seen.empty() ? 0.0 : *std::max_element(seen.begin(), seen.end());
    double error_top = std::max(percentile(seen, 0.99), 1e-6);
    if (!std::isfinite(error_top)) error_top = 1.0;
    const bool clipped = worst > error_top * (1 + 1e-9);
    double lum_top = std::max(percentile(lum, 0.98), 1e-30);
    if (!std::isfinite(lum_top)) lum_top = 1.0;

    const double pw = std::max(120.0, std::round(in.panel_size * ex / longest)), ph = std::max(120.0, std::round(in.panel_size * ez / longest));
    detail::Grid grid{3, rows, pw, ph, Axes::left_margin(lo.z, hi.z), Axes::bottom_margin(), 34, 24, 124};
    const double bars = 70;
    Figure f{Image(int(std::max(grid.width(), 700.0)), int(grid.height() + bars), Colour(0.97f)), {}};
    Image& image = f.image;
    image.text(24, 16, "Slices through the probe volume", kInk, 3);
    image.text(24, 16 + Image::text_height(3) + 10,
               std::to_string(in.kept->size()) + " kept of " + std::to_string(positions.size()) +
                   " dense; top views (x right, z down); outlines: the scene cut at the slice",
               Colour(0.3f));
    image.text(24, 16 + Image::text_height(3) + 16 + Image::text_height(),
               "dots: kept probes within " + format_number(0.5 * (hi.y - lo.y) / rows) + " of the slice" +
                   (in.outside_geometry ? "; hatched: inside geometry" : ""),
               Colour(0.3f));
    const double half = 0.5 * (hi.y - lo.y) / rows;
    const char* names[3] = {"dense", "simplified", "error"};
    for (int r = 0; r < rows; ++r) {
        const std::vector<Segment> section = horizontal_section(vertices, triangles, heights[r]);
        for (int c = 0; c < 3; ++c) {
            const Rect area = grid.area(r * 3 + c);
            Axes axes{image, area, lo.x, hi.x, lo.z, hi.z, true};
            const std::size_t base = std::size_t(r) * nx * nz;
            for (int j = 0; j < nz; ++j)
                for (int i = 0; i < nx; ++i) {
                    const std::size_t k = base + std::size_t(j) * nx + i;
                    const double x0 = area.x0 + area.width() * i / nx, y0 = area.y0 + area.height() * j / nz;
                    const double x1 = area.x0 + area.width() * (i + 1) / nx, y1 = area.y0 + area.height() * (j + 1) / nz;
                    if (!open[k]) {  // inside geometry: hatched
                        for (int py = int(std::lround(y0)); py < int(std::lround(y1)); ++py)
                            for (int px = int(std::lround(x0)); px < int(std::lround(x1)); ++px)
                                image.set(px, py, (px + py) % 7 < 2 ? Colour(0.55f) : Colour(0.85f));
                        continue;
                    }
                    const Colour colour =
                        c == 0   ? tonemap(irradiance<E>(dense[k], glm::dvec3(0, 1, 0)), in.exposure)
                        : c == 1 ? tonemap(irradiance<E>(simple[k], glm::dvec3(0, 1, 0)), in.exposure)
                                 : viridis(error[k] / error_top);
                    image.rect(x0, y0, x1, y1, colour);
                }
            axes.draw("x", "z", false);
            const std::string title = detail::fitting(
                {std::string(names[c]) + ", y = " + format_number(heights[r]), std::string(names[c])}, grid.column_width() - 24);
            image.text(area.x0 - grid.left + 4, area.y0 - 26, title, kInk);
            ClipScope clip(image, {area.x0 + 1, area.y0 + 1, area.x1 - 1, area.y1 - 1});
            detail::draw_section(image, axes, section, c == 2 ? Colour(1.0f) : Colour(0.15f));
            std::size_t near = 0;
            if (c == 1)
                for (const auto id : *in.kept) {
                    const glm::vec3& p = positions[id];
                    if (std::fabs(p.y - heights[r]) > half) continue;
                    ++near;
                    image.disc(axes.px(p.x), axes.py(p.z), 2.6, kInk);
                    image.disc(axes.px(p.x), axes.py(p.z), 1.4, Colour(1.0f));
                }
            f.panels.push_back({area, title, heights[r], near, 0});
        }
    }
    const double by = grid.height() + 24;
    const Rect first = grid.area(0), second = grid.area(1), third = grid.area(2);
    colour_bar(image, {first.x0, by, second.x1, by + 16}, detail::irradiance_ramp(lum_top, in.exposure), 0.0, lum_top,
               "irradiance facing +y (luminance)", true);
    colour_bar(image, {third.x0, by, third.x1, by + 16}, [](double t) { return viridis(t); }, 0.0, error_top,
               "relative error % (metric)", clipped);
    return f;
}

}  // namespace probeplace::pictures
