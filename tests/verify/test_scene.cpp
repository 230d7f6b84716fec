// Scene hypotheses (verify/scene.hpp, verify/search.hpp) with the CPU backend: the cell evaluation against the
// pixel-by-pixel reference, duplicates, interpenetration, pseudo-surfaces, hidden objects, the support plane,
// the searches against the exact optimum, and the four-object YCB-Video frame with decoys.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <random>

#include "render/cpu_renderer.hpp"
#include "tests/support/bop_scene.hpp"
#include "tests/support/test_models.hpp"
#include "verify/verifier.hpp"

namespace hvs {
namespace {

const Camera kCam{300, 300, 160, 120, 320, 240};

Pose at(double x, double y, double z, double yaw_deg = 0) {
  Pose p;
  p.R = Eigen::AngleAxisd(yaw_deg * M_PI / 180, Eigen::Vector3d::UnitY()).toRotationMatrix();
  p.t = {x, y, z};
  return p;
}

/// A synthetic scene: `truth` rendered over a grey wall at 0.9 m is the observed frame.
struct Synthetic {
  RenderModelLibrary lib;
  Frame frame;

  Synthetic() {
    for (const Model& m : {test::make_box(1, 0.05, 0.05, 0.05, {220, 120, 30, 255}),
                           test::make_box(2, 0.12, 0.04, 0.04, {40, 160, 60, 255}),
                           test::make_box(3, 0.07, 0.04, 0.04, {40, 160, 60, 255}),
                           test::make_quad(9, 1.0, {128, 128, 128, 255})})
      EXPECT_TRUE(lib.add(m).ok());
  }

  void observe(std::vector<Hypothesis> truth) {
    truth.push_back({9, at(0, 0, 0.9), 1});
    auto full = CpuRenderer(lib).render_full(kCam, truth);
    ASSERT_TRUE(full.ok()) << full.message();
    frame.camera = kCam;
    frame.depth = full->depth;
    frame.color = ColorImage(kCam.width, kCam.height);
    for (size_t i = 0; i < full->color.data.size(); ++i) {
      const Rgba8 c = full->color.data[i];
      frame.color.data[i] = {c.r, c.g, c.b};
    }
  }

