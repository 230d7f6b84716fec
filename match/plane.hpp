#pragma once
// The dominant support plane (RANSAC) and the points that stand on it.
#include <Eigen/Core>
#include <cstdint>
#include <limits>
#include <vector>

#include "match/segment.hpp"

namespace hvs::match {

/// Plane n . x + d = 0 with unit n; signed_distance > 0 on the side n points to ("above").
struct Plane {
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  double d = 0;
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

struct AboveParams {
  double min_height_m = 0.01;  ///< keep points at least this far above the plane [m] ...
  double max_height_m = std::numeric_limits<double>::infinity();  ///< ... and at most this far [m]

  Status validate() const;
};

/// Indices (ascending) of the points whose signed distance to `plane` lies in [min_height_m, max_height_m].
/// Errors: bad params, NaN point.
Result<std::vector<int>> segment_above_plane(const std::vector<Eigen::Vector3f>& points, const Plane& plane,
                                             const AboveParams& params = {});

/// The same for the measured pixels of a depth image (camera frame): their points and pixel indices.
Result<FramePoints> segment_above_plane(const DepthImage& depth, const Camera& camera, const Plane& plane,
                                        const AboveParams& params = {});

}  // namespace hvs::match
