// A compile-time configured tool: the encoding (SH2), the connectivity (Delaunay) and the
// metric (chrominance preset, 32 irradiance directions) are fixed here, so the whole simplifier
// is one instantiation with nothing dispatched at run time. Engines embed it the same way.
#include <probeplace/core.hpp>

#include <cstdio>
#include <random>
#include <vector>

int main() {
    using Encoding = probeplace::SH2;
    using Connectivity = probeplace::DelaunayConnectivity;

    // A 6x3x6 grid of probes in the synthetic room and 128 random EPs (the prototype's case).
    std::vector<glm::vec3> probes;
    for (int i = 0; i < 6; ++i)
        for (int j = 0; j < 3; ++j)
            for (int k = 0; k < 6; ++k) probes.push_back({0.1f + 0.16f * i, 0.1f + 0.4f * j, 0.1f + 0.16f * k});
    std::vector<Encoding::Coefficients> coefficients;
    for (const auto& p : probes) coefficients.push_back(probeplace::synthetic_room<Encoding>(glm::dvec3(p)));
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> u(0.1f, 0.9f);
    std::vector<glm::vec3> points(128);
    for (auto& p : points) p = {u(rng), u(rng), u(rng)};

    Connectivity connectivity;
    connectivity.build(probes.data(), probes.size());
    connectivity.attach_points(points.data(), points.size());
    probeplace::MetricSettings metric_settings;
    metric_settings.weights = probeplace::MetricWeights::chrominance_preset();
    probeplace::Metric<Encoding> metric(metric_settings);
    const auto reference = probeplace::interpolate_points<Encoding>(connectivity, coefficients.data());
    metric.set_reference(reference.data(), reference.size());

    probeplace::Simplifier<Encoding, Connectivity> simplifier(connectivity, coefficients.data(), metric);
    probeplace::SimplifySettings settings;  // tolerance 3%
    const probeplace::RemovalRecord record = simplifier.run(settings);
    std::printf("fixed configuration (SH2, Delaunay, chrominance): %zu -> %zu probes, error %.3f%%, stop: %s\n",
                probes.size(), probes.size() - record.order.size(),
                record.error_after.empty() ? 0.0 : record.error_after.back(), probeplace::to_string(record.stop));
    return 0;
}
