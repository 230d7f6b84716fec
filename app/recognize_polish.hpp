#pragma once
// A last refinement of a candidate's pose for `hvs recognize`: symmetric point-to-point ICP between the segment
// and the model's camera-facing sample points. Point-to-plane ICP (match/icp.hpp) cannot see a slide along a
// direction that every visible face is parallel to -- a box seen on its top and its front slides along its
// length -- and such a slide of a few millimetres moves a printed label out of its correlation sites. Point pairs
// in both directions pull the outline of the model onto the outline of the segment.
#include <Eigen/Core>
#include <vector>

#include "core/pose.hpp"
#include "match/candidates.hpp"

namespace hvs::app {

struct PolishParams {
  double max_pair_m = 0.008;        ///< pairs farther apart are not used [m]
  int max_iterations = 40;
  double translation_epsilon_m = 2e-5;  ///< stop when an update moves less than this ...
  double rotation_epsilon_rad = 2e-5;   ///< ... and turns less than this
  double score_distance_m = 0.01;   ///< fitness / RMSE as match::Candidate defines them, at this distance [m]
  /// Model points seen more obliquely than this (cosine between normal and line of sight) are left out: range
  /// sensors rarely measure such surfaces, and an unmeasured face would pull the model off along the slide.
  double min_view_cos = 0.3;
  double max_move_m = 0.02;         ///< a polish that moves the model farther than this is discarded [m]
};

/// The candidate with its pose polished and fitness / inlier_rmse recomputed over `segment_points` (camera
/// frame [m], subsampled by the caller). Unchanged when fewer than 10 pairs are found or the pose moves too far.
match::Candidate polish_candidate(const std::vector<Eigen::Vector3f>& segment_points, const match::CandidateModel& model,
                                  const match::Candidate& candidate, const PolishParams& params = {});

}  // namespace hvs::app
