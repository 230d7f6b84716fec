#include "verify/collision.hpp"

#include <algorithm>
#include <vector>

#include <cmath>

namespace hvs {

WorldBox place_box(const OrientedBox& obb, const Pose& T, double shrink) {
  return {T * obb.center, T.R * obb.axes, obb.half_extents * shrink};
}

// Gottschalk et al. 1996, section 4: in A's frame, with R = A^T B and t the centre offset, an axis L separates
// the boxes when |t . L| > r_A(L) + r_B(L). A small epsilon on |R| keeps near-parallel edge pairs, whose
// cross products vanish, from producing false separations (the face axes cover those cases).
bool boxes_intersect(const WorldBox& a, const WorldBox& b) {
  const Eigen::Matrix3d R = a.axes.transpose() * b.axes;
  const Eigen::Vector3d t = a.axes.transpose() * (b.center - a.center);
  Eigen::Matrix3d absR = R.cwiseAbs().array() + 1e-9;
  const Eigen::Vector3d& ea = a.half;
  const Eigen::Vector3d& eb = b.half;
  for (int i = 0; i < 3; ++i)  // A's face normals
    if (std::abs(t[i]) > ea[i] + absR.row(i).dot(eb)) return false;
  for (int j = 0; j < 3; ++j)  // B's face normals
    if (std::abs(t.dot(R.col(j))) > ea.dot(absR.col(j)) + eb[j]) return false;
  for (int i = 0; i < 3; ++i)  // A_i x B_j
    for (int j = 0; j < 3; ++j) {
      const int i1 = (i + 1) % 3, i2 = (i + 2) % 3, j1 = (j + 1) % 3, j2 = (j + 2) % 3;
      const double ra = ea[i1] * absR(i2, j) + ea[i2] * absR(i1, j);
      const double rb = eb[j1] * absR(i, j2) + eb[j2] * absR(i, j1);
      const double d = std::abs(t[i2] * R(i1, j) - t[i1] * R(i2, j));
      if (d > ra + rb) return false;
    }
  return true;
}

bool physically_consistent(const OrientedBox& a, const Pose& Ta, const OrientedBox& b, const Pose& Tb,
                           double shrink) {
  return !boxes_intersect(place_box(a, Ta, shrink), place_box(b, Tb, shrink));
}

namespace {

// The deepest point of `surface` (in its own model frame; T maps it into the probe's frame) inside `probe` [m].
double surface_depth(const std::vector<Eigen::Vector3f>& surface, const Pose& T, const SolidModel& probe, double best,
                     double stop_above_m) {
  for (const Eigen::Vector3f& q : surface) {
    const double d = -probe.distance(T * q.cast<double>());
    if (d > best) best = d;
    if (best > stop_above_m) break;
  }
  return best;
}

}  // namespace

double interpenetration(const SolidModel& a, const Pose& Ta, const SolidModel& b, const Pose& Tb, double stop_above_m) {
  const Pose T_ab = Ta.inverse() * Tb;  // b's frame -> a's frame
  const Pose T_ba = T_ab.inverse();
  // 1. Each surface into the other solid.
  double best = surface_depth(b.surface(), T_ab, a, 0, stop_above_m);
  if (best > stop_above_m) return best;
  best = surface_depth(a.surface(), T_ba, b, best, stop_above_m);
  if (best > stop_above_m) return best;
  // 2. The thickness of the shared part: walk the solid with fewer interior cells, evaluate the other's distance
  // at each cell centre.
  const bool swap = b.interior().size() < a.interior().size();
  const SolidModel& walk = swap ? b : a;
  const SolidModel& probe = swap ? a : b;
  const Pose& T = swap ? T_ab : T_ba;  // walk frame -> probe frame
  double ball = 0;  // largest min(depth in walk, depth in probe) so far
  struct Seed {
    double v;
    Eigen::Vector3d p;
  };
  std::vector<Seed> seeds;
  for (const SolidModel::Cell& c : walk.interior()) {
    if (c.depth <= ball) continue;  // cannot beat the best: min(depth, .) <= depth
    const Eigen::Vector3d p = c.center.cast<double>();
    const double d = probe.distance(T * p);
    if (d >= 0) continue;
    const double v = std::min<double>(c.depth, -d);
    seeds.push_back({v, p});
    if (v > ball) ball = v;
    if (2 * ball > stop_above_m) return std::max(best, 2 * ball);
  }
  // The cells are a lattice: refine the best few on a quarter-cell lattice around them (both distances trilinear).
  std::sort(seeds.begin(), seeds.end(), [](const Seed& x, const Seed& y) { return x.v > y.v; });
  const double h = walk.cell_m() / 4;
  for (size_t k = 0; k < std::min<size_t>(seeds.size(), 8); ++k)
    for (int i = -2; i <= 2; ++i)
      for (int j = -2; j <= 2; ++j)
        for (int l = -2; l <= 2; ++l) {
          const Eigen::Vector3d p = seeds[k].p + h * Eigen::Vector3d(i, j, l);
          const double v = std::min(-walk.distance(p), -probe.distance(T * p));
          if (v > ball) ball = v;
        }
  return std::max(best, 2 * ball);
}

}  // namespace hvs
