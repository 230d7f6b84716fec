#pragma once
// A nanoflann kD-tree over a vector of Eigen::Vector3f (Debian libnanoflann-dev, header-only) (the points are referenced, not
// copied: keep them alive and unchanged while the tree is used).
#include <nanoflann.hpp>

#include <Eigen/Core>
#include <memory>
#include <utility>
#include <vector>

namespace hvs {

class KdTree {
 public:
  explicit KdTree(const std::vector<Eigen::Vector3f>& points) : adaptor_{&points} {
    if (!points.empty()) {
      index_ = std::make_unique<Index>(3, adaptor_, nanoflann::KDTreeSingleIndexAdaptorParams(10));
      index_->buildIndex();
    }
  }
  size_t size() const { return adaptor_.pts->size(); }

  /// Index of the nearest point and its squared distance; false when the tree is empty.
  bool nearest(const Eigen::Vector3f& q, size_t& index, float& dist2) const {
    if (!index_) return false;
    nanoflann::KNNResultSet<float, size_t> rs(1);
    rs.init(&index, &dist2);
    index_->findNeighbors(rs, q.data(), nanoflann::SearchParams());
    return rs.size() == 1;
  }
  /// The same, among the points closer than sqrt(max_dist2): false when there is none. Where the nearest point
  /// is that close this is the very point nearest() gives (the search visits the branches in the same order and
  /// skips only branches beyond the bound), found faster: far branches are never opened.
  bool nearest_within(const Eigen::Vector3f& q, float max_dist2, size_t& index, float& dist2) const {
    if (!index_) return false;
    nanoflann::KNNResultSet<float, size_t> rs(1);
    rs.init(&index, &dist2);
    dist2 = max_dist2;  // the result set's worst distance: only closer points are added
    index_->findNeighbors(rs, q.data(), nanoflann::SearchParams());
    return rs.size() == 1;
  }
  /// Up to k nearest points.
  size_t knn(const Eigen::Vector3f& q, size_t k, std::vector<size_t>& idx, std::vector<float>& d2) const {
    idx.resize(k), d2.resize(k);
    if (!index_) return 0;
    const size_t n = index_->knnSearch(q.data(), k, idx.data(), d2.data());
    idx.resize(n), d2.resize(n);
    return n;
  }
  /// Every point within `radius` (unsorted): pairs (index, squared distance).
  size_t radius(const Eigen::Vector3f& q, float radius, std::vector<std::pair<size_t, float>>& out) const {
    out.clear();
    if (!index_) return 0;
    return index_->radiusSearch(q.data(), radius * radius, out, nanoflann::SearchParams(32, 0, false));
  }

 private:
  struct Adaptor {
    const std::vector<Eigen::Vector3f>* pts;
    size_t kdtree_get_point_count() const { return pts->size(); }
    float kdtree_get_pt(size_t i, size_t d) const { return (*pts)[i][static_cast<int>(d)]; }
    template <class B>
    bool kdtree_get_bbox(B&) const { return false; }
  };
  using Index = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, Adaptor>, Adaptor, 3, size_t>;
  Adaptor adaptor_;
  std::unique_ptr<Index> index_;
};

}  // namespace hvs
