// A small RGB raster for report pictures: rectangles, lines, discs, text (stb_easy_font's quads,
// Debian's libstb), a clip rectangle, plot axes with "nice" ticks, and colour bars; written as
// PNG by stb_image_write (the implementation is Debian's libstb: link probeplace::pictures).
//
// Every text drawn is recorded with its box (Image::labels), so that a layout can be checked for
// overlapping labels by a test instead of by eye. Everything here is deterministic: the same
// calls give the same bytes on any machine.
//
// Why in-house and not a plotting library: the pictures are written by a C++ tool with no
// interpreter at hand, and Debian's C++ plotting options (gnuplot, matplotlib-cpp) drive an
// external program. The drawing is a few hundred lines on top of stb.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <string>
#include <vector>

#include <glm/vec3.hpp>

#include "probeplace/core/error.hpp"

#include <stb/stb_easy_font.h>    // header-only, static functions
#include <stb/stb_image_write.h>  // declarations; the implementation is Debian's libstb

namespace probeplace::pictures {

using Colour = glm::vec3;  ///< display colour, each channel in [0, 1]

/// A pixel rectangle [x0, x1) x [y0, y1), y down.
struct Rect {
    double x0 = 0, y0 = 0, x1 = 0, y1 = 0;
    double width() const { return x1 - x0; }
    double height() const { return y1 - y0; }
    bool overlaps(const Rect& o) const { return x0 < o.x1 && o.x0 < x1 && y0 < o.y1 && o.y0 < y1; }
    bool inside(const Rect& o) const { return x0 >= o.x0 && y0 >= o.y0 && x1 <= o.x1 && y1 <= o.y1; }
};

/// stb_easy_font's glyph cell: 9 units high with descenders.
constexpr int kGlyphHeight = 9;

class Image {
public:
    int width = 0, height = 0;
    std::vector<std::uint8_t> rgb;
    std::vector<Rect> labels;  ///< the box of every text drawn, in drawing order
    Rect clip;                 ///< pixels outside it are left alone

    Image(int w, int h, Colour background = Colour(1.0f))
        : width(w), height(h), rgb(std::size_t(w) * std::size_t(h) * 3), clip{0, 0, double(w), double(h)} {
        for (int y = 0; y < h; ++y)
            for (int x = 0; x < w; ++x) set(x, y, background);
    }
    Rect bounds() const { return {0, 0, double(width), double(height)}; }

    void set(int x, int y, const Colour& c) {
        if (x < clip.x0 || y < clip.y0 || x >= clip.x1 || y >= clip.y1 || x < 0 || y < 0 || x >= width || y >= height) return;
        std::uint8_t* p = &rgb[(std::size_t(y) * width + x) * 3];
        for (int k = 0; k < 3; ++k) p[k] = static_cast<std::uint8_t>(std::lround(std::clamp(c[k], 0.0f, 1.0f) * 255.0f));
    }
    Colour get(int x, int y) const {
        const std::uint8_t* p = &rgb[(std::size_t(y) * width + x) * 3];
        return Colour(p[0], p[1], p[2]) / 255.0f;
    }
    void rect(double x0, double y0, double x1, double y1, const Colour& c) {
        const int ix0 = std::max(0, int(std::lround(x0))), iy0 = std::max(0, int(std::lround(y0)));
        const int ix1 = std::min(width, int(std::lround(x1))), iy1 = std::min(height, int(std::lround(y1)));
        for (int y = iy0; y < iy1; ++y)
            for (int x = ix0; x < ix1; ++x) set(x, y, c);
    }
    void frame(const Rect& r, const Colour& c) {
        line(r.x0, r.y0, r.x1 - 1, r.y0, c);
        line(r.x0, r.y1 - 1, r.x1 - 1, r.y1 - 1, c);
        line(r.x0, r.y0, r.x0, r.y1 - 1, c);
        line(r.x1 - 1, r.y0, r.x1 - 1, r.y1 - 1, c);
    }
    /// A one-pixel line; dash > 0 leaves every other run of `dash` pixels out.
    void line(double x0, double y0, double x1, double y1, const Colour& c, int dash = 0) {
        if (!std::isfinite(x0) || !std::isfinite(y0) || !std::isfinite(x1) || !std::isfinite(y1)) return;
        // Clipped to the image first: a line to 1e30 must not take 1e30 steps.
        const double lo = -4.0, hx = width + 4.0, hy = height + 4.0;
        if (!clip_line(x0, y0, x1, y1, lo, lo, hx, hy)) return;
        const int steps = static_cast<int>(std::ceil(std::max(std::fabs(x1 - x0), std::fabs(y1 - y0)))) + 1;
        for (int i = 0; i <= steps; ++i) {
            if (dash > 0 && (i / dash) % 2 == 1) continue;
            const double t = double(i) / steps;
            set(static_cast<int>(std::lround(x0 + (x1 - x0) * t)), static_cast<int>(std::lround(y0 + (y1 - y0) * t)), c);
        }
    }
    void disc(double cx, double cy, double r, const Colour& c) {
        if (!std::isfinite(cx) || !std::isfinite(cy)) return;
        for (int y = static_cast<int>(std::floor(cy - r)); y <= static_cast<int>(std::ceil(cy + r)); ++y)
            for (int x = static_cast<int>(std::floor(cx - r)); x <= static_cast<int>(std::ceil(cx + r)); ++x)
                if ((x - cx) * (x - cx) + (y - cy) * (y - cy) <= r * r) set(x, y, c);
    }

