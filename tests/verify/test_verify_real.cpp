// Verdicts on real data with the CPU backend and VerifyParams{} (the defaults were chosen on these frames, see
// verify/verdict.hpp): LM-O scene 2 image 3 (the can, obj 5) and two YCB-Video frames (7 instances). Ground
// truth is accepted; the same models turned, shifted, floating in front, or replaced by another shape are
// rejected for the expected reason; a hypothesis hidden behind another object is not rejected for being hidden.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>

#include "render/cpu_renderer.hpp"
#include "tests/support/bop_scene.hpp"
#include "verify/verifier.hpp"

namespace hvs {
namespace {

using test::along_ray;
using test::data;
using test::Scene;
using test::shifted;
using test::turned;

void print(const std::string& what, const HypothesisResult& r) {
  const HypothesisEvidence& e = r.evidence;
  std::printf("  %-26s %-20s px %6u occl %.2f inliers %.3f conflicts %.3f hue %6.3f agree %6.3f score %.3f\n",
              what.c_str(), reason_name(r.verdict.reason), e.rendered_px,
              e.rendered_px ? double(e.occluded_px) / e.rendered_px : 0,
              r.verdict.inlier_fraction, r.verdict.conflict_fraction, r.verdict.hue_consistency,
              r.verdict.hue_agreement, r.verdict.score);
}

// ---------------------------------------------------------------------------------------------------- LM-O

class LmoCan : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { scene_ = Scene::load("bop_lmo_sample", 2, 3).release(); }
  static void TearDownTestSuite() { delete scene_; }
  static const Pose& gt() { return scene_->gt.at(0).T_cam_model; }
  static Eigen::Vector3d centre() { return scene_->models.at(5).obb.center; }
  static Scene* scene_;
};
Scene* LmoCan::scene_ = nullptr;

TEST_F(LmoCan, GroundTruthIsAccepted) {
  ASSERT_EQ(scene_->gt.size(), 1u);
  ASSERT_EQ(scene_->gt[0].obj_id, 5);
  const auto r = scene_->verify({Hypothesis{5, gt(), 1}});
  print("LM-O can GT", r[0]);
  EXPECT_TRUE(r[0].verdict.accepted) << r[0].verdict.detail;
  EXPECT_EQ(r[0].verdict.reason, RejectReason::None);
  EXPECT_TRUE(r[0].evidence.photometric);
  EXPECT_GT(r[0].evidence.rendered_px, 4000u);
}

TEST_F(LmoCan, TurnedShiftedOrFloatingPosesAreRejectedForTheirConflicts) {
  // Each perturbed pose puts part of the can where the sensor sees a surface behind it (the table, the wall):
  // the hypothesis would hide it, so the reason is TooManyConflicts.
  struct Case {
    std::string name;
    Pose pose;
  };
  std::vector<Case> cases;
  const char* axes = "xyz";
  for (int a = 0; a < 3; ++a) {
    cases.push_back({std::string("turned 20 about camera ") + axes[a],
                     turned(gt(), centre(), Eigen::Vector3d::Unit(a), 20)});
    cases.push_back({std::string("turned 20 about model ") + axes[a], turned(gt(), centre(), gt().R.col(a), 20)});
  }
  for (int a = 0; a < 2; ++a)
    for (double s : {-0.02, 0.02})
      cases.push_back({std::string("shifted ") + (s > 0 ? "+" : "-") + "2 cm along " + axes[a],
                       shifted(gt(), Eigen::Vector3d::Unit(a) * s)});
  cases.push_back({"10 cm toward the camera", along_ray(gt(), centre(), -0.10)});
  std::vector<Hypothesis> hyps;
  for (const Case& c : cases) hyps.push_back({5, c.pose, 1});
  const auto r = scene_->verify(hyps);
  for (size_t i = 0; i < cases.size(); ++i) {
    SCOPED_TRACE(cases[i].name);
    print(cases[i].name, r[i]);
    EXPECT_FALSE(r[i].verdict.accepted);
    EXPECT_EQ(r[i].verdict.reason, RejectReason::TooManyConflicts) << r[i].verdict.detail;
  }
  EXPECT_GT(r.back().verdict.conflict_fraction, 0.9);  // floating in front: nearly everything conflicts
}

/// A closed box with the half extents and the placement of `obb`.
Model box_like(int id, const OrientedBox& obb) {
  Model m;
  m.id = id;
  for (int a = 0; a < 3; ++a)
    for (int sign : {-1, 1}) {
      const int b = (a + 1) % 3, c = (a + 2) % 3;
      const uint32_t first = static_cast<uint32_t>(m.positions.size());
      for (const auto& k : {std::array<int, 2>{-1, -1}, {1, -1}, {1, 1}, {-1, 1}}) {
        Eigen::Vector3d s;
        s[a] = sign, s[b] = k[0] * sign, s[c] = k[1];
        m.positions.push_back((obb.center + obb.axes * s.cwiseProduct(obb.half_extents)).cast<float>());
        m.colors.push_back({200, 200, 200, 255});
      }
      for (uint32_t k : {0u, 1u, 2u, 0u, 2u, 3u}) m.indices.push_back(first + k);
    }
  EXPECT_TRUE(finalize_model(m, "box").ok());
  return m;
}

TEST_F(LmoCan, ADifferentShapeAtTheCansPoseIsRejected) {
  // The Stanford bunny (metres, no colour), centred on the can's centre, and a box the size of the can's OBB.
  auto bunny = load_ply(data("stanford_bunny_ply/bun_zipper_res3_teaser.ply"), {.id = 100});
  ASSERT_TRUE(bunny.ok()) << bunny.message();
  Model box = box_like(101, scene_->models.at(5).obb);
  RenderModelLibrary lib;
  ASSERT_TRUE(lib.add(*bunny).ok());
  ASSERT_TRUE(lib.add(box).ok());
  ASSERT_TRUE(lib.add(scene_->models.at(5)).ok());
  // Bunny pose: the can's rotation, its centre moved onto the can's centre.
  const Pose bunny_pose{gt().R, gt() * centre() - gt().R * bunny->obb.center};
  const VerifyParams params;
  auto backend = make_cpu_backend(lib, RenderParams{}, params.evidence);
  auto res = verify_hypotheses(*backend, scene_->frame,
                               {Hypothesis{100, bunny_pose, 1}, Hypothesis{101, gt(), 1}, Hypothesis{5, gt(), 1}},
                               params);
  ASSERT_TRUE(res.ok()) << res.message();
  std::map<int, HypothesisResult> by_index;
  for (auto& h : *res) by_index[h.index] = h;
  print("bunny at the can's pose", by_index[0]);
  print("box of the can's size", by_index[1]);
  EXPECT_FALSE(by_index[0].evidence.photometric);  // the bunny has no colour: depth alone
  EXPECT_EQ(by_index[0].verdict.reason, RejectReason::TooManyConflicts) << by_index[0].verdict.detail;
  EXPECT_EQ(by_index[1].verdict.reason, RejectReason::TooManyConflicts) << by_index[1].verdict.detail;
  // Sorted: the accepted can first.
  EXPECT_EQ(res->front().index, 2);
  EXPECT_TRUE(res->front().verdict.accepted);
}

// ---------------------------------------------------------------------------------------------------- YCB-V

class Ycbv : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    scenes_ = new std::vector<std::unique_ptr<Scene>>;
    scenes_->push_back(Scene::load("ycbv_sample", 1, 1));
    scenes_->push_back(Scene::load("ycbv_sample", 2, 2));
  }
  static void TearDownTestSuite() { delete scenes_; }
  static std::vector<std::unique_ptr<Scene>>* scenes_;
};
std::vector<std::unique_ptr<Scene>>* Ycbv::scenes_ = nullptr;

