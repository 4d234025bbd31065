// Meshes as macrostructure (docs/FORMATS.md, "Meshes"): the OBJ/PLY readers and their checks,
// the normalized depth that plays ‖P_i‖, and bakes of the torus and a mixed template.
#include "cloudbake/bake/baker.h"
#include "cloudbake/bake/instance.h"
#include "cloudbake/error.h"
#include "cloudbake/format/mesh.h"

#include <openvdb/openvdb.h>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <stdlib.h>
#include <unistd.h>

using namespace cloudbake;
using namespace cloudbake::bake;
using cloudbake::Error;
using cloudbake::ExitCode;

namespace {

struct TempDir {
    std::string path;
    TempDir()
    {
        char buf[] = "/tmp/cloudbake-mesh-test-XXXXXX";
        path = ::mkdtemp(buf);
    }
    ~TempDir() { std::system(("rm -rf '" + path + "'").c_str()); }
    std::string write(const std::string& name, const std::string& text) const
    {
        const std::string p = path + "/" + name;
        std::ofstream(p, std::ios::binary) << text;
        return p;
    }
};

const std::string kCube = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n"
                          "f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n";

// A UV sphere of radius r about c, y-up: vertices on the sphere, so the mesh lies inside it.
std::string sphereObj(double r, int rings, int sides)
{
    std::string s;
    char buf[128];
    std::snprintf(buf, sizeof buf, "v 0 %.17g 0\n", r);
    s += buf;
    for (int i = 1; i < rings; ++i)
        for (int j = 0; j < sides; ++j) {
            const double th = M_PI * i / rings, ph = 2 * M_PI * j / sides;
            std::snprintf(buf, sizeof buf, "v %.17g %.17g %.17g\n", r * std::sin(th) * std::cos(ph), r * std::cos(th),
                          -r * std::sin(th) * std::sin(ph));
            s += buf;
        }
    std::snprintf(buf, sizeof buf, "v 0 %.17g 0\n", -r);
    s += buf;
    const int south = 1 + (rings - 1) * sides + 1;
    auto at = [&](int i, int j) { return 2 + (i - 1) * sides + (j % sides); };
    for (int j = 0; j < sides; ++j) s += "f 1 " + std::to_string(at(1, j)) + " " + std::to_string(at(1, j + 1)) + "\n";
    for (int i = 1; i + 1 < rings; ++i)
        for (int j = 0; j < sides; ++j)
            s += "f " + std::to_string(at(i, j)) + " " + std::to_string(at(i + 1, j)) + " " + std::to_string(at(i + 1, j + 1)) +
                 " " + std::to_string(at(i, j + 1)) + "\n";
    for (int j = 0; j < sides; ++j)
        s += "f " + std::to_string(at(rings - 1, j)) + " " + std::to_string(south) + " " + std::to_string(at(rings - 1, j + 1)) + "\n";
    return s;
}

std::pair<ExitCode, std::string> meshError(const std::string& bytes, const std::string& name = "m.obj")
{
    try {
        format::parseMesh(bytes, name);
    } catch (const Error& e) {
        return {e.code(), e.what()};
    }
    ADD_FAILURE() << "expected an error for: " << bytes.substr(0, 200);
    return {ExitCode::Ok, ""};
}

openvdb::FloatGrid::Ptr gridOf(const BakedGrid& g) { return std::static_pointer_cast<openvdb::FloatGrid>(g.grid); }

BakedGrid bakeInput(const BakeInput& in, double voxelSize)
{
    const std::vector<Instance> inst = instantiate(in, {});
    const DensityField f = buildDensityField(inst, voxelSize);
    return bakeGrid(f, voxelSize, nullptr, SourceRef{});
}

} // namespace

TEST(MeshReader, ObjQuadsPolygonsNegativeIndicesAndIgnoredStatements)
{
    const format::MeshGeometry m = format::parseMesh(kCube, "cube.obj");
    EXPECT_EQ(m.vertices.size(), 8u);
    EXPECT_EQ(m.triangles.size(), 12u);
    EXPECT_NEAR(m.volume, 1.0, 1e-12);
    // The same cube with negative indices, a/t/n forms, comments and statements to ignore.
    const std::string odd = "# cube\nmtllib x.mtl\no cube\n" + kCube.substr(0, kCube.find("f ")) +
                            "vt 0 0\nvn 0 0 1\ns off\nusemtl m\n"
                            "f -8/1/1 -5/1/1 -6/1/1 -7/1/1\nf 5//1 6//1 7//1 8//1\nf 1/1 2/1 6/1 5/1\n"
                            "f 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8 # last\n";
    const format::MeshGeometry n = format::parseMesh(odd, "odd.obj");
    EXPECT_EQ(n.triangles.size(), 12u);
    EXPECT_NEAR(n.volume, 1.0, 1e-12);
}

