#include "core/normals.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>

#include "core/kdtree.hpp"

namespace hvs {

std::vector<Eigen::Vector3f> estimate_normals(const std::vector<Eigen::Vector3f>& pts, int k,
                                              const std::optional<Eigen::Vector3f>& viewpoint) {
  KdTree tree(pts);
  Eigen::Vector3f centroid = Eigen::Vector3f::Zero();
  for (const auto& p : pts) centroid += p;
  if (!pts.empty()) centroid /= static_cast<float>(pts.size());
  std::vector<Eigen::Vector3f> out(pts.size());
  std::vector<size_t> idx;
  std::vector<float> d2;
  for (size_t i = 0; i < pts.size(); ++i) {
    const Eigen::Vector3f towards = viewpoint ? Eigen::Vector3f(*viewpoint - pts[i]) : Eigen::Vector3f(pts[i] - centroid);
    const Eigen::Vector3f fallback = towards.norm() > 0 ? Eigen::Vector3f(towards.normalized()) : Eigen::Vector3f::UnitZ();
    tree.knn(pts[i], static_cast<size_t>(std::max(k, 3)), idx, d2);
    if (idx.size() < 3) {
      out[i] = fallback;
      continue;
    }
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (size_t j : idx) mean += pts[j].cast<double>();
    mean /= static_cast<double>(idx.size());
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    for (size_t j : idx) {
      const Eigen::Vector3d q = pts[j].cast<double>() - mean;
      cov += q * q.transpose();
    }
    Eigen::Vector3f n = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(cov).eigenvectors().col(0).cast<float>();
    if (!n.allFinite()) {
      out[i] = fallback;
      continue;
    }
    if (n.dot(towards) < 0) n = -n;
    out[i] = n.normalized();
  }
  return out;
}

}  // namespace hvs
