// Pictures for `probeplace run`: a small RGB raster with lines, discs and text (stb_easy_font's
// quads), plots drawn on it in-house (axes, ticks, labels), written as PNG by stb_image_write
// (Debian's libstb) through a temporary file and a rename.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include <glm/vec3.hpp>

#include <probeplace/core/error.hpp>
#include <probeplace/io/probe_set.hpp>

#include <stb/stb_easy_font.h>    // header-only, static functions
#include <stb/stb_image_write.h>  // declarations; the implementation is Debian's libstb

namespace pictures {

using Colour = glm::vec3;  // linear-ish display colour in [0, 1]

struct Image {
    int width = 0, height = 0;
    std::vector<std::uint8_t> rgb;

    Image(int w, int h, Colour background = Colour(1.0f)) : width(w), height(h), rgb(std::size_t(w) * h * 3) {
        for (int y = 0; y < h; ++y)
            for (int x = 0; x < w; ++x) set(x, y, background);
    }
    void set(int x, int y, const Colour& c) {
        if (x < 0 || y < 0 || x >= width || y >= height) return;
        std::uint8_t* p = &rgb[(std::size_t(y) * width + x) * 3];
        for (int k = 0; k < 3; ++k) p[k] = static_cast<std::uint8_t>(std::lround(std::clamp(c[k], 0.0f, 1.0f) * 255.0f));
    }
    void rect(int x0, int y0, int x1, int y1, const Colour& c) {
        for (int y = std::max(0, y0); y < std::min(height, y1); ++y)
            for (int x = std::max(0, x0); x < std::min(width, x1); ++x) set(x, y, c);
    }
    void line(double x0, double y0, double x1, double y1, const Colour& c, int dash = 0) {
        const int steps = static_cast<int>(std::ceil(std::max(std::fabs(x1 - x0), std::fabs(y1 - y0)))) + 1;
        for (int i = 0; i <= steps; ++i) {
            if (dash > 0 && (i / dash) % 2 == 1) continue;
            const double t = double(i) / steps;
            set(static_cast<int>(std::lround(x0 + (x1 - x0) * t)), static_cast<int>(std::lround(y0 + (y1 - y0) * t)), c);
        }
    }
    void disc(double cx, double cy, double r, const Colour& c) {
        for (int y = static_cast<int>(std::floor(cy - r)); y <= static_cast<int>(std::ceil(cy + r)); ++y)
            for (int x = static_cast<int>(std::floor(cx - r)); x <= static_cast<int>(std::ceil(cx + r)); ++x)
                if ((x - cx) * (x - cx) + (y - cy) * (y - cy) <= r * r) set(x, y, c);
    }
    /// Text with its top-left at (x, y), stb_easy_font's 6-pixel-high glyphs scaled by `scale`.
    void text(double x, double y, const std::string& s, const Colour& c, int scale = 2) {
        std::vector<char> buffer(s.size() * 300 + 600);
        std::string copy = s;
        const int quads = stb_easy_font_print(0.0f, 0.0f, copy.data(), nullptr, buffer.data(), static_cast<int>(buffer.size()));
        const float* v = reinterpret_cast<const float*>(buffer.data());
        for (int q = 0; q < quads; ++q) {
            const float* a = v + q * 16;  // 4 vertices of (x, y, z, colour as 4 bytes) = 16 floats
            const float qx0 = a[0], qy0 = a[1], qx1 = a[8], qy1 = a[9];
            rect(static_cast<int>(x + qx0 * scale), static_cast<int>(y + qy0 * scale), static_cast<int>(x + qx1 * scale),
                 static_cast<int>(y + qy1 * scale), c);
        }
    }
    static int text_width(const std::string& s, int scale = 2) {
        std::string copy = s;
        return stb_easy_font_width(copy.data()) * scale;
    }
    /// PNG bytes through stb_image_write, then an atomic write.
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
};

/// Display colour of a linear RGB value: exposure, Reinhard, sRGB-like gamma.
inline Colour tonemap(const glm::vec3& linear, float exposure) {
    Colour c;
    for (int k = 0; k < 3; ++k) {
        const float v = std::max(0.0f, linear[k] * exposure);
        c[k] = std::pow(v / (1.0f + v), 1.0f / 2.2f);
    }
    return c;
}

/// A perceptual-ish ramp (dark blue, teal, yellow) for error heat maps, t in [0, 1].
inline Colour heat(double t) {
    t = std::clamp(t, 0.0, 1.0);
    const Colour stops[4] = {{0.05f, 0.03f, 0.25f}, {0.1f, 0.45f, 0.55f}, {0.55f, 0.8f, 0.3f}, {1.0f, 0.95f, 0.2f}};
    const double s = t * 3.0;
    const int i = std::min(2, static_cast<int>(s));
    const float f = static_cast<float>(s - i);
    return stops[i] * (1.0f - f) + stops[i + 1] * f;
}

/// "Nice" tick step for a range: 1, 2 or 5 times a power of ten, about `count` ticks.
inline double tick_step(double range, int count) {
    const double raw = range / std::max(1, count);
    const double p = std::pow(10.0, std::floor(std::log10(raw)));
    for (const double m : {1.0, 2.0, 5.0, 10.0})
        if (m * p >= raw) return m * p;
    return 10.0 * p;
}

inline std::string format_number(double v) {
    char b[32];
    if (std::fabs(v) >= 1000 || (std::fabs(v - std::round(v)) < 1e-9 && std::fabs(v) >= 1))
        std::snprintf(b, sizeof b, "%.0f", v);
    else
        std::snprintf(b, sizeof b, "%.3g", v);
    return b;
}

/// A plot frame: data ranges mapped into the image rectangle inside margins, with axes, ticks
/// and labels drawn.
struct Plot {
    Image& image;
    double x0, x1, y0, y1;  // data ranges
    int left = 90, right = 30, top = 50, bottom = 70;

