#pragma once
// Physical consistency between two object hypotheses (warehouse-picking system, DESIGN.md): C(h_i, h_j) = 0
// when their oriented bounding boxes, each shrunk about its centre by a factor (default 0.9), intersect.
// The test is the exact separating-axis test of Gottschalk, Lin & Manocha (1996, "OBBTree"): two boxes are
// disjoint iff their projections are disjoint on one of 15 axes — the 3 face normals of each box and the 9
// cross products of an edge direction of one with an edge direction of the other.
#include "core/model.hpp"
#include "core/pose.hpp"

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

}  // namespace hvs
