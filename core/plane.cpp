#include "core/plane.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <cmath>
#include <random>
#include <sstream>

namespace hvs {
namespace {

Status check_points(const char* what, const std::vector<Eigen::Vector3f>& pts) {
  for (size_t i = 0; i < pts.size(); ++i)
    if (!pts[i].allFinite()) return Error{std::string(what) + ": point " + std::to_string(i) + " is not finite"};
  return Status::Ok();
}

std::vector<int> band(const std::vector<Eigen::Vector3f>& pts, const Plane& pl, double th) {
  std::vector<int> in;
  for (size_t i = 0; i < pts.size(); ++i)
    if (std::abs(pl.signed_distance(pts[i].cast<double>())) <= th) in.push_back(static_cast<int>(i));
  return in;
}

Plane refit(const std::vector<Eigen::Vector3f>& pts, const std::vector<int>& idx) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (int i : idx) mean += pts[i].cast<double>();
  mean /= static_cast<double>(idx.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (int i : idx) {
    const Eigen::Vector3d q = pts[i].cast<double>() - mean;
    cov += q * q.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
  Plane pl;
  pl.normal = es.eigenvectors().col(0).normalized();
  pl.d = -pl.normal.dot(mean);
  return pl;
}

}  // namespace

Status PlaneParams::validate() const {
  if (!(std::isfinite(distance_threshold_m) && distance_threshold_m > 0)) {
    std::ostringstream os;
    os << "plane: distance_threshold_m must be finite and > 0 (got " << distance_threshold_m << ")";
    return Error{os.str(), ErrorCode::InvalidArgument};
  }
  if (max_iterations < 1) return Error{"plane: max_iterations must be >= 1 (got " + std::to_string(max_iterations) + ")"};
  if (!(confidence > 0 && confidence < 1)) {
    std::ostringstream os;
    os << "plane: confidence must be in (0, 1) (got " << confidence << ")";
    return Error{os.str()};
  }
  if (min_inliers < 3) return Error{"plane: min_inliers must be >= 3"};
  return Status::Ok();
}

Result<PlaneFit> fit_plane_ransac(const std::vector<Eigen::Vector3f>& pts, const PlaneParams& p,
                                  const Eigen::Vector3d& viewpoint) {
  if (Status s = p.validate(); !s) return s.error();
  if (pts.size() < 3) return Error{"plane: need at least 3 points, got " + std::to_string(pts.size())};
  if (Status s = check_points("plane", pts); !s) return s.error();
  if (!viewpoint.allFinite()) return Error{"plane: the viewpoint is not finite"};
  std::mt19937 rng(p.seed);
  std::uniform_int_distribution<size_t> pick(0, pts.size() - 1);
  size_t best_count = 0;
  Plane best;
  int needed = p.max_iterations;
  for (int it = 0; it < needed && it < p.max_iterations; ++it) {
    const Eigen::Vector3d a = pts[pick(rng)].cast<double>(), b = pts[pick(rng)].cast<double>(),
                          c = pts[pick(rng)].cast<double>();
    const Eigen::Vector3d n = (b - a).cross(c - a);
    if (n.norm() < 1e-12) continue;
    Plane pl{n.normalized(), 0};
    pl.d = -pl.normal.dot(a);
    size_t count = 0;
    for (const auto& q : pts) count += std::abs(pl.signed_distance(q.cast<double>())) <= p.distance_threshold_m;
    if (count > best_count) {
      best_count = count, best = pl;
      // Adaptive stop: iterations for `confidence` to draw one all-inlier sample at this inlier ratio.
      const double w = static_cast<double>(count) / pts.size();
      const double miss = 1 - w * w * w;
      if (miss <= 0) break;
      needed = static_cast<int>(std::ceil(std::log(1 - p.confidence) / std::log(miss)));
    }
  }
  if (best_count < p.min_inliers) {
    std::ostringstream os;
    os << "plane: no plane with at least " << p.min_inliers << " inliers (best has " << best_count << ")";
    return Error{os.str()};
  }
  PlaneFit fit;
  fit.plane = refit(pts, band(pts, best, p.distance_threshold_m));
  fit.inliers = band(pts, fit.plane, p.distance_threshold_m);
  if (fit.inliers.size() < p.min_inliers) fit.plane = best, fit.inliers = band(pts, best, p.distance_threshold_m);
  if (fit.plane.signed_distance(viewpoint) < 0) fit.plane.normal = -fit.plane.normal, fit.plane.d = -fit.plane.d;
  double s2 = 0;
  for (int i : fit.inliers) s2 += std::pow(fit.plane.signed_distance(pts[i].cast<double>()), 2);
  fit.inlier_rmse = std::sqrt(s2 / static_cast<double>(fit.inliers.size()));
  return fit;
}

}  // namespace hvs