TEST(MeshReader, PlyAsciiAndBinaryLittleEndian)
{
    const std::string header = "element vertex 8\nproperty float x\nproperty float y\nproperty float z\n"
                               "property uchar red\nelement face 6\nproperty list uchar int vertex_indices\n"
                               "element edge 1\nproperty int a\nproperty int b\nend_header\n";
    const float v[8][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}};
    const int f[6][4] = {{0, 3, 2, 1}, {4, 5, 6, 7}, {0, 1, 5, 4}, {1, 2, 6, 5}, {2, 3, 7, 6}, {3, 0, 4, 7}};
    std::string ascii = "ply\nformat ascii 1.0\ncomment made by a test\n" + header;
    for (const auto& p : v) ascii += std::to_string(p[0]) + " " + std::to_string(p[1]) + " " + std::to_string(p[2]) + " 255\n";
    for (const auto& q : f) ascii += "4 " + std::to_string(q[0]) + " " + std::to_string(q[1]) + " " + std::to_string(q[2]) + " " + std::to_string(q[3]) + "\n";
    ascii += "0 1\n";
    const format::MeshGeometry a = format::parseMesh(ascii, "cube.ply");
    EXPECT_EQ(a.triangles.size(), 12u);
    EXPECT_NEAR(a.volume, 1.0, 1e-6);

    std::string bin = "ply\r\nformat binary_little_endian 1.0\r\n" + header;
    for (const auto& p : v) {
        bin.append(reinterpret_cast<const char*>(p), 12);  // x86 and arm64 are little-endian
        bin += char(255);
    }
    for (const auto& q : f) {
        bin += char(4);
        bin.append(reinterpret_cast<const char*>(q), 16);
    }
    const int32_t edge[2] = {0, 1};
    bin.append(reinterpret_cast<const char*>(edge), 8);
    const format::MeshGeometry b = format::parseMesh(bin, "cube_bin.ply");
    EXPECT_EQ(b.triangles.size(), 12u);
    EXPECT_NEAR(b.volume, 1.0, 1e-6);

    // Truncated binary data, big-endian, a missing face element: errors naming the file.
    EXPECT_NE(meshError(bin.substr(0, bin.size() - 20), "t.ply").second.find("t.ply"), std::string::npos);
    std::string big = bin;
    big.replace(big.find("binary_little_endian"), 20, "binary_big_endian");
    EXPECT_NE(meshError(big, "big.ply").second.find("big.ply:2: found \"format binary_big_endian 1.0\", expected"), std::string::npos)
        << meshError(big, "big.ply").second;
}