  Result<SceneVerification> verify(const std::vector<Hypothesis>& hyps, const SceneParams& scene = {},
                                   const SearchParams& search = {}) {
    const VerifyParams params;
    auto backend = make_cpu_backend(lib, RenderParams{}, params.evidence);
    return verify_scene(*backend, lib, frame, hyps, params, scene, search);
  }
};

/// Result of request index i.
const HypothesisResult& result(const SceneVerification& v, int i) {
  for (const HypothesisResult& r : v.results)
    if (r.index == i) return r;
  throw std::runtime_error("no result " + std::to_string(i));
}

std::vector<int> members(const SceneVerification& v) {
  std::vector<int> out;
  for (size_t i = 0; i < v.search.in.size(); ++i)
    if (v.search.in[i]) out.push_back(static_cast<int>(i));
  return out;
}

double score_of(const SceneProblem& pb, std::vector<int> set) {
  std::vector<uint8_t> in(pb.hypotheses, 0);
  for (int h : set) in[h] = 1;
  return evaluate_scene(pb, in).score(pb.params);
}

// keep_renders: a second call that meets earlier hypotheses again (in another order, with new ones, on the
// same camera) reuses their tiles and gives exactly what a fresh backend gives; off, nothing is kept.
TEST(SceneScore, KeptRendersGiveTheSameEvidenceAndCells) {
  Synthetic s;
  s.observe({{1, at(-0.06, 0.0, 0.5, 20), 1}, {2, at(0.08, 0.05, 0.6), 1}});
  const std::vector<Hypothesis> first = {{1, at(-0.06, 0.0, 0.5, 20), 1}, {2, at(0.08, 0.05, 0.6), 1},
                                         {3, at(0.0, 0.05, 0.6), 1}};
  const std::vector<Hypothesis> second = {{3, at(0.0, 0.05, 0.6), 1}, {1, at(0.1, -0.1, 0.4, 45), 1},
                                          {1, at(-0.06, 0.0, 0.5, 20), 1}, {2, at(-0.05, 0.02, 0.55, 30), 1},
                                          {2, at(0.08, 0.05, 0.6), 1}};
  const VerifyParams params;
  auto obs = prepare_observed(s.frame);
  ASSERT_TRUE(obs.ok());
  auto kept = make_cpu_backend(s.lib, RenderParams{}, params.evidence);
  kept->keep_renders(true);
  ASSERT_TRUE(kept->score_scene(*obs, first, {}).ok());
  auto reused = kept->score_scene(*obs, second, {});
  ASSERT_TRUE(reused.ok()) << reused.message();
  auto fresh = make_cpu_backend(s.lib, RenderParams{}, params.evidence)->score_scene(*obs, second, {});
  ASSERT_TRUE(fresh.ok()) << fresh.message();
  ASSERT_EQ(reused->evidence.size(), second.size());
  for (size_t i = 0; i < second.size(); ++i) {
    EXPECT_EQ(reused->evidence[i].inlier_px, fresh->evidence[i].inlier_px) << i;
    EXPECT_EQ(reused->evidence[i].rendered_px, fresh->evidence[i].rendered_px) << i;
    EXPECT_EQ(reused->evidence[i].conflict_px, fresh->evidence[i].conflict_px) << i;
    EXPECT_EQ(reused->evidence[i].hue_sum, fresh->evidence[i].hue_sum) << i;
  }
  EXPECT_GT(fresh->cells.cells.size(), 3u);
  EXPECT_EQ(reused->cells.cells.size(), fresh->cells.cells.size());
  EXPECT_TRUE(reused->cells.entries == fresh->cells.entries);
  for (size_t c = 0; c < fresh->cells.cells.size() && c < reused->cells.cells.size(); ++c)
    EXPECT_EQ(reused->cells.cells[c].pixels, fresh->cells.cells[c].pixels) << c;
  // An unknown model is still named by its place in the request, kept tiles or not.
  std::vector<Hypothesis> bad = second;
  bad[3].model_id = 77;
  auto e = kept->score_scene(*obs, bad, {});
  ASSERT_FALSE(e.ok());
  EXPECT_NE(e.message().find("77"), std::string::npos) << e.message();
  kept->keep_renders(false);
  EXPECT_TRUE(kept->score_scene(*obs, second, {}).ok());
}

TEST(SceneScore, CellsEqualThePixelByPixelReferenceOnEverySubset) {
  Synthetic s;
  s.observe({{1, at(-0.06, 0.0, 0.5, 20), 1}, {2, at(0.08, 0.05, 0.6), 1}, {1, at(0.02, -0.03, 0.7), 1}});
  // Truth, a duplicate, a hidden one, an interpenetrating one, a wrong one, a non-candidate (search_all below).
  const std::vector<Hypothesis> hyps = {{1, at(-0.06, 0.0, 0.5, 20), 1},  {1, at(-0.058, 0.0, 0.5, 20), 1},
                                        {2, at(0.08, 0.05, 0.6), 1},      {1, at(0.02, -0.03, 0.7), 1},
                                        {3, at(0.0, 0.05, 0.6), 1},       {1, at(0.1, -0.1, 0.4, 45), 1},
                                        {2, at(-0.05, 0.02, 0.55, 30), 1}};
  const VerifyParams params;
  SceneParams scene;
  scene.candidates_must_pass = false;
  auto obs = prepare_observed(s.frame);
  ASSERT_TRUE(obs.ok());
  CpuRenderer renderer(s.lib);
  auto tiles = renderer.render_tiles(obs->camera, hyps);
  ASSERT_TRUE(tiles.ok());
  auto cells = build_cells(*obs, *tiles, hyps, s.lib, params.evidence, scene.compose);
  ASSERT_TRUE(cells.ok()) << cells.message();
  EXPECT_GT(cells->cells.size(), 10u);
  std::vector<uint32_t> rendered(hyps.size(), 1000);
  auto pb = make_scene_problem(*cells, hyps, s.lib, std::vector<uint8_t>(hyps.size(), 1), rendered, scene,
                               std::nullopt);
  ASSERT_TRUE(pb.ok()) << pb.message();
  ASSERT_FALSE(pb->collisions.empty());
  int nonzero_dup = 0, nonzero_clutter = 0;
  for (uint32_t mask = 0; mask < (1u << hyps.size()); ++mask) {
    std::vector<uint8_t> in(hyps.size());
    for (size_t k = 0; k < hyps.size(); ++k) in[k] = (mask >> k) & 1u;
    const SceneTerms a = evaluate_scene(*pb, in);
    const SceneTerms b = compose_reference(*obs, *tiles, hyps, s.lib, params.evidence, *pb, in);
    SCOPED_TRACE("subset " + std::to_string(mask));
    EXPECT_NEAR(a.explained, b.explained, 1e-6 * std::max(1.0, b.explained));
    EXPECT_EQ(a.conflict, b.conflict);
    EXPECT_EQ(a.clutter, b.clutter);
    EXPECT_EQ(a.duplicity, b.duplicity);
    EXPECT_EQ(a.consistent, b.consistent);
    nonzero_dup += a.duplicity > 0;
    nonzero_clutter += a.clutter > 0;
  }
  EXPECT_GT(nonzero_dup, 10);  // the terms were exercised, not only zeros
  EXPECT_GT(nonzero_clutter, 10);
}

TEST(SceneSearch, OfTwoNearIdenticalHypothesesExactlyOneIsKept) {
  Synthetic s;
  s.observe({{1, at(0.0, 0.0, 0.5, 20), 1}});
  auto v = s.verify({{1, at(0.0, 0.0, 0.5, 20), 1}, {1, at(0.0, 0.002, 0.5, 20), 1}});
  ASSERT_TRUE(v.ok()) << v.message();
  EXPECT_TRUE(result(*v, 0).passed_alone);
  EXPECT_TRUE(result(*v, 1).passed_alone);
  EXPECT_EQ(members(*v).size(), 1u);
  const HypothesisResult& dropped = result(*v, members(*v)[0] == 0 ? 1 : 0);
  EXPECT_FALSE(dropped.verdict.accepted);
  EXPECT_THAT(dropped.verdict.reason, ::testing::AnyOf(RejectReason::Collision, RejectReason::NotInBestScene));
}

TEST(SceneSearch, DuplicatesThatDoNotCollideAreRemovedByTheDuplicityTerm) {
  Synthetic s;
  s.observe({{1, at(0.0, 0.0, 0.5, 20), 1}});
  SceneParams scene;
  scene.collision_test = CollisionTest::ShrunkBox;  // the seed system's rule, with
  scene.box_shrink = 0.01;  // boxes shrunk to points: the two cannot collide, only D(X) separates them
  auto v = s.verify({{1, at(0.0, 0.0, 0.5, 20), 1}, {1, at(0.0, 0.003, 0.5, 20), 1}}, scene);
  ASSERT_TRUE(v.ok()) << v.message();
  EXPECT_TRUE(v->problem.collisions.empty());
  ASSERT_EQ(members(*v).size(), 1u);
  EXPECT_EQ(result(*v, members(*v)[0] == 0 ? 1 : 0).verdict.reason, RejectReason::NotInBestScene);
  EXPECT_LT(score_of(v->problem, {0, 1}), score_of(v->problem, {members(*v)[0]}));
}

TEST(SceneSearch, InterpenetratingHypothesesAreNeverBothKept) {
  // One long box observed; two shorter boxes explain its two halves, overlapping in the middle. Each alone is
  // a good explanation and together they would explain more, but they pass through each other.
  Synthetic s;
  s.observe({{2, at(0.0, 0.0, 0.5), 1}});
  const std::vector<Hypothesis> hyps = {{3, at(-0.05, 0.0, 0.5), 1}, {3, at(0.05, 0.0, 0.5), 1}};
  for (SearchMethod m : {SearchMethod::Exhaustive, SearchMethod::Greedy, SearchMethod::Genetic}) {
    SCOPED_TRACE(search_name(m));
    SearchParams search;
    search.method = m;
    auto v = s.verify(hyps, {}, search);
    ASSERT_TRUE(v.ok()) << v.message();
    EXPECT_TRUE(result(*v, 0).passed_alone);
    EXPECT_TRUE(result(*v, 1).passed_alone);
    ASSERT_EQ(v->problem.collisions.size(), 1u);
    std::vector<uint8_t> both = {1, 1};
    const SceneTerms t = evaluate_scene(v->problem, both);
    EXPECT_FALSE(t.consistent);
    EXPECT_GT(t.bracket(v->problem.params), score_of(v->problem, {0}));  // only P(X) stops the pair
    EXPECT_EQ(members(*v).size(), 1u);
    const HypothesisResult& dropped = result(*v, members(*v)[0] == 0 ? 1 : 0);
    EXPECT_EQ(dropped.verdict.reason, RejectReason::Collision) << dropped.verdict.detail;
    EXPECT_EQ(dropped.marginal, -std::numeric_limits<double>::infinity());
  }
}

TEST(SceneSearch, APseudoSurfaceSpanningTwoTouchingObjectsIsRejected) {
  Synthetic s;
  s.observe({{1, at(-0.05, 0.0, 0.5), 1}, {1, at(0.05, 0.0, 0.5), 1}});
  const std::vector<Hypothesis> hyps = {{1, at(0.0, 0.0, 0.5), 1}, {1, at(-0.05, 0.0, 0.5), 1}, {1, at(0.05, 0.0, 0.5), 1}};
  auto v = s.verify(hyps);
  ASSERT_TRUE(v.ok()) << v.message();
  EXPECT_TRUE(result(*v, 0).passed_alone) << result(*v, 0).verdict.detail;  // it fits the front faces alone
  EXPECT_THAT(members(*v), ::testing::ElementsAre(1, 2));
  EXPECT_FALSE(result(*v, 0).verdict.accepted);
  EXPECT_EQ(result(*v, 0).verdict.reason, RejectReason::Collision);
}

TEST(SceneSearch, AHypothesisHiddenBehindAnAcceptedOneIsNotPenalisedForIt) {
  Synthetic s;
  const Hypothesis front{1, at(-0.02, 0.0, 0.42), 1}, back{2, at(0.06, 0.0, 0.6), 1};
  s.observe({front, back});
  auto v = s.verify({front, back});
  ASSERT_TRUE(v.ok()) << v.message();
  ASSERT_THAT(members(*v), ::testing::ElementsAre(0, 1));
  const HypothesisEvidence& e = result(*v, 1).evidence;
  EXPECT_GT(e.occluded_px, e.rendered_px / 5) << "the back box must be substantially hidden for this test";
  // Its marginal contribution is what it explains where it is seen, whether the front box is in X or not.
  const double alone = score_of(v->problem, {1});
  EXPECT_NEAR(result(*v, 1).marginal, score_of(v->problem, {0, 1}) - score_of(v->problem, {0}), 1e-6);
  EXPECT_GT(result(*v, 1).marginal, 0.95 * alone);
  EXPECT_GT(alone, 0.8 * e.inlier_px);
}

TEST(SceneSearch, SupportPlaneExcludesSinkingHypothesesAndPenalisesUnsupportedFloaters) {
  Synthetic s;
  // Camera looks at a floor: the wall quad turned into a floor plane below the boxes is simpler to state as a
  // plane directly; the boxes' bottoms are at y = 0.05 (camera y points down, so "up" is -y).
  s.observe({{1, at(0.0, 0.0, 0.5), 1}});
  SceneParams scene;
  scene.support = Plane{Eigen::Vector3d(0, -1, 0), 0.05};  // plane y = 0.05, normal up (-y)
  auto v = s.verify({{1, at(0.0, 0.0, 0.5), 1}, {1, at(0.0, 0.03, 0.5), 1}}, scene);
  ASSERT_TRUE(v.ok()) << v.message();
  EXPECT_TRUE(v->problem.candidate[0]);
  EXPECT_FALSE(v->problem.candidate[1]);  // 3 cm into the floor
  if (result(*v, 1).passed_alone) {
    EXPECT_EQ(result(*v, 1).verdict.reason, RejectReason::BelowSupport);
  }
  // Observed 5 cm above the plane with nothing below: floating, its cost is its rendered area times the weight.
  s.observe({{1, at(0.0, -0.05, 0.5), 1}});
  auto f = s.verify({{1, at(0.0, -0.05, 0.5), 1}}, scene);
  ASSERT_TRUE(f.ok());
  EXPECT_TRUE(f->problem.floating[0]);
  std::vector<uint8_t> in = {1};
  EXPECT_GT(evaluate_scene(f->problem, in).floating, 0);
}

TEST(SceneSearch, EstimatedSupportPlaneOfARealFrame) {
  auto scene = test::Scene::load("ycbv_sample", 2, 2);
  auto obs = prepare_observed(scene->frame, 2);
  ASSERT_TRUE(obs.ok());
  auto plane = estimate_support_plane(*obs);
  ASSERT_TRUE(plane.has_value());
  // The can, the sugar box and the pitcher stand on the table: their lowest vertices lie within 1.5 cm of the
  // plane; the potted-meat can (obj 9) rests 3 cm up, against the sugar box. Nothing is below the plane.
  int resting = 0;
  for (const BopGtEntry& g : scene->gt) {
    const RenderModel* m = scene->lib.find(g.obj_id);
    double lo = 1e9;
    for (const RenderVertex& v : m->levels.front().vertices)
      lo = std::min(lo, plane->signed_distance(g.T_cam_model * Eigen::Vector3d(v.pos[0], v.pos[1], v.pos[2])));
    std::printf("  obj %2d lowest point %+.4f m\n", g.obj_id, lo);
    resting += std::abs(lo) < 0.015;
    EXPECT_GT(lo, -0.015) << "obj " << g.obj_id;
  }
  EXPECT_GE(resting, 3);
}

// ------------------------------------------------------------------------------------------ real data, search

class YcbvScene : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { scene_ = test::Scene::load("ycbv_sample", 2, 2).release(); }
  static void TearDownTestSuite() { delete scene_; }
  static test::Scene* scene_;

