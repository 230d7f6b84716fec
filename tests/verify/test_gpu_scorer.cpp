// GPU evidence (Vulkan raster + compute, render/gpu_scorer) against the plain C++ reference score_tile on
// the same rendered tiles: integer counts equal and sums equal (they are exact integer sums by design),
// on the real LM-O frame and on a synthetic multi-object scene.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <random>

#include "core/bop.hpp"
#include "core/model_io.hpp"
#include "render/hsv.hpp"
#include "render/cpu_renderer.hpp"
#include "render/gpu_scorer.hpp"
#include "tests/support/lmo.hpp"
#include "tests/support/test_models.hpp"
#include "tests/support/vulkan_test.hpp"
#include "verify/gpu_backend.hpp"
#include "verify/sites.hpp"

namespace hvs {
namespace {


Pose perturb(const Pose& p, std::mt19937& rng, double rot_deg, double shift_m) {
  std::normal_distribution<double> n(0, 1);
  Eigen::Vector3d axis(n(rng), n(rng), n(rng));
  Pose out = p;
  out.R = Eigen::AngleAxisd(rot_deg * M_PI / 180 * n(rng), axis.normalized()).toRotationMatrix() * p.R;
  out.t += Eigen::Vector3d(n(rng), n(rng), n(rng)) * shift_m;
  return out;
}

void expect_same(const HypothesisEvidence& g, const HypothesisEvidence& c, size_t i) {
  SCOPED_TRACE("hypothesis " + std::to_string(i));
  EXPECT_EQ(g.rendered_px, c.rendered_px);
  EXPECT_EQ(g.no_depth_px, c.no_depth_px);
  EXPECT_EQ(g.inlier_px, c.inlier_px);
  EXPECT_EQ(g.occluded_px, c.occluded_px);
  EXPECT_EQ(g.conflict_px, c.conflict_px);
  EXPECT_EQ(g.hue_px, c.hue_px);
  EXPECT_EQ(g.gray_px, c.gray_px);
  EXPECT_EQ(g.hue_agree_px, c.hue_agree_px);
  EXPECT_NEAR(g.hue_sum, c.hue_sum, 1e-4 * std::max(1.0, c.hue_sum));
  EXPECT_NEAR(g.gray_sum, c.gray_sum, 1e-4 * std::max(1.0, c.gray_sum));
  EXPECT_NEAR(g.score_sum, c.score_sum, 1e-4 * std::max(1.0, c.score_sum));
  EXPECT_EQ(g.photometric, c.photometric);
  ASSERT_EQ(g.sites.size(), c.sites.size());
  for (size_t k = 0; k < g.sites.size(); ++k) {
    EXPECT_EQ(g.sites[k].visibility, c.sites[k].visibility) << "site " << k;
    EXPECT_EQ(g.sites[k].u, c.sites[k].u);
    EXPECT_EQ(g.sites[k].v, c.sites[k].v);
    if (c.sites[k].visible()) {
      EXPECT_NEAR(g.sites[k].ncc, c.sites[k].ncc, 1e-5) << "site " << k;
    }
  }
}

class GpuScorerTest : public test::VulkanTest {
 protected:
  void release() override { scorer_.reset(); }

  // GPU evidence and the CPU reference on the GPU's own tiles.
  void compare(const ObservedFrame& obs, const std::vector<Hypothesis>& hyps) {
    auto s = GpuScorer::create(*ctx_, lib_);
    ASSERT_TRUE(s.ok()) << s.message();
    scorer_ = std::move(s).value();
    auto gpu = scorer_->score(obs, hyps);
    ASSERT_TRUE(gpu.ok()) << gpu.message();
    auto tiles = scorer_->renderer().render_tiles(obs.camera, hyps);
    ASSERT_TRUE(tiles.ok()) << tiles.message();
    long total_inliers = 0, sites_seen = 0;
    hue_px_ = agree_px_ = 0;
    for (size_t i = 0; i < hyps.size(); ++i) {
      const RenderModel* m = lib_.find(hyps[i].model_id);
      const HypothesisEvidence ref =
          score_tile(obs, (*tiles)[i], hyps[i].T_cam_model, m->sites, m->photometric && obs.has_color, {});
      expect_same((*gpu)[i], ref, i);
      total_inliers += ref.inlier_px;
      hue_px_ += ref.hue_px;
      agree_px_ += ref.hue_agree_px;
      for (const auto& se : ref.sites) sites_seen += se.visible();
    }
    EXPECT_GT(total_inliers, 1000);  // the comparison covered real agreement, not only empty tiles
    if (expect_sites_) {
      EXPECT_GT(sites_seen, 0);
    }
  }

