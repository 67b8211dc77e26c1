/// @file
/// @brief VisibleDelaunayConnectivity: the Delaunay connectivity with each EP's four barycentric
/// weights reweighted by the probes' visibility towards it (core/visibility.hpp), in the EPs'
/// current weights and in every trial removal's, so that the simplifier's removal costs see the
/// leak an engine with visibility-aware interpolation will show (and not the one it hides).
/// Everything else (the tetrahedra, removals, replicas, the location cache) is
/// DelaunayConnectivity's. GLM and the standard library only.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include <glm/vec3.hpp>

#include "probeplace/core/delaunay_connectivity.hpp"
#include "probeplace/core/error.hpp"
#include "probeplace/core/visibility.hpp"

namespace probeplace {

class VisibleDelaunayConnectivity : public DelaunayConnectivity {
public:
    static constexpr const char* kName = "delaunay+visibility";

    /// A trial with the reweighted weights of its affected EPs.
    struct Trial : DelaunayConnectivity::Trial {
        std::vector<float> visible;  ///< 4 per affected EP
        const float* weights(std::size_t i) const { return visible.data() + 4 * i; }
    };

    /// The probes' positions (in build order) and visibility rows (kVisibilityFloats each, the
    /// same order); every attached EP's weights are reweighted. Call after build and
    /// attach_points (ConnectivityBuilder does); attach_points again keeps the data.
    void set_visibility(std::vector<glm::vec3> probe_positions, std::vector<float> visibility) {
        if (visibility.size() != probe_positions.size() * kVisibilityFloats)
            throw InputError("visibility: " + std::to_string(visibility.size()) + " floats for " +
                             std::to_string(probe_positions.size()) + " probes (expected " +
                             std::to_string(kVisibilityFloats) + " each)");
        positions_ = std::move(probe_positions);
        visibility_ = std::move(visibility);
        reweight_all();
    }

    template <class Vec3>
    void attach_points(const Vec3* points, std::size_t count) {
        DelaunayConnectivity::attach_points(points, count);
        points_.resize(count);
        for (std::size_t e = 0; e < count; ++e) points_[e] = glm::dvec3(points[e].x, points[e].y, points[e].z);
        reweight_all();
    }

    const float* influence_weights(std::size_t point) const { return visible_.data() + 4 * point; }

    bool trial_removal(std::uint32_t probe, Workspace& ws, Trial& trial) const {
        if (!DelaunayConnectivity::trial_removal(probe, ws, trial)) return false;
        trial.visible.resize(4 * trial.affected_count());
        for (std::size_t i = 0; i < trial.affected_count(); ++i) {
            const float* w = trial.DelaunayConnectivity::Trial::weights(i);
            std::copy(w, w + 4, trial.visible.begin() + 4 * static_cast<std::ptrdiff_t>(i));
            reweight(trial.point(i), trial.probes(i), trial.visible.data() + 4 * i);
        }
        return true;
    }
    void complete(Trial& trial, Workspace& ws) const { DelaunayConnectivity::complete(trial, ws); }
    void commit(const Trial& trial) {
        DelaunayConnectivity::commit(trial);
        for (std::size_t i = 0; i < trial.affected_count(); ++i)
            std::copy(trial.visible.begin() + 4 * static_cast<std::ptrdiff_t>(i),
                      trial.visible.begin() + 4 * static_cast<std::ptrdiff_t>(i) + 4,
                      visible_.begin() + 4 * static_cast<std::ptrdiff_t>(trial.point(i)));
    }

private:
    void reweight(std::uint32_t point, const std::uint32_t* ids, float* weights) const {
        if (visibility_.empty()) return;
        weight_by_visibility(positions_.data(), visibility_.data(), ids, weights, 4, points_[point]);
    }
    void reweight_all() {
        const std::size_t n = point_count();
        visible_.resize(4 * n);
        for (std::size_t e = 0; e < n; ++e) {
            const float* w = DelaunayConnectivity::influence_weights(e);
            std::copy(w, w + 4, visible_.begin() + 4 * static_cast<std::ptrdiff_t>(e));
            reweight(static_cast<std::uint32_t>(e), influence_probes(e), visible_.data() + 4 * e);
        }
    }

    std::vector<glm::vec3> positions_;
    std::vector<float> visibility_;
    std::vector<glm::dvec3> points_;
    std::vector<float> visible_;
};

}  // namespace probeplace
