#pragma once
// Internal to match/: a closest-point lookup table. A regular grid over the points' bounding box grown by a
// margin holds, for every cell, the index of the point nearest the cell's centre (found once with the kD-tree).
// A query is then one array read: the answer is the exact nearest point for queries at cell centres and within
// half a cell diagonal of it elsewhere -- plenty for ICP pairing, whose residuals use the point's tangent plane.
// Queries outside the grid (farther than `margin` from the bounding box, so from every point) find nothing.
// A cell whose centre is farther than reach = margin + half a cell diagonal from every point holds none either,
// however it is filled: every query in it is farther than the margin from every point, beyond any pairing
// distance used with the table. Eagerly, the table is filled whichever way costs less: a kD-tree search per
// cell bounded by the reach, or by splatting every point into the cells within the reach of it. Filled on
// demand, a cell is searched (bounded the same way) the first time a query lands in it: for a table that few
// queries visit, such as a segment's, which the polish queries only near the model. All three fills give the
// same table (up to the choice among points exactly as near).
#include <Eigen/Core>
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <memory>
#include <vector>

#include "core/parallel.hpp"
#include "core/kdtree.hpp"

namespace hvs::match::detail {

class NearestGrid {
 public:
  /// `cell` [m] is grown when the grid would have more than `max_cells` cells. On demand, `tree` must outlive
  /// the table (it is searched by lookup()); lookups may then run on several threads at once.
  NearestGrid(const std::vector<Eigen::Vector3f>& points, const KdTree& tree, double cell, double margin,
              bool on_demand = false, size_t max_cells = size_t{1} << 23) {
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
    for (int a = 0; a < 3; ++a) bricks_[a] = (dims_[a] + kBrick - 1) / kBrick;
    n_cells_ = static_cast<size_t>(dims_[0]) * dims_[1] * dims_[2];
    const size_t n_slots = static_cast<size_t>(bricks_[0]) * bricks_[1] * bricks_[2] * kBrick * kBrick * kBrick;
    const double reach = margin + cell * std::sqrt(3.0) / 2;
    reach2_ = static_cast<float>(reach * reach);
    if (on_demand) {
      tree_ = &tree;
      lazy_ = std::make_unique<std::atomic<int32_t>[]>(n_slots);  // value-initialised: 0, not searched yet
      return;
    }
    narrow_ = points.size() < kNone16;
    if (narrow_) index16_.assign(n_slots, kNone16);
    else index32_.assign(n_slots, -1);
    auto set = [&](size_t k, size_t i) {
      if (narrow_) index16_[k] = static_cast<uint16_t>(i);
      else index32_[k] = static_cast<int32_t>(i);
    };
    const int r = static_cast<int>(std::ceil(reach / cell));
    const double splat_cost = static_cast<double>(points.size()) * std::pow(2.0 * r + 1, 3) * 3e-9;
    const double tree_cost = static_cast<double>(n_cells_) * 3e-7;
    // Both fills run on the cores in slabs of z: a cell is written by its slab's thread only, and sees the
    // points in the same order, so the table is the same whatever the threads.
    if (splat_cost < tree_cost) {
      std::vector<float> best(n_slots, reach2_);
      for_slabs([&](int z0, int z1) {
        for (size_t i = 0; i < points.size(); ++i) {
          const Eigen::Vector3f f = (points[i] - origin_) / cell_;
          const int cx = static_cast<int>(f.x()), cy = static_cast<int>(f.y()), cz = static_cast<int>(f.z());
          for (int z = std::max(z0, cz - r); z <= std::min(z1 - 1, cz + r); ++z)
            for (int y = std::max(0, cy - r); y <= std::min(dims_[1] - 1, cy + r); ++y)
              for (int x = std::max(0, cx - r); x <= std::min(dims_[0] - 1, cx + r); ++x) {
                const size_t k = slot(x, y, z);
                const float d2 = (centre(x, y, z) - points[i]).squaredNorm();
                if (d2 < best[k]) best[k] = d2, set(k, i);
              }
        }
      });
      return;
    }
    for_slabs([&](int z0, int z1) {
      for (int z = z0; z < z1; ++z)
        for (int y = 0; y < dims_[1]; ++y)
          for (int x = 0; x < dims_[0]; ++x) {
            size_t j = 0;
            float d2 = 0;
            if (tree.nearest_within(centre(x, y, z), reach2_, j, d2)) set(slot(x, y, z), j);
          }
    });
  }
  bool empty() const { return n_cells_ == 0; }
  double cell() const { return cell_; }
  size_t cells() const { return n_cells_; }

