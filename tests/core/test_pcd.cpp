// PCD loader: PCL's test clouds (ascii, binary, binary_compressed), cross-checked against the milk PLY.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdio>
#include <cstring>

#include "core/model_io.hpp"
#include "test_util.hpp"

namespace hvs {
namespace {
using test::data;
using ::testing::HasSubstr;

TEST(CorePcd, Bun0AsciiWithNormals) {
  Result<Model> r = load_pcd(data("pcl_test/bun0.pcd"));
  ASSERT_TRUE(r.ok()) << r.message();
  EXPECT_EQ(r->kind, ModelKind::PointSet);
  EXPECT_EQ(r->vertex_count(), 397u);
  EXPECT_TRUE(r->colors.empty());
  // First line: 0.0054215998 0.11349 0.040748999 -0.16884723 -0.45159745 -0.87609947 (curvature skipped).
  EXPECT_TRUE(r->positions[0].isApprox(Eigen::Vector3f(0.0054215998f, 0.11349f, 0.040748999f)));
  EXPECT_TRUE(r->normals[0].isApprox(Eigen::Vector3f(-0.16884723f, -0.45159745f, -0.87609947f), 1e-5f));
  ASSERT_EQ(r->radii.size(), 397u);
  EXPECT_GT(r->radii[0], 0.001f);
  EXPECT_LT(r->radii[0], 0.01f);
  // bunny.pcd (v.5, no COUNT line, xyz only) holds the same points.
  Result<Model> v5 = load_pcd(data("pcl_test/bunny.pcd"));
  ASSERT_TRUE(v5.ok()) << v5.message();
  ASSERT_EQ(v5->vertex_count(), 397u);
  for (size_t i = 0; i < 397; ++i) EXPECT_LT((v5->positions[i] - r->positions[i]).norm(), 1e-6f);
  for (const auto& n : v5->normals) EXPECT_NEAR(n.norm(), 1.0f, 1e-5f);  // estimated
}

TEST(CorePcd, MilkBinaryCompressedMatchesTheBopPly) {
  Result<Model> pcd = load_pcd(data("pcl_test/milk.pcd"));
  ASSERT_TRUE(pcd.ok()) << pcd.message();
  EXPECT_EQ(pcd->vertex_count(), 13704u);
  // pcl_milk_bop/models/obj_000001.ply = (milk - (-63.138, -137.754, 802.500) mm) in mm, same order.
  ModelLoadOptions mm;
  mm.units = LengthUnit::Millimetre;
  Result<Model> ply = load_ply(data("pcl_milk_bop/models/obj_000001.ply"), mm);
  ASSERT_TRUE(ply.ok()) << ply.message();
  ASSERT_EQ(ply->vertex_count(), 13704u);
  const Eigen::Vector3f offset(-0.063138f, -0.137754f, 0.8025f);
  float worst = 0;
  for (size_t i = 0; i < 13704; ++i) worst = std::max(worst, (pcd->positions[i] - offset - ply->positions[i]).norm());
  EXPECT_LT(worst, 2e-6f);
  EXPECT_NEAR(pcd->diameter, 0.26631, 1e-4);

  Result<Model> color = load_pcd(data("pcl_test/milk_color.pcd"));
  ASSERT_TRUE(color.ok()) << color.message();
  EXPECT_EQ(color->positions, pcd->positions);
  ASSERT_EQ(color->colors.size(), 13704u);
  // Same colours as the PLY made from it; mean about (91, 93, 95).
  EXPECT_TRUE(color->colors == ply->colors);
  double sum[3] = {0, 0, 0};
  for (const auto& c : color->colors) {
    sum[0] += c.r;
    sum[1] += c.g;
    sum[2] += c.b;
    EXPECT_EQ(c.a, 255);
  }
  EXPECT_NEAR(sum[0] / 13704, 91, 3);
  EXPECT_NEAR(sum[1] / 13704, 93, 3);
  EXPECT_NEAR(sum[2] / 13704, 95, 3);
}

TEST(CorePcd, ColoredCloudBinaryAndOrganizedSceneWithNaN) {
  Result<Model> r = load_pcd(data("pcl_test/colored_cloud.pcd"));
  ASSERT_TRUE(r.ok()) << r.message();
  EXPECT_EQ(r->vertex_count(), 1000u);
  EXPECT_EQ(r->colors.size(), 1000u);
  EXPECT_EQ(r->normals.size(), 1000u);
  // The organized Kinect scene: 640 x 480 points, 241407 finite; the NaN ones are dropped.
  Result<Model> scene = load_pcd(data("pcl_test/milk_cartoon_all_small_clorox.pcd"));
  ASSERT_TRUE(scene.ok()) << scene.message();
  EXPECT_EQ(scene->vertex_count(), 241407u);
  EXPECT_EQ(scene->colors.size(), 241407u);
  for (size_t i = 0; i < scene->vertex_count(); i += 1000) EXPECT_TRUE(scene->positions[i].allFinite());
}

TEST(CorePcd, WrittenHereBinaryDoublesCountsAndPackedAsciiRgb) {
  Result<Model> bun = load_pcd(data("pcl_test/bun0.pcd"));
  ASSERT_TRUE(bun.ok());
  test::TempDir dir;
  // binary: x y z as F8, an I2 field with COUNT 3 before them, a U1 field after.
  std::string s =
      "VERSION 0.7\nFIELDS extra x y z flag\nSIZE 2 8 8 8 1\nTYPE I F F F U\nCOUNT 3 1 1 1 1\n"
      "WIDTH 397\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 397\nDATA binary\n";
  for (const auto& p : bun->positions) {
    const int16_t extra[3] = {1, -2, 3};
    s.append(reinterpret_cast<const char*>(extra), 6);
    for (int a = 0; a < 3; ++a) {
      const double v = p[a];
      s.append(reinterpret_cast<const char*>(&v), 8);
    }
    s.push_back('\x07');
  }
  test::write_bytes(dir.file("bun.pcd"), s);
  Result<Model> bin = load_pcd(dir.file("bun.pcd"));
  ASSERT_TRUE(bin.ok()) << bin.message();
  EXPECT_EQ(bin->positions, bun->positions);

  // ascii with a packed float rgb (0x00RRGGBB in the float's bits, as PCL writes it) and one NaN point.
  const uint32_t packed = 0x00FF8040u;
  float f;
  std::memcpy(&f, &packed, 4);
  char rgb[64];
  std::snprintf(rgb, sizeof(rgb), "%.9g", f);
  const std::string a =
      std::string("VERSION 0.7\nFIELDS x y z rgb\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\nWIDTH 3\n") +
      "HEIGHT 1\nPOINTS 3\nDATA ascii\n0 0 1 " + rgb + "\nnan nan nan " + rgb + "\n0.01 0 1 " + rgb + "\n";
  test::write_bytes(dir.file("rgb.pcd"), a);
  Result<Model> c = load_pcd(dir.file("rgb.pcd"));
  ASSERT_TRUE(c.ok()) << c.message();
  EXPECT_EQ(c->vertex_count(), 2u);
  EXPECT_EQ(c->colors[1], (Rgba8{255, 128, 64, 255}));
  ModelLoadOptions mm;
  mm.units = LengthUnit::Millimetre;
  Result<Model> cm = load_pcd(dir.file("rgb.pcd"), mm);
  ASSERT_TRUE(cm.ok());
  EXPECT_FLOAT_EQ(cm->positions[1].x(), 1e-5f);
}

TEST(CorePcd, RejectsDamagedFiles) {
  test::TempDir dir;
  const std::string p = dir.file("cloud.pcd");
  // Inf coordinates (NaN ones are invalid points and are dropped instead).
  test::write_replaced(data("pcl_test/bun0.pcd"), p, "0.0054215998 0.11349", "inf 0.11349");
  EXPECT_THAT(load_pcd(p).message(), HasSubstr(p + ": point 0 has an infinite coordinate"));
  test::write_replaced(data("pcl_test/bun0.pcd"), p, "0.0054215998 0.11349", "0.0054215998 x0.11349");
  EXPECT_THAT(load_pcd(p).message(), HasSubstr("cannot parse 'x0.11349' (field 'y', point 0)"));
  // Truncated ascii, binary and binary_compressed data, and a cut header.
  test::write_truncated(data("pcl_test/bun0.pcd"), p, 0.5);
  EXPECT_THAT(load_pcd(p).message(), HasSubstr(p + ": file is truncated"));
  test::write_truncated(data("pcl_test/colored_cloud.pcd"), p, 0.7);
  EXPECT_THAT(load_pcd(p).message(), HasSubstr("file is truncated: 1000 points of 32 bytes"));
  test::write_truncated(data("pcl_test/milk.pcd"), p, 0.7);
  EXPECT_THAT(load_pcd(p).message(), HasSubstr("file is truncated: compressed data of"));
  test::write_bytes(p, test::read_bytes(data("pcl_test/milk.pcd")).substr(0, 100));
  EXPECT_THAT(load_pcd(p).message(), HasSubstr("the header has no DATA line"));
  // Corrupt LZF stream: same length, bytes overwritten in the middle.
  std::string milk = test::read_bytes(data("pcl_test/milk.pcd"));
  for (size_t i = milk.size() / 2; i < milk.size() / 2 + 64; ++i) milk[i] = '\xff';
  test::write_bytes(p, milk);
  EXPECT_THAT(load_pcd(p).message(), HasSubstr("LZF decompression failed"));
  // Counts beyond the limit or the data.
  test::write_replaced(data("pcl_test/bun0.pcd"), p, "POINTS 397", "POINTS 99999999999");
  EXPECT_THAT(load_pcd(p).message(), HasSubstr("declares 99999999999 points, more than the limit"));
  test::write_replaced(data("pcl_test/colored_cloud.pcd"), p, "POINTS 1000", "POINTS 5000000");
  EXPECT_THAT(load_pcd(p).message(), HasSubstr("file is truncated"));
  // Header problems.
  test::write_replaced(data("pcl_test/bun0.pcd"), p, "SIZE 4 4 4 4 4 4 4", "SIZE 4 4 4 4 4 4");
  EXPECT_THAT(load_pcd(p).message(), HasSubstr("FIELDS, SIZE, TYPE and COUNT have different lengths"));
  test::write_replaced(data("pcl_test/bunny.pcd"), p, "FIELDS x y z", "FIELDS a b c");
  EXPECT_THAT(load_pcd(p).message(), HasSubstr("no x, y and z fields"));
  test::write_bytes(p, "ply\nformat ascii 1.0\n");
  EXPECT_THAT(load_pcd(p).message(), HasSubstr("unknown header keyword 'ply'"));
  const std::string nan_only =
      "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nHEIGHT 1\nDATA ascii\nnan nan nan\nnan 0 0\n";
  test::write_bytes(p, nan_only);
  EXPECT_THAT(load_pcd(p).message(), HasSubstr("no finite points"));
  EXPECT_EQ(load_pcd(dir.file("none.pcd")).message(), dir.file("none.pcd") + ": file does not exist");
}

}  // namespace
}  // namespace hvs