TEST_F(Ycbv, EveryGroundTruthPoseIsAccepted) {
  int instances = 0;
  for (const auto& scene : *scenes_) {
    std::vector<Hypothesis> hyps;
    for (const BopGtEntry& g : scene->gt) hyps.push_back({g.obj_id, g.T_cam_model, 1});
    const auto r = scene->verify(hyps);
    for (size_t i = 0; i < hyps.size(); ++i) {
      const int obj = hyps[i].model_id;
      SCOPED_TRACE("obj " + std::to_string(obj));
      print("YCB-V GT obj " + std::to_string(obj), r[i]);
      EXPECT_TRUE(r[i].verdict.accepted) << r[i].verdict.detail;
      // obj 11 (pitcher) and 14 (mug) come without colours: judged on depth alone.
      EXPECT_EQ(r[i].evidence.photometric, obj != 11 && obj != 14);
      if (!r[i].evidence.photometric) {
        EXPECT_EQ(r[i].evidence.hue_px + r[i].evidence.gray_px, 0u);
      }
      ++instances;
    }
  }
  EXPECT_EQ(instances, 7);
}

TEST_F(Ycbv, PosesTurnedBy30DegreesOrMovedBy3CmAreRejected) {
  // Turns about the camera and the model axes through the object centre, skipping axes within 35 degrees of a
  // symmetry axis (the model z of the master chef can 1, the mug 14 and the pitcher 11, whose jug bodies are
  // round: turning them about it moves only the handle, which depth alone does not see reliably); moves of 3 cm
  // sideways (camera x, y) and toward the camera.
  int rejected = 0, cases = 0;
  for (const auto& scene : *scenes_) {
    for (const BopGtEntry& g : scene->gt) {
      const Pose& T = g.T_cam_model;
      const Eigen::Vector3d c = scene->models.at(g.obj_id).obb.center;
      const bool round = g.obj_id == 1 || g.obj_id == 14 || g.obj_id == 11;
      std::vector<std::string> names;
      std::vector<Hypothesis> hyps;
      for (int frame = 0; frame < 2; ++frame)
        for (int a = 0; a < 3; ++a) {
          const Eigen::Vector3d axis = frame == 0 ? Eigen::Vector3d(Eigen::Vector3d::Unit(a)) : Eigen::Vector3d(T.R.col(a));
          if (round && std::abs(axis.dot(T.R.col(2))) > std::cos(35 * M_PI / 180)) continue;
          names.push_back(std::string("turned 30 about ") + (frame == 0 ? "camera " : "model ") + "xyz"[a]);
          hyps.push_back({g.obj_id, turned(T, c, axis, 30), 1});
        }
      for (int a = 0; a < 2; ++a)
        for (double s : {-0.03, 0.03}) {
          names.push_back(std::string("moved ") + (s > 0 ? "+" : "-") + "3 cm along " + "xy"[a]);
          hyps.push_back({g.obj_id, shifted(T, Eigen::Vector3d::Unit(a) * s), 1});
        }
      names.push_back("moved 3 cm toward the camera");
      hyps.push_back({g.obj_id, along_ray(T, c, -0.03), 1});
      const auto r = scene->verify(hyps);
      for (size_t i = 0; i < hyps.size(); ++i) {
        SCOPED_TRACE("obj " + std::to_string(g.obj_id) + " " + names[i]);
        print("obj " + std::to_string(g.obj_id) + " " + names[i], r[i]);
        EXPECT_FALSE(r[i].verdict.accepted);
        EXPECT_THAT(r[i].verdict.reason,
                    ::testing::AnyOf(RejectReason::TooManyConflicts, RejectReason::TooFewInliers))
            << r[i].verdict.detail;
        rejected += !r[i].verdict.accepted;
        ++cases;
      }
    }
  }
  std::printf("  %d of %d perturbed YCB-V poses rejected\n", rejected, cases);
}

