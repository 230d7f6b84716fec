// CPU reference renderer: tiles vs full frames, point-set discs, shading, textures, LOD, clipping, bad input,
// and the real LM-O can against its Kinect depth.
#include "tests/render/cpu_test_util.hpp"

#include <gtest/gtest.h>

namespace hvs {
namespace {

using namespace cpu_test;

Model textured_box(int id) {
  Model m = box_model(id, {0.05f, 0.04f, 0.02f});
  for (const Eigen::Vector3f& p : m.positions) m.uvs.emplace_back(p.x() * 10 + p.z() * 7, p.y() * 12 - p.z() * 5);
  m.texture = Image<Rgba8>(8, 4);
  for (size_t i = 0; i < m.texture.data.size(); ++i)
    m.texture.data[i] = {static_cast<uint8_t>(37 * i), static_cast<uint8_t>(255 - 29 * i), static_cast<uint8_t>(91 * i),
                         255};
  return finished(std::move(m));
}

Model disc_grid(int id, int n, float spacing, float radius) {
  Model m;
  m.id = id;
  m.kind = ModelKind::PointSet;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      m.positions.emplace_back((i - (n - 1) / 2.f) * spacing, (j - (n - 1) / 2.f) * spacing, 0.f);
  m.normals.assign(m.positions.size(), Eigen::Vector3f(0, 0, -1));
  m.radii.assign(m.positions.size(), radius);
  m.colors.assign(m.positions.size(), Rgba8{90, 200, 120, 255});
  return finished(std::move(m));
}

// A tile is bit-identical to the same window of a full-frame render of that hypothesis alone, and nothing of the
// hypothesis falls outside its tile.
TEST(CpuRenderer, TileEqualsCropOfFullFrameRenderOfTheHypothesisAlone) {
  RenderModelLibrary lib;
  ASSERT_TRUE(lib.add(textured_box(1)).ok());
  ASSERT_TRUE(lib.add(disc_grid(2, 9, 0.01f, 0.007f)).ok());
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> ang(-180, 180), off(-0.15, 0.15), depth(0.3, 1.2);
  std::vector<Hypothesis> hyps;
  for (int i = 0; i < 12; ++i)
    hyps.push_back(
        hyp(1 + i % 2, rot({1, 2, 3}, ang(rng)) * rot({1, 0, 0}, ang(rng)), {off(rng), off(rng), depth(rng)}));
  hyps.push_back(hyp(1, rot({1, 0, 0}, 80), {0.0, 0.0, 0.03}));   // crosses the near plane: whole-frame tile
  hyps.push_back(hyp(1, Eigen::Matrix3d::Identity(), {5, 0, 1}));  // out of view
  CpuRenderer r(lib);
  auto tiles = r.render_tiles(kCam, hyps);
  ASSERT_TRUE(tiles.ok()) << tiles.message();
  ASSERT_EQ(tiles->size(), hyps.size());
  for (size_t i = 0; i < hyps.size(); ++i) {
    const TileRender& tile = (*tiles)[i];
    EXPECT_EQ(tile.hypothesis, static_cast<int>(i));
    const auto f = render_full(lib, {hyps[i]});
    if (i + 1 == hyps.size()) {
      EXPECT_TRUE(tile.roi.empty() && tile.depth.empty() && tile.color.empty());
      continue;
    }
    ASSERT_FALSE(tile.roi.empty()) << i;
    ASSERT_EQ(tile.depth.width, tile.roi.width);
    ASSERT_EQ(tile.color.height, tile.roi.height);
    int inside = 0;
    for (int v = 0; v < kCam.height; ++v) {
      for (int u = 0; u < kCam.width; ++u) {
        const int tu = u - tile.roi.u0, tv = v - tile.roi.v0;
        if (tu < 0 || tv < 0 || tu >= tile.roi.width || tv >= tile.roi.height) {
          ASSERT_FALSE(covered(f, u, v)) << "hypothesis " << i << " draws outside its tile at " << u << "," << v;
          continue;
        }
        inside += covered(f, u, v);
        ASSERT_EQ(tile.depth.at(tu, tv), f.depth.at(u, v)) << i << ": " << u << "," << v;
        ASSERT_EQ(tile.color.at(tu, tv), f.color.at(u, v)) << i << ": " << u << "," << v;
      }
    }
    EXPECT_GT(inside, 20) << i;
  }
}

TEST(CpuRenderer, PointSetDiscsCoverADensePlaneWithoutHolesAtTheRightDepth) {
  const float spacing = 0.002f;
  RenderModelLibrary lib;
  ASSERT_TRUE(lib.add(disc_grid(1, 41, spacing, 0.75f * spacing)).ok());  // r > spacing / sqrt(2): no gaps
  RenderParams params;
  params.use_lod = false;
  const Eigen::Vector3d t(0.004, -0.003, 0.5);
  const auto f = render_full(lib, {hyp(1, Eigen::Matrix3d::Identity(), t)}, params);
  int n = 0;
  for (int v = 0; v < kCam.height; ++v) {
    for (int u = 0; u < kCam.width; ++u) {
      const Eigen::Vector3d p = pixel_ray(kCam, u, v) * t.z() - t;  // on the plane, model frame
      if (std::abs(p.x()) > 0.038 || std::abs(p.y()) > 0.038) continue;
      ++n;
      ASSERT_TRUE(covered(f, u, v)) << "hole at " << u << "," << v;
      ASSERT_NEAR(f.depth.at(u, v), t.z(), kDepthTol);
      const double shade = 0.3 + 0.7 * pixel_ray(kCam, u, v).normalized().z();  // the discs face the camera
      const Rgba8 c = f.color.at(u, v);
      ASSERT_NEAR(c.r, 90 * shade, 0.5 + 1e-9);
      ASSERT_NEAR(c.g, 200 * shade, 0.5 + 1e-9);
      ASSERT_NEAR(c.b, 120 * shade, 0.5 + 1e-9);
    }
  }
  EXPECT_GT(n, 8000);  // 91 x 91 px
}

TEST(CpuRenderer, PointSetQuadsAreCutToDiscs) {
  RenderModelLibrary lib;
  ASSERT_TRUE(lib.add(disc_grid(1, 1, 0, 0.02f)).ok());
  const auto f = render_full(lib, {hyp(1, rot({1, 1, 0}, 30), {0, 0, 0.5})});
  const double r_px = kCam.fx * 0.02 / 0.5, ellipse = M_PI * r_px * r_px * std::cos(30 * M_PI / 180);
  int count = 0;
  for (const Rgba8& c : f.color.data) count += c.a != 0;
  EXPECT_NEAR(count, ellipse, 0.02 * ellipse);  // the quad would cover 4 / pi times as much
}

TEST(CpuRenderer, ShadingIsHeadlightLambertOfVertexColour) {
  const Camera cam{500, 500, 320, 240, 640, 480};
  RenderModelLibrary lib;
  ASSERT_TRUE(lib.add(square_model(1, 1.0f, {200, 100, 50, 255})).ok());
  for (double tilt : {0.0, 50.0}) {
    const Eigen::Matrix3d R = rot({0, 1, 0}, tilt);
    const auto f = render_full(lib, {hyp(1, R, {0, 0, 1})}, {}, cam);
    for (auto [u, v] : {std::pair{320, 240}, {200, 100}, {450, 380}}) {
      ASSERT_TRUE(covered(f, u, v));
      const Eigen::Vector3d w = -pixel_ray(cam, u, v).normalized();
      const double shade = 0.3 + 0.7 * std::abs(R.col(2).dot(w));
      const Rgba8 c = f.color.at(u, v);
      EXPECT_NEAR(c.r, 200 * shade, 0.5 + 1e-9) << u << "," << v;
      EXPECT_NEAR(c.g, 100 * shade, 0.5 + 1e-9);
      EXPECT_NEAR(c.b, 50 * shade, 0.5 + 1e-9);
      EXPECT_EQ(c.a, 255);
    }
  }
}

// A 4 x 2 texture on a fronto-parallel square whose uv run over [0, 2] x [0, 1]: texel centres map to pixel centres,
// row 0 is at the top (v down), and REPEAT wraps in u (the left border mixes the last and the first column).
TEST(CpuRenderer, TextureIsBilinearRepeatWithRowZeroAtTop) {
  const Camera cam{100, 100, 50, 50, 240, 120};
  Model m;
  m.id = 1;
  auto P = [](double u, double v) { return Eigen::Vector3f((u - 50) / 100, (v - 50) / 100, 0); };
  m.positions = {P(20, 20), P(180, 20), P(180, 60), P(20, 60)};  // 160 x 40 px: 20 px per texel
  m.uvs = {{0, 0}, {2, 0}, {2, 1}, {0, 1}};
  m.indices = {0, 1, 2, 0, 2, 3};
  m.texture = Image<Rgba8>(4, 2);
  const Rgba8 top[4] = {{255, 0, 0, 255}, {0, 255, 0, 255}, {0, 0, 255, 255}, {255, 255, 255, 255}};
  for (int i = 0; i < 4; ++i) m.texture.at(i, 0) = top[i], m.texture.at(i, 1) = {10, 20, 30, 255};
  RenderModelLibrary lib;
  ASSERT_TRUE(lib.add(finished(std::move(m))).ok());
  RenderParams params;
  params.ambient = 1.0f;  // colour = albedo
  const auto f = render_full(lib, {hyp(1, Eigen::Matrix3d::Identity(), {0, 0, 1})}, params, cam);
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(f.color.at(30 + 20 * i, 30), top[i]) << "texel " << i;
    EXPECT_EQ(f.color.at(110 + 20 * i, 30), top[i]) << "repeated texel " << i;
    EXPECT_EQ(f.color.at(30 + 20 * i, 50), (Rgba8{10, 20, 30, 255})) << "bottom row " << i;
  }
  const Rgba8 border = f.color.at(20, 30);  // u = 0: half the last column, half the first
  EXPECT_EQ(border, (Rgba8{255, 128, 128, 255}));
}

/// UV sphere of radius r with smooth shared vertices (about 2 * stacks * slices triangles).
Model sphere_model(int id, float r, int stacks, int slices) {
  Model m;
  m.id = id;
  for (int i = 0; i <= stacks; ++i) {
    const double th = M_PI * i / stacks;
    for (int j = 0; j < slices; ++j) {
      const double ph = 2 * M_PI * j / slices;
      const Eigen::Vector3f n(std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph), std::cos(th));
      m.positions.push_back(r * n);
      m.normals.push_back(n);
    }
  }
  for (int i = 0; i < stacks; ++i) {
    for (int j = 0; j < slices; ++j) {
      const uint32_t a = i * slices + j, b = i * slices + (j + 1) % slices, c = a + slices, d = b + slices;
      if (i > 0) m.indices.insert(m.indices.end(), {a, c, b});
      if (i + 1 < stacks) m.indices.insert(m.indices.end(), {b, c, d});
    }
  }
  return finished(std::move(m));
}