  RenderModelLibrary lib_;
  std::unique_ptr<GpuScorer> scorer_;
  bool expect_sites_ = false;
  long hue_px_ = 0, agree_px_ = 0;  ///< over the last compare(): hue pixels, and those whose hue agrees
};

TEST_F(GpuScorerTest, EqualsTheCpuReferenceOnTheRealLmoFrame) {
  auto lmo = test::load_lmo_can();
  ASSERT_TRUE(lmo.ok()) << lmo.message();
  Model* can = &lmo->can;
  const Frame* frame = &lmo->frame;
  can->sites = select_sites(*can);
  ASSERT_GE(can->sites.size(), 3u);
  ASSERT_TRUE(lib_.add(*can).ok());
  const Pose gt_pose = lmo->gt;
  std::mt19937 rng(42);
  std::vector<Hypothesis> hyps{{5, gt_pose, 1.0}};
  for (int i = 0; i < 40; ++i) hyps.push_back({5, perturb(gt_pose, rng, 15, 0.02), 0.5});
  auto obs = prepare_observed(*frame);
  ASSERT_TRUE(obs.ok()) << obs.message();
  expect_sites_ = true;
  compare(*obs, hyps);
}

TEST_F(GpuScorerTest, EqualsTheCpuReferenceOnASampledGrid) {
  auto lmo = test::load_lmo_can();
  ASSERT_TRUE(lmo.ok()) << lmo.message();
  Model* can = &lmo->can;
  const Frame* frame = &lmo->frame;
  can->sites = select_sites(*can);
  ASSERT_TRUE(lib_.add(*can).ok());
  const Pose gt_pose = lmo->gt;
  std::mt19937 rng(5);
  std::vector<Hypothesis> hyps{{5, gt_pose, 1.0}};
  for (int i = 0; i < 20; ++i) hyps.push_back({5, perturb(gt_pose, rng, 15, 0.02), 0.5});
  auto obs = prepare_observed(*frame, 2);
  ASSERT_TRUE(obs.ok()) << obs.message();
  ASSERT_EQ(obs->camera.width, 320);
  compare(*obs, hyps);
}

TEST_F(GpuScorerTest, EqualsTheCpuReferenceOnASyntheticScene) {
  // Observed frame: three boxes rendered by the CPU reference; hypotheses: random poses around them,
  // including a depth-only model.
  Model a = test::make_box(1, 0.05, 0.04, 0.03, {220, 40, 40, 255});
  Model b = test::make_box(2, 0.03, 0.06, 0.04, {40, 200, 60, 255});
  Model c = test::make_box(3, 0.04, 0.04, 0.04, {255, 255, 255, 255});
  c.colors.clear();  // no photometric attributes: judged on depth alone
  c.has_base_color = false;
  // Box a's shape in near hues, at box a's pose: 14 degrees from its red (10 steps of 8-bit hue, exactly the
  // agreement distance: every pixel agrees) and orange (30 degrees, 21 steps: none does).
  Model near_red = test::make_box(4, 0.05, 0.04, 0.03, {220, 82, 40, 255});
  Model orange = test::make_box(5, 0.05, 0.04, 0.03, {230, 130, 30, 255});
  ASSERT_TRUE(lib_.add(a).ok() && lib_.add(b).ok() && lib_.add(c).ok());
  ASSERT_TRUE(lib_.add(near_red).ok() && lib_.add(orange).ok());
  const Camera cam{600, 600, 319.5, 239.5, 640, 480};
  std::vector<Hypothesis> truth{{1, {Eigen::Matrix3d::Identity(), {-0.08, 0, 0.6}}, 1},
                                {2, {Eigen::Matrix3d::Identity(), {0.05, 0.02, 0.7}}, 1},
                                {3, {Eigen::Matrix3d::Identity(), {0.0, -0.06, 0.65}}, 1}};
  CpuRenderer cpu(lib_);
  auto full = cpu.render_full(cam, truth);
  ASSERT_TRUE(full.ok()) << full.message();
  Frame f;
  f.camera = cam;
  f.depth = full->depth;
  f.color = ColorImage(cam.width, cam.height, Rgb8{90, 90, 90});
  for (size_t i = 0; i < f.color.data.size(); ++i)
    if (full->color.data[i].a) f.color.data[i] = {full->color.data[i].r, full->color.data[i].g, full->color.data[i].b};
  for (size_t i = 0; i < f.depth.data.size(); ++i) {
    if (f.depth.data[i] == 0) f.depth.data[i] = 0.9f;  // a wall behind
    if (i % 97 == 0) f.depth.data[i] = 0;            // holes
  }
  auto obs = prepare_observed(f);
  ASSERT_TRUE(obs.ok()) << obs.message();
  std::mt19937 rng(7);
  std::vector<Hypothesis> hyps = truth;
  for (int i = 0; i < 30; ++i) {
    Hypothesis h = truth[i % 3];
    h.T_cam_model = perturb(h.T_cam_model, rng, 20, 0.03);
    hyps.push_back(h);
  }
  hyps.push_back({4, truth[0].T_cam_model, 1});
  hyps.push_back({5, truth[0].T_cam_model, 1});
  compare(*obs, hyps);
  // Both sides of the hue agreement were compared.
  EXPECT_GT(agree_px_, 0);
  EXPECT_LT(agree_px_, hue_px_);
}

TEST_F(GpuScorerTest, GpuBackendVerifiesLikeTheCpuBackend) {
  auto lmo = test::load_lmo_can();
  ASSERT_TRUE(lmo.ok()) << lmo.message();
  Model* can = &lmo->can;
  const Frame* frame = &lmo->frame;
  ASSERT_TRUE(lib_.add(*can).ok());
  const Pose gt_pose = lmo->gt;
  std::mt19937 rng(3);
  std::vector<Hypothesis> hyps{{5, gt_pose, 1.0}};
  for (int i = 0; i < 10; ++i) hyps.push_back({5, perturb(gt_pose, rng, 25, 0.03), 0.5});
  auto gpu = make_gpu_backend(*ctx_, lib_, {}, {});
  ASSERT_TRUE(gpu.ok()) << gpu.message();
  auto cpu = make_cpu_backend(lib_, {}, {});
  auto rg = verify_hypotheses(**gpu, *frame, hyps, {});
  auto rc = verify_hypotheses(*cpu, *frame, hyps, {});
  ASSERT_TRUE(rg.ok()) << rg.message();
  ASSERT_TRUE(rc.ok()) << rc.message();
  ASSERT_EQ(rg->size(), rc->size());
  int agree = 0, accepted = 0;
  for (const auto& g : *rg)
    for (const auto& c : *rc)
      if (g.index == c.index) {
        agree += g.verdict.accepted == c.verdict.accepted;
        accepted += g.verdict.accepted;
        // Rendering differs from the CPU reference only on silhouette pixels.
        EXPECT_NEAR(g.verdict.inlier_fraction, c.verdict.inlier_fraction, 0.02) << "hypothesis " << g.index;
      }
  EXPECT_EQ(agree, static_cast<int>(hyps.size()));
  EXPECT_GE(accepted, 1);
  gpu->reset();
}

// Scoring every second pixel keeps the verdicts of the real LM-O cases: the ground truth accepted, the can
// turned by 20 degrees or shifted by 2 cm rejected, on both backends.
TEST_F(GpuScorerTest, PixelStrideTwoKeepsTheLmoVerdicts) {
  auto lmo = test::load_lmo_can();
  ASSERT_TRUE(lmo.ok()) << lmo.message();
  Model* can = &lmo->can;
  const Frame* frame = &lmo->frame;
  ASSERT_TRUE(lib_.add(*can).ok());
  const Pose gt_pose = lmo->gt;
  const Eigen::Vector3d c = gt_pose * can->obb.center;
  std::vector<Hypothesis> hyps{{5, gt_pose, 1.0}};
  for (int a = 0; a < 3; ++a) {
    const Eigen::Vector3d axis = Eigen::Vector3d::Unit(a);
    Pose p = gt_pose;  // turned about the object's centre
    const Eigen::Matrix3d R = Eigen::AngleAxisd(20 * M_PI / 180, axis).toRotationMatrix();
    p.R = R * gt_pose.R;
    p.t = R * (gt_pose.t - c) + c;
    hyps.push_back({5, p, 0.5});
  }
  for (const Eigen::Vector3d& d : {Eigen::Vector3d(0.02, 0, 0), Eigen::Vector3d(0, 0.02, 0)}) {
    Pose p = gt_pose;
    p.t += d;
    hyps.push_back({5, p, 0.5});
  }
  VerifyParams strided, every;  // evidence compared between the grids: every hypothesis scored on its grid
  strided.pixel_stride = 2;
  strided.cascade.enabled = every.cascade.enabled = false;
  auto gpu = make_gpu_backend(*ctx_, lib_, {}, strided.evidence);
  ASSERT_TRUE(gpu.ok()) << gpu.message();
  auto cpu = make_cpu_backend(lib_, {}, strided.evidence);
  for (EvidenceBackend* b : {gpu->get(), cpu.get()}) {
    auto full = verify_hypotheses(*b, *frame, hyps, every);
    auto half = verify_hypotheses(*b, *frame, hyps, strided);
    ASSERT_TRUE(full.ok()) << full.message();
    ASSERT_TRUE(half.ok()) << half.message();
    for (const auto& r : *half) {
      EXPECT_EQ(r.verdict.accepted, r.index == 0) << "hypothesis " << r.index << ": " << r.verdict.detail;
      for (const auto& f : *full)
        if (f.index == r.index) {
          EXPECT_EQ(f.verdict.accepted, r.verdict.accepted);
          EXPECT_NEAR(f.verdict.conflict_fraction, r.verdict.conflict_fraction, 0.03) << "hypothesis " << r.index;
          // About a quarter of the pixels are scored.
          EXPECT_NEAR(static_cast<double>(r.evidence.rendered_px) / f.evidence.rendered_px, 0.25, 0.03);
        }
    }
  }
  gpu->reset();
}

/// A 101 x 77 frame whose depth and colour vary with the pixel; with holes, where `depth` gives 0.
template <class Depth>
Frame pixel_frame(Depth depth) {
  Frame f;
  f.camera = {500, 510, 301.3, 222.7, 101, 77};
  f.depth = DepthImage(101, 77);
  f.color = ColorImage(101, 77);
  for (int v = 0; v < 77; ++v)
    for (int u = 0; u < 101; ++u) {
      f.depth.at(u, v) = depth(u, v);
      f.color.at(u, v) = {static_cast<uint8_t>(u), static_cast<uint8_t>(v), 200};
    }
  return f;
}

TEST(ObservedFrame, SampledPixelIsTheFramePixelAtStrideTimesItsIndex) {
  const Frame f = pixel_frame([](int u, int v) { return 0.5f + 0.001f * u + 0.0001f * v; });
  auto o = prepare_observed(f, 3);
  ASSERT_TRUE(o.ok()) << o.message();
  EXPECT_EQ(o->camera.width, 34);
  EXPECT_EQ(o->camera.height, 26);
  for (int v = 0; v < 26; ++v)
    for (int u = 0; u < 34; ++u) {
      EXPECT_EQ(o->depth.at(u, v), f.depth.at(3 * u, 3 * v));
      EXPECT_EQ(o->hsv.at(u, v), hsv8(f.color.at(3 * u, 3 * v)));
    }
  // A point projecting to frame pixel (3u, 3v) projects to (u, v) on the sampled grid.
  const Eigen::Vector3d p((30 - f.camera.cx) / f.camera.fx, (60 - f.camera.cy) / f.camera.fy, 1.0);
  EXPECT_NEAR(o->camera.fx * p.x() + o->camera.cx, 10.0, 1e-9);
  EXPECT_NEAR(o->camera.fy * p.y() + o->camera.cy, 20.0, 1e-9);
  EXPECT_FALSE(prepare_observed(f, 0).ok());
  auto bad = prepare_observed(f, 9);
  ASSERT_FALSE(bad.ok());
  EXPECT_THAT(bad.message(), ::testing::HasSubstr("stride"));
}

TEST(ObservedGrids, PreparesEachStrideOnceAsPrepareObservedWouldAndOnlyForItsFrame) {
  const Frame f =  // holes, some of them explained
      pixel_frame([](int u, int v) { return (u / 7 + v / 5) % 4 == 0 ? 0.0f : 0.5f + 0.001f * u; });
  ObservedGrids grids;
  for (int stride : {1, 2, 4}) {
    auto a = grids.get(f, stride, {});
    ASSERT_TRUE(a.ok()) << a.message();
    auto b = grids.get(f, stride, {});
    ASSERT_TRUE(b.ok());
    EXPECT_EQ(*a, *b) << "prepared once";
    auto fresh = prepare_observed(f, stride, {});
    ASSERT_TRUE(fresh.ok());
    EXPECT_EQ((*a)->camera.width, fresh->camera.width);
    EXPECT_EQ((*a)->depth.data, fresh->depth.data) << stride;
    EXPECT_EQ((*a)->hsv.data, fresh->hsv.data) << stride;
  }
  EXPECT_EQ(grids.prepared(), 3u);
  auto bad = grids.get(f, 9, {});
  ASSERT_FALSE(bad.ok());
  EXPECT_THAT(bad.message(), ::testing::HasSubstr("stride"));
  const Frame other = f;
  auto wrong = grids.get(other, 1, {});
  ASSERT_FALSE(wrong.ok());
  EXPECT_THAT(wrong.message(), ::testing::HasSubstr("another frame"));
}

TEST_F(GpuScorerTest, RejectsAnObservedFrameOfTheWrongSize) {
  ASSERT_TRUE(lib_.add(test::make_box(1, 0.05, 0.05, 0.05)).ok());
  auto s = GpuScorer::create(*ctx_, lib_);
  ASSERT_TRUE(s.ok()) << s.message();
  ObservedFrame obs;
  obs.camera = {600, 600, 319.5, 239.5, 640, 480};
  obs.depth = DepthImage(320, 240);
  auto r = (*s)->score(obs, {{1, {Eigen::Matrix3d::Identity(), {0, 0, 0.5}}, 1}});
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.message(), ::testing::HasSubstr("320x240"));
}

}  // namespace
}  // namespace hvs
