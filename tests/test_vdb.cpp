// The .vdb probe field: bit-identical round trips against the JSON form, and clear errors.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>

#include <openvdb/points/PointAttribute.h>

#include "probeplace/io/probe_set.hpp"
#include "probeplace/vdb.hpp"

using namespace probeplace;

namespace {
ProbeSet sample(bool with_optional) {
    ProbeSet s;
    s.encoding = "sh3";
    std::mt19937 rng(3);
    std::uniform_real_distribution<float> u(-20, 20);
    for (int i = 0; i < 500; ++i) {
        s.positions.push_back({u(rng), u(rng), u(rng)});
        for (int k = 0; k < 27; ++k) s.coefficients.push_back(u(rng) * 0.01f);
    }
    if (with_optional) {
        s.pinned = {0, 7, 499};
        for (std::uint32_t i = 0; i < 500; ++i) s.source_indices.push_back(3 * i + 1);
        for (int i = 0; i < 500; ++i) s.noise.push_back(std::fabs(u(rng)) * 1e-3f);
        s.invalid = {3, 250};
        for (std::size_t k = 0; k < 500 * kVisibilityFloats; ++k) s.visibility.push_back(std::fabs(u(rng)));
        for (int e = 0; e < 300; ++e) {
            s.evaluation_points.push_back({u(rng), u(rng), u(rng)});
            for (int k = 0; k < 27; ++k) s.reference.push_back(u(rng));
        }
    }
    return s;
}
std::string temp(const std::string& name) { return ::testing::TempDir() + "/" + name; }
}  // namespace

TEST(VdbProbeField, RoundTripIsBitIdentical) {
    for (const bool optional : {false, true}) {
        const ProbeSet s = sample(optional);
        const std::string path = temp(optional ? "full.vdb" : "plain.vdb");
        write_probe_set_vdb(path, s);
        const ProbeSet r = read_probe_set_vdb(path);
        EXPECT_EQ(r.encoding, s.encoding);
        ASSERT_EQ(r.positions.size(), s.positions.size());
        EXPECT_EQ(std::memcmp(r.positions.data(), s.positions.data(), s.positions.size() * sizeof(glm::vec3)), 0);
        EXPECT_EQ(r.coefficients, s.coefficients);
        EXPECT_EQ(r.pinned, s.pinned);
        EXPECT_EQ(r.source_indices, s.source_indices);
        EXPECT_EQ(r.noise, s.noise);
        EXPECT_EQ(r.invalid, s.invalid);
        EXPECT_EQ(r.visibility, s.visibility);
        ASSERT_EQ(r.evaluation_points.size(), s.evaluation_points.size());
        if (!s.evaluation_points.empty()) {  // memcmp must not see the null data() of empty vectors
            EXPECT_EQ(std::memcmp(r.evaluation_points.data(), s.evaluation_points.data(), s.evaluation_points.size() * sizeof(glm::vec3)), 0);
        }
        EXPECT_EQ(r.reference, s.reference);
        // ...and JSON -> VDB -> JSON gives the same text.
        EXPECT_EQ(probe_set_json(r).dump(), probe_set_json(s).dump());
    }
}

TEST(VdbProbeField, BadFilesGiveClearErrors) {
    write_file_atomically(temp("not.vdb"), "this is not a vdb file");
    EXPECT_THROW(read_probe_set_vdb(temp("not.vdb")), InputError);  // not an OpenVDB file: its content is wrong
    EXPECT_THROW(read_probe_set_vdb(temp("missing.vdb")), FileError);
    // A VDB file without the probes grid.
    openvdb::initialize();
    {
        auto g = openvdb::FloatGrid::create();
        g->setName("density");
        openvdb::io::File other(temp("other.vdb"));
        other.setCompression(openvdb::io::COMPRESS_ZIP);  // the reader refuses blosc
        other.write({g});
    }
    try {
        read_probe_set_vdb(temp("other.vdb"));
        FAIL();
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("no grid named \"probes\""), std::string::npos) << e.what();
    }
    // A probes grid that lacks an attribute: a good file with its coefficients dropped.
    {
        ProbeSet good;
        good.encoding = "sh3";
        good.positions = {{0, 0, 0}, {1, 1, 1}};
        good.coefficients.assign(2 * 27, 0.5f);
        write_probe_set_vdb(temp("good.vdb"), good);
        openvdb::io::File in(temp("good.vdb"));
        in.open();
        openvdb::GridPtrVecPtr grids = in.getGrids();
        in.close();
        for (const auto& g : *grids)
            if (auto points = openvdb::gridPtrCast<openvdb::points::PointDataGrid>(g))
                openvdb::points::dropAttribute(points->tree(), "coefficients");
        openvdb::io::File noattr(temp("noattr.vdb"));
        noattr.setCompression(openvdb::io::COMPRESS_ZIP);  // the reader refuses blosc
        noattr.write(*grids);
    }
    try {
        read_probe_set_vdb(temp("noattr.vdb"));
        FAIL();
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("grid \"probes\": missing attribute \"coefficients\""), std::string::npos) << e.what();
    }
    // Visibility data of another version, or of the wrong size (a stride other than 128).
    {
        ProbeSet good;
        good.encoding = "sh3";
        good.positions = {{0, 0, 0}, {1, 1, 1}};
        good.coefficients.assign(2 * 27, 0.5f);
        good.visibility.assign(2 * kVisibilityFloats, 1.0f);
        write_probe_set_vdb(temp("visible.vdb"), good);
        const auto rewrite = [&](const std::string& name, auto&& change) {
            openvdb::io::File in(temp("visible.vdb"));
            in.open();
            openvdb::GridPtrVecPtr grids = in.getGrids();
            in.close();
            for (const auto& g : *grids)
                if (auto points = openvdb::gridPtrCast<openvdb::points::PointDataGrid>(g)) change(*points);
            openvdb::io::File out(temp(name));
            out.setCompression(openvdb::io::COMPRESS_ZIP);
            out.write(*grids);
        };
        rewrite("visible_v2.vdb", [](openvdb::points::PointDataGrid& g) {
            g.removeMeta("visibility_format");
            g.insertMeta("visibility_format", openvdb::StringMetadata("probeplace/visibility@2"));
        });
        rewrite("visible_stride.vdb", [](openvdb::points::PointDataGrid& g) {
            openvdb::points::dropAttribute(g.tree(), "visibility");
            openvdb::points::appendAttribute(g.tree(), "visibility", openvdb::points::TypedAttributeArray<float>::attributeType(),
                                             /*stride=*/64);
        });
        for (const auto& [file, expect] : {std::pair<std::string, std::string>{"visible_v2.vdb", "metadata visibility_format is \"probeplace/visibility@2\""},
                                           {"visible_stride.vdb", "attribute \"visibility\" has stride 64, expected 128"}}) {
            try {
                read_probe_set_vdb(temp(file));
                ADD_FAILURE() << file;
            } catch (const InputError& e) {
                EXPECT_NE(std::string(e.what()).find(expect), std::string::npos) << e.what();
                EXPECT_NE(std::string(e.what()).find(file), std::string::npos) << e.what();
            }
        }
    }
}