TEST(CpuRenderer, LevelOfDetailGetsCoarserFurtherAway) {
  RenderModelLibrary lib;
  ASSERT_TRUE(lib.add(sphere_model(1, 0.05f, 100, 100)).ok());
  const RenderModel& rm = *lib.find(1);
  ASSERT_GE(rm.levels.size(), 3u);
  const std::vector<Hypothesis> hyps = {hyp(1, Eigen::Matrix3d::Identity(), {0, 0, 0.2}),
                                        hyp(1, Eigen::Matrix3d::Identity(), {0, 0, 1.5}),
                                        hyp(1, Eigen::Matrix3d::Identity(), {0, 0, 8.0})};
  CpuRenderer r(lib);
  auto tiles = r.render_tiles(kCam, hyps);
  ASSERT_TRUE(tiles.ok()) << tiles.message();
  for (size_t i = 0; i < hyps.size(); ++i) {
    const TileRender& t = (*tiles)[i];
    EXPECT_EQ(t.level, select_level(rm, kCam, hyps[i].T_cam_model, RenderParams{}.max_error_px));
    EXPECT_GT(std::count_if(t.color.data.begin(), t.color.data.end(), [](Rgba8 c) { return c.a != 0; }), 0);
    if (i > 0) {
      EXPECT_GT(t.level, (*tiles)[i - 1].level) << "hypothesis " << i;
    }
  }
  RenderParams full_detail;
  full_detail.use_lod = false;
  auto full = CpuRenderer(lib, full_detail).render_tiles(kCam, hyps);
  ASSERT_TRUE(full.ok());
  for (const TileRender& t : *full) EXPECT_EQ(t.level, 0);
}

