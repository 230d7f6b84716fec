#include "core/pose.hpp"

#include <Eigen/SVD>
#include <cmath>
#include <sstream>

namespace hvs {

Eigen::Matrix4d Pose::matrix() const {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = R;
  m.topRightCorner<3, 1>() = t;
  return m;
}

Status Pose::validate(double orthonormal_tol) const {
  if (!R.allFinite() || !t.allFinite()) return Error{"pose contains a non-finite value (NaN or Inf)"};
  const double dev = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (!(dev <= orthonormal_tol)) {
    std::ostringstream os;
    os << "rotation is not orthonormal: max |R^T R - I| = " << dev << " exceeds " << orthonormal_tol;
    return Error{os.str()};
  }
  const double det = R.determinant();
  if (!(det > 0)) {
    std::ostringstream os;
    os << "rotation has determinant " << det << " (a reflection, not a rotation)";
    return Error{os.str()};
  }
  return Status::Ok();
}

Pose Pose::orthonormalized() const {
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d U = svd.matrixU();
  if ((U * svd.matrixV().transpose()).determinant() < 0) U.col(2) = -U.col(2);
  return {U * svd.matrixV().transpose(), t};
}

Pose Pose::from_row_major(const double R9[9], const double t3[3]) {
  Pose p;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) p.R(r, c) = R9[3 * r + c];
  p.t = Eigen::Vector3d(t3[0], t3[1], t3[2]);
  return p;
}

}  // namespace hvs