TEST(MeshReader, BadMeshesAreInputErrorsNamingTheFileAndLine)
{
    struct Case {
        const char* what;
        std::string bytes;
        std::string expect;
    };
    const std::string open = kCube.substr(0, kCube.rfind("f "));  // one face missing
    const Case cases[] = {
        {"empty", "", "m.obj: is empty"},
        {"no faces", "v 0 0 0\nv 1 0 0\nv 0 1 0\n", "m.obj: has no faces"},
        {"not closed", open, "m.obj: is not closed: the edge between vertices"},
        {"garbage coordinate", "v 0 0 zero\n" + kCube, "m.obj:1: found \"v 0 0 zero\", expected \"v x y z\""},
        {"short vertex", "v 0 0\n", "m.obj:1: found \"v 0 0\""},
        {"index out of range", kCube + "f 1 2 9\n", "m.obj:15: found vertex index 9, expected 1 to 8"},
        {"index 0", kCube + "f 0 1 2\n", "m.obj:15: found \"0\""},
        {"bad index", kCube + "f 1 x 2\n", "m.obj:15: found \"x\""},
        {"two-vertex face", kCube + "f 1 2\n", "m.obj:15: found a face of 2 vertices, expected at least 3"},
        {"repeated vertex", kCube + "f 1 2 2\n", "m.obj:15: found a face that uses vertex 2 twice"},
        {"huge coordinate", "v 0 0 1e13\n" + kCube, "m.obj:1: found"},
        {"binary junk", std::string("\x7f" "ELF\0\0", 6), "m.obj: holds binary data"},
        {"non-manifold edge", kCube + "v 2 0 0\nv 2 1 0\nf 2 9 10 3\nf 3 10 9 2\n", "m.obj: is not a manifold surface: the edge between vertices 2 and 3 (1-based) belongs to 4 faces"},
        {"flat", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 3 2 1\n", "m.obj: is flat"},
        {"ply without end_header", "ply\nformat ascii 1.0\nelement vertex 0\n", "m.obj: ended in the header"},
        {"ply index out of range", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                                   "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n",
         "m.obj:13: found vertex index 7, expected 0 to 2"},
        // An ascii value past its type: a count of 1e300 for a uchar (the loop counts in int64).
        {"ply count past its type", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                                    "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n1e300 0 1 2\n",
         "m.obj:13: found \"1e300\", expected a value of type uchar (vertex_indices count)"},
        {"ply fractional index", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                                 "element face 1\nproperty list uchar float vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 1.5\n",
         "m.obj:13: found vertex index 1.5, expected 0 to 2"},
    };
    for (const Case& c : cases) {
        const auto [code, message] = meshError(c.bytes);
        EXPECT_EQ(code, ExitCode::Input) << c.what << ": " << message;
        EXPECT_NE(message.find(c.expect), std::string::npos) << c.what << ": " << message;
    }
}

TEST(MeshReader, FilesPastTheLimitAreRefusedBeforeReading)
{
    TempDir d;
    const std::string path = d.path + "/huge.obj";
    {
        std::ofstream(path) << "v 0 0 0\n";
    }
    ASSERT_EQ(::truncate(path.c_str(), (2ll << 30)), 0);  // sparse: 2 GiB of zeros, no disk used
    try {
        format::readMesh(path);
        ADD_FAILURE() << "a 2 GiB mesh was read";
    } catch (const Error& e) {
        EXPECT_EQ(e.code(), ExitCode::Input);
        EXPECT_NE(std::string(e.what()).find("huge.obj: cannot read mesh: 2147483648 bytes, larger than the limit of 1 GiB"),
                  std::string::npos) << e.what();
    }
}

TEST(MeshTemplate, MeshesParseRelativeToTheTemplateAndErrorsNameTheKey)
{
    TempDir d;
    std::system(("mkdir -p '" + d.path + "/m'").c_str());
    d.write("m/cube.obj", kCube);
    d.write("m/open.obj", kCube.substr(0, kCube.rfind("f ")));
    const std::string base = R"({ "cloudbake": 1, "voxel_size": 0.1,
  "meshes": [ { "file": "m/cube.obj", "translate": [1, 2, 3], "scale": 2 } ] })";
    const std::string path = d.write("t.json", base);
    const BakeInput in = loadInput(path);
    ASSERT_EQ(in.tmpl.meshes.size(), 1u);
    EXPECT_TRUE(in.tmpl.ellipsoids.empty());
    EXPECT_EQ(in.tmpl.meshes[0].path, d.path + "/m/cube.obj");
    EXPECT_EQ(in.tmpl.meshes[0].translate[1], 2.0);
    EXPECT_EQ(in.tmpl.meshes[0].scale, 2.0);
    ASSERT_TRUE(in.tmpl.meshes[0].geometry);

    auto errorOf = [&](const std::string& text) -> std::pair<ExitCode, std::string> {
        try {
            loadInput(d.write("bad.json", text));
        } catch (const Error& e) {
            return {e.code(), e.what()};
        }
        ADD_FAILURE() << "expected an error for " << text;
        return {ExitCode::Ok, ""};
    };
    auto sub = [&](const std::string& from, const std::string& to) {
        std::string s = base;
        s.replace(s.find(from), from.size(), to);
        return s;
    };
    auto e = errorOf(sub("m/cube.obj", "m/open.obj"));
    EXPECT_EQ(e.first, ExitCode::Input);
    EXPECT_NE(e.second.find("bad.json:2:25: /meshes/0/file: bad mesh: " + d.path + "/m/open.obj: is not closed"), std::string::npos) << e.second;
    e = errorOf(sub("m/cube.obj", "m/missing.obj"));
    EXPECT_EQ(e.first, ExitCode::Input);
    EXPECT_NE(e.second.find("/meshes/0/file: bad mesh: " + d.path + "/m/missing.obj: cannot read mesh: No such file"), std::string::npos) << e.second;
    e = errorOf(sub("\"scale\": 2", "\"scale\": 0"));
    EXPECT_EQ(e.first, ExitCode::Usage);
    EXPECT_NE(e.second.find("/meshes/0/scale: found 0"), std::string::npos) << e.second;
    e = errorOf(sub("\"scale\": 2", "\"scael\": 2"));
    EXPECT_NE(e.second.find("did you mean \"scale\""), std::string::npos) << e.second;
    e = errorOf(sub("\"file\": \"m/cube.obj\", ", ""));
    EXPECT_EQ(e.first, ExitCode::Usage);
    EXPECT_NE(e.second.find("/meshes/0: missing required field \"file\""), std::string::npos) << e.second;
    e = errorOf(R"({ "cloudbake": 1, "voxel_size": 1, "meshes": [] })");
    EXPECT_EQ(e.first, ExitCode::Usage);
    EXPECT_NE(e.second.find("/meshes: found an empty array"), std::string::npos) << e.second;
    e = errorOf(R"({ "cloudbake": 1, "voxel_size": 1, "meshes": [], "ellipsoids": [] })");
    EXPECT_NE(e.second.find("found an empty array"), std::string::npos) << e.second;
}

