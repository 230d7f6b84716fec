#pragma once
// Internal to match/: a closest-point lookup table. A regular grid over the points' bounding box grown by a
// margin holds, for every cell, the index of the point nearest the cell's centre (found once with the kD-tree).
// A query is then one array read: the answer is the exact nearest point for queries at cell centres and within
// half a cell diagonal of it elsewhere -- plenty for ICP pairing, whose residuals use the point's tangent plane.
// Queries outside the grid (farther than `margin` from the bounding box, so from every point) find nothing.
// The table is filled whichever way costs less: a kD-tree search per cell, or by splatting every point into
// the cells within margin + half a cell diagonal of it (a cell no point reaches that way holds none; such
// cells are farther than the margin from every point, beyond any pairing distance used with the table).
#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "core/parallel.hpp"
#include "match/detail/kdtree.hpp"

namespace hvs::match::detail {

class NearestGrid {
 public:
  /// `cell` [m] is grown when the grid would have more than `max_cells` cells.
  NearestGrid(const std::vector<Eigen::Vector3f>& points, const KdTree& tree, double cell, double margin,
              size_t max_cells = size_t{1} << 23) {
    if (points.empty()) return;
    Eigen::Vector3f lo = points.front(), hi = points.front();
    for (const auto& p : points) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
    const Eigen::Vector3d span = (hi - lo).cast<double>().array() + 2 * margin;
    for (;;) {
      for (int a = 0; a < 3; ++a) dims_[a] = std::max(1, static_cast<int>(std::ceil(span[a] / cell)));
      if (static_cast<size_t>(dims_[0]) * dims_[1] * dims_[2] <= max_cells) break;
      cell *= 1.25;
    }
    cell_ = static_cast<float>(cell);
    origin_ = lo - Eigen::Vector3f::Constant(static_cast<float>(margin));
    const size_t n_cells = static_cast<size_t>(dims_[0]) * dims_[1] * dims_[2];
    const double reach = margin + cell * std::sqrt(3.0) / 2;
    const int r = static_cast<int>(std::ceil(reach / cell));
    const double splat_cost = static_cast<double>(points.size()) * std::pow(2.0 * r + 1, 3) * 3e-9;
    const double tree_cost = static_cast<double>(n_cells) * 3e-7;
    // Both fills run on the cores in slabs of z: a cell is written by its slab's thread only, and sees the
    // points in the same order, so the table is the same whatever the threads.
    if (splat_cost < tree_cost) {
      index_.assign(n_cells, -1);
      std::vector<float> best(n_cells, static_cast<float>(reach * reach));
      for_slabs([&](int z0, int z1) {
        for (size_t i = 0; i < points.size(); ++i) {
          const Eigen::Vector3f f = (points[i] - origin_) / cell_;
          const int cx = static_cast<int>(f.x()), cy = static_cast<int>(f.y()), cz = static_cast<int>(f.z());
          for (int z = std::max(z0, cz - r); z <= std::min(z1 - 1, cz + r); ++z)
            for (int y = std::max(0, cy - r); y <= std::min(dims_[1] - 1, cy + r); ++y)
              for (int x = std::max(0, cx - r); x <= std::min(dims_[0] - 1, cx + r); ++x) {
                const size_t k = (static_cast<size_t>(z) * dims_[1] + y) * dims_[0] + x;
                const Eigen::Vector3f c = origin_ + cell_ * Eigen::Vector3f(x + 0.5f, y + 0.5f, z + 0.5f);
                const float d2 = (c - points[i]).squaredNorm();
                if (d2 < best[k]) best[k] = d2, index_[k] = static_cast<int32_t>(i);
              }
        }
      });
      return;
    }
    index_.resize(n_cells);
    for_slabs([&](int z0, int z1) {
      size_t k = static_cast<size_t>(z0) * dims_[1] * dims_[0];
      for (int z = z0; z < z1; ++z)
        for (int y = 0; y < dims_[1]; ++y)
          for (int x = 0; x < dims_[0]; ++x, ++k) {
            const Eigen::Vector3f c = origin_ + cell_ * Eigen::Vector3f(x + 0.5f, y + 0.5f, z + 0.5f);
            size_t j = 0;
            float d2 = 0;
            tree.nearest(c, j, d2);
            index_[k] = static_cast<int32_t>(j);
          }
    });
  }
  bool empty() const { return index_.empty(); }
  double cell() const { return cell_; }
  size_t cells() const { return index_.size(); }

  /// The table's nearest point to q, or -1 outside the grid (or, splatted, beyond the margin of every point).
  int32_t lookup(const Eigen::Vector3f& q) const {
    const Eigen::Vector3f f = (q - origin_) / cell_;
    const int x = static_cast<int>(std::floor(f.x())), y = static_cast<int>(std::floor(f.y())),
              z = static_cast<int>(std::floor(f.z()));
    if (x < 0 || y < 0 || z < 0 || x >= dims_[0] || y >= dims_[1] || z >= dims_[2]) return -1;
    return index_[(static_cast<size_t>(z) * dims_[1] + y) * dims_[0] + x];
  }

 private:
  /// f(z0, z1) for contiguous slabs [z0, z1) of the grid's z range, one per core (at most 8).
  template <class F>
  void for_slabs(F&& f) const {
    const size_t n = std::min({static_cast<size_t>(dims_[2]), size_t{8}, worker_count()});
    parallel_ranges(static_cast<size_t>(dims_[2]), n,
                    [&](size_t, size_t z0, size_t z1) { f(static_cast<int>(z0), static_cast<int>(z1)); });
  }

  Eigen::Vector3f origin_ = Eigen::Vector3f::Zero();
  float cell_ = 1;
  int dims_[3] = {0, 0, 0};
  std::vector<int32_t> index_;
};

}  // namespace hvs::match::detail
