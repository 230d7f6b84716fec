#pragma once
// Rigid transforms. T_cam_model takes model coordinates [m] to camera coordinates [m] (BOP cam_R_m2c, cam_t_m2c).
#include <Eigen/Core>
#include <Eigen/Geometry>

#include "core/result.hpp"

namespace hvs {

struct Pose {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  ///< rotation, row-major on the wire
  Eigen::Vector3d t = Eigen::Vector3d::Zero();      ///< translation [m]

  Eigen::Vector3d operator*(const Eigen::Vector3d& p) const { return R * p + t; }
  Pose operator*(const Pose& o) const { return {R * o.R, R * o.t + t}; }
  Pose inverse() const { return {R.transpose(), -(R.transpose() * t)}; }
  Eigen::Matrix4d matrix() const;

  /// Checks finiteness and that R is a rotation: |R^T R - I| <= tol elementwise and det(R) > 0.
  Status validate(double orthonormal_tol = 1e-4) const;
  /// The same pose with R replaced by the nearest rotation (SVD projection onto SO(3)); t unchanged.
  Pose orthonormalized() const;
  /// Builds a pose from 9 row-major rotation numbers and 3 translation numbers [m].
  static Pose from_row_major(const double R9[9], const double t3[3]);
};

}  // namespace hvs
