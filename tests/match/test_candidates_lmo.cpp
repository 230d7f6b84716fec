// Candidates on the real LM-O frame (scene 2, image 3): support plane, points above it, Euclidean clusters,
// multi-start ICP of every plausible cluster against the can model. The ground truth is used only for the
// final check, never for segmentation or starts. The can (LM obj 5) has no symmetry in BOP's models_info
// (no symmetries_discrete / _continuous: it is a watering can with a spout and a handle), so the rotation error
// is the plain geodesic angle.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <chrono>
#include <cstdio>

#include "match/candidates.hpp"
#include "tests/match/lmo_clusters.hpp"

using namespace hvs;
using namespace hvs::match;

namespace {

double rot_err_deg(const Pose& a, const Pose& b) { return Eigen::AngleAxisd(a.R.transpose() * b.R).angle() * 180 / M_PI; }
double score(const Candidate& c) { return c.fitness * c.model_coverage; }

}  // namespace

TEST(CandidatesLmo, CanFromSupportPlaneAndClusters) {
  auto lmo = test::load_lmo_can();
  ASSERT_TRUE(lmo.ok()) << lmo.message();
  const auto t0 = std::chrono::steady_clock::now();
  auto seg = test::lmo_clusters(lmo->frame);
  ASSERT_TRUE(seg.ok()) << seg.message();
  // The camera looks down on the table: it is above the plane, about 1 m away.
  EXPECT_GT(seg->plane.signed_distance(Eigen::Vector3d::Zero()), 0.5);
  ASSERT_GT(seg->clusters.size(), 5u);

  auto model = CandidateModel::create(lmo->can);
  ASSERT_TRUE(model.ok()) << model.message();
  EXPECT_GE(model->resting.size(), 2u);
  Candidate best;
  best.fitness = -1, best.model_coverage = 1;
  int tried = 0;
  for (const auto& pts : seg->clusters) {
    const Eigen::Vector3d c = test::centroid(pts);
    double extent = 0;
    for (const auto& q : pts) extent = std::max(extent, (q.cast<double>() - c).norm());
    if (extent > model->diameter || extent < 0.2 * model->diameter) continue;  // cannot be the can
    ++tried;
    auto cands = icp_candidates(pts, *model, seg->plane);
    ASSERT_TRUE(cands.ok()) << cands.message();
    ASSERT_FALSE(cands->empty());
    // Across segments, fitness alone favours small segments that fit anywhere on the model: rank by
    // fitness x model coverage (the share of the model's camera-facing surface the segment explains).
    if (score(cands->front()) > score(best)) best = cands->front();
  }
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const double et = (best.T_cam_model.t - lmo->gt.t).norm(), er = rot_err_deg(best.T_cam_model, lmo->gt);
  std::printf("%d clusters tried in %.2f s; best: fitness %.3f coverage %.3f rmse %.2f mm, %d iterations; "
              "error %.1f mm, %.2f deg\n", tried, secs, best.fitness, best.model_coverage, 1000 * best.inlier_rmse,
              best.iterations, 1000 * et, er);
  EXPECT_GT(best.fitness, 0.9);
  EXPECT_LT(et, 0.010);
  EXPECT_LT(er, 5.0);
}
