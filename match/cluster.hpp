#pragma once
// Euclidean clustering: points closer than `tolerance_m` to each other (transitively) form one cluster.
#include <Eigen/Core>
#include <vector>

#include "core/result.hpp"

namespace hvs::match {

struct ClusterParams {
  double tolerance_m = 0.02;   ///< largest gap between neighbouring points of one cluster [m]
  size_t min_points = 50;      ///< smaller clusters are dropped
  size_t max_points = 1'000'000;  ///< larger clusters are dropped (too big to be one object)

  /// tolerance finite and > 0, 1 <= min_points <= max_points.
  Status validate() const;
};

/// Clusters as point indices (each ascending), largest first. Errors: bad params, NaN/infinite point.
/// An empty input gives no clusters.
Result<std::vector<std::vector<int>>> euclidean_clusters(const std::vector<Eigen::Vector3f>& points,
                                                         const ClusterParams& params = {});

namespace detail {
/// Reference for the tests: every component (any size), by region growing over the kD-tree, in the order of
/// their lowest point index. euclidean_clusters finds the same ones on a voxel grid with union-find.
std::vector<std::vector<int>> euclidean_components_reference(const std::vector<Eigen::Vector3f>& points,
                                                             float tolerance);
}  // namespace detail

}  // namespace hvs::match