  /// The table's nearest point to q, or -1 outside the grid or beyond the reach of every point.
  int32_t lookup(const Eigen::Vector3f& q) const {
    const Eigen::Vector3f f = (q - origin_) / cell_;
    // Below the origin is outside; above it truncation is floor (and costs no libm call). NaN fails both.
    if (!(f.x() >= 0 && f.y() >= 0 && f.z() >= 0)) return -1;
    if (!(f.x() < static_cast<float>(dims_[0]) && f.y() < static_cast<float>(dims_[1]) &&
          f.z() < static_cast<float>(dims_[2])))
      return -1;
    const int x = static_cast<int>(f.x()), y = static_cast<int>(f.y()), z = static_cast<int>(f.z());
    const size_t k = slot(x, y, z);
    if (narrow_) return index16_[k] == kNone16 ? -1 : static_cast<int32_t>(index16_[k]);
    if (!lazy_) return index32_[k];
    // On demand: 0 = not searched yet, -1 = none within the reach, else index + 1. Two threads searching one
    // cell store the same value.
    int32_t v = lazy_[k].load(std::memory_order_relaxed);
    if (v == 0) {
      size_t j = 0;
      float d2 = 0;
      v = tree_->nearest_within(centre(x, y, z), reach2_, j, d2) ? static_cast<int32_t>(j) + 1 : -1;
      lazy_[k].store(v, std::memory_order_relaxed);
    }
    return v < 0 ? -1 : v - 1;
  }

 private:
  // Cells are stored in bricks of 4 x 4 x 4 (a query's neighbours on a surface mostly share its brick, so a
  // pass over a cloud touches fewer cache lines), as 16-bit indices when there are fewer than 65,535 points.
  static constexpr int kBrick = 4;
  static constexpr uint16_t kNone16 = 0xffff;

  size_t slot(int x, int y, int z) const {
    const size_t brick = (static_cast<size_t>(z >> 2) * bricks_[1] + (y >> 2)) * bricks_[0] + (x >> 2);
    return brick * 64 + static_cast<size_t>(((z & 3) << 4) | ((y & 3) << 2) | (x & 3));
  }
  Eigen::Vector3f centre(int x, int y, int z) const {
    return origin_ + cell_ * Eigen::Vector3f(x + 0.5f, y + 0.5f, z + 0.5f);
  }

  /// f(z0, z1) for contiguous slabs [z0, z1) of the grid's z range, one per core (at most 8).
  template <class F>
  void for_slabs(F&& f) const {
    const size_t n = std::min({static_cast<size_t>(dims_[2]), size_t{8}, worker_count()});
    parallel_ranges(static_cast<size_t>(dims_[2]), n,
                    [&](size_t, size_t z0, size_t z1) { f(static_cast<int>(z0), static_cast<int>(z1)); });
  }

  Eigen::Vector3f origin_ = Eigen::Vector3f::Zero();
  float cell_ = 1;
  float reach2_ = 0;  // squared reach [m^2]: a cell centre farther than this from every point holds none
  int dims_[3] = {0, 0, 0};
  int bricks_[3] = {0, 0, 0};
  size_t n_cells_ = 0;
  bool narrow_ = false;
  std::vector<uint16_t> index16_;  // narrow: point index, kNone16 for none
  std::vector<int32_t> index32_;   // wide: point index, -1 for none
  const KdTree* tree_ = nullptr;                  // on demand only
  std::unique_ptr<std::atomic<int32_t>[]> lazy_;  // on demand only: index + 1, 0 before the first search
};

}  // namespace hvs::match::detail
