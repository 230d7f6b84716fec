#include "match/polish.hpp"

#include <Eigen/Geometry>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <utility>

#include "match/segment.hpp"

namespace hvs::match {

Status PolishParams::validate() const {
  for (auto [what, v] : {std::pair{"polish: max_pair_m", max_pair_m},
                         {"polish: translation_epsilon_m", translation_epsilon_m},
                         {"polish: rotation_epsilon_rad", rotation_epsilon_rad},
                         {"polish: score_distance_m", score_distance_m},
                         {"polish: max_move_m", max_move_m}})
    if (Status s = detail::require_positive(what, v); !s) return s;
  if (max_iterations < 1) return Error{"polish: max_iterations must be >= 1 (got " + std::to_string(max_iterations) + ")"};
  if (!(slide_eigen_ratio >= 0 && slide_eigen_ratio < 1))
    return Error{"polish: slide_eigen_ratio must be in [0, 1) (got " + std::to_string(slide_eigen_ratio) + ")"};
  if (!(slide_quantile >= 0 && slide_quantile < 0.5))
    return Error{"polish: slide_quantile must be in [0, 0.5) (got " + std::to_string(slide_quantile) + ")"};
  if (!(min_view_cos >= 0 && min_view_cos < 1))
    return Error{"polish: min_view_cos must be in [0, 1) (got " + std::to_string(min_view_cos) + ")"};
  return Status::Ok();
}

namespace {

/// The value below which a share `q` of `v` lies (v is reordered).
double quantile(std::vector<double>& v, double q) {
  const size_t k = std::min(v.size() - 1, static_cast<size_t>(q * static_cast<double>(v.size())));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

/// When every facing model face is parallel to one direction u (the smallest eigenvalue of the normals' scatter
/// is below slide_eigen_ratio of the largest), pairs cannot fix a slide along u: shift the model along u so that
/// the middle of its facing points' extent along u (robust: quantiles slide_quantile and 1 - slide_quantile)
/// meets the middle of the segment's.
Pose align_extent(const std::vector<Eigen::Vector3f>& seg, const std::vector<Eigen::Vector3f>& mp,
                  const std::vector<Eigen::Vector3f>& mn, const Pose& T, const PolishParams& params) {
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  std::vector<Eigen::Vector3d> facing;
  for (size_t i = 0; i < mp.size(); ++i) {
    const Eigen::Vector3d x = T * mp[i].cast<double>(), n = T.R * mn[i].cast<double>();
    if (n.dot(x) >= -params.min_view_cos * x.norm()) continue;
    facing.push_back(x);
    scatter += n * n.transpose();
  }
  if (facing.size() < 20) return T;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(scatter);
  if (eig.eigenvalues()(0) > params.slide_eigen_ratio * eig.eigenvalues()(2)) return T;  // no free direction
  const Eigen::Vector3d u = eig.eigenvectors().col(0);
  std::vector<double> a, b;
  for (const auto& x : facing) a.push_back(u.dot(x));
  for (const auto& s : seg) b.push_back(u.dot(s.cast<double>()));
  const double q = params.slide_quantile;
  const double mid_model = 0.5 * (quantile(a, q) + quantile(a, 1 - q));
  const double mid_seg = 0.5 * (quantile(b, q) + quantile(b, 1 - q));
  return Pose{T.R, T.t + (mid_seg - mid_model) * u};
}

}  // namespace

Candidate polish_candidate(const IcpTarget& segment, const CandidateModel& model, const Candidate& candidate,
                           const PolishParams& params) {
  const std::vector<Eigen::Vector3f>& seg = segment.points();
  if (seg.size() < 10 || !params.validate()) return candidate;
  const IcpTarget& seg_tree = segment;
  const IcpTarget& model_tree = model.target;
  const auto& mp = model.target.points();
  const auto& mn = model.target.normals();
  const float max_d2 = static_cast<float>(params.max_pair_m * params.max_pair_m);
  // Model point i faces the camera at pose T (seen less obliquely than min_view_cos): with the camera at
  // c = R^T (-t) in the model frame, g = n . (p - c) is the normal's product with the line of sight (rotations
  // keep products and lengths), and the point faces when g < -min_view_cos |p - c|, i.e. g < 0 and
  // g^2 > min_view_cos^2 |p - c|^2: no square root, and no point moved into the camera frame to be tested.
  const double cos2 = params.min_view_cos * params.min_view_cos;
  auto faces_camera = [&](const Eigen::Vector3d& c, size_t i) {
    const Eigen::Vector3d v = mp[i].cast<double>() - c;
    const double g = mn[i].cast<double>().dot(v);
    return g < 0 && g * g > cos2 * v.squaredNorm();
  };
  struct Pairs {
    std::vector<Eigen::Vector3d> from, to;  // model point (camera frame) -> segment point
  };
  // The pairs at the current pose, at the best update tried so far, and at the one being tried: every pass
  // collects its pairs, so the pose an iteration moves to needs no second pass. The buffers stay with the
  // thread between polishes (a polish is short: fresh ones would cost it a page fault per 4 KiB they grow).
  thread_local Pairs current, best_pairs, trial_pairs;
  // The pairs at pose T (into `out`) and the truncated symmetric chamfer cost: the mean of min(d^2,
  // max_pair^2) over the segment points and over the facing model points. An overhang of the model beyond
  // the segment's outline costs in proportion to its size, so the cost sees the slide that the pairs only
  // nudge.
  // Per pass: the model points facing the camera at T (in order), a flag per model point, and the facing
  // points at T (camera frame; the others' entries are stale).
  thread_local std::vector<uint32_t> faces;
  thread_local std::vector<char> faces_flag;
  thread_local std::vector<Eigen::Vector3d> at_T;
  auto pass = [&](const Pose& T, Pairs& out) {
    std::vector<Eigen::Vector3d>& from = out.from;
    std::vector<Eigen::Vector3d>& to = out.to;
    from.clear(), to.clear();
    const Pose T_model_cam = T.inverse();
    // The facing model points first, as both directions ask (the segment's pairs only with facing ones).
    const Eigen::Vector3d eye = T_model_cam.t;  // the camera in the model frame
    faces.clear(), faces_flag.assign(mp.size(), 0), at_T.resize(mp.size());
    for (size_t i = 0; i < mp.size(); ++i)
      if (faces_camera(eye, i)) {
        at_T[i] = T * mp[i].cast<double>();
        faces.push_back(static_cast<uint32_t>(i)), faces_flag[i] = 1;
      }
    size_t j;
    float d2;
    double cost_seg = 0, cost_model = 0;
    // Segment -> nearest model point (searched in the model frame; paired when that point faces the camera).
    for (const auto& s : seg) {
      const Eigen::Vector3f q = (T_model_cam * s.cast<double>()).cast<float>();
      const bool near = model_tree.nearest(q, j, d2) && d2 <= max_d2;
      cost_seg += near ? d2 : max_d2;
      if (near && faces_flag[j]) from.push_back(at_T[j]), to.push_back(s.cast<double>());
    }
    // Facing model point -> nearest segment point.
    for (uint32_t i : faces) {
      const Eigen::Vector3d& x = at_T[i];
      const bool near = seg_tree.nearest(x.cast<float>(), j, d2) && d2 <= max_d2;
      cost_model += near ? d2 : max_d2;
      if (near) from.push_back(x), to.push_back(seg[j].cast<double>());
    }
    const size_t n_model = faces.size();
    return cost_seg / static_cast<double>(seg.size()) + (n_model ? cost_model / static_cast<double>(n_model) : max_d2);
  };
  // Besl and McKay's acceleration: each update (Umeyama on the pairs, as a turn about the pairs' centroid and a
  // shift) is tried 1, 2, 4, ... 32 times over along its own direction while the cost keeps falling.
  auto scaled = [](const Pose& delta, const Eigen::Vector3d& c, double k) {
    const Eigen::AngleAxisd aa(delta.R);
    const Eigen::Matrix3d R = Eigen::AngleAxisd(k * aa.angle(), aa.axis()).toRotationMatrix();
    const Eigen::Vector3d shift = delta.R * c + delta.t - c;  // delta = turn about c, then this shift
    return Pose{R, c + k * shift - R * c};
  };
  Pose T = candidate.T_cam_model;
  double cost = pass(T, current);
  for (int it = 0; it < params.max_iterations; ++it) {
    const size_t n_pairs = current.from.size();
    if (n_pairs < 10) return candidate;
    const Eigen::Map<const Eigen::Matrix3Xd> A(current.from.front().data(), 3, static_cast<Eigen::Index>(n_pairs));
    const Eigen::Map<const Eigen::Matrix3Xd> B(current.to.front().data(), 3, static_cast<Eigen::Index>(n_pairs));
    const Eigen::Matrix4d D = Eigen::umeyama(A, B, false);
    const Pose delta{D.topLeftCorner<3, 3>(), D.topRightCorner<3, 1>()};
    const Eigen::Vector3d c = A.rowwise().mean();
    Pose best = (delta * T).orthonormalized();
    double best_cost = pass(best, best_pairs);
    for (double k = 2; k <= 32; k *= 2) {
      const Pose trial = (scaled(delta, c, k) * T).orthonormalized();
      const double trial_cost = pass(trial, trial_pairs);
      if (trial_cost >= best_cost) break;
      best = trial, best_cost = trial_cost;
      std::swap(best_pairs, trial_pairs);
    }
    const Pose step = best * T.inverse();
    const double moved = (best.t - T.t).norm(), turned = Eigen::AngleAxisd(step.R).angle();
    if (best_cost > cost) break;  // the update does not help any more
    T = best;
    cost = best_cost;
    std::swap(current, best_pairs);  // the pairs at T, as a pass at T would collect them
    if (moved < params.translation_epsilon_m && turned < params.rotation_epsilon_rad) break;
  }
  T = align_extent(seg, mp, mn, T, params);
  if ((T.t - candidate.T_cam_model.t).norm() > params.max_move_m) return candidate;
  // Fitness and RMSE as match::Candidate defines them (segment points with a model point within the distance).
  const Pose T_model_cam = T.inverse();
  const float score_d2 = static_cast<float>(params.score_distance_m * params.score_distance_m);
  size_t inliers = 0;
  double sum2 = 0;
  for (const auto& s : seg) {
    size_t j;
    float d2;
    if (model_tree.nearest((T_model_cam * s.cast<double>()).cast<float>(), j, d2) && d2 <= score_d2) ++inliers, sum2 += d2;
  }
  Candidate out = candidate;
  out.T_cam_model = T;
  out.fitness = static_cast<double>(inliers) / static_cast<double>(seg.size());
  out.inlier_rmse = inliers ? std::sqrt(sum2 / static_cast<double>(inliers)) : 0;
  return out;
}

}  // namespace hvs::match