TEST_F(Ycbv, AHypothesisHiddenBehindAnotherObjectIsNotRejectedForBeingHidden) {
  // Frame 2: put the real pitcher (obj 11, its mesh at a pose 12 cm in front of the sugar box, obj 3) between the
  // camera and the sugar box, i.e. paint its depth and colour into the frame where it is nearer.
  Scene& scene = *(*scenes_)[1];
  const BopGtEntry* sugar = nullptr;
  for (const BopGtEntry& g : scene.gt)
    if (g.obj_id == 3) sugar = &g;
  ASSERT_NE(sugar, nullptr);
  const Pose& T = sugar->T_cam_model;
  const Eigen::Vector3d c = T * scene.models.at(3).obb.center;
  const Pose occluder{Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitX()).toRotationMatrix(),
                      c - c.normalized() * 0.12 + Eigen::Vector3d(0.03, 0, 0)};
  auto full = CpuRenderer(scene.lib).render_full(scene.frame.camera, {Hypothesis{11, occluder, 1}});
  ASSERT_TRUE(full.ok());
  Frame occluded = scene.frame;
  for (size_t i = 0; i < occluded.depth.data.size(); ++i) {
    const float d = full->depth.data[i];
    if (d == 0 || (occluded.depth.data[i] != 0 && occluded.depth.data[i] < d)) continue;
    occluded.depth.data[i] = d;
    occluded.color.data[i] = {full->color.data[i].r, full->color.data[i].g, full->color.data[i].b};
  }
  const auto r = scene.verify({Hypothesis{3, T, 1}}, &occluded);
  print("sugar box GT behind the pitcher", r[0]);
  const HypothesisEvidence& e = r[0].evidence;
  EXPECT_GT(e.occluded_px, e.rendered_px / 2) << "the occluder should hide most of the box";
  EXPECT_TRUE(r[0].verdict.accepted) << r[0].verdict.detail;

  // The real occlusion in frame 1: the mug (obj 14) is partly hidden, and accepted.
  const Scene& f1 = *(*scenes_)[0];
  for (const BopGtEntry& g : f1.gt) {
    if (g.obj_id != 14) continue;
    const auto m = f1.verify({Hypothesis{14, g.T_cam_model, 1}});
    print("mug GT, partly hidden", m[0]);
    EXPECT_GT(m[0].evidence.occluded_px, m[0].evidence.rendered_px / 10);
    EXPECT_TRUE(m[0].verdict.accepted) << m[0].verdict.detail;
  }
}

