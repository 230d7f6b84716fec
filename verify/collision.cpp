#include "verify/collision.hpp"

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

}  // namespace hvs
