#pragma once
// Physical consistency between two object hypotheses (warehouse-picking system, DESIGN.md). The seed system's
// rule: C(h_i, h_j) = 0 when their oriented bounding boxes, each shrunk about its centre by a factor (default 0.9),
// intersect. hvs's default (verify/scene.hpp, CollisionTest::Solid) keeps the full boxes as the broad phase and
// decides the pairs they cannot clear by the interpenetration of the two models themselves (interpenetration()).
// The test is the exact separating-axis test of Gottschalk, Lin & Manocha (1996, "OBBTree"): two boxes are
// disjoint iff their projections are disjoint on one of 15 axes — the 3 face normals of each box and the 9
// cross products of an edge direction of one with an edge direction of the other.
#include <limits>

#include "core/model.hpp"
#include "core/pose.hpp"
#include "core/solid.hpp"

namespace hvs {

/// A box in the camera frame: centre [m], axes (columns, a rotation), half extents [m].
struct WorldBox {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  Eigen::Matrix3d axes = Eigen::Matrix3d::Identity();
  Eigen::Vector3d half = Eigen::Vector3d::Zero();
};

/// The model-space box `obb` placed by `T_cam_model`, its half extents scaled by `shrink`.
WorldBox place_box(const OrientedBox& obb, const Pose& T_cam_model, double shrink = 1.0);

/// True when the two (closed) boxes share a point: no separating axis among the 15 (touching counts).
bool boxes_intersect(const WorldBox& a, const WorldBox& b);

/// C(h_i, h_j) of the source system: false (inconsistent) when the boxes shrunk by `shrink` intersect.
bool physically_consistent(const OrientedBox& a, const Pose& Ta, const OrientedBox& b, const Pose& Tb,
                           double shrink = 0.9);

/// How deep two posed solids (core/solid.hpp) interpenetrate [m]: a lower bound on their penetration depth (the
/// shortest translation that separates them), the larger of two that each hold for any shapes:
///   - the deepest point of either surface inside the other solid (a point at depth d stays inside while the
///     other moves less than d);
///   - the thickness of the thickest part they share, 2 x the largest min(depth inside a, depth inside b) over
///     the points inside both (a ball of that radius lies in both; moved apart by less than its diameter, the two
///     balls still meet). This one sees a duplicate of a thin disc moved sideways, whose surfaces lie at most half
///     the thickness inside each other.
/// Objects that touch give about 0 whatever their shapes (a box resting on a torus, a bunny against a cone); a face
/// pushed d into a face gives about d. Walks the surface samples and the interior cells of the smaller solid and
/// refines the best cells on a quarter-cell lattice; returns as soon as the value exceeds `stop_above_m` (the
/// caller only needs to know that).
double interpenetration(const SolidModel& a, const Pose& Ta, const SolidModel& b, const Pose& Tb,
                        double stop_above_m = std::numeric_limits<double>::infinity());

}  // namespace hvs
