#include "core/point_ops.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <unordered_map>
#include <utility>

namespace hvs::detail {
namespace {

constexpr int64_t kMaxCellIndex = (int64_t{1} << 21) - 1;

/// Uniform voxel grid over a point set: points sorted by cell, cells found through a hash map.
class VoxelGrid {
 public:
  VoxelGrid(const std::vector<Eigen::Vector3f>& points, double cell) {
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::max());
    Eigen::Vector3d hi = -lo;
    for (const auto& p : points) {
      lo = lo.cwiseMin(p.cast<double>());
      hi = hi.cwiseMax(p.cast<double>());
    }
    origin_ = lo;
    const double max_extent = (hi - lo).maxCoeff();
    cell_ = std::max(cell, max_extent / static_cast<double>(kMaxCellIndex - 1));
    if (!(cell_ > 0)) cell_ = 1.0;
    std::vector<std::pair<uint64_t, uint32_t>> keyed(points.size());
    for (size_t i = 0; i < points.size(); ++i) keyed[i] = {key_of(cell_of(points[i])), static_cast<uint32_t>(i)};
    std::sort(keyed.begin(), keyed.end());
    order_.resize(keyed.size());
    for (size_t i = 0; i < keyed.size(); ++i) {
      order_[i] = keyed[i].second;
      if (i == 0 || keyed[i].first != keyed[i - 1].first) cells_[keyed[i].first] = {static_cast<uint32_t>(i), 0};
      cells_[keyed[i].first].second = static_cast<uint32_t>(i + 1);
    }
  }

  double cell() const { return cell_; }

  /// Calls f(index) for every point in the (2 ring + 1)^3 cells around p.
  template <typename F>
  void for_each_near(const Eigen::Vector3f& p, int ring, F&& f) const {
    const Eigen::Array3i c = cell_of(p);
    for (int dx = -ring; dx <= ring; ++dx)
      for (int dy = -ring; dy <= ring; ++dy)
        for (int dz = -ring; dz <= ring; ++dz) {
          const Eigen::Array3i q(c.x() + dx, c.y() + dy, c.z() + dz);
          if ((q < 0).any() || (q > static_cast<int>(kMaxCellIndex)).any()) continue;
          auto it = cells_.find(key_of(q));
          if (it == cells_.end()) continue;
          for (uint32_t i = it->second.first; i < it->second.second; ++i) f(order_[i]);
        }
  }

 private:
  Eigen::Array3i cell_of(const Eigen::Vector3f& p) const {
    Eigen::Array3i c;
    for (int a = 0; a < 3; ++a) {
      const double v = std::floor((p[a] - origin_[a]) / cell_);
      c[a] = static_cast<int>(std::clamp(v, 0.0, static_cast<double>(kMaxCellIndex)));
    }
    return c;
  }
  static uint64_t key_of(const Eigen::Array3i& c) {
    return (static_cast<uint64_t>(c.x()) << 42) | (static_cast<uint64_t>(c.y()) << 21) | static_cast<uint64_t>(c.z());
  }

  Eigen::Vector3d origin_;
  double cell_ = 1;
  std::vector<uint32_t> order_;
  std::unordered_map<uint64_t, std::pair<uint32_t, uint32_t>> cells_;
};

double bbox_diagonal(const std::vector<Eigen::Vector3f>& points, Eigen::Vector3d* extent = nullptr) {
  if (points.empty()) return 0;
  Eigen::Vector3f lo = points[0], hi = points[0];
  for (const auto& p : points) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const Eigen::Vector3d e = (hi - lo).cast<double>();
  if (extent) *extent = e;
  return e.norm();
}

}  // namespace

double mean_nearest_neighbour_spacing(const std::vector<Eigen::Vector3f>& points, size_t max_samples) {
  const size_t n = points.size();
  if (n < 2) return 0;
  Eigen::Vector3d e;
  const double diag = bbox_diagonal(points, &e);
  if (!(diag > 0)) return 0;
  // Initial cell: the spacing the points would have if they covered the bounding box's surface.
  const double area = 2 * (e.x() * e.y() + e.y() * e.z() + e.z() * e.x());
  double h = area > 0 ? std::sqrt(area / static_cast<double>(n)) : diag / static_cast<double>(n);
  const size_t samples = std::min(n, std::max<size_t>(max_samples, 1));
  const double stride = static_cast<double>(n) / static_cast<double>(samples);
  for (int attempt = 0; attempt < 16; ++attempt, h *= 2) {
    const VoxelGrid grid(points, h);
    double sum = 0;
    size_t found = 0;
    for (size_t s = 0; s < samples; ++s) {
      const size_t i = std::min(n - 1, static_cast<size_t>(static_cast<double>(s) * stride));
      const Eigen::Vector3f& p = points[i];
      float best = std::numeric_limits<float>::max();
      grid.for_each_near(p, 1, [&](uint32_t j) {
        const float d2 = (points[j] - p).squaredNorm();
        if (d2 > 0 && d2 < best) best = d2;
      });
      if (best < std::numeric_limits<float>::max()) {
        sum += std::sqrt(static_cast<double>(best));
        ++found;
      }
    }
    if (found * 2 >= samples) return sum / static_cast<double>(found);
  }
  return 0;
}

float estimate_point_radius(const std::vector<Eigen::Vector3f>& points) {
  const double spacing = mean_nearest_neighbour_spacing(points);
  if (spacing > 0) return static_cast<float>(0.7 * spacing);
  const double diag = bbox_diagonal(points);
  return static_cast<float>(diag > 0 ? 0.01 * diag : 1e-3);
}

}  // namespace hvs::detail
