#include "match/plane.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <cmath>
#include <random>
#include <sstream>

namespace hvs::match {
namespace {

Status check_points(const char* what, const std::vector<Eigen::Vector3f>& pts) {
  for (size_t i = 0; i < pts.size(); ++i)
    if (!pts[i].allFinite()) return Error{std::string(what) + ": point " + std::to_string(i) + " is not finite"};
  return Status::Ok();
}

}  // namespace

Status AboveParams::validate() const {
  if (std::isnan(min_height_m) || std::isnan(max_height_m) || !(max_height_m >= min_height_m)) {
    std::ostringstream os;
    os << "above plane: need min_height_m <= max_height_m (got " << min_height_m << ", " << max_height_m << ")";
    return Error{os.str()};
  }
  return Status::Ok();
}

Result<std::vector<int>> segment_above_plane(const std::vector<Eigen::Vector3f>& pts, const Plane& plane,
                                             const AboveParams& p) {
  if (Status s = p.validate(); !s) return s.error();
  if (!plane.normal.allFinite() || !std::isfinite(plane.d) || std::abs(plane.normal.norm() - 1) > 1e-6)
    return Error{"above plane: the plane needs a finite unit normal and a finite d"};
  if (Status s = check_points("above plane", pts); !s) return s.error();
  std::vector<int> out;
  for (size_t i = 0; i < pts.size(); ++i) {
    const double h = plane.signed_distance(pts[i].cast<double>());
    if (h >= p.min_height_m && h <= p.max_height_m) out.push_back(static_cast<int>(i));
  }
  return out;
}

Result<FramePoints> segment_above_plane(const DepthImage& depth, const Camera& camera, const Plane& plane,
                                        const AboveParams& p) {
  auto all = frame_points(depth, camera);
  if (!all) return all.error();
  auto idx = segment_above_plane(all->points, plane, p);
  if (!idx) return idx.error();
  FramePoints out;
  for (int i : *idx) out.points.push_back(all->points[i]), out.pixels.push_back(all->pixels[i]);
  return out;
}

}  // namespace hvs::match
