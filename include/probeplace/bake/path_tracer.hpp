/// @file
/// @brief A unidirectional path tracer over an Embree scene: Lambertian surfaces, next-event
/// estimation for point, spot, sun and area lights and the sky, MIS (power heuristic) for area
/// lights and the sky, Russian roulette. It estimates the radiance arriving at a point along a
/// direction, which the baker projects onto an encoding.
///
/// Light paths are counted in bounces: a path of b bounces leaves a light, scatters off b surfaces
/// and reaches the probe. `bounces = B` keeps paths with b <= B; `indirect_only` drops b = 0.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include <embree3/rtcore.h>
#include <glm/geometric.hpp>
#include <glm/trigonometric.hpp>
#include <glm/vec3.hpp>

#include "probeplace/bake/embree_scene.hpp"
#include "probeplace/bake/sampling.hpp"
#include "probeplace/core/encodings.hpp"
#include "probeplace/scene/scene.hpp"

namespace probeplace {

/// One ray as the tracer cast it (for replaying the same rays through raw Embree calls).
struct RecordedRay {
    glm::vec3 origin, direction;
    float tfar;
    bool shadow;
};

/// Per-thread tracing state: the ray count and an optional log of every ray.
struct TraceContext {
    std::uint64_t rays = 0;
    std::vector<RecordedRay>* log = nullptr;
};

/// What the first segment of a probe ray hit (for the validity test).
struct FirstHit {
    bool hit = false;
    bool back_face = false;
    double distance = 0.0;
};

class PathTracer {
public:
    PathTracer(const Scene& scene, const EmbreeScene& embree) : scene_(&scene), embree_(&embree) {
        const Box b = scene.bounds();
        double extent = 1.0;
        if (!scene.triangles.empty())
            for (int k = 0; k < 3; ++k)
                extent = std::max({extent, std::fabs(double(b.min[k])), std::fabs(double(b.max[k]))});
        epsilon_ = 1e-4 * extent;
        diagonal_ = scene.triangles.empty() ? 1.0 : double(glm::length(b.extent()));
        const std::size_t n = scene.triangles.size();
        normals_.resize(n);
        albedo_.resize(n);
        albedo_over_pi_.resize(n);
        emission_.resize(n);
        emitter_area_pdf_.assign(n, 0.0);
        for (const auto& sun : scene.sun_lights)
            sun_cos_max_.push_back(std::cos(glm::radians(double(sun.angular_radius_degrees))));
        double total = 0.0;
        for (std::size_t i = 0; i < n; ++i) {
            const glm::dvec3 cross(scene.normal(i));
            const double twice_area = glm::length(cross);
            normals_[i] = twice_area > 0.0 ? cross / twice_area : glm::dvec3(0.0);
            albedo_[i] = glm::dvec3(scene.materials[scene.triangle_material[i]].albedo);
            albedo_over_pi_[i] = albedo_[i] * kInvPi;
            emission_[i] = glm::dvec3(scene.materials[scene.triangle_material[i]].emission);
            const glm::dvec3 le = emission_[i];
            const double power = 0.5 * twice_area * luminance(le);
            if (power > 0.0) {
                emitters_.push_back(static_cast<std::uint32_t>(i));
                total += power;
                emitter_cdf_.push_back(total);
            }
        }
        for (std::size_t e = 0; e < emitters_.size(); ++e) {
            const std::uint32_t i = emitters_[e];
            const double power = emitter_cdf_[e] - (e ? emitter_cdf_[e - 1] : 0.0);
            emitter_area_pdf_[i] = (power / total) / (0.5 * glm::length(glm::dvec3(scene.normal(i))));
        }
        for (double& c : emitter_cdf_) c /= total;
        for (const std::uint32_t i : emitters_) {
            const auto& t = scene.triangles[i];
            const glm::dvec3 a(scene.vertices[t[0]]);
            emitter_shapes_.push_back({a, glm::dvec3(scene.vertices[t[1]]) - a, glm::dvec3(scene.vertices[t[2]]) - a,
                                       normals_[i], emission_[i], emitter_area_pdf_[i]});
        }
    }

