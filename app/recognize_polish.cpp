#include "app/recognize_polish.hpp"

#include <Eigen/Geometry>

#include <cmath>
#include <unordered_map>

namespace hvs::app {
namespace {

/// Points in cubes of side `cell`: the nearest point within one cell side, by looking at the 27 cubes around.
class Grid {
 public:
  Grid(const std::vector<Eigen::Vector3d>& pts, double cell) : pts_(pts), cell_(cell) {
    for (size_t i = 0; i < pts.size(); ++i) cells_[key(cube(pts[i]))].push_back(static_cast<int>(i));
  }
  /// Index of the nearest point within `max_d` (<= cell), or -1.
  int nearest(const Eigen::Vector3d& q, double max_d, double& d2_out) const {
    const Eigen::Vector3i c = cube(q);
    int best = -1;
    double best_d2 = max_d * max_d;
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz) {
          auto it = cells_.find(key(c + Eigen::Vector3i(dx, dy, dz)));
          if (it == cells_.end()) continue;
          for (int i : it->second) {
            const double d2 = (pts_[i] - q).squaredNorm();
            if (d2 <= best_d2) best_d2 = d2, best = i;
          }
        }
    d2_out = best_d2;
    return best;
  }

 private:
  Eigen::Vector3i cube(const Eigen::Vector3d& p) const {
    return {static_cast<int>(std::floor(p.x() / cell_)), static_cast<int>(std::floor(p.y() / cell_)),
            static_cast<int>(std::floor(p.z() / cell_))};
  }
  static int64_t key(const Eigen::Vector3i& c) {
    return (static_cast<int64_t>(c.x() & 0x1fffff) << 42) | (static_cast<int64_t>(c.y() & 0x1fffff) << 21) |
           static_cast<int64_t>(c.z() & 0x1fffff);
  }
  const std::vector<Eigen::Vector3d>& pts_;
  double cell_;
  std::unordered_map<int64_t, std::vector<int>> cells_;
};

/// The model's sample points that face the camera at the origin, in the camera frame.
std::vector<Eigen::Vector3d> facing_points(const match::CandidateModel& m, const Pose& T, double min_cos) {
  std::vector<Eigen::Vector3d> out;
  const auto& p = m.target.points();
  const auto& n = m.target.normals();
  for (size_t i = 0; i < p.size(); ++i) {
    const Eigen::Vector3d x = T * p[i].cast<double>();
    if ((T.R * n[i].cast<double>()).dot(x) < -min_cos * x.norm()) out.push_back(x);
  }
  return out;
}

}  // namespace

match::Candidate polish_candidate(const std::vector<Eigen::Vector3f>& segment_points, const match::CandidateModel& model,
                                  const match::Candidate& candidate, const PolishParams& params) {
  std::vector<Eigen::Vector3d> seg;
  seg.reserve(segment_points.size());
  for (const auto& p : segment_points) seg.push_back(p.cast<double>());
  const Grid seg_grid(seg, params.max_pair_m);
  Pose T = candidate.T_cam_model;
  for (int it = 0; it < params.max_iterations; ++it) {
    const std::vector<Eigen::Vector3d> facing = facing_points(model, T, params.min_view_cos);
    const Grid model_grid(facing, params.max_pair_m);
    std::vector<Eigen::Vector3d> from, to;  // model point (camera frame) -> segment point
    double d2;
    for (const auto& s : seg)
      if (int j = model_grid.nearest(s, params.max_pair_m, d2); j >= 0) from.push_back(facing[j]), to.push_back(s);
    for (const auto& q : facing)
      if (int j = seg_grid.nearest(q, params.max_pair_m, d2); j >= 0) from.push_back(q), to.push_back(seg[j]);
    if (from.size() < 10) return candidate;
    Eigen::Matrix3Xd A(3, from.size()), B(3, to.size());
    for (size_t i = 0; i < from.size(); ++i) A.col(static_cast<Eigen::Index>(i)) = from[i], B.col(static_cast<Eigen::Index>(i)) = to[i];
    const Eigen::Matrix4d D = Eigen::umeyama(A, B, false);
    const Pose delta{D.topLeftCorner<3, 3>(), D.topRightCorner<3, 1>()};
    T = (delta * T).orthonormalized();
    const double angle = Eigen::AngleAxisd(delta.R).angle();
    if (delta.t.norm() < params.translation_epsilon_m && angle < params.rotation_epsilon_rad) break;
  }
  if ((T.t - candidate.T_cam_model.t).norm() > params.max_move_m) return candidate;
  // Fitness and RMSE as match::Candidate defines them (segment points with a model point within the distance).
  const std::vector<Eigen::Vector3d> all = [&] {
    std::vector<Eigen::Vector3d> v;
    for (const auto& p : model.target.points()) v.push_back(T * p.cast<double>());
    return v;
  }();
  const Grid model_grid(all, params.score_distance_m);
  size_t inliers = 0;
  double sum2 = 0, d2;
  for (const auto& s : seg)
    if (model_grid.nearest(s, params.score_distance_m, d2) >= 0) ++inliers, sum2 += d2;
  match::Candidate out = candidate;
  out.T_cam_model = T;
  out.fitness = seg.empty() ? 0 : static_cast<double>(inliers) / static_cast<double>(seg.size());
  out.inlier_rmse = inliers ? std::sqrt(sum2 / static_cast<double>(inliers)) : 0;
  return out;
}

}  // namespace hvs::app
