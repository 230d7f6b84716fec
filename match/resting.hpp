#pragma once
// Stable resting orientations of a model on a horizontal support: the faces of its convex hull on which it
// stands without tipping over.
#include <Eigen/Core>
#include <vector>

#include "core/model.hpp"

namespace hvs::match {

struct RestingParams {
  double merge_angle_rad = 0.0873;     ///< hull facets whose normals differ by less than this (5 deg) form one face
  double min_margin_fraction = 0.02;   ///< the centre of mass must project this far (x diameter) inside the face
  size_t max_orientations = 8;         ///< keep the largest faces

  Status validate() const;
};

struct RestingOrientation {
  Eigen::Vector3d down = -Eigen::Vector3d::UnitZ();  ///< outward unit normal of the face it stands on (model frame)
  double support_offset_m = 0;  ///< the face lies in the plane x . down = support_offset_m (model frame) [m]
  double margin_m = 0;          ///< distance of the centre of mass's projection inside the face polygon [m]
  double face_area_m2 = 0;      ///< area of the hull facets merged into the face [m^2]
};

/// Centre of mass of a uniform solid: the signed-tetrahedra volume centroid of a closed mesh, the area-weighted
/// centroid of an open one (|volume| ~ 0), the mean of a point set.
Eigen::Vector3d centre_of_mass(const Model& model);

/// The convex hull (qhull through PCL) of the model's vertices; its triangles grouped into faces by normal
/// (merge_angle_rad); a face is a resting orientation when the centre of mass projects inside the face's
/// polygon (the 2D hull of its vertices) with at least min_margin_fraction x diameter to spare. Largest faces
/// first. When no face qualifies (a sphere, say), the 6 faces of the model's OBB are returned with margin 0.
/// Errors: bad params, fewer than 4 vertices, a hull that cannot be built (all points coplanar).
Result<std::vector<RestingOrientation>> resting_orientations(const Model& model, const RestingParams& params = {});

}  // namespace hvs::match