/// `c` with its hue turned by `deg` degrees (HSV: saturation and value kept).
Rgba8 hue_turned(Rgba8 c, double deg) {
  const double r = c.r / 255.0, g = c.g / 255.0, b = c.b / 255.0;
  const double mx = std::max({r, g, b}), mn = std::min({r, g, b}), d = mx - mn;
  if (d <= 0) return c;
  double h = mx == r ? std::fmod((g - b) / d + 6, 6) : mx == g ? (b - r) / d + 2 : (r - g) / d + 4;
  h = std::fmod(h + deg / 60 + 6, 6);
  const double x = d * (1 - std::abs(std::fmod(h, 2) - 1));
  const int sector = static_cast<int>(h);
  const std::array<double, 3> rgb = sector == 0 ? std::array<double, 3>{d, x, 0}
                                    : sector == 1 ? std::array<double, 3>{x, d, 0}
                                    : sector == 2 ? std::array<double, 3>{0, d, x}
                                    : sector == 3 ? std::array<double, 3>{0, x, d}
                                    : sector == 4 ? std::array<double, 3>{x, 0, d}
                                                  : std::array<double, 3>{d, 0, x};
  auto q = [&](double v) { return static_cast<uint8_t>(std::lround(std::clamp(v + mn, 0.0, 1.0) * 255)); };
  return {q(rgb[0]), q(rgb[1]), q(rgb[2]), c.a};
}