TEST(CpuRenderer, TrianglesCrossingTheNearPlaneAreClipped) {
  RenderModelLibrary lib;
  ASSERT_TRUE(lib.add(square_model(1, 0.4f)).ok());
  RenderParams params;
  params.near_m = 0.45;
  const Eigen::Matrix3d R = rot({1, 0, 0}, 60);  // runs from Z = 0.15 (upper rows) to Z = 0.85 (lower rows)
  const Eigen::Vector3d t(0, 0, 0.5);
  const auto f = render_full(lib, {hyp(1, R, t)}, params);
  const Eigen::Vector3d n = R.col(2);
  int near_side = 0, far_side = 0;
  for (int v = 0; v < kCam.height; ++v) {
    for (int u = 0; u < kCam.width; ++u) {
      const double z = n.dot(t) / n.dot(pixel_ray(kCam, u, v));
      const Eigen::Vector3d p = R.transpose() * (pixel_ray(kCam, u, v) * z - t);
      if (std::abs(p.x()) > 0.39 || std::abs(p.y()) > 0.39 || z <= 0) continue;  // not on the square
      if (z > params.near_m * 1.01) {
        ++far_side;
        ASSERT_TRUE(covered(f, u, v)) << u << "," << v;
        ASSERT_NEAR(f.depth.at(u, v), z, kDepthTol);
      } else if (z < params.near_m * 0.99) {
        ++near_side;
        ASSERT_FALSE(covered(f, u, v)) << "in front of the near plane at " << u << "," << v;
      }
    }
  }
  EXPECT_GT(near_side, 1000);
  EXPECT_GT(far_side, 10000);
}