    const Scene& scene() const { return *scene_; }
    double epsilon() const { return epsilon_; }
    double diagonal() const { return diagonal_; }
    std::size_t emitter_count() const { return emitters_.size(); }

    /// Rec. 601-like luminance the noise estimate and light selection use (YCoCg's Y).
    static double luminance(const glm::dvec3& c) { return 0.25 * (c.x + 2.0 * c.y + c.z); }

    struct Hit {
        bool hit = false;
        double t = 0.0;
        std::uint32_t triangle = 0;
    };

    Hit intersect(const glm::dvec3& o, const glm::dvec3& d, TraceContext& context) const {
        RTCIntersectContext ctx;
        rtcInitIntersectContext(&ctx);
        RTCRayHit rh;
        set_ray(rh.ray, o, d, std::numeric_limits<float>::infinity());
        rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
        rh.hit.primID = RTC_INVALID_GEOMETRY_ID;
        ++context.rays;
        if (context.log) context.log->push_back({glm::vec3(o), glm::vec3(d), rh.ray.tfar, false});
        rtcIntersect1(embree_->get(), &ctx, &rh);
        Hit h;
        if (rh.hit.geomID != RTC_INVALID_GEOMETRY_ID) {
            h.hit = true;
            h.t = rh.ray.tfar;
            h.triangle = rh.hit.primID;
        }
        return h;
    }

    /// Rays traced together by intersect_packet and occluded_packet.
    static constexpr int kPacket = 8;

    /// intersect() of `count` (<= kPacket) rays that share their origin, as one Embree packet:
    /// a probe's rays all leave from it, and Embree traverses such a packet faster than the
    /// single rays (Bake_RayThroughput_*).
    void intersect_packet(const glm::dvec3& o, const glm::dvec3* d, int count, Hit* out, TraceContext& context) const {
        RTCIntersectContext ctx;
        rtcInitIntersectContext(&ctx);
        alignas(32) RTCRayHit8 rh;
        alignas(32) int valid[kPacket];
        start_packet(rh.ray, valid, o, d, nullptr, count, false, context);
        for (int k = 0; k < kPacket; ++k) {
            rh.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
            rh.hit.primID[k] = RTC_INVALID_GEOMETRY_ID;
        }
        rtcIntersect8(valid, embree_->get(), &ctx, &rh);
        for (int k = 0; k < count; ++k) {
            out[k] = Hit{};
            if (rh.hit.geomID[k] != RTC_INVALID_GEOMETRY_ID) {
                out[k].hit = true;
                out[k].t = rh.ray.tfar[k];
                out[k].triangle = rh.hit.primID[k];
            }
        }
    }

    /// unoccluded() of `count` (<= kPacket) rays that share their origin, as one packet.
    void occluded_packet(const glm::dvec3& o, const glm::dvec3* d, const double* tfar, int count, bool* visible,
                         TraceContext& context) const {
        RTCIntersectContext ctx;
        rtcInitIntersectContext(&ctx);
        alignas(32) RTCRay8 ray;
        alignas(32) int valid[kPacket];
        start_packet(ray, valid, o, d, tfar, count, true, context);
        rtcOccluded8(valid, embree_->get(), &ctx, &ray);
        for (int k = 0; k < count; ++k) visible[k] = ray.tfar[k] >= 0.0f;
    }

    /// True when nothing blocks o + t d for t in (0, tfar).
    bool unoccluded(const glm::dvec3& o, const glm::dvec3& d, double tfar, TraceContext& context) const {
        RTCIntersectContext ctx;
        rtcInitIntersectContext(&ctx);
        RTCRay ray;
        set_ray(ray, o, d, static_cast<float>(tfar));
        ++context.rays;
        if (context.log) context.log->push_back({glm::vec3(o), glm::vec3(d), ray.tfar, true});
        rtcOccluded1(embree_->get(), &ctx, &ray);
        return ray.tfar >= 0.0f;
    }

