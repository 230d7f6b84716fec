#pragma once
// The one plane of hvs (a support plane, a table, a floor) and the one way to fit it: RANSAC over 3-point
// samples with a least-squares refit. Used by recognition (match/) and by the scene search's support terms
// (verify/), and carried through reports and the wire.
#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "core/result.hpp"

namespace hvs {

/// Plane n . x + d = 0 with unit n; signed_distance > 0 on the side n points to ("above": where objects stand).
struct Plane {
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  double d = 0;  ///< [m]
  double signed_distance(const Eigen::Vector3d& x) const { return normal.dot(x) + d; }
};

struct PlaneParams {
  double distance_threshold_m = 0.01;  ///< inlier band half-width [m]
  int max_iterations = 1000;           ///< RANSAC hypotheses at most
  double confidence = 0.999;           ///< stop once a better plane is this unlikely to be missed
  size_t min_inliers = 100;            ///< fewer inliers than this is "no plane"
  uint32_t seed = 1;                   ///< random seed (results are deterministic for a seed)

  Status validate() const;
};

struct PlaneFit {
  Plane plane;               ///< least-squares refit over the inliers, normal towards the viewpoint
  std::vector<int> inliers;  ///< indices of points within distance_threshold_m, ascending
  double inlier_rmse = 0;    ///< [m]
};

/// RANSAC over 3-point samples, then a least-squares (PCA) refit on the inliers and one re-selection.
/// The normal is oriented so that `viewpoint` (the camera, by default the origin) is above the plane.
/// Errors: bad params, fewer than 3 points, NaN points, no plane with min_inliers.
Result<PlaneFit> fit_plane_ransac(const std::vector<Eigen::Vector3f>& points, const PlaneParams& params = {},
                                  const Eigen::Vector3d& viewpoint = Eigen::Vector3d::Zero());

}  // namespace hvs
