#pragma once
// A last refinement of a candidate's pose: symmetric point-to-point ICP between the segment and the model's
// camera-facing sample points. Point-to-plane ICP (match/icp.hpp) cannot see a slide along a direction that
// every visible face is parallel to -- a box seen on its top and its front slides along its length -- and such a
// slide of a few millimetres moves a printed label out of its correlation sites. Point pairs in both directions
// pull the outline of the model onto the outline of the segment.
#include <Eigen/Core>
#include <vector>

#include "core/pose.hpp"
#include "match/candidates.hpp"

namespace hvs::match {

struct PolishParams {
  double max_pair_m = 0.008;            ///< pairs farther apart are not used [m]
  int max_iterations = 40;              ///< Umeyama updates at most
  double translation_epsilon_m = 2e-5;  ///< stop when an update moves less than this [m] ...
  double rotation_epsilon_rad = 2e-5;   ///< ... and turns less than this [rad]
  double score_distance_m = 0.01;       ///< fitness / RMSE as match::Candidate defines them, at this distance [m]
  /// Model points seen more obliquely than this (cosine between normal and line of sight) are left out: range
  /// sensors rarely measure such surfaces, and an unmeasured face would pull the model off along the slide.
  double min_view_cos = 0.3;
  double max_move_m = 0.02;             ///< a polish that moves the model farther than this is discarded [m]
  /// When all facing faces are parallel to one direction (the smallest eigenvalue of their normals' scatter is
  /// below this share of the largest), the model's facing extent along it is centred on the segment's ...
  double slide_eigen_ratio = 0.02;
  double slide_quantile = 0.02;         ///< ... both extents measured between this quantile and 1 - it

  /// Names the first bad field: distances and epsilons finite and > 0, max_iterations >= 1, min_view_cos in [0, 1).
  Status validate() const;
};

/// The candidate with its pose polished and fitness / inlier_rmse recomputed over the segment's points (camera
/// frame [m], the camera at the origin; subsample them first: every point is used). Both sides are IcpTargets,
/// built once and shared by every polish: with lookup tables (IcpTarget::with_lookup, margins >= max_pair_m
/// and score_distance_m) a pairing costs one array read. The candidate comes back unchanged when fewer than 10
/// pairs are found or the pose would move farther than max_move_m.
Candidate polish_candidate(const IcpTarget& segment, const CandidateModel& model, const Candidate& candidate,
                           const PolishParams& params = {});

}  // namespace hvs::match