    /// Light from the point and spot lights arriving at x (irradiance normal to each light's
    /// direction), as (direction, value) pairs: deterministic, so the baker adds it once.
    template <class Sink>
    void delta_lights(const glm::dvec3& x, TraceContext& context, Sink&& sink) const {
        for (const auto& l : scene_->point_lights) add_delta(x, glm::dvec3(l.position), glm::dvec3(l.intensity), context, sink);
        for (const auto& l : scene_->spot_lights) {
            const glm::dvec3 to = glm::dvec3(l.position) - x;
            const double d = glm::length(to);
            if (d <= 0.0) continue;
            const double falloff = spot_falloff(l, -to / d);
            if (falloff > 0.0) add_delta(x, glm::dvec3(l.position), glm::dvec3(l.intensity) * falloff, context, sink);
        }
    }

    /// One sample of the sun(s) and the area lights as seen from a probe at x, before its
    /// shadow rays: sink(direction, tfar, weighted radiance / pdf), to be counted when the ray
    /// from x along direction is unoccluded up to tfar. The area-light part is MIS-weighted
    /// against the probe's uniform sphere directions (pdf 1/4pi), which trace() weights the
    /// other way. `u` holds 5 numbers in [0, 1) (the baker passes low-discrepancy ones): emitter
    /// choice, point on it, sun disc.
    template <class Sink>
    void probe_light_samples(const glm::dvec3& x, const double* u, Sink&& sink) const {
        for (std::size_t k = 0; k < scene_->sun_lights.size(); ++k)
            sink(sample_sun(k, {u[3], u[4]}), kInfinity, glm::dvec3(scene_->sun_lights[k].irradiance));
        if (emitters_.empty()) return;
        const LightSample ls = sample_emitter(x, u[0], {u[1], u[2]});
        if (ls.pdf > 0.0)
            sink(ls.direction, ls.distance * (1.0 - 1e-4) - epsilon_,
                 ls.radiance * power_heuristic_over_pdf(ls.pdf, kSpherePdf));
    }

    /// Radiance arriving at x from direction -d (the ray x + t d), estimated with one path.
    /// `first` (may be null) receives what the first segment hit. `first_hit` (may be null):
    /// that segment already traced (by intersect_packet).
    glm::dvec3 trace(const glm::dvec3& x, const glm::dvec3& d0, RandomStream& rng, const BakeSettings& settings,
                     TraceContext& context, FirstHit* first = nullptr, const Hit* first_hit = nullptr) const {
        glm::dvec3 radiance(0.0), beta(1.0);
        glm::dvec3 o = x, d = d0;
        double previous_pdf = kSpherePdf;  // the probe samples directions uniformly
        for (int vertex = 1;; ++vertex) {
            const bool counts = !(settings.indirect_only && vertex == 1);
            const Hit h = vertex == 1 && first_hit ? *first_hit : intersect(o, d, context);
            if (!h.hit) {
                if (counts && scene_->sky.active()) {
                    const double w = vertex == 1 ? 1.0 : power_heuristic(previous_pdf, kSpherePdf);
                    radiance += beta * w * glm::dvec3(scene_->sky.radiance(glm::vec3(d)));
                }
                break;
            }
            const glm::dvec3& ng = normals_[h.triangle];
            const double cos_in = glm::dot(d, ng);
            if (vertex == 1 && first) *first = {true, cos_in > 0.0, h.t};
            if (counts && cos_in < 0.0 && emitter_area_pdf_[h.triangle] > 0.0) {
                // The power heuristic of previous_pdf against the light's solid-angle pdf
                // (area pdf * t^2 / -cos_in), both scaled by -cos_in: no division for the pdf.
                const double a = previous_pdf * -cos_in, l = emitter_area_pdf_[h.triangle] * h.t * h.t;
                radiance += beta * emission_[h.triangle] * ((a * a) / (a * a + l * l));
            }
            if (vertex > settings.bounces) break;
            const glm::dvec3& albedo = albedo_[h.triangle];
            if (albedo.x <= 0.0 && albedo.y <= 0.0 && albedo.z <= 0.0) break;
            const glm::dvec3 n = cos_in < 0.0 ? ng : -ng;  // two-sided Lambertian
            const glm::dvec3 p = o + d * h.t + n * epsilon_;
            radiance += beta * albedo_over_pi_[h.triangle] * direct_at_surface(p, n, rng, context);
            d = cosine_hemisphere(n, {rng.uniform(), rng.uniform()});
            previous_pdf = std::max(0.0, glm::dot(n, d)) * kInvPi;
            o = p;
            beta *= albedo;
            if (vertex >= settings.russian_roulette_depth) {
                const double q = std::min(0.95, std::max({beta.x, beta.y, beta.z}));
                if (rng.uniform() >= q) break;
                beta *= 1.0 / q;  // one division, not three
            }
        }
        return radiance;
    }

private:
    static constexpr double kInfinity = std::numeric_limits<double>::infinity();
    static constexpr double kSpherePdf = 1.0 / (4.0 * kPi);
    static constexpr double kInvPi = 1.0 / kPi;