TEST(MeshDepthMapping, ASphereMeshHasTheEllipsoidsNormalizedRadius)
{
    // ‖P‖ = 1 − depth / D_max; for a sphere the depth is r − |p − c|, so ‖P‖ = |p − c| / r,
    // the ellipsoid's own — up to the tessellation and the voxel.
    TempDir d;
    d.write("sphere.obj", sphereObj(1.0, 48, 96));
    const std::string path = d.write("s.json", R"({ "cloudbake": 1, "voxel_size": 10,
      "meshes": [ { "file": "sphere.obj", "translate": [0, 1000, 0], "scale": 400 } ] })");
    const BakeInput in = loadInput(path);
    const double vs = 10.0;
    const DensityField f = buildDensityField(instantiate(in, {}), vs);
    ASSERT_EQ(f.ellipsoids().size(), 1u);
    const FieldEllipsoid& e = f.ellipsoids()[0];
    ASSERT_TRUE(e.mesh);
    EXPECT_NEAR(e.mesh->maxDepth(), 400.0, 1.5 * vs);
    EXPECT_NEAR(e.center[1], 1000.0, 1e-9);
    EXPECT_NEAR(e.radii[0], 400.0, 1e-9);
    double worst = 0;
    for (double rad : {0.0, 50.0, 100.0, 200.0, 300.0, 380.0})
        for (int axis = 0; axis < 3; ++axis) {
            Vec3 p = {0, 1000, 0};
            p[size_t(axis)] += rad;
            const double r2 = e.mesh->r2At(p);
            worst = std::max(worst, std::fabs(std::sqrt(r2) - rad / 400.0));
        }
    EXPECT_LT(worst, 0.03) << "the normalized radius from the depth differs from the sphere's";
    EXPECT_GE(e.mesh->r2At({0, 1000, 410}), 1.0);  // outside
    EXPECT_GE(e.mesh->r2At({0, 0, 0}), 1.0);
}

TEST(MeshBake, TorusActiveVoxelsLieInsideAndMostOfItIsFilled)
{
    openvdb::initialize();
    const BakeInput in = loadInput(std::string(CLOUDBAKE_EXAMPLES_DIR) + "/torus.json");
    ASSERT_EQ(in.tmpl.meshes.size(), 1u);
    const double vs = in.tmpl.voxel_size;
    const BakedGrid g = bakeInput(in, vs);
    auto grid = gridOf(g);
    // examples/torus.json: major radius 2, minor 1, scaled by 400, centred at y = 1500.
    const double R = 800, r = 400, cy = 1500;
    auto excess = [&](const openvdb::Coord& c) {
        const double x = c.x() * vs, y = c.y() * vs - cy, z = c.z() * vs;
        return std::hypot(std::hypot(x, z) - R, y) - r;
    };
    uint64_t active = 0;
    double worst = -1e300;
    for (auto it = grid->cbeginValueOn(); it; ++it) {
        ASSERT_TRUE(it.isVoxelValue());
        worst = std::max(worst, excess(it.getCoord()));
        ++active;
    }
    EXPECT_GT(active, 100000u);
    EXPECT_LE(worst, 0.0) << "an active voxel lies " << worst << " m outside the torus";
    uint64_t interior = 0, filled = 0;
    const auto acc = grid->getConstAccessor();
    const int n = int(std::ceil((R + r) / vs)) + 1;
    for (int i = -n; i <= n; ++i)
        for (int j = int((cy - r) / vs) - 1; j <= int((cy + r) / vs) + 1; ++j)
            for (int k = -n; k <= n; ++k) {
                const openvdb::Coord c(i, j, k);
                if (excess(c) < 0) {
                    ++interior;
                    filled += acc.isValueOn(c);
                }
            }
    const double fraction = double(filled) / double(interior);
    std::printf("torus: %llu active voxels, %.1f %% of the %llu interior voxels\n", (unsigned long long)active,
                100 * fraction, (unsigned long long)interior);
    // Measured 66.7 % with the example's t_B = 0.6, n = 2 (the thesis's threshold leaves the
    // outer shell partly empty, as it does for an ellipsoid).
    EXPECT_GE(fraction, 0.6);
    // The hole is empty.
    EXPECT_FALSE(acc.isValueOn(openvdb::Coord(0, int(cy / vs), 0)));
}