TEST(CpuRenderer, BadInputIsAnErrorNamingTheHypothesis) {
  RenderModelLibrary lib;
  ASSERT_TRUE(lib.add(square_model(1, 0.1f)).ok());
  CpuRenderer r(lib);
  const Hypothesis good = hyp(1, Eigen::Matrix3d::Identity(), {0, 0, 1});
  Hypothesis nan = good;
  nan.T_cam_model.t.y() = std::nan("");
  Hypothesis skew = good;
  skew.T_cam_model.R(0, 1) = 0.5;
  struct Case {
    std::vector<Hypothesis> hyps;
    std::vector<std::string> words;
  };
  const Case cases[] = {{{good, hyp(17, Eigen::Matrix3d::Identity(), {0, 0, 1})}, {"hypothesis 1", "17"}},
                        {{good, good, nan}, {"hypothesis 2", "non-finite"}},
                        {{skew}, {"hypothesis 0", "orthonormal"}}};
  for (const Case& c : cases) {
    auto tiles = r.render_tiles(kCam, c.hyps);
    auto full = r.render_full(kCam, c.hyps);
    ASSERT_FALSE(tiles.ok());
    ASSERT_FALSE(full.ok());
    for (const std::string& w : c.words) {
      EXPECT_NE(tiles.message().find(w), std::string::npos) << tiles.message();
      EXPECT_NE(full.message().find(w), std::string::npos) << full.message();
    }
  }
  Camera bad_cam = kCam;
  bad_cam.fx = 0;
  EXPECT_FALSE(r.render_tiles(bad_cam, {good}).ok());
  EXPECT_FALSE(r.render_full(bad_cam, {good}).ok());
  RenderParams bad_params;
  bad_params.near_m = 0;
  EXPECT_FALSE(CpuRenderer(lib, bad_params).render_full(kCam, {good}).ok());
  EXPECT_TRUE(RenderParams{}.validate().ok());
  auto empty = r.render_tiles(kCam, {});
  ASSERT_TRUE(empty.ok());
  EXPECT_TRUE(empty->empty());
}

// Real data: the LM-O can (obj 5) rendered at its ground-truth pose matches the Kinect depth of image 3.
TEST(CpuRenderer, LmoCanAtGroundTruthMatchesObservedDepth) {
  const std::string root = std::string(HVS_SHARED_DATA) + "/bop_lmo_sample";
  if (!std::filesystem::exists(root + "/models/obj_000005.ply")) GTEST_SKIP() << "no LM-O sample in " << root;
  auto ds = open_bop_dataset(root);
  ASSERT_TRUE(ds.ok()) << ds.message();
  auto frame = load_bop_frame(*ds, 2, 3);
  ASSERT_TRUE(frame.ok()) << frame.message();
  auto model = load_bop_model(*ds, 5);
  ASSERT_TRUE(model.ok()) << model.message();
  // The GT pose of obj 5 in image 3, read here directly: read_scene_gt() refuses the whole file because other
  // instances of this image deviate up to 2e-3 from orthonormal.
  std::ifstream gt_file(ds->scene_dir(2) + "/scene_gt.json");
  const nlohmann::json gt = nlohmann::json::parse(gt_file);
  Pose T_cam_model;
  bool found = false;
  for (const auto& e : gt.at("3")) {
    if (e.at("obj_id") != 5) continue;
    const auto R = e.at("cam_R_m2c").get<std::vector<double>>(), t = e.at("cam_t_m2c").get<std::vector<double>>();
    const double t_m[3] = {t[0] / 1000, t[1] / 1000, t[2] / 1000};
    T_cam_model = Pose::from_row_major(R.data(), t_m);
    found = true;
  }
  ASSERT_TRUE(found);

  RenderModelLibrary lib;
  ASSERT_TRUE(lib.add(*model).ok());
  CpuRenderer r(lib);
  auto tiles = r.render_tiles(frame->camera, {Hypothesis{5, T_cam_model, 1.0}});
  ASSERT_TRUE(tiles.ok()) << tiles.message();
  const TileRender& tile = tiles->front();
  std::vector<double> diff;
  for (int v = 0; v < tile.roi.height; ++v) {
    for (int u = 0; u < tile.roi.width; ++u) {
      const float z = tile.depth.at(u, v), obs = frame->depth.at(u + tile.roi.u0, v + tile.roi.v0);
      if (z > 0 && obs > 0) diff.push_back(std::abs(z - obs));
    }
  }
  ASSERT_GT(diff.size(), 1000u);
  std::nth_element(diff.begin(), diff.begin() + diff.size() / 2, diff.end());
  const double median = diff[diff.size() / 2];
  std::printf("LM-O can at GT: median |rendered - observed| = %.2f mm over %zu px\n", median * 1000, diff.size());
  EXPECT_LT(median, 0.010);
}


}  // namespace
}  // namespace hvs
