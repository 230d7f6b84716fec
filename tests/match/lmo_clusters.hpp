#pragma once
// The LM-O frame split into object clusters without ground truth: RANSAC support plane, the points 1.2 cm to
// 35 cm above it, Euclidean clusters (8 mm tolerance, >= 500 points). Shared by the candidate and PPF tests.
#include <vector>

#include "match/cluster.hpp"
#include "match/plane.hpp"
#include "tests/support/lmo.hpp"

namespace hvs::test {

struct LmoClusters {
  Plane plane;
  std::vector<std::vector<Eigen::Vector3f>> clusters;  ///< camera frame [m], largest first
};

inline Result<LmoClusters> lmo_clusters(const Frame& f) {
  auto sparse = match::frame_points(f.depth, f.camera, 2);
  if (!sparse) return sparse.error();
  PlaneParams pp;
  pp.distance_threshold_m = 0.012;
  auto plane = fit_plane_ransac(sparse->points, pp);
  if (!plane) return plane.error();
  auto above = match::segment_above_plane(f.depth, f.camera, plane->plane, {0.012, 0.35});
  if (!above) return above.error();
  match::ClusterParams cp;
  cp.tolerance_m = 0.008;
  cp.min_points = 500;
  auto clusters = match::euclidean_clusters(above->points, cp);
  if (!clusters) return clusters.error();
  LmoClusters out{plane->plane, {}};
  for (const auto& c : *clusters) {
    out.clusters.emplace_back();
    for (int i : c) out.clusters.back().push_back(above->points[i]);
  }
  return out;
}

inline Eigen::Vector3d centroid(const std::vector<Eigen::Vector3f>& pts) {
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& q : pts) c += q.cast<double>();
  return c / static_cast<double>(std::max<size_t>(pts.size(), 1));
}

}  // namespace hvs::test