    /// The drawn width of a text: to the right edge of its last glyph.
    static int text_width(const std::string& s, int scale = 2) {
        std::vector<char> buffer(s.size() * 300 + 600);
        std::string copy = s;
        const int quads = stb_easy_font_print(0.0f, 0.0f, copy.data(), nullptr, buffer.data(), static_cast<int>(buffer.size()));
        const float* v = reinterpret_cast<const float*>(buffer.data());
        float right = 0.0f;
        for (int q = 0; q < quads; ++q) right = std::max(right, v[q * 16 + 8]);
        return static_cast<int>(std::lround(right)) * scale;
    }
    static int text_height(int scale = 2) { return kGlyphHeight * scale; }
    /// Text with its box's top-left at (x, y); returns (and records) the box.
    Rect text(double x, double y, const std::string& s, const Colour& c, int scale = 2) {
        return glyphs(x, y, s, c, scale, false);
    }
    /// Text read from bottom to top (a y-axis label), its box's top-left at (x, y).
    Rect text_up(double x, double y, const std::string& s, const Colour& c, int scale = 2) {
        return glyphs(x, y, s, c, scale, true);
    }
    Rect text_centred(double cx, double y, const std::string& s, const Colour& c, int scale = 2) {
        return text(std::round(cx - text_width(s, scale) / 2.0), y, s, c, scale);
    }
    Rect text_right(double x1, double y, const std::string& s, const Colour& c, int scale = 2) {
        return text(x1 - text_width(s, scale), y, s, c, scale);
    }

