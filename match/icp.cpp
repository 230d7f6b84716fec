#include "match/icp.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <unordered_map>

#include "core/kdtree.hpp"
#include "core/normals.hpp"
#include "match/detail/nearest_grid.hpp"
#include "match/segment.hpp"

namespace hvs::match {

struct IcpTarget::Impl {
  std::vector<Eigen::Vector3f> points, normals;
  KdTree tree;
  std::optional<detail::NearestGrid> grid;
  Impl(std::vector<Eigen::Vector3f> p, std::vector<Eigen::Vector3f> n)
      : points(std::move(p)), normals(std::move(n)), tree(points) {}
  bool nearest(const Eigen::Vector3f& q, size_t& j, float& d2) const {
    if (!grid) return tree.nearest(q, j, d2);
    const int32_t k = grid->lookup(q);
    if (k < 0) return false;
    j = static_cast<size_t>(k);
    d2 = (points[j] - q).squaredNorm();
    return true;
  }
};

const std::vector<Eigen::Vector3f>& IcpTarget::points() const { return impl_->points; }
const std::vector<Eigen::Vector3f>& IcpTarget::normals() const { return impl_->normals; }
bool IcpTarget::nearest(const Eigen::Vector3f& q, size_t& index, float& dist2) const {
  return impl_->nearest(q, index, dist2);
}
bool IcpTarget::has_lookup() const { return impl_->grid.has_value(); }

Result<IcpTarget> IcpTarget::with_lookup(double cell_m, double margin_m, Fill fill) const {
  if (Status s = detail::require_positive("icp target: lookup cell_m", cell_m); !s) return s.error();
  if (Status s = detail::require_positive("icp target: lookup margin_m", margin_m); !s) return s.error();
  auto impl = std::make_shared<Impl>(impl_->points, impl_->normals);
  impl->grid.emplace(impl->points, impl->tree, cell_m, margin_m, fill == Fill::OnDemand);
  IcpTarget t;
  t.impl_ = std::move(impl);
  return t;
}

std::vector<int> voxel_subsample(const std::vector<Eigen::Vector3f>& pts, double voxel_m) {
  struct Acc {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    int n = 0;
    int best = -1;
    double best_d2 = 0;
  };
  auto key = [&](const Eigen::Vector3f& p) {
    const auto f = [&](float x) { return static_cast<int64_t>(std::floor(x / voxel_m)) & 0x1fffff; };
    return (f(p.x()) << 42) | (f(p.y()) << 21) | f(p.z());
  };
  std::unordered_map<int64_t, Acc> cells;
  for (const auto& p : pts) {
    Acc& a = cells[key(p)];
    a.sum += p.cast<double>(), ++a.n;
  }
  for (size_t i = 0; i < pts.size(); ++i) {
    Acc& a = cells[key(pts[i])];
    const double d2 = (pts[i].cast<double>() - a.sum / a.n).squaredNorm();
    if (a.best < 0 || d2 < a.best_d2) a.best = static_cast<int>(i), a.best_d2 = d2;
  }
  std::vector<int> out;
  out.reserve(cells.size());
  for (const auto& [k, a] : cells) out.push_back(a.best);
  std::sort(out.begin(), out.end());
  return out;
}

Result<IcpTarget> IcpTarget::create(std::vector<Eigen::Vector3f> points, std::vector<Eigen::Vector3f> normals,
                                    int pca_neighbours) {
  if (points.size() < 3) return Error{"icp target: need at least 3 points, got " + std::to_string(points.size())};
  for (size_t i = 0; i < points.size(); ++i)
    if (!points[i].allFinite()) return Error{"icp target: point " + std::to_string(i) + " is not finite"};
  if (normals.empty()) {
    if (pca_neighbours < 3) return Error{"icp target: pca_neighbours must be >= 3"};
    normals = estimate_normals(points, pca_neighbours);
  } else if (normals.size() != points.size()) {
    std::ostringstream os;
    os << "icp target: " << normals.size() << " normals for " << points.size() << " points";
    return Error{os.str()};
  }
  for (size_t i = 0; i < normals.size(); ++i) {
    if (!normals[i].allFinite() || normals[i].norm() < 1e-6)
      return Error{"icp target: normal " + std::to_string(i) + " is not a finite non-zero vector"};
    normals[i].normalize();
  }
  IcpTarget t;
  t.impl_ = std::make_shared<const Impl>(std::move(points), std::move(normals));
  return t;
}

Status IcpParams::validate() const {
  if (Status s = detail::require_positive("icp: max_correspondence_m", max_correspondence_m); !s) return s;
  if (max_iterations < 1) return Error{"icp: max_iterations must be >= 1 (got " + std::to_string(max_iterations) + ")"};
  if (Status s = detail::require_positive("icp: rotation_epsilon_rad", rotation_epsilon_rad); !s) return s;
  if (Status s = detail::require_positive("icp: translation_epsilon_m", translation_epsilon_m); !s) return s;
  if (stall_iterations < 0)
    return Error{"icp: stall_iterations must be >= 0 (got " + std::to_string(stall_iterations) + ")"};
  if (!(stall_fraction > 0 && stall_fraction < 1))
    return Error{"icp: stall_fraction must be in (0, 1) (got " + std::to_string(stall_fraction) + ")"};
  return Status::Ok();
}

namespace {

struct Pairs {
  size_t inliers = 0;
  double sum_d2 = 0;
  Eigen::Matrix<double, 6, 6> H = Eigen::Matrix<double, 6, 6>::Zero();
  Eigen::Matrix<double, 6, 1> g = Eigen::Matrix<double, 6, 1>::Zero();
};

// One correspondence pass at pose T: the normal equations of the linearised point-to-plane residuals.
Pairs pair_up(const std::vector<Eigen::Vector3f>& src, const IcpTarget::Impl& tg, const Pose& T, double max_d,
              const std::optional<Eigen::Vector3d>& viewpoint) {
  Pairs pr;
  const float max_d2 = static_cast<float>(max_d * max_d);
  const Eigen::Matrix3f R = T.R.cast<float>();
  const Eigen::Vector3f t = T.t.cast<float>();
  const bool use_eye = viewpoint.has_value();
  const Eigen::Vector3f eye = use_eye ? Eigen::Vector3f((T * *viewpoint).cast<float>()) : Eigen::Vector3f::Zero();
  for (const auto& ps : src) {
    const Eigen::Vector3f p = R * ps + t;
    size_t j;
    float d2;
    if (!tg.nearest(p, j, d2) || d2 > max_d2) continue;
    const Eigen::Vector3f& q = tg.points[j];
    const Eigen::Vector3f& n = tg.normals[j];
    if (use_eye && n.dot(eye - q) < 0) continue;  // the target surface faces away from the viewer
    ++pr.inliers;
    pr.sum_d2 += d2;
    // r = n . (p - q); dr/d(omega) = p x n, dr/d(tau) = n  (p' = p + omega x p + tau).
    Eigen::Matrix<double, 6, 1> J;
    J.head<3>() = p.cast<double>().cross(n.cast<double>());
    J.tail<3>() = n.cast<double>();
    const double r = n.cast<double>().dot((p - q).cast<double>());
    for (int a = 0; a < 6; ++a)  // the lower triangle of J J^T; the upper is mirrored below
      for (int b = 0; b <= a; ++b) pr.H(a, b) += J(a) * J(b);
    pr.g.noalias() += J * r;
  }
  pr.H.triangularView<Eigen::StrictlyUpper>() = pr.H.transpose();
  return pr;
}

}  // namespace

Result<IcpResult> icp_point_to_plane(const std::vector<Eigen::Vector3f>& source, const IcpTarget& target,
                                     const Pose& initial, const IcpParams& p,
                                     const std::optional<Eigen::Vector3d>& viewpoint) {
  if (Status s = p.validate(); !s) return s.error();
  if (source.empty()) return Error{"icp: the source has no points"};
  for (size_t i = 0; i < source.size(); ++i)
    if (!source[i].allFinite()) return Error{"icp: source point " + std::to_string(i) + " is not finite"};
  if (Status s = initial.validate(); !s) return Error{"icp: initial pose: " + s.message()};
  const std::optional<Eigen::Vector3d> eye = p.reject_backfacing ? viewpoint : std::nullopt;
  IcpResult res;
  Pose T = initial.orthonormalized();
  const double max_d2 = p.max_correspondence_m * p.max_correspondence_m;
  double lowest_cost = std::numeric_limits<double>::infinity();
  int since_lowest = 0;
  for (int it = 0; it < p.max_iterations; ++it) {
    const Pairs pr = pair_up(source, target.impl(), T, p.max_correspondence_m, eye);
    if (pr.inliers < 6) break;  // too few pairs to fix 6 degrees of freedom
    if (p.stall_iterations > 0) {
      const double cost = (pr.sum_d2 + static_cast<double>(source.size() - pr.inliers) * max_d2) /
                          static_cast<double>(source.size());
      if (cost < (1 - p.stall_fraction) * lowest_cost) lowest_cost = cost, since_lowest = 0;
      else if (++since_lowest >= p.stall_iterations) {
        res.stalled = true;
        break;
      }
    }
    const Eigen::Matrix<double, 6, 1> x = pr.H.ldlt().solve(-pr.g);
    if (!x.allFinite()) break;
    const Eigen::Vector3d omega = x.head<3>(), tau = x.tail<3>();
    const double angle = omega.norm();
    const Eigen::Matrix3d dR =
        angle > 0 ? Eigen::AngleAxisd(angle, omega / angle).toRotationMatrix() : Eigen::Matrix3d::Identity();
    T = Pose{dR, tau} * T;
    ++res.iterations;
    if (angle < p.rotation_epsilon_rad && tau.norm() < p.translation_epsilon_m) {
      res.converged = true;
      break;
    }
  }
  T = T.orthonormalized();
  const Pairs fin = pair_up(source, target.impl(), T, p.max_correspondence_m, eye);
  res.T_target_source = T;
  res.fitness = static_cast<double>(fin.inliers) / static_cast<double>(source.size());
  res.inlier_rmse = fin.inliers ? std::sqrt(fin.sum_d2 / static_cast<double>(fin.inliers)) : 0.0;
  return res;
}

}  // namespace hvs::match