TEST(MeshBake, SparseBakeEqualsThePointEvaluation)
{
    TempDir d;
    d.write("cube.obj", kCube);
    const std::string path = d.write("t.json", R"({ "cloudbake": 1, "voxel_size": 10,
      "noise": { "space": "world", "feature_size": 150 },
      "ellipsoids": [ { "center": [150, 350, 100], "radii": [200, 150, 180] } ],
      "meshes": [ { "file": "cube.obj", "translate": [-200, 0, -150], "scale": 400 } ] })");
    const BakeInput in = loadInput(path);
    const DensityField f = buildDensityField(instantiate(in, {}), 10.0);
    const BakedGrid g = bakeGrid(f, 10.0, nullptr, SourceRef{});
    auto grid = gridOf(g);
    EXPECT_GT(g.activeVoxels, 10000u);
    // Bit for bit at a sample of voxels, active or not, inside the shapes' boxes.
    size_t checked = 0, mismatches = 0;
    const auto acc = grid->getConstAccessor();
    for (int i = -22; i <= 36; i += 3)
        for (int j = -2; j <= 52; j += 3)
            for (int k = -17; k <= 30; k += 2) {
                const float dense = f.density({i * 10.0, j * 10.0, k * 10.0});
                mismatches += dense != acc.getValue(openvdb::Coord(i, j, k));
                ++checked;
            }
    EXPECT_EQ(mismatches, 0u) << "of " << checked;
    // Both shapes are there: the cube's far corner and the ellipsoid's top.
    openvdb::CoordBBox box = grid->evalActiveVoxelBoundingBox();
    EXPECT_LE(box.min().x(), -19);
    EXPECT_GE(box.max().y(), 48);
}

TEST(MeshBake, SceneInstancesPlaceTheMeshTurnedAndScaled)
{
    // A scene's rotate_y / scale / translate move the mesh with its cloud.
    TempDir d;
    d.write("cube.obj", kCube);
    d.write("t.json", R"({ "cloudbake": 1, "voxel_size": 10,
      "meshes": [ { "file": "cube.obj", "translate": [0, 0, 0], "scale": 100 } ] })");
    const std::string scene = d.write("s.json", R"({ "cloudbake": 1, "voxel_size": 10,
      "clouds": [ { "template": "t.json", "translate": [1000, 500, 0], "scale": 2, "rotate_y": 90 } ] })");
    const BakeInput in = loadInput(scene);
    const DensityField f = buildDensityField(instantiate(in, {}), 10.0);
    ASSERT_EQ(f.ellipsoids().size(), 1u);
    const FieldEllipsoid& e = f.ellipsoids()[0];
    // The cube [0, 100]³ scaled by 2 and turned 90° about +y: x' = z, z' = −x.
    EXPECT_NEAR(e.boxMin[0], 1000.0, 1e-9);
    EXPECT_NEAR(e.boxMax[0], 1200.0, 1e-9);
    EXPECT_NEAR(e.boxMin[1], 500.0, 1e-9);
    EXPECT_NEAR(e.boxMax[1], 700.0, 1e-9);
    EXPECT_NEAR(e.boxMin[2], -200.0, 1e-9);
    EXPECT_NEAR(e.boxMax[2], 0.0, 1e-9);
    EXPECT_NEAR(e.meshVolume, 200.0 * 200.0 * 200.0, 1e-3);
    EXPECT_GT(e.mesh->interiorVoxels(), 6000u);
    const BakeEstimate est = estimateBake(f, 10.0);
    EXPECT_NEAR(est.activeVoxels, 8000.0, 1e-6);
    EXPECT_GT(est.meshVoxels, 0.0);
}