  /// The four ground-truth poses (indices 0..3) mixed with decoys of each (tests/support/bop_scene.hpp).
  static std::vector<Hypothesis> hypotheses() { return test::ground_truth_with_decoys(*scene_); }
};
test::Scene* YcbvScene::scene_ = nullptr;

TEST_F(YcbvScene, GroundTruthMixedWithDecoysComesOutAsTheBestScene) {
  ASSERT_EQ(scene_->gt.size(), 4u);
  const auto hyps = hypotheses();
  const VerifyParams params;
  auto backend = make_cpu_backend(scene_->lib, RenderParams{}, params.evidence);
  auto v = verify_scene(*backend, scene_->lib, scene_->frame, hyps, params, {}, {});
  ASSERT_TRUE(v.ok()) << v.message();
  int passed_alone = 0;
  for (const HypothesisResult& r : v->results) {
    std::printf("  hyp %2d obj %2d alone %-20s scene %-18s marginal %9.1f %s\n", r.index, r.hypothesis.model_id,
                r.passed_alone ? "accepted" : "rejected", reason_name(r.verdict.reason), r.marginal,
                r.verdict.detail.c_str());
    passed_alone += r.passed_alone;
  }
  EXPECT_GT(passed_alone, 4) << "some decoys must pass on their own for the scene search to matter";
  EXPECT_THAT(members(*v), ::testing::ElementsAre(0, 1, 2, 3));
  for (int i = 0; i < 4; ++i) EXPECT_GT(result(*v, i).marginal, 0);
  EXPECT_GT(v->search.score, 0);

  // With the support plane estimated from the frame the answer is the same: the potted-meat can, 3 cm above
  // the table, is carried by the sugar box.
  SceneParams with_support;
  with_support.estimate_support = true;
  auto s = verify_scene(*backend, scene_->lib, scene_->frame, hyps, params, with_support, {});
  ASSERT_TRUE(s.ok()) << s.message();
  ASSERT_TRUE(s->problem.support.has_value());
  EXPECT_THAT(members(*s), ::testing::ElementsAre(0, 1, 2, 3));
  EXPECT_EQ(evaluate_scene(s->problem, s->search.in).floating, 0);
}

/// The CPU reference, counting the hypotheses it is asked to measure at full resolution (score_scene).
class CountingBackend final : public EvidenceBackend {
 public:
  explicit CountingBackend(std::unique_ptr<EvidenceBackend> inner) : inner_(std::move(inner)) {}
  Result<std::vector<HypothesisEvidence>> score(const ObservedFrame& o, const std::vector<Hypothesis>& h) override {
    return inner_->score(o, h);
  }
  Result<SceneEvidence> score_scene(const ObservedFrame& o, const std::vector<Hypothesis>& h,
                                    const ComposeParams& c, const CellsKeep& keep) override {
    full_ += h.size();
    return inner_->score_scene(o, h, c, keep);
  }
  std::optional<Rect> tile_roi(const Camera& c, const Hypothesis& h) const override { return inner_->tile_roi(c, h); }
  size_t full() const { return full_; }

