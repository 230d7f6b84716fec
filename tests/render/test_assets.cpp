// The demo assets (assets/*.glb, made by tools/make_assets.cpp) load through hvs::load_gltf, have the documented
// size and frame, are closed outward-facing meshes, and render: the label box with its label the right way round.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <array>
#include <cmath>
#include <map>
#include <string>

#include "core/model_io.hpp"
#include "render/cpu_renderer.hpp"

namespace hvs {
namespace {

struct AssetSpec {
  const char* file;
  Rgba8 color;  ///< sRGB base colour of the main material (the label box: its cardboard sides)
};

const AssetSpec kAssets[] = {{"tape_dispenser_base.glb", {150, 28, 36, 255}},
                             {"tape_dispenser_roller.glb", {236, 168, 38, 255}},
                             {"tape_dispenser_cover.glb", {40, 85, 160, 255}},
                             {"label_box.glb", {190, 150, 100, 255}}};

std::string asset_path(const char* file) { return std::string(HVS_SOURCE_DIR) + "/assets/" + file; }

Result<Model> load(const char* file, int id) {
  ModelLoadOptions opt;
  opt.id = id;
  return load_gltf(asset_path(file), opt);
}

/// Every edge, keyed by vertex positions rounded to 1 um, is used once in each direction: closed and consistently
/// oriented. Returns the number of bad edges.
int open_or_inconsistent_edges(const Model& m) {
  using Key = std::array<long, 3>;
  auto key = [&](uint32_t i) {
    const Eigen::Vector3f& p = m.positions[i];
    return Key{std::lround(p.x() * 1e6), std::lround(p.y() * 1e6), std::lround(p.z() * 1e6)};
  };
  std::map<std::pair<Key, Key>, int> directed;
  for (size_t f = 0; f < m.indices.size(); f += 3)
    for (int k = 0; k < 3; ++k) ++directed[{key(m.indices[f + k]), key(m.indices[f + (k + 1) % 3])}];
  int bad = 0;
  for (const auto& [edge, count] : directed) {
    auto back = directed.find({edge.second, edge.first});
    bad += count != 1 || back == directed.end() || back->second != 1;
  }
  return bad;
}

TEST(Assets, LoadWithTheDocumentedSizeAndFrame) {
  for (const AssetSpec& spec : kAssets) {
    SCOPED_TRACE(spec.file);
    auto m = load(spec.file, 1);
    ASSERT_TRUE(m.ok()) << m.message();
    Eigen::Vector3f lo = m->positions[0], hi = lo;
    for (const Eigen::Vector3f& p : m->positions) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
    const Eigen::Vector3f size = hi - lo;
    EXPECT_GE(size.maxCoeff(), 0.05f);
    EXPECT_LE(size.maxCoeff(), 0.15f);
    EXPECT_LE(m->diameter, 0.15);
    EXPECT_LT((0.5f * (lo + hi)).norm(), 1e-6f) << "origin is not at the bounding-box centre";
    EXPECT_TRUE(m->has_photometric());
    EXPECT_FALSE(m->sites.empty());
  }
}

TEST(Assets, AreClosedMeshesWithOutwardFacesAndNormals) {
  for (const AssetSpec& spec : kAssets) {
    SCOPED_TRACE(spec.file);
    auto m = load(spec.file, 1);
    ASSERT_TRUE(m.ok()) << m.message();
    EXPECT_EQ(open_or_inconsistent_edges(*m), 0);
    double volume = 0;
    int against = 0;
    for (size_t f = 0; f < m->indices.size(); f += 3) {
      const uint32_t i0 = m->indices[f], i1 = m->indices[f + 1], i2 = m->indices[f + 2];
      const Eigen::Vector3d a = m->positions[i0].cast<double>(), b = m->positions[i1].cast<double>(),
                            c = m->positions[i2].cast<double>();
      volume += a.dot(b.cross(c)) / 6;
      const Eigen::Vector3d n = (b - a).cross(c - a);
      for (uint32_t i : {i0, i1, i2}) against += n.dot(m->normals[i].cast<double>()) <= 0;
    }
    EXPECT_GT(volume, 1e-5) << "faces point inwards or the mesh is open";
    EXPECT_EQ(against, 0) << "vertex normals disagree with the counter-clockwise face normals";
  }
  auto box = load("label_box.glb", 1);
  ASSERT_TRUE(box.ok());
  double volume = 0;
  for (size_t f = 0; f < box->indices.size(); f += 3) {
    auto p = [&](int k) { return box->positions[box->indices[f + k]].cast<double>(); };
    volume += p(0).dot(p(1).cross(p(2))) / 6;
  }
  EXPECT_NEAR(volume, 0.10 * 0.08 * 0.04, 1e-8);
}

/// Renders a model seen from above (camera looking down the model's -Z, model x to the right, y up in the image).
TileRender render_from_above(const Model& m, float ambient = 1.0f) {
  RenderModelLibrary lib;
  EXPECT_TRUE(lib.add(m).ok());
  RenderParams params;
  params.ambient = ambient;
  const Camera cam{600, 600, 319.5, 239.5, 640, 480};
  const Pose pose{Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix(), {0, 0, 0.4}};
  auto tiles = CpuRenderer(lib, params).render_tiles(cam, {Hypothesis{m.id, pose, 1.0}});
  EXPECT_TRUE(tiles.ok()) << (tiles.ok() ? "" : tiles.message());
  return tiles.ok() ? tiles->front() : TileRender{};
}

TEST(Assets, RenderNonEmptyInTheirOwnColours) {
  for (const AssetSpec& spec : kAssets) {
    SCOPED_TRACE(spec.file);
    auto m = load(spec.file, 7);
    ASSERT_TRUE(m.ok()) << m.message();
    const TileRender t = render_from_above(*m);
    int covered = 0, own_color = 0;
    for (const Rgba8& c : t.color.data) {
      covered += c.a != 0;
      own_color += c.a != 0 && std::abs(c.r - spec.color.r) <= 2 && std::abs(c.g - spec.color.g) <= 2 &&
                   std::abs(c.b - spec.color.b) <= 2;
    }
    EXPECT_GT(covered, 3000);
    if (std::string(spec.file) != "label_box.glb") {
      EXPECT_GT(own_color, covered / 4);
    }
  }
}

// The label's red corner mark is at the top left of the texture: seen from above it must appear at the box's
// -x, +y corner (left and up in the image), which a 180 degree turn or a mirrored v would move.
TEST(Assets, LabelBoxShowsItsLabelTheRightWayRound) {
  auto m = load("label_box.glb", 1);
  ASSERT_TRUE(m.ok()) << m.message();
  ASSERT_FALSE(m->texture.empty());
  EXPECT_EQ(m->texture.width, 320);
  const TileRender t = render_from_above(*m);
  double su = 0, sv = 0, cu = 0, cv = 0;
  int red = 0, covered = 0;
  for (int v = 0; v < t.roi.height; ++v) {
    for (int u = 0; u < t.roi.width; ++u) {
      const Rgba8 c = t.color.at(u, v);
      if (c.a == 0) continue;
      ++covered, cu += u, cv += v;
      if (c.r > 150 && c.g < 80 && c.b < 80) ++red, su += u, sv += v;
    }
  }
  ASSERT_GT(red, 200);
  EXPECT_LT(su / red, cu / covered - 30) << "red mark is not on the left";
  EXPECT_LT(sv / red, cv / covered - 30) << "red mark is not at the top";
}

}  // namespace
}  // namespace hvs