TEST_F(Ycbv, AModelWhoseColoursAreTurnedFromRedToOrangeIsAHueMismatch) {
  // Red and orange are 30 degrees apart in hue. Each photometric ground-truth object is verified at its pose with
  // its own model and with the model's colours turned by +30 and by -30 degrees. The models' own colours are off
  // the frame's by up to 45 degrees (the master chef can on frame 2, verify/verdict.hpp), so one of the two turns
  // may bring them nearer to the frame; the other, the one that agrees less, turns them away and must be rejected
  // as a hue mismatch, which the mean f_C alone (min_hue_agreement_over_chance 0) does not do.
  const VerifyParams params;
  VerifyParams mean_only = params;
  mean_only.min_hue_agreement_over_chance = 0;
  int objects = 0, mean_only_mismatches = 0;
  for (const auto& scene : *scenes_) {
    for (const BopGtEntry& g : scene->gt) {
      const Model& m = scene->models.at(g.obj_id);
      if (!m.has_photometric()) continue;
      SCOPED_TRACE("obj " + std::to_string(g.obj_id));
      RenderModelLibrary lib;
      ASSERT_TRUE(lib.add(m).ok());
      for (int k = 0; k < 2; ++k) {
        Model turned = m;
        turned.id = 1000 * (k + 1) + m.id;
        for (Rgba8& c : turned.colors) c = hue_turned(c, k ? 30 : -30);
        for (Rgba8& c : turned.texture.data) c = hue_turned(c, k ? 30 : -30);
        ASSERT_TRUE(lib.add(turned).ok());
      }
      const std::vector<Hypothesis> hyps = {{m.id, g.T_cam_model, 1}, {1000 + m.id, g.T_cam_model, 1},
                                            {2000 + m.id, g.T_cam_model, 1}};
      auto backend = make_cpu_backend(lib, RenderParams{}, params.evidence);
      auto run = [&](const VerifyParams& p) {
        std::vector<HypothesisResult> out(hyps.size());
        auto res = verify_hypotheses(*backend, scene->frame, hyps, p);
        EXPECT_TRUE(res.ok()) << res.message();
        if (res)
          for (HypothesisResult& h : *res) out.at(h.index) = std::move(h);
        return out;
      };
      const std::vector<HypothesisResult> r = run(params), mean = run(mean_only);
      print("obj " + std::to_string(m.id) + " GT", r[0]);
      print("  colours turned -30 deg", r[1]);
      print("  colours turned +30 deg", r[2]);
      EXPECT_TRUE(r[0].verdict.accepted) << r[0].verdict.detail;
      ASSERT_GE(r[1].verdict.hue_agreement, 0);
      ASSERT_GE(r[2].verdict.hue_agreement, 0);
      const int away = r[1].verdict.hue_agreement < r[2].verdict.hue_agreement ? 1 : 2;
      EXPECT_EQ(r[away].verdict.reason, RejectReason::HueMismatch) << r[away].verdict.detail;
      EXPECT_LT(r[away].verdict.hue_agreement, r[0].verdict.hue_agreement);
      mean_only_mismatches += mean[away].verdict.reason == RejectReason::HueMismatch;
      ++objects;
    }
  }
  EXPECT_EQ(objects, 5);  // frame 1: 8, 21; frame 2: 1, 3, 9 (the mug and the pitcher have no colour)
  std::printf("  the mean f_C alone rejects %d of the %d turned-away models as a hue mismatch\n", mean_only_mismatches,
              objects);
  EXPECT_LE(mean_only_mismatches, 2);
}

TEST_F(Ycbv, ErrorsNameTheHypothesisAndTheFrame) {
  const Scene& scene = *(*scenes_)[0];
  const VerifyParams params;
  auto backend = make_cpu_backend(scene.lib, RenderParams{}, params.evidence);
  auto r = verify_hypotheses(*backend, scene.frame, {Hypothesis{8, scene.gt[0].T_cam_model, 1}, Hypothesis{99, {}, 1}},
                             params);
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.message(), ::testing::HasSubstr("hypothesis 1"));
  Frame bad = scene.frame;
  bad.depth.width -= 1;
  r = verify_hypotheses(*backend, bad, {}, params);
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.message(), ::testing::HasSubstr("depth"));
  VerifyParams wrong;
  wrong.max_conflict_fraction = 2;
  r = verify_hypotheses(*backend, scene.frame, {}, wrong);
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.message(), ::testing::HasSubstr("max_conflict_fraction"));
  // An empty request is fine.
  r = verify_hypotheses(*backend, scene.frame, {}, params);
  ASSERT_TRUE(r.ok());
  EXPECT_TRUE(r->empty());
}

}  // namespace
}  // namespace hvs
