// The cascade of verify/cascade.hpp: its levels, its margin, and the margin's bound on the real frames.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "render/observed.hpp"
#include "render/vk_context.hpp"
#include "tests/support/bop_scene.hpp"
#include "verify/cascade.hpp"
#include "verify/gpu_backend.hpp"

namespace hvs {
namespace {

TEST(CascadeMargin, IsZStandardErrorsAtTheThresholdOrAtOneHalf) {
  EXPECT_NEAR(cascade_margin(0.18, true, 400, 4), 4 * std::sqrt(0.18 * 0.82 / 400), 1e-12);
  EXPECT_NEAR(cascade_margin(0.75, false, 100, 4), 4 * std::sqrt(0.75 * 0.25 / 100), 1e-12);
  // 1/2 lies on the accepting side: the largest variance there is 1/4.
  EXPECT_NEAR(cascade_margin(0.6, true, 100, 4), 4 * 0.5 / 10, 1e-12);
  EXPECT_NEAR(cascade_margin(0.3, false, 100, 4), 4 * 0.5 / 10, 1e-12);
  EXPECT_GT(cascade_margin(0.18, true, 0, 4), 1.0);
  EXPECT_LT(cascade_margin(0.18, true, 10000, 4), cascade_margin(0.18, true, 100, 4));
}

TEST(CascadeParams, ValidateNamesTheField) {
  VerifyParams p;
  EXPECT_TRUE(p.validate());
  p.cascade.first_samples = 4;
  EXPECT_EQ(p.validate().message(), "VerifyParams: cascade.first_samples must be in [16, 16777216] (got 4)");
  p = {};
  p.cascade.z = std::nan("");
  EXPECT_NE(p.validate().message().find("cascade.z must be in [0, 100]"), std::string::npos);
}

TEST(CascadeStride, BoundsTheSamplesAndEndsAtThePixelStride) {
  const CascadeParams c;  // 1024 samples at the first level
  EXPECT_EQ(cascade_stride(20000, 0, 1, c), 5);  // 20000 / 25 = 800 samples
  EXPECT_EQ(cascade_stride(20000, 1, 1, c), 3);  // budget 4096
  EXPECT_EQ(cascade_stride(20000, 2, 1, c), 2);
  EXPECT_EQ(cascade_stride(20000, 3, 1, c), 0);  // full resolution next
  EXPECT_EQ(cascade_stride(20000, 1, 3, c), 0);  // not coarser than the pixel stride
  EXPECT_EQ(cascade_stride(900, 0, 1, c), 0);    // a small tile has no coarse level
  EXPECT_EQ(cascade_stride(640 * 480, 0, 1, c), kMaxPixelStride);
  EXPECT_EQ(cascade_stride(0, 0, 1, c), 0);
}

HypothesisEvidence evidence(uint32_t inliers, uint32_t conflicts, uint32_t holes) {
  HypothesisEvidence e;
  e.inlier_px = inliers, e.conflict_px = conflicts, e.no_depth_px = holes;
  e.rendered_px = inliers + conflicts + holes;
  e.photometric = false;
  e.score_sum = inliers;
  return e;
}

TEST(CascadeRejection, OnlyBeyondTheThresholdByTheMargin) {
  VerifyParams p;  // conflicts <= 0.18, inliers >= 0.75, z = 4, 64 samples at least
  // 400 measured samples with 22 % conflicts: beyond 0.18, but within the margin 4 sqrt(0.18 0.82 / 400) = 0.077.
  EXPECT_FALSE(coarse_rejection(evidence(312, 88, 0), 4, p));
  // The same fraction rejects without the margin: this is the test that fails when the margin is removed.
  VerifyParams no_margin = p;
  no_margin.cascade.z = 0;
  auto v = coarse_rejection(evidence(312, 88, 0), 4, no_margin);
  ASSERT_TRUE(v);
  EXPECT_EQ(v->reason, RejectReason::TooManyConflicts);
  // 30 % conflicts is beyond the margin too.
  v = coarse_rejection(evidence(280, 120, 0), 4, p);
  ASSERT_TRUE(v);
  EXPECT_EQ(v->reason, RejectReason::TooManyConflicts);
  EXPECT_NE(v->detail.find("coarse (stride 4, 400 samples)"), std::string::npos) << v->detail;
  // Inliers: 0.70 of 400 visible is within 4 sqrt(0.75 0.25 / 400) = 0.087 of 0.75; 0.60 is not.
  EXPECT_FALSE(coarse_rejection(evidence(280, 0, 120), 4, p));
  v = coarse_rejection(evidence(240, 0, 160), 4, p);
  ASSERT_TRUE(v);
  EXPECT_EQ(v->reason, RejectReason::TooFewInliers);
  // Too few samples: never rejected coarsely, however bad.
  EXPECT_FALSE(coarse_rejection(evidence(10, 40, 0), 4, p));
}

TEST(CascadeRejection, NeverOnTheHue) {
  // Coarse levels draw coarser levels of detail, whose vertex colours are averages (cascade.hpp): hue is judged at
  // full resolution only.
  VerifyParams p;
  HypothesisEvidence e = evidence(1000, 0, 0);
  e.photometric = true;
  e.hue_px = 1000;
  e.hue_sum = 100;  // consistency 0.1
  EXPECT_FALSE(coarse_rejection(e, 4, p));
  EXPECT_EQ(judge(e, p).reason, RejectReason::HueMismatch);  // what the full level says of the same counts
  // Nor on the hue agreement: a near hue (consistency 0.84) that agrees nowhere.
  e.hue_sum = 840;
  e.hue_agree_px = 0;
  EXPECT_FALSE(coarse_rejection(e, 4, p));
  EXPECT_EQ(judge(e, p).reason, RejectReason::HueMismatch);
}

/// The coarse and full evidence of hypotheses around the ground truth of a real frame, per coarse level.
struct Measured {
  int hypotheses = 0, fractions = 0, beyond_bound = 0;
  int accepted = 0, accepted_rejected = 0, accepted_rejected_without_margin = 0, rejected_coarsely = 0;
  double worst = 0;      // largest error towards rejection where the full level accepts, in sqrt(v(t) / n)
  double worst_any = 0;  // largest |coarse - full| in sqrt(v(t) / n), wherever the full level stands
};

/// `full_backend` scores the full level and `coarse_backend` the coarse ones; the CPU reference where null.
Measured measure(const test::Scene& scene, int per_object, unsigned seed, EvidenceBackend* full_backend = nullptr,
                 EvidenceBackend* coarse_backend = nullptr) {
  Measured out;
  VerifyParams params;
  params.cascade.enabled = false;
  auto cpu = make_cpu_backend(scene.lib, {}, params.evidence);
  EvidenceBackend* backend = full_backend ? full_backend : cpu.get();
  EvidenceBackend* coarse_scorer = coarse_backend ? coarse_backend : cpu.get();
  std::vector<Hypothesis> hyps;
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0, 1);
  std::uniform_real_distribution<double> u(0, 1);
  for (const BopGtEntry& e : scene.gt)
    for (int k = 0; k < per_object; ++k) {
      // Half of them close to the truth (within 8 degrees / 6 mm): the ones near the thresholds.
      const double deg = k % 2 ? 30 : 8, mm = k % 2 ? 15 : 6;
      Pose p = e.T_cam_model;
      const Eigen::Vector3d axis = Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized();
      p.R = Eigen::AngleAxisd(deg * M_PI / 180 * u(rng), axis).toRotationMatrix() * p.R;
      p.t += Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized() * (mm * 1e-3 * u(rng));
      hyps.push_back({e.obj_id, p, 1.0});
    }
  out.hypotheses = static_cast<int>(hyps.size());
  auto full_obs = prepare_observed(scene.frame, 1, params.evidence.holes);
  EXPECT_TRUE(full_obs);
  auto full = backend->score(*full_obs, hyps);
  EXPECT_TRUE(full);
  if (!full_obs || !full) return out;
  VerifyParams no_margin = params;
  no_margin.cascade.z = 0;
  for (size_t i = 0; i < hyps.size(); ++i) {
    const HypothesisEvidence& f = (*full)[i];
    const bool accepted = judge(f, params).accepted;
    out.accepted += accepted;
    const auto roi = backend->tile_roi(scene.frame.camera, hyps[i]);
    if (!roi) continue;
    bool rejected = false, rejected_without_margin = false;
    for (int level = 0;; ++level) {
      const int s = cascade_stride(roi->area(), level, 1, params.cascade);
      if (s == 0) break;
      auto obs = prepare_observed(scene.frame, s, params.evidence.holes);
      auto coarse = coarse_scorer->score(*obs, {hyps[i]});
      EXPECT_TRUE(coarse);
      if (!coarse) return out;
      const HypothesisEvidence& c = (*coarse)[0];
      rejected |= coarse_rejection(c, s, params).has_value();
      rejected_without_margin |= coarse_rejection(c, s, no_margin).has_value();
      // The bound of the header on each fraction with enough samples, where the full level accepts on it: the
      // error towards the rejecting side, in units of sqrt(v(t) / n) (the margin is z of them).
      auto check = [&](double cf, uint32_t n, double p, double t, bool upper) {
        if (n < params.cascade.min_samples) return;
        ++out.fractions;
        const double unit = cascade_margin(t, upper, n, 1.0);
        const double err = (upper ? cf - p : p - cf) / unit;
        out.worst_any = std::max(out.worst_any, std::abs(cf - p) / unit);
        if (upper ? p > t : p < t) return;  // the full level rejects on it: any coarse value is right
        out.worst = std::max(out.worst, err);
        out.beyond_bound += err > params.cascade.z;
      };
      if (f.measured_px() > 0)
        check(static_cast<double>(c.conflict_px) / std::max(1u, c.measured_px()), c.measured_px(),
              static_cast<double>(f.conflict_px) / f.measured_px(), params.max_conflict_fraction, true);
      if (f.visible_px() > 0)
        check(static_cast<double>(c.inlier_px) / std::max(1u, c.visible_px()), c.visible_px(),
              static_cast<double>(f.inlier_px) / f.visible_px(), params.min_inlier_fraction, false);
    }
    out.rejected_coarsely += rejected;
    if (accepted) {
      out.accepted_rejected += rejected;
      out.accepted_rejected_without_margin += rejected_without_margin;
    }
  }
  return out;
}

void expect_bound(const Measured& m, const std::string& what) {
  testing::Test::RecordProperty(what + "_worst_standard_errors", std::to_string(m.worst));
  std::printf("%s: %d hypotheses, %d accepted, %d rejected coarsely; %d coarse fractions, worst error towards "
              "rejection %.2f (any direction, anywhere: %.2f) standard errors at the threshold, %d beyond z; "
              "accepted ones rejected coarsely: %d with the margin, %d without\n",
              what.c_str(), m.hypotheses, m.accepted, m.rejected_coarsely, m.fractions, m.worst, m.worst_any,
              m.beyond_bound,
              m.accepted_rejected, m.accepted_rejected_without_margin);
  EXPECT_GT(m.fractions, 100) << what;
  EXPECT_EQ(m.beyond_bound, 0) << what << ": worst " << m.worst;
  EXPECT_EQ(m.accepted_rejected, 0) << what;
  EXPECT_GT(m.accepted, 0) << what;
  EXPECT_GT(m.rejected_coarsely, 0) << what;
}

TEST(CascadeBoundOnRealFrames, LmoCan) {
  auto scene = test::Scene::load("bop_lmo_sample", 2, 3);
  expect_bound(measure(*scene, 200, 1), "lmo");
}

TEST(CascadeBoundOnRealFrames, YcbvFrames) {
  for (int f : {1, 2}) {
    auto scene = test::Scene::load("ycbv_sample", f, f);
    expect_bound(measure(*scene, 40, 10 + f), "ycbv_" + std::to_string(f));
  }
}

// On a software Vulkan device (lavapipe, as here) the GPU backend hands the coarse levels to the CPU reference
// (CoarseBackend::Auto), whose raster differs from Vulkan's on silhouette pixels: the bound holds between the two,
// and between Vulkan's own coarse and full levels (CoarseBackend::Device).
TEST(CascadeBoundOnRealFrames, VulkanFullLevelWithCpuOrVulkanCoarseLevels) {
  auto ctx = vk::Context::create();
  ASSERT_TRUE(ctx.ok()) << ctx.message();
  auto lmo = test::Scene::load("bop_lmo_sample", 2, 3);
  auto ycbv = test::Scene::load("ycbv_sample", 2, 2);
  for (const test::Scene* scene : {&*lmo, &*ycbv}) {
    const bool is_lmo = scene == &*lmo;
    auto gpu = make_gpu_backend(**ctx, scene->lib, {}, {});
    ASSERT_TRUE(gpu.ok()) << gpu.message();
    EvidenceBackend& automatic = (*gpu)->coarse_backend(CoarseBackend::Auto);
    EXPECT_EQ(&(*gpu)->coarse_backend(CoarseBackend::Device), gpu->get());
    EXPECT_EQ(&(*gpu)->coarse_backend(CoarseBackend::Cpu), &automatic) << "one CPU reference, made once";
    if ((*ctx)->info().type == VK_PHYSICAL_DEVICE_TYPE_CPU) EXPECT_NE(&automatic, gpu->get());
    else EXPECT_EQ(&automatic, gpu->get()) << "a hardware GPU scores every level";
    const std::string name = is_lmo ? "lmo" : "ycbv_2";
    expect_bound(measure(*scene, is_lmo ? 100 : 30, 21, gpu->get(), &automatic), name + "_vulkan_auto");
    expect_bound(measure(*scene, is_lmo ? 100 : 30, 22, gpu->get(), gpu->get()), name + "_vulkan_device");
  }
}

TEST(CascadeBoundOnRealFrames, WithoutTheMarginTrueHypothesesWouldBeRejected) {
  // The margin is needed: on these frames some hypotheses the full level accepts have a coarse fraction on the
  // wrong side of the threshold.
  int without = 0;
  auto lmo = test::Scene::load("bop_lmo_sample", 2, 3);
  without += measure(*lmo, 200, 1).accepted_rejected_without_margin;
  for (int f : {1, 2}) {
    auto scene = test::Scene::load("ycbv_sample", f, f);
    without += measure(*scene, 40, 10 + f).accepted_rejected_without_margin;
  }
  EXPECT_GT(without, 0);
}

}  // namespace
}  // namespace hvs
