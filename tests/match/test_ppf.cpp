// The point-pair-feature generator on real scans: the bunny (bun0) turned far beyond ICP's basin, and the can
// cluster of the LM-O frame (segmented without ground truth, like test_candidates_lmo).
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cstdio>

#include "core/model_io.hpp"
#include "match/ppf.hpp"
#include "tests/match/lmo_clusters.hpp"

using namespace hvs;
using namespace hvs::match;

namespace {

double rot_err_deg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a.transpose() * b).angle() * 180 / M_PI;
}

}  // namespace

TEST(Ppf, DefaultsAreValid) { EXPECT_TRUE(PpfParams{}.validate().ok()); }

TEST(Ppf, BunnyTurnedBeyondIcp) {
  auto bun = load_pcd(std::string(HVS_SHARED_DATA) + "/pcl_test/bun0.pcd", {.id = 7});
  ASSERT_TRUE(bun.ok()) << bun.message();
  auto model = CandidateModel::create(*bun, {.voxel_m = 0.003});
  ASSERT_TRUE(model.ok()) << model.message();
  auto ppf = PpfModel::create(*bun);
  ASSERT_TRUE(ppf.ok()) << ppf.message();
  const Pose truth{Eigen::AngleAxisd(150 * M_PI / 180, Eigen::Vector3d(0.3, -1, 0.5).normalized()).toRotationMatrix(),
                   {0.05, -0.02, 0.6}};
  std::vector<Eigen::Vector3f> scene;
  for (const auto& p : bun->positions) scene.push_back((truth * p.cast<double>()).cast<float>());

  // One ICP run from the segment's centroid (identity rotation) does not get there ...
  CandidateParams cp;
  cp.reject_backfacing = false;  // the whole scan is moved, not re-viewed: much of it faces away from the camera
  Pose start{Eigen::Matrix3d::Identity(), test::centroid(scene) - model->centre_of_mass};
  auto icp = refine_candidate(scene, *model, start, cp);
  ASSERT_TRUE(icp.ok()) << icp.message();
  EXPECT_GT(rot_err_deg(icp->T_cam_model.R, truth.R), 30);
  // ... point-pair features do.
  auto c = ppf_candidates(scene, *ppf, *model, cp);
  ASSERT_TRUE(c.ok()) << c.message();
  ASSERT_GE(c->size(), 1u);
  const Candidate& best = c->front();
  EXPECT_EQ(best.generator, Generator::PointPairFeatures);
  EXPECT_EQ(best.model_id, 7);
  EXPECT_LT((best.T_cam_model.t - truth.t).norm(), 0.001);
  EXPECT_LT(rot_err_deg(best.T_cam_model.R, truth.R), 0.5);
  EXPECT_GT(best.fitness, 0.99);
}

/// The LM-O frame's clusters with the can's models for both generators, made once.
class PpfLmo : public ::testing::Test {
 protected:
  struct Data {
    test::LmoCan lmo;
    test::LmoClusters clusters;
    CandidateModel model;
    PpfModel ppf;
  };
  static void SetUpTestSuite() {
    auto lmo = test::load_lmo_can();
    if (!lmo) return;
    auto clusters = test::lmo_clusters(lmo->frame);
    auto model = CandidateModel::create(lmo->can);
    auto ppf = PpfModel::create(lmo->can);
    if (clusters && model && ppf)
      data_ = new Data{std::move(lmo).value(), std::move(clusters).value(), std::move(model).value(),
                       std::move(ppf).value()};
  }
  static void TearDownTestSuite() { delete data_; }
  void SetUp() override { ASSERT_NE(data_, nullptr) << "the LM-O sample, its clusters or the can's models"; }
  static Data* data_;
};
PpfLmo::Data* PpfLmo::data_ = nullptr;

