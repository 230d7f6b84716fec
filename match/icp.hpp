#pragma once
// Point-to-plane ICP against a target with normals, closest points from a kD-tree (nanoflann).
#include <Eigen/Core>
#include <memory>
#include <optional>
#include <vector>

#include "core/pose.hpp"
#include "core/result.hpp"

namespace hvs::match {

struct IcpParams {
  double max_correspondence_m = 0.02;    ///< closest points farther than this are not paired [m]
  int max_iterations = 50;               ///< Gauss-Newton updates at most
  double rotation_epsilon_rad = 1e-5;    ///< converged when an update rotates less than this [rad] ...
  double translation_epsilon_m = 1e-6;   ///< ... and translates less than this [m]
  bool reject_backfacing = false;        ///< drop pairs whose target normal faces away from the viewpoint
  /// Stop early, not converged, when the truncated cost (mean over source points of min(d^2, max_corr^2)) has
  /// not fallen below (1 - stall_fraction) x its lowest so far for this many iterations; 0: never. Closest
  /// points that jump between neighbours (a lookup table's cells, a solid of revolution turning about its axis)
  /// keep the updates above the epsilons while the fit no longer improves.
  int stall_iterations = 0;
  double stall_fraction = 1e-3;

  /// Names the first bad field: distances and epsilons finite and > 0, max_iterations >= 1, stall_iterations
  /// >= 0, stall_fraction in (0, 1).
  Status validate() const;
};

/// The fixed side of the registration: points, unit normals and the kD-tree, built once and reused.
class IcpTarget {
 public:
  /// Normals empty: estimated by PCA over `pca_neighbours` nearest points, oriented away from the
  /// centroid. Errors: fewer than 3 points, NaN/infinite point or normal, normals of another count.
  static Result<IcpTarget> create(std::vector<Eigen::Vector3f> points, std::vector<Eigen::Vector3f> normals = {},
                                  int pca_neighbours = 12);
  const std::vector<Eigen::Vector3f>& points() const;
  const std::vector<Eigen::Vector3f>& normals() const;
  /// The same target with a closest-point lookup table (match/detail/nearest_grid.hpp): cells of `cell_m`
  /// over the bounding box grown by `margin_m`. Pairing then costs one array read instead of a tree search;
  /// the point found is within half a cell diagonal of the nearest, and none is found farther than margin_m
  /// from the bounding box (or from every point): keep every pairing distance used with it <= margin_m.
  /// Filled on demand, a cell is searched with the kD-tree the first time a query lands in it (thread-safe, the
  /// same answers as the eager fill): cheaper for a table that is built per image and queried in a small part.
  /// Errors: cell or margin <= 0.
  enum class Fill { Eager, OnDemand };
  Result<IcpTarget> with_lookup(double cell_m, double margin_m, Fill fill = Fill::Eager) const;
  bool has_lookup() const;
  /// The nearest target point to q (index, squared distance [m^2]), through the lookup table when there is
  /// one; false for an empty target, or outside the table.
  bool nearest(const Eigen::Vector3f& q, size_t& index, float& dist2) const;

  struct Impl;
  const Impl& impl() const { return *impl_; }

 private:
  std::shared_ptr<const Impl> impl_;  // immutable once built; copies share it
};

struct IcpResult {
  Pose T_target_source;   ///< takes source points onto the target
  double fitness = 0;     ///< inlier fraction: source points with a pair within max_correspondence_m
  double inlier_rmse = 0; ///< RMS point-to-point distance over the inliers [m]
  int iterations = 0;     ///< updates applied
  bool converged = false; ///< the last update was below both epsilons
  bool stalled = false;   ///< stopped by IcpParams::stall_iterations
};

/// Minimises sum (n_q . (T p - q))^2 over pairs (p, nearest q), linearised about the current pose (small-angle
/// Gauss-Newton, 6x6 normal equations). `source_viewpoint` (source frame, e.g. the camera origin) is used
/// with reject_backfacing. Errors: bad params, empty source, NaN source point, non-rigid initial pose.
Result<IcpResult> icp_point_to_plane(const std::vector<Eigen::Vector3f>& source, const IcpTarget& target,
                                     const Pose& initial_T_target_source, const IcpParams& params = {},
                                     const std::optional<Eigen::Vector3d>& source_viewpoint = std::nullopt);

/// Every `voxel_m` cube keeps the point nearest its points' mean (original points, no averaging).
std::vector<int> voxel_subsample(const std::vector<Eigen::Vector3f>& points, double voxel_m);

}  // namespace hvs::match