 private:
  std::unique_ptr<EvidenceBackend> inner_;
  size_t full_ = 0;
};

TEST_F(YcbvScene, RejectionsKeptFromAnEarlierCallAreNotMeasuredAgainAndGiveTheSameResults) {
  // Round one: ground truth and decoys. Round two, as an explaining-away round: the same and more decoys.
  const std::vector<Hypothesis> first = hypotheses();
  std::vector<Hypothesis> second = first;
  for (const BopGtEntry& g : scene_->gt) {
    second.push_back({g.obj_id, test::shifted(g.T_cam_model, {0.03, 0.0, 0.0}), 1});
    second.push_back({g.obj_id, test::shifted(g.T_cam_model, {0.0, 0.0, 0.02}), 1});
  }
  VerifyParams params;
  params.cascade.enabled = false;  // every hypothesis at full resolution, so that the memo is all that saves work
  auto make = [&] { return CountingBackend(make_cpu_backend(scene_->lib, RenderParams{}, params.evidence)); };
  CountingBackend plain = make(), remembering = make();
  auto expected = verify_scene(plain, scene_->lib, scene_->frame, second, params, {}, {});
  ASSERT_TRUE(expected.ok()) << expected.message();

  RejectionMemo memo;
  auto one = verify_scene(remembering, scene_->lib, scene_->frame, first, params, {}, {}, &memo);
  ASSERT_TRUE(one.ok()) << one.message();
  size_t rejected_alone = 0;
  for (const HypothesisResult& r : one->results) rejected_alone += !r.passed_alone;
  EXPECT_EQ(memo.size(), rejected_alone);
  EXPECT_GE(rejected_alone, 4u);
  const size_t before = remembering.full();
  auto two = verify_scene(remembering, scene_->lib, scene_->frame, second, params, {}, {}, &memo);
  ASSERT_TRUE(two.ok()) << two.message();
  EXPECT_EQ(memo.reused(), rejected_alone);
  EXPECT_EQ(remembering.full() - before, second.size() - rejected_alone) << "kept rejections are not measured again";

  // The same results as measuring everything again.
  EXPECT_EQ(two->search.score, expected->search.score);
  EXPECT_EQ(two->search.in, expected->search.in);
  ASSERT_EQ(two->results.size(), expected->results.size());
  for (size_t k = 0; k < two->results.size(); ++k) {
    const HypothesisResult &a = two->results[k], &b = expected->results[k];
    EXPECT_EQ(a.index, b.index) << k;
    EXPECT_EQ(a.verdict.accepted, b.verdict.accepted) << k;
    EXPECT_EQ(a.verdict.reason, b.verdict.reason) << k;
    EXPECT_EQ(a.verdict.score, b.verdict.score) << k;
    EXPECT_EQ(a.verdict.detail, b.verdict.detail) << k;
    EXPECT_EQ(a.passed_alone, b.passed_alone) << k;
    EXPECT_EQ(a.marginal, b.marginal) << k;
    EXPECT_EQ(a.evidence.rendered_px, b.evidence.rendered_px) << k;
    EXPECT_EQ(a.evidence.inlier_px, b.evidence.inlier_px) << k;
    EXPECT_EQ(a.evidence.conflict_px, b.evidence.conflict_px) << k;
    EXPECT_EQ(a.evidence.hue_sum, b.evidence.hue_sum) << k;
    ASSERT_EQ(a.evidence.sites.size(), b.evidence.sites.size()) << k;
    for (size_t j = 0; j < a.evidence.sites.size(); ++j) {
      EXPECT_EQ(a.evidence.sites[j].u, b.evidence.sites[j].u) << k << " site " << j;  // in frame pixels, once
      EXPECT_EQ(a.evidence.sites[j].ncc, b.evidence.sites[j].ncc) << k << " site " << j;
    }
  }
}

TEST_F(YcbvScene, TouchingGroundTruthObjectsAreNotChargedForTheirAnnotationOverlap) {
  // The four ground-truth poses alone. The sugar box reaches 5 mm into the potted-meat can and 6 mm into the
  // pitcher (annotation noise, within the solid test's tolerance): the pixels along those contacts are depth
  // inliers of both. As touching objects they are not explained twice; with the shrunk-box rule, which
  // measures no contact, every such pixel is duplicity.
  std::vector<Hypothesis> gt;
  for (const BopGtEntry& g : scene_->gt) gt.push_back({g.obj_id, g.T_cam_model, 1.0});
  const VerifyParams params;
  auto backend = make_cpu_backend(scene_->lib, RenderParams{}, params.evidence);
  SceneParams boxes;
  boxes.collision_test = CollisionTest::ShrunkBox;
  auto with_boxes = verify_scene(*backend, scene_->lib, scene_->frame, gt, params, boxes, {});
  auto with_solids = verify_scene(*backend, scene_->lib, scene_->frame, gt, params, {}, {});
  ASSERT_TRUE(with_boxes.ok()) << with_boxes.message();
  ASSERT_TRUE(with_solids.ok()) << with_solids.message();
  const std::vector<uint8_t> all(gt.size(), 1);
  const SceneTerms b = evaluate_scene(with_boxes->problem, all), t = evaluate_scene(with_solids->problem, all);
  std::printf("  duplicity: shrunk boxes %.0f px, solids %.0f px; touching pairs %zu\n", b.duplicity, t.duplicity,
              with_solids->problem.touching[3].size());
  EXPECT_GT(b.duplicity, 500);  // the contacts' pixels, counted twice by the rule that cannot see contact
  EXPECT_LT(t.duplicity, 0.1 * b.duplicity);
  EXPECT_EQ(t.explained, b.explained);
  // The pixel-by-pixel reference agrees with the cells.
  auto obs = prepare_observed(scene_->frame, 1, params.evidence.holes);
  ASSERT_TRUE(obs.ok());
  CpuRenderer renderer(scene_->lib);
  auto tiles = renderer.render_tiles(obs->camera, gt);
  ASSERT_TRUE(tiles.ok()) << tiles.message();
  EXPECT_EQ(compose_reference(*obs, *tiles, gt, scene_->lib, params.evidence, with_solids->problem, all).duplicity,
            t.duplicity);
  EXPECT_THAT(members(*with_solids), ::testing::ElementsAre(0, 1, 2, 3));
}

TEST_F(YcbvScene, GreedyAndGeneticSearchesReachTheExactOptimumAndAreDeterministic) {
  const auto hyps = hypotheses();
  VerifyParams params;
  params.pixel_stride = 2;
  auto backend = make_cpu_backend(scene_->lib, RenderParams{}, params.evidence);
  SceneParams scene;
  scene.candidates_must_pass = false;  // every hypothesis takes part: a harder search
  std::map<SearchMethod, double> best;
  for (SearchMethod m : {SearchMethod::Exhaustive, SearchMethod::Greedy, SearchMethod::Genetic}) {
    SearchParams search;
    search.method = m;
    if (m == SearchMethod::Exhaustive) search.max_exhaustive_work = 1e300;  // enumerate, however long
    auto v = verify_scene(*backend, scene_->lib, scene_->frame, hyps, params, scene, search);
    ASSERT_TRUE(v.ok()) << v.message();
    best[m] = v->search.score;
    for (const GroupStats& g : v->search.groups)
      std::printf("  %-10s group of %2zu: %8llu evaluations, %.4f s, score %.1f\n", search_name(m), g.members.size(),
                  static_cast<unsigned long long>(g.evaluations), g.seconds, g.score);
    std::printf("  cells %zu, entries %zu\n", v->problem.cells.cells.size(), v->problem.cells.entries.size());
    if (m == SearchMethod::Exhaustive) {
      for (const GroupStats& g : v->search.groups) EXPECT_TRUE(g.exact);
    }
    auto again = verify_scene(*backend, scene_->lib, scene_->frame, hyps, params, scene, search);
    ASSERT_TRUE(again.ok());
    EXPECT_EQ(again->search.in, v->search.in) << search_name(m);
    EXPECT_TRUE(evaluate_scene(v->problem, v->search.in).consistent);
  }
  EXPECT_LE(best[SearchMethod::Greedy], best[SearchMethod::Exhaustive] + 1e-6);
  EXPECT_LE(best[SearchMethod::Genetic], best[SearchMethod::Exhaustive] + 1e-6);
  EXPECT_GE(best[SearchMethod::Genetic], 0.99 * best[SearchMethod::Exhaustive]);
  EXPECT_GE(best[SearchMethod::Greedy], 0.99 * best[SearchMethod::Exhaustive]);

  // The defaults: this 16-hypothesis group overlaps too much to enumerate cheaply, so the GA takes it.
  auto d = verify_scene(*backend, scene_->lib, scene_->frame, hyps, params, scene, {});
  ASSERT_TRUE(d.ok());
  bool fell_back = false;
  for (const GroupStats& g : d->search.groups) fell_back |= g.members.size() == 16 && g.method == SearchMethod::Genetic;
  EXPECT_TRUE(fell_back);
  EXPECT_GE(d->search.score, 0.99 * best[SearchMethod::Exhaustive]);
}

TEST_F(YcbvScene, TheGeneticSearchIsTheSameOnAnyNumberOfThreads) {
  // The GA scores each generation on copies of the group state, one per thread, each in its own order: a subset's
  // score must be exact whatever flips reached it, or the threads would change the scores in their last bits.
  VerifyParams params;
  params.pixel_stride = 2;
  auto backend = make_cpu_backend(scene_->lib, RenderParams{}, params.evidence);
  SceneParams scene;
  scene.candidates_must_pass = false;  // every hypothesis takes part: one large group
  auto v = verify_scene(*backend, scene_->lib, scene_->frame, hypotheses(), params, scene, {});
  ASSERT_TRUE(v.ok()) << v.message();
  size_t largest = 0;
  for (const auto& g : v->problem.groups) largest = std::max(largest, g.size());
  ASSERT_GE(largest, 12u);
  for (uint64_t seed : {1u, 7u}) {
    std::vector<SearchResult> runs;
    for (int threads : {1, 2, 3, 5}) {
      SearchParams search;
      search.method = SearchMethod::Genetic;
      search.ga_seed_greedy = seed == 1;
      search.seed = seed;
      search.threads = threads;
      auto r = search_scene(v->problem, search);
      ASSERT_TRUE(r.ok()) << r.message();
      runs.push_back(std::move(r).value());
    }
    for (size_t k = 1; k < runs.size(); ++k) {
      EXPECT_EQ(runs[k].in, runs[0].in) << "run " << k << ", seed " << seed;
      EXPECT_EQ(runs[k].marginal, runs[0].marginal) << "run " << k << ", seed " << seed;  // bit for bit
      EXPECT_EQ(runs[k].score, runs[0].score);
      EXPECT_EQ(runs[k].evaluations, runs[0].evaluations);
      ASSERT_EQ(runs[k].groups.size(), runs[0].groups.size());
      for (size_t g = 0; g < runs[0].groups.size(); ++g) EXPECT_EQ(runs[k].groups[g].score, runs[0].groups[g].score);
    }
    EXPECT_GT(runs[0].evaluations, 100u);
  }
  SearchParams bad;
  for (int threads : {-1, 257}) {
    bad.threads = threads;
    EXPECT_THAT(bad.validate().message(), ::testing::HasSubstr("threads must be in [0, 256]")) << threads;
  }
}

TEST(SceneParamsTest, BadParametersAreNamed) {
  SceneParams p;
  p.box_shrink = 0;
  EXPECT_THAT(p.validate().message(), ::testing::HasSubstr("box_shrink"));
  p = {};
  p.clutter_weight = -1;
  EXPECT_THAT(p.validate().message(), ::testing::HasSubstr("clutter_weight"));
  p = {};
  p.support = Plane{Eigen::Vector3d(0, 2, 0), 0};
  EXPECT_THAT(p.validate().message(), ::testing::HasSubstr("unit normal"));
  SearchParams s;
  s.max_exhaustive = 40;
  EXPECT_THAT(s.validate().message(), ::testing::HasSubstr("max_exhaustive"));
  EXPECT_FALSE(parse_search("annealing").ok());
  EXPECT_THAT(parse_search("annealing").message(), ::testing::HasSubstr("exhaustive"));
}

}  // namespace
}  // namespace hvs