    /// The image as PNG bytes.
    std::string png() const {
        std::string bytes;
        const auto sink = [](void* context, void* data, int size) {
            static_cast<std::string*>(context)->append(static_cast<const char*>(data), static_cast<std::size_t>(size));
        };
        if (!stbi_write_png_to_func(sink, &bytes, width, height, 3, rgb.data(), width * 3))
            throw probeplace::Error("PNG encoding failed");
        return bytes;
    }

private:
    Rect glyphs(double x, double y, const std::string& s, const Colour& c, int scale, bool up) {
        x = std::round(x);
        y = std::round(y);
        const double w = text_width(s, scale), h = text_height(scale);
        const Rect box = up ? Rect{x, y, x + h, y + w} : Rect{x, y, x + w, y + h};
        labels.push_back(box);
        std::vector<char> buffer(s.size() * 300 + 600);
        std::string copy = s;
        const int quads = stb_easy_font_print(0.0f, 0.0f, copy.data(), nullptr, buffer.data(), static_cast<int>(buffer.size()));
        const float* v = reinterpret_cast<const float*>(buffer.data());
        for (int q = 0; q < quads; ++q) {
            const float* a = v + q * 16;  // 4 vertices of (x, y, z, colour as 4 bytes) = 16 floats
            const double qx0 = a[0] * scale, qy0 = a[1] * scale, qx1 = a[8] * scale, qy1 = a[9] * scale;
            if (!up)
                rect(x + qx0, y + qy0, x + qx1, y + qy1, c);
            else  // turned a quarter anticlockwise: the glyph's x runs up from the box's bottom
                rect(x + qy0, y + w - qx1, x + qy1, y + w - qx0, c);
        }
        return box;
    }
    /// Liang-Barsky: clips the segment to the rectangle; false when nothing is left.
    static bool clip_line(double& x0, double& y0, double& x1, double& y1, double lx, double ly, double hx, double hy) {
        double t0 = 0.0, t1 = 1.0;
        const double dx = x1 - x0, dy = y1 - y0;
        const double p[4] = {-dx, dx, -dy, dy}, q[4] = {x0 - lx, hx - x0, y0 - ly, hy - y0};
        for (int i = 0; i < 4; ++i) {
            if (p[i] == 0.0) {
                if (q[i] < 0.0) return false;
                continue;
            }
            const double t = q[i] / p[i];
            if (p[i] < 0.0) t0 = std::max(t0, t);
            else t1 = std::min(t1, t);
            if (t0 > t1) return false;
        }
        const double ax = x0 + t0 * dx, ay = y0 + t0 * dy;
        x1 = x0 + t1 * dx;
        y1 = y0 + t1 * dy;
        x0 = ax;
        y0 = ay;
        return true;
    }
};

/// Restores an image's clip rectangle when it goes out of scope.
struct ClipScope {
    Image& image;
    Rect saved;
    ClipScope(Image& i, const Rect& r) : image(i), saved(i.clip) { image.clip = r; }
    ~ClipScope() { image.clip = saved; }
    ClipScope(const ClipScope&) = delete;
    ClipScope& operator=(const ClipScope&) = delete;
};

/// Display colour of a linear RGB value: exposure, Reinhard, a 2.2 gamma.
inline Colour tonemap(const glm::vec3& linear, float exposure) {
    Colour c;
    for (int k = 0; k < 3; ++k) {
        const float v = std::max(0.0f, linear[k] * exposure);
        c[k] = std::isfinite(v) ? std::pow(v / (1.0f + v), 1.0f / 2.2f) : 1.0f;
    }
    return c;
}

/// Viridis (matplotlib's perceptually uniform map, as the viewer's EP colours), t in [0, 1].
inline Colour viridis(double t) {
    t = std::isfinite(t) ? std::clamp(t, 0.0, 1.0) : 1.0;
    static const Colour stops[9] = {{0.267f, 0.005f, 0.329f}, {0.278f, 0.175f, 0.483f}, {0.230f, 0.322f, 0.546f},
                                    {0.173f, 0.449f, 0.558f}, {0.128f, 0.567f, 0.551f}, {0.153f, 0.680f, 0.506f},
                                    {0.361f, 0.786f, 0.388f}, {0.668f, 0.862f, 0.196f}, {0.993f, 0.906f, 0.144f}};
    const double s = t * 8.0;
    const int i = std::min(7, static_cast<int>(s));
    const float f = static_cast<float>(s - i);
    return stops[i] * (1.0f - f) + stops[i + 1] * f;
}

/// "Nice" tick step for a range: 1, 2 or 5 times a power of ten, about `count` ticks.
inline double tick_step(double range, int count) {
    const double raw = range / std::max(1, count);
    if (!(raw > 0.0) || !std::isfinite(raw)) return 0.0;
    const double p = std::pow(10.0, std::floor(std::log10(raw)));
    for (const double m : {1.0, 2.0, 5.0, 10.0})
        if (m * p >= raw) return m * p;
    return 10.0 * p;
}

/// Multiples of `step` within [lo, hi], at most 50.
inline std::vector<double> ticks(double lo, double hi, double step) {
    std::vector<double> out;
    if (!(step > 0.0) || !std::isfinite(lo) || !std::isfinite(hi)) return out;
    const double first = std::ceil(lo / step - 1e-9);
    for (int i = 0; i < 50; ++i) {
        double t = (first + i) * step;
        if (t > hi + 1e-9 * step) break;
        if (std::fabs(t) < 1e-9 * step) t = 0.0;  // no "-0"
        out.push_back(t);
    }
    return out;
}

inline std::string format_number(double v) {
    char b[32];
    if (std::fabs(v) >= 1e6)
        std::snprintf(b, sizeof b, "%.3g", v);
    else if (std::fabs(v) >= 1000 || (std::fabs(v - std::round(v)) < 1e-9 && std::fabs(v) >= 1) || v == 0.0)
        std::snprintf(b, sizeof b, "%.0f", v);
    else
        std::snprintf(b, sizeof b, "%.3g", v);
    return b;
}

constexpr Colour kInk{0.1f, 0.1f, 0.1f};
constexpr Colour kGrid{0.88f, 0.88f, 0.88f};

/// A plot's frame: the data ranges [x0, x1] x [y0, y1] mapped onto the pixel rectangle `area`;
/// y grows upwards unless y_down (a top view of a right-handed, y-up scene: z grows downwards).
struct Axes {
    Image& image;
    Rect area;
    double x0, x1, y0, y1;
    bool y_down = false;