    double px(double x) const { return left + (x - x0) / (x1 - x0) * (image.width - left - right); }
    double py(double y) const { return image.height - bottom - (y - y0) / (y1 - y0) * (image.height - top - bottom); }

    void axes(const std::string& title, const std::string& xlabel, const std::string& ylabel) {
        const Colour ink(0.1f), grid(0.88f);
        const double xs = tick_step(x1 - x0, 8), ys = tick_step(y1 - y0, 6);
        // Ticks by index, at most 50 per axis: a range of 1e-300 (--tolerance 1e-300) once made
        // a loop of 1e291 steps.
        const auto ticks = [](double lo, double hi, double step) {
            std::vector<double> out;
            if (!(step > 0.0) || !std::isfinite(lo) || !std::isfinite(hi)) return out;
            const double first = std::ceil(lo / step);
            for (int i = 0; i < 50; ++i) {
                const double t = (first + i) * step;
                if (t > hi + 1e-9 * step) break;
                out.push_back(t);
            }
            return out;
        };
        for (const double t : ticks(x0, x1, xs)) {
            image.line(px(t), py(y0), px(t), py(y1), grid);
            image.line(px(t), py(y0), px(t), py(y0) + 6, ink);
            const std::string s = format_number(t);
            image.text(px(t) - Image::text_width(s) / 2.0, py(y0) + 10, s, ink);
        }
        for (const double t : ticks(y0, y1, ys)) {
            image.line(px(x0), py(t), px(x1), py(t), grid);
            image.line(px(x0) - 6, py(t), px(x0), py(t), ink);
            const std::string s = format_number(t);
            image.text(px(x0) - 10 - Image::text_width(s), py(t) - 6, s, ink);
        }
        image.line(px(x0), py(y0), px(x1), py(y0), ink);
        image.line(px(x0), py(y0), px(x0), py(y1), ink);
        image.text(left, 14, title, ink, 3);
        image.text((left + image.width - right) / 2.0 - Image::text_width(xlabel) / 2.0, image.height - 30, xlabel, ink);
        image.text(8, top - 22, ylabel, ink);
    }
};

}  // namespace pictures