    struct LightSample {
        glm::dvec3 direction{0.0};
        double distance = 0.0;
        glm::dvec3 radiance{0.0};
        double pdf = 0.0;  // solid angle at x
    };

    static void set_ray(RTCRay& r, const glm::dvec3& o, const glm::dvec3& d, float tfar) {
        r.org_x = static_cast<float>(o.x);
        r.org_y = static_cast<float>(o.y);
        r.org_z = static_cast<float>(o.z);
        r.dir_x = static_cast<float>(d.x);
        r.dir_y = static_cast<float>(d.y);
        r.dir_z = static_cast<float>(d.z);
        r.tnear = 0.0f;
        r.tfar = tfar;
        r.time = 0.0f;
        r.mask = 0xFFFFFFFFu;
        r.id = 0;
        r.flags = 0;
    }

    /// Fills a packet's lanes as set_ray does (lanes from `count` on inactive) and counts and
    /// logs its rays. tfar: per ray, or null for unbounded rays.
    static void start_packet(RTCRay8& r, int* valid, const glm::dvec3& o, const glm::dvec3* d, const double* tfar,
                             int count, bool shadow, TraceContext& context) {
        for (int k = 0; k < kPacket; ++k) {
            const bool active = k < count;
            const glm::dvec3& dk = active ? d[k] : d[0];
            valid[k] = active ? -1 : 0;
            r.org_x[k] = static_cast<float>(o.x);
            r.org_y[k] = static_cast<float>(o.y);
            r.org_z[k] = static_cast<float>(o.z);
            r.dir_x[k] = static_cast<float>(dk.x);
            r.dir_y[k] = static_cast<float>(dk.y);
            r.dir_z[k] = static_cast<float>(dk.z);
            r.tnear[k] = 0.0f;
            r.tfar[k] = !active ? 0.0f : (tfar ? static_cast<float>(tfar[k]) : std::numeric_limits<float>::infinity());
            r.time[k] = 0.0f;
            r.mask[k] = 0xFFFFFFFFu;
            r.id[k] = 0;
            r.flags[k] = 0;
        }
        for (int k = 0; k < count; ++k) {
            ++context.rays;
            if (context.log) context.log->push_back({glm::vec3(o), glm::vec3(d[k]), r.tfar[k], shadow});
        }
    }

    static double spot_falloff(const SpotLight& l, const glm::dvec3& towards_x) {
        const double c = glm::dot(glm::normalize(glm::dvec3(l.direction)), towards_x);
        const double ci = std::cos(glm::radians(double(l.inner_angle_degrees)));
        const double co = std::cos(glm::radians(double(l.outer_angle_degrees)));
        if (c >= ci) return 1.0;
        if (c <= co) return 0.0;
        const double t = (c - co) / (ci - co);
        return t * t * (3.0 - 2.0 * t);
    }

    template <class Sink>
    void add_delta(const glm::dvec3& x, const glm::dvec3& position, const glm::dvec3& intensity,
                   TraceContext& context, Sink& sink) const {
        const glm::dvec3 to = position - x;
        const double d2 = glm::dot(to, to);
        if (d2 <= 0.0) return;
        const double d = std::sqrt(d2);
        const glm::dvec3 w = to * (1.0 / d);
        if (unoccluded(x, w, d * (1.0 - 1e-6), context)) sink(w, intensity / d2);
    }

    glm::dvec3 sample_sun(std::size_t k, const glm::dvec2& u) const {
        const glm::dvec3 towards = -glm::normalize(glm::dvec3(scene_->sun_lights[k].direction));
        const double cos_max = sun_cos_max_[k];
        return cos_max >= 1.0 ? towards : uniform_cone(towards, cos_max, u);
    }

