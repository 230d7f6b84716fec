#pragma once
// The one normal estimator of hvs: PCA over the k nearest points (a kD-tree, core/kdtree.hpp). Model point sets
// without normals (core/model.cpp), ICP targets and point-pair features (match/) all use it.
#include <Eigen/Core>
#include <optional>
#include <vector>

namespace hvs {

/// Unit normals by PCA over the k nearest points (the point itself included), oriented towards `viewpoint`
/// when given, else away from the centroid. A point with fewer than 3 neighbours, or whose covariance gives no
/// finite direction, gets that orientation direction itself.
std::vector<Eigen::Vector3f> estimate_normals(const std::vector<Eigen::Vector3f>& points, int k = 12,
                                              const std::optional<Eigen::Vector3f>& viewpoint = std::nullopt);

}  // namespace hvs
