// Candidates on the real LM-O frame (scene 2, image 3): support plane, points above it, Euclidean clusters,
// multi-start ICP of every plausible cluster against the can model. The ground truth is used only for the
// final check, never for segmentation or starts.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <chrono>
#include <cstdio>

#include "match/candidates.hpp"
#include "match/cluster.hpp"
#include "match/plane.hpp"
#include "tests/support/lmo.hpp"

using namespace hvs;
using namespace hvs::match;

namespace {

double rot_err_deg(const Pose& a, const Pose& b) {
  return Eigen::AngleAxisd(a.R.transpose() * b.R).angle() * 180 / M_PI;
}

double score(const Candidate& c) { return c.fitness * c.model_coverage; }

}  // namespace

TEST(CandidatesLmo, CanFromSupportPlaneAndClusters) {
  auto lmo = test::load_lmo_can();
  ASSERT_TRUE(lmo.ok()) << lmo.message();
  const Frame& f = lmo->frame;
  const auto t0 = std::chrono::steady_clock::now();

  auto sparse = frame_points(f.depth, f.camera, 2);
  ASSERT_TRUE(sparse.ok()) << sparse.message();
  PlaneParams pp;
  pp.distance_threshold_m = 0.012;
  auto plane = fit_plane_ransac(sparse->points, pp);
  ASSERT_TRUE(plane.ok()) << plane.message();
  auto above = segment_above_plane(f.depth, f.camera, plane->plane, {0.012, 0.35});
  ASSERT_TRUE(above.ok()) << above.message();
  ClusterParams cp;
  cp.tolerance_m = 0.008;
  cp.min_points = 500;
  auto clusters = euclidean_clusters(above->points, cp);
  ASSERT_TRUE(clusters.ok()) << clusters.message();
  std::printf("plane n=(%.3f %.3f %.3f) d=%.3f inliers %zu/%zu; above %zu; clusters %zu\n", plane->plane.normal.x(),
              plane->plane.normal.y(), plane->plane.normal.z(), plane->plane.d, plane->inliers.size(),
              sparse->points.size(), above->points.size(), clusters->size());

  auto model = CandidateModel::create(lmo->can);
  ASSERT_TRUE(model.ok()) << model.message();
  std::printf("can: %zu sample points, %zu resting orientations\n", model->target.points().size(), model->resting.size());
  for (const auto& r : model->resting)
    std::printf("  down (%.2f %.2f %.2f) area %.4f margin %.4f\n", r.down.x(), r.down.y(), r.down.z(), r.face_area_m2, r.margin_m);
  const Eigen::Vector3d gt_centre = lmo->gt * model->centre_of_mass;

  Candidate best;
  best.fitness = -1, best.model_coverage = 1;
  for (size_t k = 0; k < clusters->size(); ++k) {
    std::vector<Eigen::Vector3f> pts;
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (int i : (*clusters)[k]) pts.push_back(above->points[i]), c += above->points[i].cast<double>();
    c /= static_cast<double>(pts.size());
    double extent = 0;
    for (const auto& q : pts) extent = std::max(extent, (q.cast<double>() - c).norm());
    std::printf("cluster %zu: %zu pts, centroid (%.3f %.3f %.3f), extent %.3f, %.3f m from GT centre\n", k, pts.size(),
                c.x(), c.y(), c.z(), extent, (c - gt_centre).norm());
    if (extent > model->diameter || extent < 0.2 * model->diameter) continue;  // cannot be the can
    auto cands = icp_candidates(pts, *model, plane->plane);
    ASSERT_TRUE(cands.ok()) << cands.message();
    for (const auto& cd : *cands)
      std::printf("   fitness %.3f coverage %.3f rmse %.4f it %d conv %d start %d: err %.1f mm %.1f deg\n", cd.fitness, cd.model_coverage, cd.inlier_rmse,
                  cd.iterations, cd.converged, cd.start, 1000 * (cd.T_cam_model.t - lmo->gt.t).norm(),
                  rot_err_deg(cd.T_cam_model, lmo->gt));
    // Across segments, fitness alone favours small segments that fit anywhere on the model: rank by
    // fitness x model coverage (the share of the model's camera-facing surface the segment explains).
    if (!cands->empty() && score(cands->front()) > score(best)) best = cands->front();
  }
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("total %.2f s\n", secs);
  ASSERT_GE(best.fitness, 0);
  const double et = (best.T_cam_model.t - lmo->gt.t).norm(), er = rot_err_deg(best.T_cam_model, lmo->gt);
  EXPECT_LT(et, 0.010);
  EXPECT_LT(er, 5.0);
}
