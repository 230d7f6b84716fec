#include "match/cluster.hpp"

#include <algorithm>
#include <sstream>

#include "match/detail/kdtree.hpp"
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

Result<std::vector<std::vector<int>>> euclidean_clusters(const std::vector<Eigen::Vector3f>& points,
                                                         const ClusterParams& p) {
  if (Status s = p.validate(); !s) return s.error();
  for (size_t i = 0; i < points.size(); ++i)
    if (!points[i].allFinite()) return Error{"clustering: point " + std::to_string(i) + " is not finite"};
  // Region growing over the kD-tree: each unvisited point seeds a cluster, neighbours within the tolerance join.
  detail::KdTree tree(points);
  std::vector<uint8_t> seen(points.size(), 0);
  std::vector<std::vector<int>> out;
  std::vector<std::pair<size_t, float>> nb;
  for (size_t s = 0; s < points.size(); ++s) {
    if (seen[s]) continue;
    std::vector<int> cluster{static_cast<int>(s)};
    seen[s] = 1;
    for (size_t k = 0; k < cluster.size(); ++k) {
      tree.radius(points[cluster[k]], static_cast<float>(p.tolerance_m), nb);
      for (const auto& [j, d2] : nb)
        if (!seen[j]) seen[j] = 1, cluster.push_back(static_cast<int>(j));
    }
    if (cluster.size() < p.min_points || cluster.size() > p.max_points) continue;
    std::sort(cluster.begin(), cluster.end());
    out.push_back(std::move(cluster));
  }
  std::stable_sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.size() > b.size(); });
  return out;
}

}  // namespace hvs::match
