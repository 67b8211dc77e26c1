/// @file
/// @brief RAII wrappers for an Embree 3 device and a triangle scene built from a probeplace Scene.
/// Embree reports errors through a device callback; the wrappers record the message there and
/// turn it into a probeplace::Error at the next check (throwing through Embree's C frames would
/// not be safe).
#pragma once

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <memory>
#include <string>

#include <embree3/rtcore.h>

#include "probeplace/core/error.hpp"
#include "probeplace/core/geometry.hpp"
#include "probeplace/core/placement.hpp"
#include "probeplace/scene/scene.hpp"

namespace probeplace {

/// An Embree device. Not copyable; movable.
class EmbreeDevice {
public:
    /// `config` is Embree's configuration string (for example "threads=2"); may be empty.
    explicit EmbreeDevice(const std::string& config = std::string()) : state_(std::make_unique<State>()) {
        state_->device = rtcNewDevice(config.empty() ? nullptr : config.c_str());
        if (!state_->device)
            throw Error("embree: cannot create a device (error " + std::to_string(int(rtcGetDeviceError(nullptr))) +
                        ")" + (config.empty() ? std::string() : " with config '" + config + "'"));
        rtcSetDeviceErrorFunction(state_->device, &EmbreeDevice::on_error, state_.get());
    }
    ~EmbreeDevice() {
        if (state_ && state_->device) rtcReleaseDevice(state_->device);
    }
    EmbreeDevice(EmbreeDevice&&) noexcept = default;
    EmbreeDevice& operator=(EmbreeDevice&&) noexcept = default;
    EmbreeDevice(const EmbreeDevice&) = delete;
    EmbreeDevice& operator=(const EmbreeDevice&) = delete;

    RTCDevice get() const { return state_->device; }

    /// Throws Error("embree: <what>: <message>") when Embree reported an error since the last check.
    void check(const char* what) const {
        if (state_->code == RTC_ERROR_NONE) return;
        const std::string message = state_->message;
        state_->code = RTC_ERROR_NONE;
        state_->message.clear();
        throw Error(std::string("embree: ") + what + ": " + message);
    }

private:
    struct State {
        RTCDevice device = nullptr;
        RTCError code = RTC_ERROR_NONE;
        std::string message;
    };
    static void on_error(void* user, RTCError code, const char* message) {
        auto* state = static_cast<State*>(user);
        if (state->code != RTC_ERROR_NONE) return;  // keep the first error
        state->code = code;
        state->message = message ? message : "unknown error";
    }
    std::unique_ptr<State> state_;
};

/// The scene's triangles as one committed Embree triangle geometry (geometry id 0). The
/// primitive id of a hit is the Scene's triangle index.
class EmbreeScene {
public:
    EmbreeScene(const EmbreeDevice& device, const Scene& scene) : device_(&device) {
        scene_ = rtcNewScene(device.get());
        device.check("rtcNewScene");
        rtcSetSceneBuildQuality(scene_, RTC_BUILD_QUALITY_HIGH);  // probe bakes trace many rays per build
        rtcSetSceneFlags(scene_, RTC_SCENE_FLAG_ROBUST);          // no cracks on shared edges
        if (!scene.triangles.empty()) {
            RTCGeometry geometry = rtcNewGeometry(device.get(), RTC_GEOMETRY_TYPE_TRIANGLE);
            device.check("rtcNewGeometry");
            auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_VERTEX, 0,
                                                                   RTC_FORMAT_FLOAT3, 3 * sizeof(float),
                                                                   scene.vertices.size()));
            auto* t = static_cast<std::uint32_t*>(rtcSetNewGeometryBuffer(
                geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(std::uint32_t), scene.triangles.size()));
            if (!v || !t) {
                rtcReleaseGeometry(geometry);
                rtcReleaseScene(scene_);
                device.check("rtcSetNewGeometryBuffer");
                throw Error("embree: rtcSetNewGeometryBuffer returned no buffer");
            }
            for (std::size_t i = 0; i < scene.vertices.size(); ++i) std::memcpy(v + 3 * i, &scene.vertices[i], 12);
            for (std::size_t i = 0; i < scene.triangles.size(); ++i)
                for (int k = 0; k < 3; ++k) {
                    if (scene.triangles[i][k] >= scene.vertices.size()) {
                        rtcReleaseGeometry(geometry);
                        rtcReleaseScene(scene_);
                        throw InputError("scene triangle " + std::to_string(i) + " names vertex " +
                                         std::to_string(scene.triangles[i][k]) + " of " +
                                         std::to_string(scene.vertices.size()));
                    }
                    t[3 * i + k] = scene.triangles[i][k];
                }
            rtcCommitGeometry(geometry);
            rtcAttachGeometryByID(scene_, geometry, 0);
            rtcReleaseGeometry(geometry);
        }
        rtcCommitScene(scene_);
        try {
            device.check("rtcCommitScene");
        } catch (...) {
            rtcReleaseScene(scene_);
            throw;
        }
    }
    ~EmbreeScene() {
        if (scene_) rtcReleaseScene(scene_);
    }
    EmbreeScene(const EmbreeScene&) = delete;
    EmbreeScene& operator=(const EmbreeScene&) = delete;

    RTCScene get() const { return scene_; }
    const EmbreeDevice& device() const { return *device_; }

