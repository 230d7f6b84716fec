// PLY loader: Stanford bunny, LM-O can, YCB-Video models, PCL cube and milk point set; damaged copies of them.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstring>
#include <fstream>
#include <sstream>

#include "core/bop.hpp"
#include "core/model_io.hpp"
#include "test_util.hpp"

namespace hvs {
namespace {
using test::data;
using ::testing::HasSubstr;

const std::string kCan = "bop_lmo_sample/models/obj_000005.ply";
const std::string kBunny3 = "stanford_bunny_ply/bun_zipper_res3_teaser.ply";

ModelLoadOptions mm() {
  ModelLoadOptions o;
  o.units = LengthUnit::Millimetre;
  return o;
}

void bbox(const Model& m, Eigen::Vector3f& lo, Eigen::Vector3f& hi) {
  lo = hi = m.positions.at(0);
  for (const auto& p : m.positions) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
}

TEST(CorePly, StanfordBunnyAsciiCounts) {
  Result<Model> r3 = load_ply(data(kBunny3));
  ASSERT_TRUE(r3.ok()) << r3.message();
  EXPECT_EQ(r3->vertex_count(), 1889u);
  EXPECT_EQ(r3->triangle_count(), 3851u);
  EXPECT_EQ(r3->kind, ModelKind::Mesh);
  EXPECT_TRUE(r3->colors.empty());
  EXPECT_FALSE(r3->has_photometric());
  EXPECT_TRUE(r3->positions[0].isApprox(Eigen::Vector3f(-0.0369122f, 0.127512f, 0.00276757f)));
  for (const auto& n : r3->normals) EXPECT_NEAR(n.norm(), 1.0f, 1e-5f);
  Eigen::Vector3f lo, hi;
  bbox(*r3, lo, hi);  // README: x [-0.095, 0.061], y [0.033, 0.187], z [-0.062, 0.059] m
  EXPECT_NEAR(lo.x(), -0.095, 2e-3);
  EXPECT_NEAR(hi.y(), 0.187, 3e-3);
  // float32 / uint8 / int32 type aliases.
  Result<Model> full = load_ply(data("stanford_bunny_ply/bun_zipper_full_opencv_cnn3dobj.ply"));
  ASSERT_TRUE(full.ok()) << full.message();
  EXPECT_EQ(full->vertex_count(), 35947u);
  EXPECT_EQ(full->triangle_count(), 69451u);
  EXPECT_EQ(full->name, "bun_zipper_full_opencv_cnn3dobj");
}

TEST(CorePly, LmoCanInMillimetres) {
  Result<Model> r = load_ply(data(kCan), mm());
  ASSERT_TRUE(r.ok()) << r.message();
  const Model& m = *r;
  EXPECT_EQ(m.vertex_count(), 22831u);
  EXPECT_EQ(m.triangle_count(), 45666u);
  // First vertex: -6.631 -40.9674 -76.6654 mm, normal from the file, colour 197 187 184 255.
  EXPECT_TRUE(m.positions[0].isApprox(Eigen::Vector3f(-0.006631f, -0.0409674f, -0.0766654f), 1e-6f));
  EXPECT_TRUE(m.normals[0].isApprox(Eigen::Vector3f(-0.119051f, -0.991294f, -0.0562379f).normalized(), 1e-5f));
  ASSERT_EQ(m.colors.size(), m.vertex_count());
  EXPECT_EQ(m.colors[0], (Rgba8{197, 187, 184, 255}));
  EXPECT_TRUE(m.has_photometric());
  EXPECT_NEAR(m.diameter, 0.201404, 1e-4);
  // bbox +-50.4 x +-90.9 x +-96.9 mm (models_info.json), the OBB no larger than it.
  Eigen::Vector3f lo, hi;
  bbox(m, lo, hi);
  EXPECT_TRUE(hi.isApprox(Eigen::Vector3f(0.0503958f, 0.0908979f, 0.096867f), 1e-4f));
  EXPECT_LE(m.obb.half_extents.prod(), 0.0503958 * 0.0908979 * 0.096867 * (1 + 1e-6));
  EXPECT_EQ(m.source_path, data(kCan));
}

TEST(CorePly, YcbvModelsMatchTheirModelsInfo) {
  Result<std::map<int, BopModelInfo>> info = read_models_info(data("ycbv_sample/models/models_info.json"));
  ASSERT_TRUE(info.ok()) << info.message();
  ASSERT_EQ(info->size(), 7u);
  for (const auto& [id, mi] : *info) {
    char name[64];
    std::snprintf(name, sizeof(name), "ycbv_sample/models/obj_%06d.ply", id);
    Result<Model> r = load_ply(data(name), mm());
    ASSERT_TRUE(r.ok()) << r.message();
    EXPECT_NEAR(r->diameter, mi.diameter, 1e-4) << name;  // models_info: exact, via the convex hull
    Eigen::Vector3f lo, hi;
    bbox(*r, lo, hi);
    EXPECT_TRUE(lo.cast<double>().isApprox(mi.min, 1e-4)) << name;
    EXPECT_TRUE((hi - lo).cast<double>().isApprox(mi.size, 1e-4)) << name;
    // obj 11 and 14 have no vertex colours (README).
    EXPECT_EQ(r->colors.empty(), id == 11 || id == 14) << name;
  }
}

TEST(CorePly, BinaryCubeAndMilkPointSet) {
  Result<Model> cube = load_ply(data("pcl_test/cube.ply"));
  ASSERT_TRUE(cube.ok()) << cube.message();
  EXPECT_EQ(cube->vertex_count(), 24u);
  EXPECT_EQ(cube->triangle_count(), 12u);

  Result<Model> milk = load_ply(data("pcl_milk_bop/models/obj_000001.ply"), mm());
  ASSERT_TRUE(milk.ok()) << milk.message();
  EXPECT_EQ(milk->kind, ModelKind::PointSet);
  EXPECT_EQ(milk->vertex_count(), 13704u);
  EXPECT_TRUE(milk->indices.empty());
  EXPECT_EQ(milk->colors.size(), 13704u);
  EXPECT_NEAR(milk->diameter, 0.26631, 1e-4);  // models_info: 266.31 mm
  // Kinect at 0.8 m samples about every 1.5 mm: the radius closes that (0.6-0.75 x spacing).
  ASSERT_EQ(milk->radii.size(), 13704u);
  EXPECT_GT(milk->radii[0], 0.0008f);
  EXPECT_LT(milk->radii[0], 0.0013f);
  ModelLoadOptions o = mm();
  o.point_radius = 0.002f;
  Result<Model> fixed = load_ply(data("pcl_milk_bop/models/obj_000001.ply"), o);
  ASSERT_TRUE(fixed.ok());
  EXPECT_EQ(fixed->radii[100], 0.002f);
}

template <typename T>
void put(std::string& s, T v, bool big_endian) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  if (big_endian) std::reverse(b, b + sizeof(T));
  s.append(b, sizeof(T));
}

TEST(CorePly, BinaryBigAndLittleEndianMatchAscii) {
  Result<Model> ascii = load_ply(data(kBunny3));
  ASSERT_TRUE(ascii.ok());
  // Re-encode the real bunny with mixed types, an unknown vertex property, an unknown element and faces
  // as `list uint ushort vertex_index` after a scalar face property.
  test::TempDir dir;
  for (bool be : {true, false}) {
    std::string s = std::string("ply\nformat ") + (be ? "binary_big_endian" : "binary_little_endian") +
                    " 1.0\nelement vertex 1889\nproperty double x\nproperty float y\nproperty float32 z\n"
                    "property short junk\nelement edge 2\nproperty int vertex1\nproperty list uchar int more\n"
                    "element face 3851\nproperty uchar flags\nproperty list uint ushort vertex_index\nend_header\n";
    for (const auto& p : ascii->positions) {
      put(s, static_cast<double>(p.x()), be);
      put(s, p.y(), be);
      put(s, p.z(), be);
      put(s, int16_t{-7}, be);
    }
    for (int e = 0; e < 2; ++e) {
      put(s, int32_t{e}, be);
      put(s, uint8_t{2}, be);
      put(s, int32_t{1}, be);
      put(s, int32_t{2}, be);
    }
    for (size_t t = 0; t < ascii->triangle_count(); ++t) {
      put(s, uint8_t{0}, be);
      put(s, uint32_t{3}, be);
      for (int k = 0; k < 3; ++k) put(s, static_cast<uint16_t>(ascii->indices[3 * t + k]), be);
    }
    const std::string path = dir.file(be ? "be.ply" : "le.ply");
    test::write_bytes(path, s);
    Result<Model> bin = load_ply(path);
    ASSERT_TRUE(bin.ok()) << bin.message();
    EXPECT_EQ(bin->positions, ascii->positions);
    EXPECT_EQ(bin->indices, ascii->indices);
  }
}

TEST(CorePly, PolygonsAreFannedAndTexturesRead) {
  test::TempDir dir;
  ColorImage tex(4, 2, Rgb8{10, 20, 30});
  tex.at(3, 0) = Rgb8{200, 100, 50};
  ASSERT_TRUE(write_color_png(dir.file("tex.png"), tex).ok());
  const std::string quad_and_pentagon =
      "ply\r\nformat ascii 1.0\r\ncomment TextureFile tex.png\r\nelement vertex 6\r\n"
      "property float x\r\nproperty float y\r\nproperty float z\r\nproperty float s\r\nproperty float t\r\n"
      "element face 3\r\nproperty list ushort uint vertex_index\r\nend_header\r\n"
      "0 0 0 0 0\r\n1 0 0 1 0\r\n1 1 0 1 1\r\n0 1 0 0 1\r\n0.5 1.5 0 0.5 0.25\r\n-0.5 0.5 0 0 0.5\r\n"
      "4 0 1 2 3\r\n5 0 1 2 4 5\r\n2 0 1\r\n";
  test::write_bytes(dir.file("poly.ply"), quad_and_pentagon);
  Result<Model> r = load_ply(dir.file("poly.ply"));
  ASSERT_TRUE(r.ok()) << r.message();
  EXPECT_EQ(r->triangle_count(), 2u + 3u);  // the 2-vertex face draws nothing
  EXPECT_EQ(r->indices, (std::vector<uint32_t>{0, 1, 2, 0, 2, 3, 0, 1, 2, 0, 2, 4, 0, 4, 5}));
  EXPECT_EQ(r->texture.width, 4);
  EXPECT_EQ(r->texture.at(3, 0), (Rgba8{200, 100, 50, 255}));
  ASSERT_EQ(r->uvs.size(), 6u);
  EXPECT_TRUE(r->uvs[4].isApprox(Eigen::Vector2f(0.5f, 0.75f)));  // PLY v up -> Model v down
  for (const auto& n : r->normals) EXPECT_TRUE(n.isApprox(Eigen::Vector3f(0, 0, 1)));

  // BOP-style per-face `texcoord` lists: vertices are split where a vertex has two texture coordinates.
  const std::string faces_tc =
      "ply\nformat ascii 1.0\ncomment TextureFile tex.png\nelement vertex 4\nproperty float x\nproperty float y\n"
      "property float z\nelement face 2\nproperty list uchar int vertex_indices\nproperty list uchar float texcoord\n"
      "end_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2 6 0 0 1 0 1 1\n3 0 2 3 6 0.5 0.5 1 1 0 1\n";
  test::write_bytes(dir.file("facetc.ply"), faces_tc);
  Result<Model> f = load_ply(dir.file("facetc.ply"));
  ASSERT_TRUE(f.ok()) << f.message();
  EXPECT_EQ(f->triangle_count(), 2u);
  EXPECT_EQ(f->vertex_count(), 5u);  // vertex 0 has two different corner uvs
  EXPECT_TRUE(f->uvs[f->indices[3]].isApprox(Eigen::Vector2f(0.5f, 0.5f)));
  EXPECT_TRUE(f->uvs[f->indices[1]].isApprox(Eigen::Vector2f(1.0f, 1.0f)));

  // A texture named in the header that does not exist is an error.
  std::filesystem::remove(dir.file("tex.png"));
  EXPECT_THAT(load_ply(dir.file("poly.ply")).message(), HasSubstr("comment TextureFile: 'tex.png': file does not exist"));
}

TEST(CorePly, SidecarSitesInFileUnits) {
  test::TempDir dir;
  const std::string path = dir.file("obj_000005.ply");
  test::write_bytes(path, test::read_bytes(data(kCan)));
  test::write_bytes(
      path + ".sites.json",
      R"({"sites":[{"position":[0,-90.9,0],"normal":[0,-2,0],"name":"spout"},{"position":[10,0,96.8]}]})");
  Result<Model> r = load_ply(path, mm());
  ASSERT_TRUE(r.ok()) << r.message();
  ASSERT_EQ(r->sites.size(), 2u);
  EXPECT_TRUE(r->sites[0].position.isApprox(Eigen::Vector3f(0, -0.0909f, 0)));
  EXPECT_TRUE(r->sites[0].normal.isApprox(Eigen::Vector3f(0, -1, 0)));
  EXPECT_EQ(r->sites[0].name, "spout");
  EXPECT_TRUE(r->sites[1].normal.isApprox(Eigen::Vector3f::UnitZ()));
  test::write_bytes(path + ".sites.json", R"({"sites":[{"position":[0,1]}]})");
  EXPECT_THAT(load_ply(path, mm()).message(),
              HasSubstr("obj_000005.ply.sites.json: site 0: \"position\" must be an array of 3 numbers"));
  test::write_bytes(path + ".sites.json", "{ nope");
  EXPECT_THAT(load_ply(path, mm()).message(), HasSubstr("invalid JSON"));
}

/// The can with line `line` (0-based, after the header) replaced by `text`.
std::string can_with_line(const std::string& dst, size_t line, const std::string& text) {
  std::istringstream in(test::read_bytes(data(kCan)));
  std::ostringstream out;
  std::string l;
  size_t i = 0;
  bool body = false;
  while (std::getline(in, l)) {
    if (body && i++ == line) l = text;
    if (l == "end_header") body = true;
    out << l << "\n";
  }
  test::write_bytes(dst, out.str());
  return dst;
}

TEST(CorePly, RejectsDamagedFilesNamingTheFileAndTheProblem) {
  test::TempDir dir;
  const std::string p = dir.file("obj_000005.ply");
  // Face 17 pointing past the vertices (faces start after the 22831 vertex lines).
  can_with_line(p, 22831 + 17, "3 0 99999 2");
  EXPECT_EQ(load_ply(p, mm()).message(), p + ": face 17 references vertex 99999 but only 22831 vertices exist");
  can_with_line(p, 22831 + 3, "3 0 -1 2");
  EXPECT_THAT(load_ply(p, mm()).message(), HasSubstr("face 3 references vertex -1"));
  // NaN / Inf coordinates.
  can_with_line(p, 0, "nan -40.9674 -76.6654 -0.119051 -0.991294 -0.0562379 197 187 184 255");
  EXPECT_THAT(load_ply(p, mm()).message(), HasSubstr(p + ": vertex 0 has a non-finite coordinate"));
  can_with_line(p, 5, "-6.631 inf -76.6654 -0.119051 -0.991294 -0.0562379 197 187 184 255");
  EXPECT_THAT(load_ply(p, mm()).message(), HasSubstr("vertex 5 has a non-finite coordinate"));
  can_with_line(p, 9, "-6.631 1e999 -76.6654 -0.119051 -0.991294 -0.0562379 197 187 184 255");
  EXPECT_THAT(load_ply(p, mm()).message(), HasSubstr("vertex 9 has a non-finite coordinate"));
  can_with_line(p, 2, "-6.631 abc -76.6654 -0.119051 -0.991294 -0.0562379 197 187 184 255");
  EXPECT_THAT(load_ply(p, mm()).message(), HasSubstr("cannot parse 'abc' as a number (element 'vertex', record 2)"));
  // Truncated: in the data, in the header.
  test::write_truncated(data(kCan), p, 0.6);
  EXPECT_THAT(load_ply(p, mm()).message(), HasSubstr(p + ": file is truncated"));
  test::write_bytes(p, test::read_bytes(data(kCan)).substr(0, 100));
  EXPECT_THAT(load_ply(p, mm()).message(), HasSubstr("the header has no 'end_header' line"));
  const std::string cube = dir.file("cube.ply");
  test::write_truncated(data("pcl_test/cube.ply"), cube, 0.8);
  EXPECT_THAT(load_ply(cube).message(), HasSubstr(cube + ": file is truncated"));
  // Counts the file cannot hold are refused before anything is allocated.
  test::write_replaced(data(kBunny3), p, "element vertex 1889", "element vertex 999999999");
  EXPECT_THAT(load_ply(p).message(), HasSubstr("declares 999999999 vertices, more than the limit of 20000000"));
  test::write_replaced(data(kBunny3), p, "element vertex 1889", "element vertex 5000000");
  EXPECT_THAT(load_ply(p).message(), HasSubstr("element 'vertex' declares 5000000 records"));
  test::write_replaced(data("pcl_test/cube.ply"), cube, "element face 12", "element face 2000000");
  EXPECT_THAT(load_ply(cube).message(), HasSubstr("file is truncated or its header is wrong: element 'face'"));
  ModelLoadOptions small;
  small.max_vertices = 1000;
  EXPECT_THAT(load_ply(data(kBunny3), small).message(),
              HasSubstr("declares 1889 vertices, more than the limit of 1000"));
  // Not a PLY, unsupported format, missing file.
  test::write_bytes(p, "solid cube\nfacet normal 0 0 1\n");
  EXPECT_THAT(load_ply(p).message(), HasSubstr("not a PLY file"));
  test::write_replaced(data(kBunny3), p, "format ascii 1.0", "format binary_middle_endian 1.0");
  EXPECT_THAT(load_ply(p).message(), HasSubstr("unsupported PLY format 'binary_middle_endian'"));
  test::write_replaced(data(kBunny3), p, "property float x", "property float q");
  EXPECT_THAT(load_ply(p).message(), HasSubstr("needs scalar x, y and z"));
  EXPECT_EQ(load_ply(dir.file("missing.ply")).message(), dir.file("missing.ply") + ": file does not exist");
  EXPECT_THAT(load_model(dir.file("x.obj")).message(), HasSubstr("unknown model format '.obj'"));
}

TEST(CorePly, LoadModelDispatchesOnTheExtension) {
  Result<Model> r = load_model(data(kBunny3));
  ASSERT_TRUE(r.ok()) << r.message();
  EXPECT_EQ(r->vertex_count(), 1889u);
}

TEST(CorePly, InsideOutModelsOfTheBenchmarkAreTurnedOutward) {
  // hv_synthetic_dev's L-bracket (5, closed) and bunny (8, 144 border edges) are wound clockwise seen from
  // outside, with their normals pointing in; the other six are outward. Loaded, all eight wind outward.
  for (int id = 1; id <= 8; ++id) {
    SCOPED_TRACE("obj " + std::to_string(id));
    Result<Model> r = load_ply(data("hv_synthetic_dev/dataset/models/obj_00000" + std::to_string(id) + ".ply"), mm());
    ASSERT_TRUE(r.ok()) << r.message();
    double v6 = 0;
    for (size_t f = 0; f + 2 < r->indices.size(); f += 3)
      v6 += r->positions[r->indices[f]].cast<double>().dot(
          r->positions[r->indices[f + 1]].cast<double>().cross(r->positions[r->indices[f + 2]].cast<double>()));
    EXPECT_GT(v6, 0);
    // Every normal agrees with the triangles around its vertex (which now wind outward).
    std::vector<Eigen::Vector3d> faces(r->vertex_count(), Eigen::Vector3d::Zero());
    for (size_t f = 0; f + 2 < r->indices.size(); f += 3) {
      const Eigen::Vector3d a = r->positions[r->indices[f]].cast<double>();
      const Eigen::Vector3d n = (r->positions[r->indices[f + 1]].cast<double>() - a)
                                    .cross(r->positions[r->indices[f + 2]].cast<double>() - a);
      for (int k = 0; k < 3; ++k) faces[r->indices[f + k]] += n;
    }
    size_t against = 0;
    for (size_t i = 0; i < r->vertex_count(); ++i) against += r->normals[i].cast<double>().dot(faces[i]) < 0;
    EXPECT_EQ(against, 0u);
    if (id == 5 || id == 8) {
      ASSERT_EQ(r->notes.size(), 1u);
      EXPECT_THAT(r->notes[0], HasSubstr("inside out"));
    } else {
      EXPECT_TRUE(r->notes.empty()) << r->notes.front();
    }
  }
}

}  // namespace
}  // namespace hvs
