#pragma once
// A static triangle mesh of the known world (a building) in a uniform grid, for point-to-surface distances.
// Built once per world; queries only read it, so one index may serve several threads.
#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "core/result.hpp"

namespace hvs::match {

struct WorldIndexParams {
  double cell_size_m = 0.25;  ///< grid cell edge [m]; about the distance threshold of the queries or larger
  size_t max_cells = 64'000'000;  ///< refuse worlds whose grid would need more cells

  Status validate() const;
};

class WorldIndex {
 public:
  /// Triangles of `positions` [m] indexed by `indices` (3 per triangle). Errors: no triangles, index out of
  /// range, non-finite vertex, bad params, grid larger than max_cells.
  static Result<WorldIndex> build(const std::vector<Eigen::Vector3f>& positions, const std::vector<uint32_t>& indices,
                                  const WorldIndexParams& params = {});

  size_t triangle_count() const { return a_.size(); }
  /// Exact distance from p to triangle t [m].
  double distance_to_triangle(size_t t, const Eigen::Vector3d& p) const;

  /// Marks (valid[t] = 1) the triangles that intersect the ball of `radius` around `centre` (the "valid
  /// segment" of a sensor at `centre` with that reach); `valid` is resized to triangle_count().
  void triangles_in_ball(const Eigen::Vector3d& centre, double radius, std::vector<uint8_t>& valid) const;

  /// Distance from p to the nearest triangle with valid[t] != 0 (all when `valid` is empty) if one lies within
  /// `radius`, else +infinity. With `first_hit` the search stops at the first triangle within `radius` and
  /// returns its distance (<= radius, not necessarily the smallest). `stamp` is scratch space of
  /// triangle_count() entries that the caller keeps between queries (avoids testing a triangle twice).
  double distance_within(const Eigen::Vector3d& p, double radius, const std::vector<uint8_t>& valid, bool first_hit,
                         std::vector<uint32_t>& stamp, uint32_t& stamp_id) const;

 private:
  std::vector<Eigen::Vector3f> a_, b_, c_;  // triangle corners
  Eigen::Vector3d origin_ = Eigen::Vector3d::Zero();
  double cell_ = 1;
  Eigen::Vector3i dims_ = Eigen::Vector3i::Zero();
  std::vector<uint32_t> cell_start_;  // CSR: triangles of cell i are tri_[cell_start_[i] .. cell_start_[i+1])
  std::vector<uint32_t> tri_;

  Eigen::Vector3i cell_of(const Eigen::Vector3d& p) const;
};

}  // namespace hvs::match