    LightSample sample_emitter(const glm::dvec3& x, double u, const glm::dvec2& uv) const {
        LightSample s;
        // The first CDF entry above u (a linear scan for the usual few emissive triangles).
        const std::size_t last = emitters_.size() - 1;
        std::size_t e = 0;
        if (last < 16) {
            while (e < last && !(u < emitter_cdf_[e])) ++e;
        } else {
            e = std::min<std::size_t>(
                static_cast<std::size_t>(std::upper_bound(emitter_cdf_.begin(), emitter_cdf_.end(), u) - emitter_cdf_.begin()),
                last);
        }
        const EmitterShape& shape = emitter_shapes_[e];
        const glm::dvec2 b = uniform_triangle(uv);
        const glm::dvec3 to = shape.corner + shape.edge1 * b.x + shape.edge2 * b.y - x;
        const double d2 = glm::dot(to, to);
        if (d2 <= 0.0) return s;
        s.distance = std::sqrt(d2);
        s.direction = to * (1.0 / s.distance);
        const double cos_light = -glm::dot(s.direction, shape.normal);
        if (cos_light <= 0.0) return s;  // emitters light their front side only
        s.pdf = shape.area_pdf * d2 / cos_light;
        s.radiance = shape.emission;
        return s;
    }

    /// Next-event estimation at a surface point p (already offset) with normal n: the incident
    /// radiance integral's light-sampled part, cosine-weighted, without the albedo/pi factor.
    glm::dvec3 direct_at_surface(const glm::dvec3& p, const glm::dvec3& n, RandomStream& rng, TraceContext& context) const {
        glm::dvec3 sum(0.0);
        delta_lights(p, context, [&](const glm::dvec3& w, const glm::dvec3& e) { sum += e * std::max(0.0, glm::dot(n, w)); });
        for (std::size_t k = 0; k < scene_->sun_lights.size(); ++k) {
            const SunLight& sun = scene_->sun_lights[k];
            const glm::dvec3 w = sample_sun(k, {rng.uniform(), rng.uniform()});
            const double c = glm::dot(n, w);
            if (c > 0.0 && unoccluded(p, w, kInfinity, context)) sum += glm::dvec3(sun.irradiance) * c;
        }
        if (!emitters_.empty()) {
            const double select = rng.uniform();
            const LightSample ls = sample_emitter(p, select, {rng.uniform(), rng.uniform()});
            const double c = glm::dot(n, ls.direction);
            if (ls.pdf > 0.0 && c > 0.0 &&
                unoccluded(p, ls.direction, ls.distance * (1.0 - 1e-4) - epsilon_, context))
                sum += ls.radiance * (c * power_heuristic_over_pdf(ls.pdf, c * kInvPi));
        }
        if (scene_->sky.active()) {
            const glm::dvec3 w = uniform_sphere({rng.uniform(), rng.uniform()});
            const double c = glm::dot(n, w);
            if (c > 0.0 && unoccluded(p, w, kInfinity, context))
                sum += glm::dvec3(scene_->sky.radiance(glm::vec3(w))) * (c * power_heuristic_over_pdf(kSpherePdf, c * kInvPi));
        }
        return sum;
    }

    const Scene* scene_;
    const EmbreeScene* embree_;
    double epsilon_ = 1e-4;
    double diagonal_ = 1.0;
    std::vector<glm::dvec3> normals_, albedo_, albedo_over_pi_, emission_;  // per triangle (one cache line apart, not two lookups)
    std::vector<double> sun_cos_max_;
    std::vector<double> emitter_area_pdf_;  ///< per triangle: selection probability / area
    std::vector<std::uint32_t> emitters_;
    std::vector<double> emitter_cdf_;
    /// Per emitter (in emitters_ order), what light sampling needs, without the scene's indices.
    struct EmitterShape {
        glm::dvec3 corner, edge1, edge2, normal, emission;
        double area_pdf;
    };
    std::vector<EmitterShape> emitter_shapes_;
};

}  // namespace probeplace