    double px(double x) const { return area.x0 + (x - x0) / (x1 - x0) * area.width(); }
    double py(double y) const {
        const double f = (y - y0) / (y1 - y0);
        return y_down ? area.y0 + f * area.height() : area.y1 - f * area.height();
    }
    /// Grid lines, ticks, tick labels below and left of the area, and the axis labels (the y
    /// one turned). Tick counts shrink until neighbouring labels leave a gap.
    void draw(const std::string& xlabel, const std::string& ylabel, bool grid = true, int scale = 2) {
        const double th = Image::text_height(scale);
        std::vector<double> xt, yt;
        for (int count = 8; count >= 1; --count) {
            xt = ticks(x0, x1, tick_step(x1 - x0, count));
            double widest = 0;
            for (double t : xt) widest = std::max(widest, double(Image::text_width(format_number(t), scale)));
            if (xt.size() < 2 || (px(xt[1]) - px(xt[0])) >= widest + 3 * scale) break;
        }
        for (int count = 6; count >= 1; --count) {
            yt = ticks(std::min(y0, y1), std::max(y0, y1), tick_step(std::fabs(y1 - y0), count));
            if (yt.size() < 2 || std::fabs(py(yt[1]) - py(yt[0])) >= th + 2 * scale) break;
        }
        double left_extent = 0;  // the widest y tick label, for the turned axis label
        for (double t : xt) {
            if (grid) image.line(px(t), area.y0, px(t), area.y1 - 1, kGrid);
            image.line(px(t), area.y1, px(t), area.y1 + 5, kInk);
            image.text_centred(px(t), area.y1 + 8, format_number(t), kInk, scale);
        }
        for (double t : yt) {
            if (grid) image.line(area.x0, py(t), area.x1 - 1, py(t), kGrid);
            image.line(area.x0 - 6, py(t), area.x0 - 1, py(t), kInk);
            const std::string s = format_number(t);
            left_extent = std::max(left_extent, double(Image::text_width(s, scale)));
            image.text_right(area.x0 - 9, py(t) - std::round(3.5 * scale), s, kInk, scale);
        }
        image.frame(area, kInk);
        image.text_centred((area.x0 + area.x1) / 2.0, area.y1 + 14 + th, xlabel, kInk, scale);
        const double wl = Image::text_width(ylabel, scale);
        image.text_up(area.x0 - 16 - left_extent - th, std::round((area.y0 + area.y1 - wl) / 2.0), ylabel, kInk, scale);
    }
    /// The margins draw() needs around the area: left, bottom (pixels) for these ranges.
    static double left_margin(double y0, double y1, int scale = 2) {
        double widest = 0;
        for (double t : ticks(std::min(y0, y1), std::max(y0, y1), tick_step(std::fabs(y1 - y0), 6)))
            widest = std::max(widest, double(Image::text_width(format_number(t), scale)));
        return widest + 22 + Image::text_height(scale);
    }
    static double bottom_margin(int scale = 2) { return 20 + 2 * Image::text_height(scale); }
};

/// A horizontal colour bar in `bar` from `ramp(0)` to `ramp(1)`, ticks for the values lo..hi
/// below it and a caption above; `open_top` writes the last tick as ">= hi" (a clipped scale).
inline void colour_bar(Image& image, const Rect& bar, const std::function<Colour(double)>& ramp, double lo, double hi,
                       const std::string& caption, bool open_top = false, int scale = 2) {
    for (int x = int(bar.x0); x < int(bar.x1); ++x)
        image.rect(x, bar.y0, x + 1, bar.y1, ramp((x - bar.x0 + 0.5) / bar.width()));
    image.frame(bar, kInk);
    image.text(bar.x0, bar.y0 - 6 - Image::text_height(scale), caption, kInk, scale);
    if (!(hi > lo) || !std::isfinite(hi) || !std::isfinite(lo)) return;
    std::vector<double> t;
    for (int count = 6; count >= 1; --count) {
        t = ticks(lo, hi, tick_step(hi - lo, count));
        double widest = 0;
        for (double v : t) widest = std::max(widest, double(Image::text_width(format_number(v), scale)) + 16 * scale);
        if (t.size() < 2 || (t[1] - t[0]) / (hi - lo) * bar.width() >= widest) break;
    }
    const auto at = [&](double v) { return bar.x0 + (v - lo) / (hi - lo) * (bar.width() - 1); };
    // The open end's label first, at the right end; ticks keep clear of it.
    const std::string end = ">=" + format_number(hi);
    const double end_x = bar.x1 - Image::text_width(end, scale);
    if (open_top) image.text(end_x, bar.y1 + 7, end, kInk, scale);
    double right = -1e30;  // the last label's right edge
    for (double v : t) {
        const double x = at(v);
        image.line(x, bar.y1, x, bar.y1 + 4, kInk);
        const std::string s = format_number(v);
        const double w = Image::text_width(s, scale);
        const double lx = std::clamp(x - w / 2.0, bar.x0, bar.x1 - w);
        if (lx < right + 3 * scale || (open_top && lx + w > end_x - 6 * scale)) continue;
        right = lx + w;
        image.text(lx, bar.y1 + 7, s, kInk, scale);
    }
}

}  // namespace probeplace::pictures
