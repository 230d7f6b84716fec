// glTF 2.0 loader: Khronos/assimp sample files, the invalid ones, and files written here with tinygltf's
// writer (which hvs::core compiles, so this also checks that other targets can use it).
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <tiny_gltf.h>

#include <Eigen/Geometry>

#include <cmath>
#include <cstring>

#include "core/model_io.hpp"
#include "test_util.hpp"

namespace hvs {
namespace {
using test::data;
using ::testing::HasSubstr;

const std::string kDraco = "extension KHR_draco_mesh_compression is required but not supported";

Result<Model> load(const std::string& rel) { return load_gltf(data("gltf_samples/" + rel)); }

void expect_unit_box(const Model& m) {
  EXPECT_EQ(m.kind, ModelKind::Mesh);
  EXPECT_EQ(m.vertex_count(), 24u);
  EXPECT_EQ(m.triangle_count(), 12u);
  for (const auto& p : m.positions)
    for (int a = 0; a < 3; ++a) EXPECT_FLOAT_EQ(std::abs(p[a]), 0.5f);
  for (const auto& n : m.normals) EXPECT_NEAR(n.norm(), 1.0f, 1e-6f);
  EXPECT_NEAR(m.diameter, std::sqrt(3.0), 1e-6);
  EXPECT_TRUE(m.obb.half_extents.isApprox(Eigen::Vector3d::Constant(0.5), 1e-6));
}

TEST(CoreGltf, BoxEmbeddedAppliesTheRootRotationAndBaseColour) {
  Result<Model> r = load("Box/glTF-Embedded/Box.gltf");
  ASSERT_TRUE(r.ok()) << r.message();
  const Model& m = *r;
  expect_unit_box(m);
  // Buffer vertex 0 is (-0.5, -0.5, 0.5) with normal +z; the root matrix maps (x, y, z) -> (x, z, -y).
  EXPECT_TRUE(m.positions[0].isApprox(Eigen::Vector3f(-0.5f, 0.5f, 0.5f)));
  EXPECT_TRUE(m.normals[0].isApprox(Eigen::Vector3f(0, 1, 0)));
  // baseColorFactor (0.8, 0, 0, 1) linear -> sRGB 231.
  EXPECT_TRUE(m.has_base_color);
  EXPECT_EQ(m.base_color, (Rgba8{231, 0, 0, 255}));
  EXPECT_TRUE(m.colors.empty());
  EXPECT_TRUE(m.texture.empty());
  EXPECT_TRUE(m.has_photometric());
  EXPECT_EQ(m.name, "Box");
  // Outward counter-clockwise triangles: the face normal agrees with the vertex normals.
  for (size_t t = 0; t < m.triangle_count(); ++t) {
    const auto& a = m.positions[m.indices[3 * t]];
    const Eigen::Vector3f n = (m.positions[m.indices[3 * t + 1]] - a).cross(m.positions[m.indices[3 * t + 2]] - a);
    EXPECT_GT(n.dot(m.normals[m.indices[3 * t]]), 0) << "triangle " << t;
  }
}

TEST(CoreGltf, BoxTexturedIsTheSameFromGltfGlbAndEmbedded) {
  Result<Model> a = load("BoxTextured/glTF/BoxTextured.gltf");
  Result<Model> b = load("BoxTextured/glTF-Binary/BoxTextured.glb");
  Result<Model> c = load("BoxTextured/glTF-Embedded/BoxTextured.gltf");
  ASSERT_TRUE(a.ok()) << a.message();
  ASSERT_TRUE(b.ok()) << b.message();
  ASSERT_TRUE(c.ok()) << c.message();
  expect_unit_box(*a);
  // CesiumLogoFlat.png is 211 x 211.
  EXPECT_EQ(a->texture.width, 211);
  EXPECT_EQ(a->texture.height, 211);
  EXPECT_EQ(a->uvs.size(), 24u);
  for (const Model* o : {&*b, &*c}) {
    EXPECT_EQ(o->positions, a->positions);
    EXPECT_EQ(o->uvs, a->uvs);
    EXPECT_EQ(o->indices, a->indices);
    EXPECT_EQ(o->texture.width, 211);
    EXPECT_TRUE(o->texture.data == a->texture.data);
  }
  // The logo is not a flat colour.
  EXPECT_NE(a->texture.at(0, 0), a->texture.at(105, 105));
}

TEST(CoreGltf, BoxVertexColorsConvertsLinearColour0ToSrgb) {
  Result<Model> r = load("BoxVertexColors/glTF-Embedded/BoxVertexColors.gltf");
  ASSERT_TRUE(r.ok()) << r.message();
  expect_unit_box(*r);
  ASSERT_EQ(r->colors.size(), 24u);
  // COLOR_0[0] = (4.9e-10, 0.0101, 0.99999988, ~0) linear; OPAQUE material, so alpha is 1.
  EXPECT_EQ(r->colors[0], (Rgba8{0, 26, 255, 255}));
  // COLOR_0[2] = (0.80389, 0.80387, 0.80388) -> sRGB 232.
  EXPECT_EQ(r->colors[2], (Rgba8{232, 232, 232, 255}));
  EXPECT_EQ(r->base_color, (Rgba8{231, 231, 231, 255}));  // baseColorFactor 0.8
  EXPECT_TRUE(r->texture.empty());                        // it has TEXCOORD_0 but no texture
  EXPECT_TRUE(r->uvs.empty());
}

TEST(CoreGltf, DuckGlbWithNodeScaleAndEmbeddedPng) {
  Result<Model> r = load("Duck/glTF-Binary/Duck.glb");
  ASSERT_TRUE(r.ok()) << r.message();
  const Model& m = *r;
  EXPECT_EQ(m.vertex_count(), 2399u);
  EXPECT_EQ(m.triangle_count(), 12636u / 3);
  EXPECT_EQ(m.texture.width, 512);
  EXPECT_EQ(m.texture.height, 512);
  EXPECT_EQ(m.uvs.size(), 2399u);
  // POSITION min/max (-69.30, 9.93, -61.33) / (96.18, 163.97, 53.93) under a 0.01 scale node.
  Eigen::Vector3f lo = m.positions[0], hi = lo;
  for (const auto& p : m.positions) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  EXPECT_TRUE(lo.isApprox(Eigen::Vector3f(-0.692985f, 0.0992937f, -0.613282f), 1e-5f)) << lo.transpose();
  EXPECT_TRUE(hi.isApprox(Eigen::Vector3f(0.961799f, 1.6397f, 0.539252f), 1e-5f)) << hi.transpose();
  for (const auto& uv : m.uvs) EXPECT_TRUE(uv.x() > 0.02f && uv.x() < 0.99f && uv.y() > 0.01f && uv.y() < 0.99f);
}

TEST(CoreGltf, RejectsDracoAndInvalidSamples) {
  const std::string draco_glb = data("gltf_samples/Box/glTF-Draco-Binary/Box_draco.glb");
  EXPECT_EQ(load_gltf(draco_glb).message(), draco_glb + ": " + kDraco);
  Result<Model> engine = load("2CylinderEngine/glTF-Draco/2CylinderEngine.gltf");
  EXPECT_THAT(engine.message(), HasSubstr("2CylinderEngine.gltf: " + kDraco));
  Result<Model> inf = load("invalid/BoxWithInfinites.glb");
  ASSERT_FALSE(inf.ok());
  EXPECT_THAT(inf.message(), HasSubstr("BoxWithInfinites.glb"));
  EXPECT_THAT(inf.message(), HasSubstr("POSITION"));
  EXPECT_THAT(inf.message(), HasSubstr("non-finite value"));
  ModelLoadOptions small;
  small.max_vertices = 2000;
  EXPECT_THAT(load_gltf(data("gltf_samples/Duck/glTF-Binary/Duck.glb"), small).message(),
              HasSubstr("Duck.glb: more than 2000 vertices (ModelLoadOptions::max_vertices)"));
  Result<Model> oor = load("invalid/IndexOutOfRange.gltf");
  ASSERT_FALSE(oor.ok());
  EXPECT_THAT(oor.message(), HasSubstr("IndexOutOfRange.gltf"));
  EXPECT_THAT(oor.message(), HasSubstr("references vertex 255 but only 24 vertices exist (index out of range)"));
}

TEST(CoreGltf, RejectsTruncatedAndMissingFiles) {
  test::TempDir dir;
  const std::string glb = dir.file("BoxTextured.glb");
  for (double f : {0.02, 0.5, 0.97}) {
    test::write_truncated(data("gltf_samples/BoxTextured/glTF-Binary/BoxTextured.glb"), glb, f);
    Result<Model> r = load_gltf(glb);
    ASSERT_FALSE(r.ok()) << "fraction " << f;
    EXPECT_THAT(r.message(), HasSubstr(glb)) << r.message();
  }
  // Separate files with the .bin cut short: the buffer cannot hold the accessors.
  const std::string src = data("gltf_samples/BoxTextured/glTF/");
  for (const char* f : {"BoxTextured.gltf", "CesiumLogoFlat.png"})
    test::write_bytes(dir.file(f), test::read_bytes(src + f));
  test::write_truncated(src + "BoxTextured0.bin", dir.file("BoxTextured0.bin"), 0.5);
  Result<Model> r = load_gltf(dir.file("BoxTextured.gltf"));
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.message(), HasSubstr(dir.file("BoxTextured.gltf")));
  // The .bin missing altogether, and the file itself missing.
  std::filesystem::remove(dir.file("BoxTextured0.bin"));
  EXPECT_FALSE(load_gltf(dir.file("BoxTextured.gltf")).ok());
  EXPECT_EQ(load_gltf(dir.file("nope.glb")).message(), dir.file("nope.glb") + ": file does not exist");
  test::write_bytes(dir.file("garbage.gltf"), "{ this is not json");
  EXPECT_THAT(load_gltf(dir.file("garbage.gltf")).message(), HasSubstr("cannot parse glTF"));
}

// ---- files written with tinygltf's writer ----

/// Builds a small glTF in memory: one buffer, float/uint32 accessors, nodes and materials.
struct GltfBuilder {
  tinygltf::Model m;
  GltfBuilder() {
    m.asset.version = "2.0";
    m.buffers.resize(1);
    m.scenes.resize(1);
    m.defaultScene = 0;
  }
  int view(const void* bytes, size_t n) {
    auto& b = m.buffers[0].data;
    while (b.size() % 4) b.push_back(0);
    tinygltf::BufferView v;
    v.buffer = 0;
    v.byteOffset = b.size();
    v.byteLength = n;
    b.insert(b.end(), static_cast<const unsigned char*>(bytes), static_cast<const unsigned char*>(bytes) + n);
    m.bufferViews.push_back(v);
    return static_cast<int>(m.bufferViews.size() - 1);
  }
  int accessor(const std::vector<float>& v, int type, int comps) {
    tinygltf::Accessor a;
    a.bufferView = view(v.data(), v.size() * 4);
    a.componentType = TINYGLTF_COMPONENT_TYPE_FLOAT;
    a.type = type;
    a.count = v.size() / comps;
    if (type == TINYGLTF_TYPE_VEC3) {
      a.minValues = {-1e9, -1e9, -1e9};
      a.maxValues = {1e9, 1e9, 1e9};
    }
    m.accessors.push_back(a);
    return static_cast<int>(m.accessors.size() - 1);
  }
  int indices(const std::vector<uint32_t>& v) {
    tinygltf::Accessor a;
    a.bufferView = view(v.data(), v.size() * 4);
    a.componentType = TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT;
    a.type = TINYGLTF_TYPE_SCALAR;
    a.count = v.size();
    m.accessors.push_back(a);
    return static_cast<int>(m.accessors.size() - 1);
  }
  int material(double r, double g, double b) {
    tinygltf::Material mat;
    mat.pbrMetallicRoughness.baseColorFactor = {r, g, b, 1.0};
    m.materials.push_back(mat);
    return static_cast<int>(m.materials.size() - 1);
  }
  /// A primitive with one triangle in the z = z0 plane (CCW seen from +z), normals +z.
  tinygltf::Primitive triangle(float z0, int mat) {
    tinygltf::Primitive p;
    p.attributes["POSITION"] = accessor({0, 0, z0, 1, 0, z0, 0, 1, z0}, TINYGLTF_TYPE_VEC3, 3);
    p.attributes["NORMAL"] = accessor({0, 0, 1, 0, 0, 1, 0, 0, 1}, TINYGLTF_TYPE_VEC3, 3);
    p.indices = indices({0, 1, 2});
    p.material = mat;
    p.mode = TINYGLTF_MODE_TRIANGLES;
    return p;
  }
  int mesh(std::vector<tinygltf::Primitive> prims) {
    tinygltf::Mesh me;
    me.primitives = std::move(prims);
    m.meshes.push_back(me);
    return static_cast<int>(m.meshes.size() - 1);
  }
  int node(int mesh_index, bool root = true) {
    tinygltf::Node n;
    n.mesh = mesh_index;
    m.nodes.push_back(n);
    const int i = static_cast<int>(m.nodes.size() - 1);
    if (root) m.scenes[0].nodes.push_back(i);
    return i;
  }
  std::string write(const std::string& path, bool binary = false) {
    tinygltf::TinyGLTF w;
    EXPECT_TRUE(w.WriteGltfSceneToFile(&m, path, true, true, true, binary)) << path;
    return path;
  }
};

TEST(CoreGltfWritten, DifferentBaseColoursAreBakedIntoVertexColours) {
  test::TempDir dir;
  GltfBuilder b;
  const int red = b.material(1, 0, 0), green = b.material(0, 0.5, 0);
  b.node(b.mesh({b.triangle(0, red), b.triangle(1, green)}));
  for (bool binary : {false, true}) {
    Result<Model> r = load_gltf(b.write(dir.file(binary ? "two.glb" : "two.gltf"), binary));
    ASSERT_TRUE(r.ok()) << r.message();
    EXPECT_EQ(r->vertex_count(), 6u);
    EXPECT_EQ(r->triangle_count(), 2u);
    ASSERT_EQ(r->colors.size(), 6u);
    EXPECT_EQ(r->colors[0], (Rgba8{255, 0, 0, 255}));
    EXPECT_EQ(r->colors[5], (Rgba8{0, 188, 0, 255}));  // linear 0.5 -> sRGB 188
    EXPECT_EQ(r->base_color, (Rgba8{255, 255, 255, 255}));
    EXPECT_TRUE(r->has_base_color);
    EXPECT_EQ(r->indices, (std::vector<uint32_t>{0, 1, 2, 3, 4, 5}));
  }
}

TEST(CoreGltfWritten, NodeTransformsAreFlattenedAndSitesRead) {
  test::TempDir dir;
  GltfBuilder b;
  const int mesh = b.mesh({b.triangle(0, -1)});
  const int root = b.node(-1);
  const int child = b.node(mesh, false);
  b.m.nodes[root].children = {child};
  b.m.nodes[root].translation = {1, 2, 3};
  // Child: 90 degrees about z (quaternion x y z w), scale 2 in x.
  b.m.nodes[child].rotation = {0, 0, std::sqrt(0.5), std::sqrt(0.5)};
  b.m.nodes[child].scale = {2, 1, 1};
  tinygltf::Value::Object site;
  site["position"] =
      tinygltf::Value(tinygltf::Value::Array{tinygltf::Value(0.0), tinygltf::Value(0.0), tinygltf::Value(0.5)});
  site["normal"] =
      tinygltf::Value(tinygltf::Value::Array{tinygltf::Value(0.0), tinygltf::Value(0.0), tinygltf::Value(2.0)});
  site["name"] = tinygltf::Value(std::string("label"));
  tinygltf::Value::Object extras;
  extras["hvs_sites"] = tinygltf::Value(tinygltf::Value::Array{tinygltf::Value(site)});
  b.m.nodes[root].extras = tinygltf::Value(extras);
  Result<Model> r = load_gltf(b.write(dir.file("tree.gltf")));
  ASSERT_TRUE(r.ok()) << r.message();
  // (1,0,0) -> scale (2,0,0) -> rotate (0,2,0) -> translate (1,4,3).
  EXPECT_TRUE(r->positions[1].isApprox(Eigen::Vector3f(1, 4, 3), 1e-6f)) << r->positions[1].transpose();
  EXPECT_TRUE(r->normals[0].isApprox(Eigen::Vector3f(0, 0, 1), 1e-6f));
  ASSERT_EQ(r->sites.size(), 1u);
  EXPECT_TRUE(r->sites[0].position.isApprox(Eigen::Vector3f(1, 2, 3.5f)));
  EXPECT_TRUE(r->sites[0].normal.isApprox(Eigen::Vector3f(0, 0, 1)));
  EXPECT_EQ(r->sites[0].name, "label");
  // Millimetre option scales positions and sites.
  ModelLoadOptions mm;
  mm.units = LengthUnit::Millimetre;
  Result<Model> s = load_gltf(dir.file("tree.gltf"), mm);
  ASSERT_TRUE(s.ok());
  EXPECT_TRUE(s->positions[1].isApprox(Eigen::Vector3f(0.001f, 0.004f, 0.003f), 1e-6f));
  EXPECT_TRUE(s->sites[0].position.isApprox(Eigen::Vector3f(0.001f, 0.002f, 0.0035f)));
}

TEST(CoreGltfWritten, MirroringTransformKeepsTrianglesCounterClockwise) {
  test::TempDir dir;
  GltfBuilder b;
  b.node(b.mesh({b.triangle(0, -1)}));
  b.m.nodes[0].scale = {-1, 1, 1};
  Result<Model> r = load_gltf(b.write(dir.file("mirror.gltf")));
  ASSERT_TRUE(r.ok()) << r.message();
  const auto& p = r->positions;
  const Eigen::Vector3f n = (p[r->indices[1]] - p[r->indices[0]]).cross(p[r->indices[2]] - p[r->indices[0]]);
  EXPECT_GT(n.dot(r->normals[0]), 0);
  EXPECT_TRUE(r->normals[0].isApprox(Eigen::Vector3f(0, 0, 1)));
}

TEST(CoreGltfWritten, RejectsPointsOutOfBoundsAccessorsAndUnknownRequiredExtensions) {
  test::TempDir dir;
  {
    GltfBuilder b;
    tinygltf::Primitive p = b.triangle(0, -1);
    p.mode = TINYGLTF_MODE_POINTS;
    b.node(b.mesh({p}));
    EXPECT_THAT(load_gltf(b.write(dir.file("points.gltf"))).message(),
                HasSubstr("points.gltf: mesh 0 primitive 0: primitive mode POINTS is not supported (triangles only)"));
  }
  {
    GltfBuilder b;
    b.node(b.mesh({b.triangle(0, -1)}));
    b.m.accessors[0].count = 1000;  // POSITION claims more than its bufferView holds
    Result<Model> r = load_gltf(b.write(dir.file("oob.gltf")));
    ASSERT_FALSE(r.ok());
    EXPECT_THAT(r.message(), HasSubstr("oob.gltf"));
    EXPECT_THAT(r.message(), HasSubstr("out of bounds"));
  }
  {
    GltfBuilder b;
    b.node(b.mesh({b.triangle(0, -1)}));
    b.m.bufferViews[0].byteLength = 100000;  // the view itself runs past the buffer
    Result<Model> r = load_gltf(b.write(dir.file("view.gltf")));
    ASSERT_FALSE(r.ok());
    EXPECT_THAT(r.message(), HasSubstr("view.gltf"));
  }
  {
    GltfBuilder b;
    b.node(b.mesh({b.triangle(0, -1)}));
    b.m.extensionsUsed = {"EXT_imaginary"};
    b.m.extensionsRequired = {"EXT_imaginary"};
    EXPECT_THAT(load_gltf(b.write(dir.file("ext.gltf"))).message(),
                HasSubstr("ext.gltf: extension EXT_imaginary is required but not supported"));
  }
  {
    GltfBuilder b;
    b.m.buffers.clear();
    b.m.nodes[b.node(-1)].name = "nothing here";
    EXPECT_THAT(load_gltf(b.write(dir.file("empty.gltf"))).message(), HasSubstr("no triangle mesh"));
  }
}

}  // namespace
}  // namespace hvs
