#pragma once
// Internal to core/: neighbourhood operations on point sets (voxel-grid based, no kD-tree dependency).
#include <Eigen/Core>
#include <optional>
#include <vector>

namespace hvs::detail {

/// Mean distance from a point to its nearest distinct neighbour, estimated on up to `max_samples` points
/// spread evenly over the set; 0 when it cannot be estimated (fewer than 2 distinct points).
double mean_nearest_neighbour_spacing(const std::vector<Eigen::Vector3f>& points, size_t max_samples = 4096);

/// Disc radius [same unit as the points] that closes the surface of a scanned point set: 0.7 x spacing,
/// falling back to 1 % of the bounding-box diagonal (or 1 mm) when the spacing cannot be estimated.
float estimate_point_radius(const std::vector<Eigen::Vector3f>& points);

}  // namespace hvs::detail