TEST_F(PpfLmo, CanClusterOfTheLmoFrame) {
  const auto* seg = &data_->clusters;
  const auto* model = &data_->model;
  const auto* ppf = &data_->ppf;
  const auto* lmo = &data_->lmo;
  // Every cluster of the can's size gets the PPF candidate; the best fitness x coverage must be the can.
  Candidate best;
  double best_score = -1;
  for (const auto& pts : seg->clusters) {
    const Eigen::Vector3d c = test::centroid(pts);
    double extent = 0;
    for (const auto& q : pts) extent = std::max(extent, (q.cast<double>() - c).norm());
    if (extent > model->diameter || extent < 0.2 * model->diameter) continue;
    auto cands = ppf_candidates(pts, *ppf, *model);
    ASSERT_TRUE(cands.ok()) << cands.message();
    for (const auto& cd : *cands)
      if (cd.fitness * cd.model_coverage > best_score) best = cd, best_score = cd.fitness * cd.model_coverage;
  }
  const double et = (best.T_cam_model.t - lmo->gt.t).norm(), er = rot_err_deg(best.T_cam_model.R, lmo->gt.R);
  std::printf("PPF on LM-O: fitness %.3f coverage %.3f; error %.1f mm %.2f deg\n", best.fitness, best.model_coverage,
              1000 * et, er);
  EXPECT_LT(et, 0.010);
  EXPECT_LT(er, 5.0);
}

// The voting, the starts and the refinements spread over threads: the same candidates, bit for bit.
TEST_F(PpfLmo, ThreadsDoNotChangeTheCandidatesOfEitherGenerator) {
  // 160-760 PPF reference points per cluster: the voting splits 2-3 ways.
  const auto* seg = &data_->clusters;
  const auto* model = &data_->model;
  const auto* ppf = &data_->ppf;
  auto same = [](const std::vector<Candidate>& a, const std::vector<Candidate>& b) {
    if (a.size() != b.size()) return false;
    for (size_t i = 0; i < a.size(); ++i)
      if (a[i].T_cam_model.R != b[i].T_cam_model.R || a[i].T_cam_model.t != b[i].T_cam_model.t ||
          a[i].fitness != b[i].fitness || a[i].model_coverage != b[i].model_coverage || a[i].start != b[i].start)
        return false;
    return true;
  };
  size_t compared = 0;
  for (size_t k = 0; k < seg->clusters.size() && k < 3; ++k) {
    const auto& pts = seg->clusters[k];
    auto p1 = ppf_candidates(pts, *ppf, *model, {}, 1), p3 = ppf_candidates(pts, *ppf, *model, {}, 3);
    ASSERT_TRUE(p1.ok() && p3.ok());
    EXPECT_FALSE(p1->empty());
    EXPECT_TRUE(same(*p1, *p3)) << "PPF, cluster " << k;
    auto i1 = icp_candidates(pts, *model, seg->plane, {}, 1), i3 = icp_candidates(pts, *model, seg->plane, {}, 3);
    ASSERT_TRUE(i1.ok() && i3.ok());
    EXPECT_FALSE(i1->empty());
    EXPECT_TRUE(same(*i1, *i3)) << "ICP, cluster " << k;
    ++compared;
  }
  EXPECT_GE(compared, 2u);
  // Bad input is still refused.
  std::vector<Eigen::Vector3f> bad = seg->clusters[0];
  bad[bad.size() / 2].x() = NAN;
  EXPECT_FALSE(ppf_candidates(bad, *ppf, *model, {}, 3).ok());
  EXPECT_FALSE(icp_candidates(bad, *model, seg->plane, {}, 3).ok());
}

TEST(Ppf, BadInput) {
  auto bun = load_pcd(std::string(HVS_SHARED_DATA) + "/pcl_test/bun0.pcd");
  ASSERT_TRUE(bun.ok());
  PpfParams p;
  p.angle_step_rad = 0;
  auto e1 = PpfModel::create(*bun, p);
  ASSERT_FALSE(e1.ok());
  EXPECT_NE(e1.message().find("angle_step_rad must be finite and > 0"), std::string::npos) << e1.message();
  auto model = CandidateModel::create(*bun);
  auto ppf = PpfModel::create(*bun);
  ASSERT_TRUE(model.ok() && ppf.ok());
  auto e2 = ppf_candidates({{0, 0, 1}}, *ppf, *model);
  ASSERT_FALSE(e2.ok());
  EXPECT_NE(e2.message().find("1 points (need >= 10)"), std::string::npos) << e2.message();
  std::vector<Eigen::Vector3f> nan_pts(20, Eigen::Vector3f(0, 0, 1));
  nan_pts[3].x() = std::numeric_limits<float>::quiet_NaN();
  auto e3 = ppf_candidates(nan_pts, *ppf, *model);
  ASSERT_FALSE(e3.ok());
  EXPECT_NE(e3.message().find("segment point 3 is not finite"), std::string::npos) << e3.message();
}