private:
    const EmbreeDevice* device_;
    RTCScene scene_ = nullptr;
};

namespace embree_detail {
struct NearestSearch {
    const Scene* scene;
    double q[3];
    double best_squared;
    glm::dvec3 best;
};
/// Embree calls this for each triangle whose bounds meet the query sphere; it keeps the nearest
/// point (computed in double from the scene's vertices) and shrinks the sphere to it.
inline bool nearest_on_triangle(RTCPointQueryFunctionArguments* args) {
    auto* search = static_cast<NearestSearch*>(args->userPtr);
    const Scene& scene = *search->scene;
    const auto& t = scene.triangles[args->primID];
    double v[3][3], w[3];
    for (int k = 0; k < 3; ++k)
        for (int a = 0; a < 3; ++a) v[k][a] = scene.vertices[t[k]][a];
    const double d2 = detail::closest_on_triangle(v[0], v[1], v[2], search->q, w);
    if (!(d2 < search->best_squared)) return false;
    search->best_squared = d2;
    for (int a = 0; a < 3; ++a) search->best[a] = w[0] * v[0][a] + w[1] * v[1][a] + w[2] * v[2][a];
    // Embree prunes with the float query point: keep a relative margin so that no triangle
    // nearer in double is pruned.
    const float radius = static_cast<float>(std::sqrt(d2) * (1.0 + 1e-5) + 1e-6 * (std::fabs(search->q[0]) + std::fabs(search->q[1]) +
                                                                                 std::fabs(search->q[2])));
    if (radius >= args->query->radius) return false;
    args->query->radius = radius;
    return true;
}
}  // namespace embree_detail

/// The exact nearest point of `scene`'s triangles to `p` within `radius` (Embree's BVH with
/// rtcPointQuery; the distance is computed in double). `embree` must be built from `scene`.
/// Thread-safe: Embree's point queries on a committed scene may run concurrently.
inline NearestSurface nearest_surface(const EmbreeScene& embree, const Scene& scene, const glm::dvec3& p, double radius) {
    NearestSurface out;
    if (scene.triangles.empty()) return out;
    embree_detail::NearestSearch search{&scene, {p.x, p.y, p.z}, std::numeric_limits<double>::infinity(), glm::dvec3(0.0)};
    const double margin = radius * (1.0 + 1e-5) + 1e-6 * (std::fabs(p.x) + std::fabs(p.y) + std::fabs(p.z));
    RTCPointQuery query;
    query.x = static_cast<float>(p.x);
    query.y = static_cast<float>(p.y);
    query.z = static_cast<float>(p.z);
    query.time = 0.0f;
    query.radius = std::isfinite(margin) && margin < 3e38 ? static_cast<float>(margin) : std::numeric_limits<float>::infinity();
    RTCPointQueryContext context;
    rtcInitPointQueryContext(&context);
    rtcPointQuery(embree.get(), &query, &context, &embree_detail::nearest_on_triangle, &search);
    if (search.best_squared <= radius * radius) {
        out.distance = std::sqrt(search.best_squared);
        out.point = search.best;
    }
    return out;
}

/// nearest_surface as a NearestSurfaceQuery (for cull_probes); `embree` and `scene` must outlive it.
inline NearestSurfaceQuery nearest_surface_query(const EmbreeScene& embree, const Scene& scene) {
    return [&embree, &scene](const glm::dvec3& p, double radius) { return nearest_surface(embree, scene, p, radius); };
}

}  // namespace probeplace
