// The Vulkan batch renderer on lavapipe (or a GPU): projection, analytic depth, batching, full-frame
// occlusion, agreement with the CPU reference, and real data (LM-O can, PCL milk point set).
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <cmath>
#include <random>

#include "core/bop.hpp"
#include "core/model_io.hpp"
#include "render/cpu_renderer.hpp"
#include "render/gpu_renderer.hpp"
#include "tests/support/test_models.hpp"
#include "tests/support/vulkan_test.hpp"

namespace hvs {
namespace {

const std::string kData = HVS_SHARED_DATA;

Pose pose_at(double x, double y, double z, double rx = 0, double ry = 0, double rz = 0) {
  Pose p;
  p.R = (Eigen::AngleAxisd(rz, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(ry, Eigen::Vector3d::UnitY()) *
         Eigen::AngleAxisd(rx, Eigen::Vector3d::UnitX()))
            .toRotationMatrix();
  p.t = {x, y, z};
  return p;
}

Hypothesis hyp(int id, const Pose& p) { return Hypothesis{id, p, 0.0}; }

const Camera kCam{572.4114, 573.57043, 325.2611, 242.04899, 640, 480};

class GpuRendererTest : public test::VulkanTest {
 protected:
  void release() override { renderer_.reset(); }
  GpuRenderer& gpu(RenderParams p = {}) {
    auto r = GpuRenderer::create(*ctx_, lib_, p);
    EXPECT_TRUE(r.ok()) << r.message();
    renderer_ = std::move(r).value();
    return *renderer_;
  }
  void add(const Model& m) { ASSERT_TRUE(lib_.add(m).ok()); }

  RenderModelLibrary lib_;
  std::unique_ptr<GpuRenderer> renderer_;
};

TEST_F(GpuRendererTest, ReportsTheDeviceItUses) {
  EXPECT_FALSE(ctx_->info().name.empty());
  // ctest sets HVS_VK_VALIDATION=1 and setup.sh installs the layer: the checks in TearDown must be live.
  if (const char* v = std::getenv("HVS_VK_VALIDATION"); v && std::string(v) == "1") {
    EXPECT_TRUE(ctx_->validation_enabled());
  }
  EXPECT_GE(ctx_->devices_found().size(), 1u);
  vk::ContextOptions o;
  o.device_name = "no-such-device-xyz";
  auto bad = vk::Context::create(o);
  ASSERT_FALSE(bad.ok());
  EXPECT_THAT(bad.message(), ::testing::HasSubstr("no-such-device-xyz"));
  EXPECT_THAT(bad.message(), ::testing::HasSubstr(ctx_->info().name));
}

// A quad's left and top edges placed 0.04 px either side of a pixel centre: the first covered column/row
// must flip exactly there, which pins the projection to within 0.05 px (DESIGN.md's +0.5 convention).
TEST_F(GpuRendererTest, EdgesLandOnTheOpenCvProjectedPixelWithinFiveHundredthsOfAPixel) {
  add(test::make_quad(1, 0.05));
  GpuRenderer& r = gpu();
  const double Z = 0.5;
  for (double target_u : {300.0, 311.0}) {
    for (double delta : {-0.04, 0.04}) {
      // Left edge of the quad at u = target_u + delta; top edge at v = 200 + delta.
      const double u_edge = target_u + delta, v_edge = 200 + delta;
      const double X = (u_edge - kCam.cx) * Z / kCam.fx + 0.05;
      const double Y = (v_edge - kCam.cy) * Z / kCam.fy + 0.05;
      auto out = r.render_full(kCam, {hyp(1, pose_at(X, Y, Z))});
      ASSERT_TRUE(out.ok()) << out.message();
      const int row = 230, col = static_cast<int>(target_u) + 20;
      int first_u = -1, first_v = -1;
      for (int u = 0; u < kCam.width && first_u < 0; ++u)
        if (out->instance.at(u, row) != 0) first_u = u;
      for (int v = 0; v < kCam.height && first_v < 0; ++v)
        if (out->instance.at(col, v) != 0) first_v = v;
      EXPECT_EQ(first_u, static_cast<int>(std::ceil(u_edge))) << "u edge " << u_edge;
      EXPECT_EQ(first_v, static_cast<int>(std::ceil(v_edge))) << "v edge " << v_edge;
    }
  }
}

TEST_F(GpuRendererTest, PlaneDepthEqualsAnalyticDepth) {
  add(test::make_quad(1, 0.3));
  GpuRenderer& r = gpu();
  // Tilted plane: quad rotated 30 degrees about y at 0.9 m.
  const Pose P = pose_at(0.0, 0.0, 0.9, 0.0, 30.0 * M_PI / 180.0, 0.0);
  auto out = r.render_full(kCam, {hyp(1, P)});
  ASSERT_TRUE(out.ok()) << out.message();
  const Eigen::Vector3d n = P.R.col(2);
  int checked = 0;
  double worst = 0;
  for (int v = 140; v < 340; v += 3)
    for (int u = 220; u < 420; u += 3) {
      if (out->instance.at(u, v) == 0) continue;
      const Eigen::Vector3d ray((u - kCam.cx) / kCam.fx, (v - kCam.cy) / kCam.fy, 1.0);
      const double Z = n.dot(P.t) / n.dot(ray);  // ray-plane depth
      worst = std::max(worst, std::abs(out->depth.at(u, v) - Z));
      ++checked;
    }
  EXPECT_GT(checked, 1000);
  EXPECT_LT(worst, 1e-4) << "max depth error [m]";
}

TEST_F(GpuRendererTest, BoxFrontFaceDepth) {
  add(test::make_box(2, 0.05, 0.04, 0.03));
  GpuRenderer& r = gpu();
  auto out = r.render_tiles(kCam, {hyp(2, pose_at(0.02, -0.01, 0.7))});
  ASSERT_TRUE(out.ok()) << out.message();
  const TileRender& t = (*out)[0];
  ASSERT_FALSE(t.roi.empty());
  // Front face z = 0.7 - 0.03 everywhere it is seen head-on (interior of the tile).
  int n = 0;
  for (int v = t.roi.height / 3; v < 2 * t.roi.height / 3; ++v)
    for (int u = t.roi.width / 3; u < 2 * t.roi.width / 3; ++u) {
      ASSERT_TRUE(t.covered(u, v));
      EXPECT_NEAR(t.depth.at(u, v), 0.67, 1e-4);
      ++n;
    }
  EXPECT_GT(n, 100);
}

TEST_F(GpuRendererTest, FullFrameResolvesMutualOcclusion) {
  add(test::make_box(1, 0.05, 0.05, 0.05, {255, 0, 0, 255}));
  add(test::make_box(2, 0.08, 0.08, 0.02, {0, 0, 255, 255}));
  GpuRenderer& r = gpu();
  // Far box first in the list, near one second: the near one must win where they overlap.
  auto out = r.render_full(kCam, {hyp(2, pose_at(0, 0, 1.0)), hyp(1, pose_at(0.03, 0, 0.6))});
  ASSERT_TRUE(out.ok()) << out.message();
  const int cu = static_cast<int>(std::lround(kCam.cx + kCam.fx * 0.03 / 0.55));
  const int cv = static_cast<int>(std::lround(kCam.cy));
  EXPECT_EQ(out->instance.at(cu, cv), 2);
  EXPECT_NEAR(out->depth.at(cu, cv), 0.55, 1e-4);
  EXPECT_GT(out->color.at(cu, cv).r, 100);
  EXPECT_EQ(out->color.at(cu, cv).b, 0);
  // Far box visible to the left of the near one.
  const int fu = static_cast<int>(std::lround(kCam.cx - kCam.fx * 0.07 / 0.98));
  EXPECT_EQ(out->instance.at(fu, cv), 1);
  EXPECT_NEAR(out->depth.at(fu, cv), 0.98, 1e-4);
  EXPECT_EQ(out->instance.at(5, 5), 0);
  EXPECT_EQ(out->depth.at(5, 5), 0.0f);
}

// Coverage may differ only on silhouette pixels: a differing pixel must have a neighbour that the
// reference leaves uncovered (or covers) differently.
struct Agreement {
  long both = 0, depth_ok = 0, differ = 0, differ_interior = 0;
};

Agreement compare(const TileRender& g, const TileRender& c) {
  Agreement a;
  for (int v = 0; v < g.roi.height; ++v)
    for (int u = 0; u < g.roi.width; ++u) {
      const bool gc = g.covered(u, v), cc = c.covered(u, v);
      if (gc && cc) {
        ++a.both;
        if (std::abs(g.depth.at(u, v) - c.depth.at(u, v)) < 5e-4) ++a.depth_ok;
      } else if (gc != cc) {
        ++a.differ;
        bool edge = false;
        for (int dv = -1; dv <= 1; ++dv)
          for (int du = -1; du <= 1; ++du) {
            const int uu = u + du, vv = v + dv;
            if (uu < 0 || vv < 0 || uu >= g.roi.width || vv >= g.roi.height) {
              edge = true;
              continue;
            }
            if (c.covered(uu, vv) != cc) edge = true;
          }
        if (!edge) ++a.differ_interior;
      }
    }
  return a;
}

void expect_gpu_matches_cpu(GpuRenderer& gpu, CpuRenderer& cpu, const std::vector<Hypothesis>& hyps) {
  auto g = gpu.render_tiles(kCam, hyps);
  auto c = cpu.render_tiles(kCam, hyps);
  ASSERT_TRUE(g.ok()) << g.message();
  ASSERT_TRUE(c.ok()) << c.message();
  ASSERT_EQ(g->size(), c->size());
  long both = 0, ok = 0, differ_interior = 0;
  for (size_t i = 0; i < hyps.size(); ++i) {
    ASSERT_EQ((*g)[i].roi, (*c)[i].roi) << "hypothesis " << i;
    ASSERT_EQ((*g)[i].level, (*c)[i].level);
    const Agreement a = compare((*g)[i], (*c)[i]);
    both += a.both, ok += a.depth_ok, differ_interior += a.differ_interior;
  }
  ASSERT_GT(both, 1000);
  EXPECT_GE(static_cast<double>(ok) / both, 0.995) << ok << " of " << both << " pixels within 0.5 mm";
  EXPECT_EQ(differ_interior, 0) << "coverage differs away from silhouettes";
}

std::vector<Hypothesis> random_hypotheses(int model, int n, double zmin, double zmax, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> ux(-0.15, 0.15), uz(zmin, zmax), ua(-M_PI, M_PI);
  std::vector<Hypothesis> out;
  for (int i = 0; i < n; ++i) out.push_back(hyp(model, pose_at(ux(rng), ux(rng) * 0.7, uz(rng), ua(rng), ua(rng), ua(rng))));
  return out;
}

TEST_F(GpuRendererTest, MatchesCpuReferenceOnTheLmoCan) {
  ModelLoadOptions o;
  o.id = 5;
  o.units = LengthUnit::Millimetre;
  auto can = load_ply(kData + "/bop_lmo_sample/models/obj_000005.ply", o);
  ASSERT_TRUE(can.ok()) << can.message();
  add(*can);
  GpuRenderer& g = gpu();
  CpuRenderer c(lib_);
  expect_gpu_matches_cpu(g, c, random_hypotheses(5, 12, 0.5, 1.5, 7));
}

TEST_F(GpuRendererTest, MatchesCpuReferenceOnTheBunny) {
  ModelLoadOptions o;
  o.id = 3;
  auto bunny = load_ply(kData + "/stanford_bunny_ply/bun_zipper_full_opencv_cnn3dobj.ply", o);
  ASSERT_TRUE(bunny.ok()) << bunny.message();
  add(*bunny);
  GpuRenderer& g = gpu();
  CpuRenderer c(lib_);
  expect_gpu_matches_cpu(g, c, random_hypotheses(3, 8, 0.4, 1.0, 11));
}

TEST_F(GpuRendererTest, TileInABatchEqualsTheSameHypothesisAlone) {
  ModelLoadOptions o;
  o.id = 5;
  o.units = LengthUnit::Millimetre;
  auto can = load_ply(kData + "/bop_lmo_sample/models/obj_000005.ply", o);
  ASSERT_TRUE(can.ok()) << can.message();
  add(*can);
  add(test::make_box(9, 0.04, 0.03, 0.05));
  std::vector<Hypothesis> hyps = random_hypotheses(5, 20, 0.6, 1.4, 3);
  for (auto& h : random_hypotheses(9, 10, 0.5, 1.0, 4)) hyps.push_back(h);
  GpuRenderer& r = gpu();
  auto batch = r.render_tiles(kCam, hyps);
  ASSERT_TRUE(batch.ok()) << batch.message();
  EXPECT_LT(r.last_stats().draws, static_cast<int>(hyps.size()));  // instanced: fewer draws than hypotheses
  for (size_t i = 0; i < hyps.size(); i += 3) {
    auto alone = r.render_tiles(kCam, {hyps[i]});
    ASSERT_TRUE(alone.ok());
    const TileRender &a = (*alone)[0], &b = (*batch)[i];
    ASSERT_EQ(a.roi, b.roi);
    // The atlas offset changes float rounding in the vertex stage by an ulp, so depth is compared within
    // 10 um (a z-fight between near-coplanar faces may flip a pixel); coverage must be identical.
    long cov_diff = 0, depth_off = 0, color_off = 0, covered = 0;
    for (size_t k = 0; k < a.depth.data.size(); ++k) {
      const bool ca = a.color.data[k].a != 0, cb = b.color.data[k].a != 0;
      covered += ca;
      if (ca != cb) ++cov_diff;
      if (ca && cb && std::abs(a.depth.data[k] - b.depth.data[k]) > 1e-5f) ++depth_off;
      if (ca && cb && !(a.color.data[k] == b.color.data[k])) ++color_off;
    }
    EXPECT_EQ(cov_diff, 0) << "hypothesis " << i;
    EXPECT_LE(depth_off, covered / 1000) << "hypothesis " << i;
    EXPECT_LE(color_off, covered / 200) << "hypothesis " << i;
  }
}

TEST_F(GpuRendererTest, ManyHypothesesSpillOverSeveralAtlasPages) {
  add(test::make_box(1, 0.05, 0.05, 0.05));
  GpuRendererOptions small;
  small.atlas_size = 640;
  auto rr = GpuRenderer::create(*ctx_, lib_, {}, small);
  ASSERT_TRUE(rr.ok()) << rr.message();
  std::vector<Hypothesis> hyps = random_hypotheses(1, 60, 0.3, 0.6, 5);
  auto out = (*rr)->render_tiles(kCam, hyps);
  ASSERT_TRUE(out.ok()) << out.message();
  EXPECT_GT((*rr)->last_stats().pages, 1);
  CpuRenderer c(lib_);
  auto ref = c.render_tiles(kCam, hyps);
  ASSERT_TRUE(ref.ok());
  for (size_t i = 0; i < hyps.size(); ++i) {
    const Agreement a = compare((*out)[i], (*ref)[i]);
    EXPECT_EQ(a.differ_interior, 0);
    EXPECT_GE(a.depth_ok, a.both * 99 / 100);
  }
}

TEST_F(GpuRendererTest, RejectsBadHypothesesWithAClearError) {
  add(test::make_box(1, 0.05, 0.05, 0.05));
  GpuRenderer& r = gpu();
  auto unknown = r.render_tiles(kCam, {hyp(1, pose_at(0, 0, 1)), hyp(42, pose_at(0, 0, 1))});
  ASSERT_FALSE(unknown.ok());
  EXPECT_THAT(unknown.message(), ::testing::HasSubstr("unknown model id 42"));
  Pose nan = pose_at(0, 0, 1);
  nan.t.x() = std::nan("");
  auto bad = r.render_full(kCam, {hyp(1, nan)});
  ASSERT_FALSE(bad.ok());
  EXPECT_THAT(bad.message(), ::testing::HasSubstr("hypothesis 0"));
  // Behind the camera: an empty tile, not an error.
  auto behind = r.render_tiles(kCam, {hyp(1, pose_at(0, 0, -1))});
  ASSERT_TRUE(behind.ok());
  EXPECT_TRUE((*behind)[0].roi.empty());
}

// Real data: the LM-O can at its ground-truth pose against the Kinect depth image.
TEST_F(GpuRendererTest, LmoCanAtGroundTruthAgreesWithRealDepth) {
  auto ds = open_bop_dataset(kData + "/bop_lmo_sample");
  ASSERT_TRUE(ds.ok()) << ds.message();
  auto frame = load_bop_frame(*ds, 2, 3);
  ASSERT_TRUE(frame.ok()) << frame.message();
  auto gt = read_scene_gt(ds->scene_dir(2) + "/scene_gt.json");
  ASSERT_TRUE(gt.ok()) << gt.message();
  auto can = load_bop_model(*ds, 5);
  ASSERT_TRUE(can.ok()) << can.message();
  add(*can);
  const BopGtEntry* e = nullptr;
  for (const auto& g : gt->at(3))
    if (g.obj_id == 5) e = &g;
  ASSERT_NE(e, nullptr);
  auto out = gpu().render_full(frame->camera, {hyp(5, e->T_cam_model)});
  ASSERT_TRUE(out.ok()) << out.message();
  std::vector<double> err;
  double su = 0, sv = 0;
  long n = 0;
  for (int v = 0; v < frame->camera.height; ++v)
    for (int u = 0; u < frame->camera.width; ++u) {
      const float d = out->depth.at(u, v);
      if (d <= 0) continue;
      su += u, sv += v, ++n;
      const float o = frame->depth.at(u, v);
      if (o > 0) err.push_back(std::abs(d - o));
    }
  ASSERT_GT(err.size(), 2000u);
  std::nth_element(err.begin(), err.begin() + err.size() / 2, err.end());
  EXPECT_LT(err[err.size() / 2], 0.010) << "median |rendered - observed| [m]";
  // The silhouette sits on the can: centroid near the can's projected centre (405, 269) px.
  EXPECT_NEAR(su / n, 405, 15);
  EXPECT_NEAR(sv / n, 269, 15);
}

// Real data: the PCL milk carton as a scanned point set (discs) at its exact pose.
TEST_F(GpuRendererTest, PointSetModelRendersAsDiscsOnRealDepth) {
  auto ds = open_bop_dataset(kData + "/pcl_milk_bop");
  ASSERT_TRUE(ds.ok()) << ds.message();
  const int scene = ds->scene_ids().front();
  auto gt = read_scene_gt(ds->scene_dir(scene) + "/scene_gt.json");
  ASSERT_TRUE(gt.ok()) << gt.message();
  const int im = gt->begin()->first;
  auto frame = load_bop_frame(*ds, scene, im);
  ASSERT_TRUE(frame.ok()) << frame.message();
  const BopGtEntry e = gt->begin()->second.front();
  auto milk = load_bop_model(*ds, e.obj_id);
  ASSERT_TRUE(milk.ok()) << milk.message();
  ASSERT_EQ(milk->kind, ModelKind::PointSet);
  add(*milk);
  auto out = gpu().render_full(frame->camera, {hyp(e.obj_id, e.T_cam_model)});
  ASSERT_TRUE(out.ok()) << out.message();
  long covered = 0, within = 0, valid = 0;
  for (size_t i = 0; i < out->depth.data.size(); ++i) {
    if (out->depth.data[i] <= 0) continue;
    ++covered;
    const float o = frame->depth.data[i];
    if (o <= 0) continue;
    ++valid;
    if (std::abs(o - out->depth.data[i]) < 0.005) ++within;
  }
  EXPECT_GT(covered, 8000);  // the discs close the surface (13,704 points)
  EXPECT_GT(static_cast<double>(within) / valid, 0.9);
}

}  // namespace
}  // namespace hvs
