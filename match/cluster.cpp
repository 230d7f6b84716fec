#include "match/cluster.hpp"

#include <algorithm>
#include <cmath>
#include <optional>
#include <tuple>
#include <sstream>

#include "core/kdtree.hpp"
#include "match/segment.hpp"

namespace hvs::match {

Status ClusterParams::validate() const {
  if (Status s = detail::require_positive("clustering: tolerance_m", tolerance_m); !s) return s;
  if (min_points < 1) return Error{"clustering: min_points must be >= 1"};
  if (max_points < min_points) {
    std::ostringstream os;
    os << "clustering: max_points (" << max_points << ") must be >= min_points (" << min_points << ")";
    return Error{os.str()};
  }
  return Status::Ok();
}

namespace {

struct UnionFind {
  std::vector<int> parent;
  explicit UnionFind(size_t n) : parent(n) {
    for (size_t i = 0; i < n; ++i) parent[i] = static_cast<int>(i);
  }
  int find(int i) {
    while (parent[i] != i) i = parent[i] = parent[parent[i]];
    return i;
  }
  void unite(int a, int b) {
    a = find(a), b = find(b);
    if (a != b) parent[std::max(a, b)] = std::min(a, b);
  }
};

/// Squared distance in float, summed x, y, z as the kD-tree's metric does.
float dist2(const Eigen::Vector3f& a, const Eigen::Vector3f& b) {
  const float dx = a.x() - b.x(), dy = a.y() - b.y(), dz = a.z() - b.z();
  float d = dx * dx;
  d += dy * dy;
  d += dz * dz;
  return d;
}

/// Region growing over the kD-tree (the reference; also the fallback for coordinates too far out for the grid):
/// each unvisited point seeds a cluster, its neighbours closer than the tolerance join.
std::vector<std::vector<int>> grow_regions(const std::vector<Eigen::Vector3f>& points, float tolerance) {
  KdTree tree(points);
  std::vector<uint8_t> seen(points.size(), 0);
  std::vector<std::vector<int>> out;
  std::vector<std::pair<size_t, float>> nb;
  for (size_t s = 0; s < points.size(); ++s) {
    if (seen[s]) continue;
    std::vector<int> cluster{static_cast<int>(s)};
    seen[s] = 1;
    for (size_t k = 0; k < cluster.size(); ++k) {
      tree.radius(points[cluster[k]], tolerance, nb);
      for (const auto& [j, d2] : nb)
        if (!seen[j]) seen[j] = 1, cluster.push_back(static_cast<int>(j));
    }
    out.push_back(std::move(cluster));
  }
  return out;
}

/// The same components (connected by "closer than the tolerance"), by union-find on a voxel grid of side
/// tolerance / 2: the points of one voxel are all closer than the tolerance (its diagonal is 0.87 of it), so
/// they join at once, and two voxels up to two apart on each axis join at the first pair found closer than the
/// tolerance (none is looked for once they are in one component). Empty when a coordinate is too far out.
std::optional<std::vector<std::vector<int>>> grid_components(const std::vector<Eigen::Vector3f>& points,
                                                             float tolerance) {
  const double side = 0.5 * tolerance;
  struct Cell {
    int64_t x, y, z;
    bool operator<(const Cell& o) const { return std::tie(x, y, z) < std::tie(o.x, o.y, o.z); }
    bool operator==(const Cell& o) const { return x == o.x && y == o.y && z == o.z; }
  };
  std::vector<std::pair<Cell, int>> order(points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    int64_t c[3];
    for (int k = 0; k < 3; ++k) {
      const double v = std::floor(static_cast<double>(points[i][k]) / side);
      if (!(std::abs(v) < 1e15)) return std::nullopt;
      c[k] = static_cast<int64_t>(v);
    }
    order[i] = {{c[0], c[1], c[2]}, static_cast<int>(i)};
  }
  std::sort(order.begin(), order.end(), [](const auto& a, const auto& b) {
    return a.first < b.first || (a.first == b.first && a.second < b.second);
  });
  std::vector<Cell> cells;
  std::vector<size_t> first;  // cell k's points: order[first[k] .. first[k + 1])
  for (size_t i = 0; i < order.size(); ++i)
    if (i == 0 || !(order[i].first == order[i - 1].first)) cells.push_back(order[i].first), first.push_back(i);
  first.push_back(order.size());
  UnionFind uf(points.size());
  for (size_t k = 0; k < cells.size(); ++k)
    for (size_t i = first[k] + 1; i < first[k + 1]; ++i) uf.unite(order[first[k]].second, order[i].second);
  const float t2 = tolerance * tolerance;
  for (size_t k = 0; k < cells.size(); ++k) {
    const Cell& a = cells[k];
    for (int64_t dx = -2; dx <= 2; ++dx)
      for (int64_t dy = -2; dy <= 2; ++dy)
        for (int64_t dz = -2; dz <= 2; ++dz) {
          const Cell b{a.x + dx, a.y + dy, a.z + dz};
          if (!(a < b)) continue;  // each pair of cells once
          const auto it = std::lower_bound(cells.begin(), cells.end(), b);
          if (it == cells.end() || !(*it == b)) continue;
          const size_t kb = static_cast<size_t>(it - cells.begin());
          if (uf.find(order[first[k]].second) == uf.find(order[first[kb]].second)) continue;
          bool joined = false;
          for (size_t i = first[k]; i < first[k + 1] && !joined; ++i)
            for (size_t j = first[kb]; j < first[kb + 1]; ++j)
              if (dist2(points[order[i].second], points[order[j].second]) < t2) {
                uf.unite(order[i].second, order[j].second);
                joined = true;
                break;
              }
        }
  }
  // Components numbered by their lowest point index (the seeds' order of the region growing).
  std::vector<int> id(points.size(), -1);
  std::vector<std::vector<int>> out;
  for (size_t i = 0; i < points.size(); ++i) {
    const int r = uf.find(static_cast<int>(i));
    if (id[r] < 0) id[r] = static_cast<int>(out.size()), out.emplace_back();
    out[id[r]].push_back(static_cast<int>(i));
  }
  return out;
}

}  // namespace

Result<std::vector<std::vector<int>>> euclidean_clusters(const std::vector<Eigen::Vector3f>& points,
                                                         const ClusterParams& p) {
  if (Status s = p.validate(); !s) return s.error();
  for (size_t i = 0; i < points.size(); ++i)
    if (!points[i].allFinite()) return Error{"clustering: point " + std::to_string(i) + " is not finite"};
  const float tolerance = static_cast<float>(p.tolerance_m);
  auto grid = grid_components(points, tolerance);
  std::vector<std::vector<int>> all = grid ? std::move(*grid) : grow_regions(points, tolerance);
  std::vector<std::vector<int>> out;
  for (std::vector<int>& c : all) {
    if (c.size() < p.min_points || c.size() > p.max_points) continue;
    std::sort(c.begin(), c.end());
    out.push_back(std::move(c));
  }
  std::stable_sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.size() > b.size(); });
  return out;
}

namespace detail {
std::vector<std::vector<int>> euclidean_components_reference(const std::vector<Eigen::Vector3f>& points,
                                                             float tolerance) {
  return grow_regions(points, tolerance);
}
}  // namespace detail

}  // namespace hvs::match
