// A consumer of the installed package: builds a triangulation and interpolates one probe set.
#include <probeplace/probeplace.hpp>

#include <cstdio>
#include <vector>

int main() {
    std::vector<glm::vec3> probes;
    for (int i = 0; i < 2; ++i)
        for (int j = 0; j < 2; ++j)
            for (int k = 0; k < 2; ++k) probes.push_back({float(i), float(j), float(k)});
    probeplace::DelaunayConnectivity connectivity;
    connectivity.build(probes.data(), probes.size());
    const glm::vec3 point(0.25f, 0.5f, 0.75f);
    connectivity.attach_points(&point, 1);
    // Barycentric weights reproduce linear functions: sum w_i x_i must equal the point.
    glm::dvec3 sum(0.0);
    for (int j = 0; j < 4; ++j)
        sum += double(connectivity.influence_weights(0)[j]) *
               glm::dvec3(probes[connectivity.influence_probes(0)[j]]);
    const bool ok = std::abs(sum.x - 0.25) < 1e-6 && std::abs(sum.y - 0.5) < 1e-6 && std::abs(sum.z - 0.75) < 1e-6;
    std::printf("consumer: interpolated position (%g, %g, %g) %s\n", sum.x, sum.y, sum.z, ok ? "ok" : "WRONG");
    return ok ? 0 : 1;
}
