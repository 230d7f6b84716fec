#pragma once
// Object hypotheses for one segment and one model by multi-start ICP: the model's resting orientations on the
// support plane x N rotations about its normal, each start run a few iterations, the best K refined.
#include <Eigen/Core>
#include <memory>
#include <optional>
#include <vector>

#include "core/model.hpp"
#include "core/pose.hpp"
#include "match/icp.hpp"
#include "match/plane.hpp"
#include "match/resting.hpp"

namespace hvs {
class KdTree;
}

namespace hvs::match {

/// A model prepared once for matching: a voxel sample of its vertices with their normals in a kD-tree,
/// its centre of mass and resting orientations.
struct CandidateModelParams {
  double voxel_m = 0.004;  ///< model sample spacing [m]
  RestingParams resting;   ///< how resting orientations are found
  /// Closest-point lookup table of the sample (IcpTarget::with_lookup): cell side [m], 0 for none (kD-tree
  /// searches), and its margin [m], which must cover every pairing distance used with the model (the
  /// CandidateParams correspondences, the polish's pairs and scores).
  double lookup_cell_m = 0.002;
  double lookup_margin_m = 0.03;
  /// A half turn about a model axis is a symmetry of the shape when it moves no sample point farther than
  /// this x voxel_m from the sample (95 % of the points; all within 2x).
  double symmetry_tolerance_voxels = 1.0;

  Status validate() const;
};

struct CandidateModel {
  int model_id = 0;
  double diameter = 0;                        ///< [m]
  double spacing_m = 0;                       ///< the sample's voxel (CandidateModelParams::voxel_m) [m]
  IcpTarget target;                           ///< sampled model points + normals (model frame)
  Eigen::Vector3d centre_of_mass = Eigen::Vector3d::Zero();
  std::vector<RestingOrientation> resting;    ///< largest faces first
  /// Half turns S about the model's x, y or z axis (through its origin) that map the shape onto itself: a box
  /// has three. A pose T and T * S fit a segment equally well; only colour and correlation sites tell them apart.
  std::vector<Eigen::Matrix3d> symmetries;

  /// Errors: bad params, a model without vertices or normals, a hull that cannot be built.
  static Result<CandidateModel> create(const Model& model, const CandidateModelParams& params = {});
};

struct CandidateParams {
  int rotations_about_normal = 12;            ///< N starts per resting orientation, 360/N degrees apart
  int coarse_iterations = 5;                  ///< ICP iterations every start gets
  int refine_best = 3;                        ///< K starts (best fitness after the coarse run) refined
  int top_k = 3;                              ///< candidates returned at most
  double coarse_max_correspondence_m = 0.03;  ///< pairing distance of the coarse iterations [m]
  double fine_max_correspondence_m = 0.01;    ///< pairing distance of the refinement and the scores [m]
  int fine_max_iterations = 50;               ///< refinement iterations at most
  int fine_stall_iterations = 12;             ///< ... stopped after this many without a better fit (IcpParams)
  double segment_voxel_m = 0.004;             ///< segment points are subsampled on this grid [m] ...
  double coarse_segment_voxel_m = 0.008;      ///< ... and for the coarse iterations of every start on this one [m]
  double fine_rotation_epsilon_rad = 1e-4;    ///< the refinement has converged when an update turns less than
  double fine_translation_epsilon_m = 1e-5;   ///< this and moves less than this [m]
  bool reject_backfacing = true;              ///< pair only with model points facing the camera
  double duplicate_translation_m = 0.005;     ///< refined poses closer than this ...
  double duplicate_rotation_rad = 0.0873;     ///< ... and this (5 deg) count once
  /// The model coverage leaves out model points that face the camera but are hidden behind nearer ones (the
  /// inside of a mug): a z-buffer of the facing points over cells of this many sample spacings (at their median
  /// depth), a point more than two spacings behind its cell's nearest hidden. 0: every facing point counts.
  double coverage_occlusion_cells = 2;

  Status validate() const;
};

enum class Generator { MultiStartIcp, PointPairFeatures };

struct Candidate {
  int model_id = 0;
  Pose T_cam_model;          ///< model -> camera
  double fitness = 0;        ///< fraction of segment points with a model point within fine_max_correspondence_m
  double inlier_rmse = 0;    ///< over those points [m]
  double model_coverage = 0; ///< fraction of the model sample points facing the camera and not hidden behind
                             ///< its own nearer points (CandidateParams::coverage_occlusion_cells; other objects
                             ///< are not considered) with a segment point within fine_max_correspondence_m: low
                             ///< when a small segment fits on a large model
  int iterations = 0;        ///< ICP iterations, coarse + refinement
  bool converged = false;    ///< the refinement met the ICP epsilons
  int start = -1;            ///< index into the start poses; -1 for other generators
  Generator generator = Generator::MultiStartIcp;
};

/// The start poses (T_cam_model): with a support plane (normal towards the camera), each resting orientation
/// turned so its face lies on the plane, times N rotations about the plane normal; without one, the 24
/// rotations of the cube group. Each start is placed so that the centroid of its camera-facing model points
/// sits over the segment centroid (along the plane, then dropped onto the plane when there is one).
std::vector<Pose> start_poses(const std::vector<Eigen::Vector3f>& segment_points, const CandidateModel& model,
                              const std::optional<Plane>& support, int rotations_about_normal);

/// Multi-start ICP of the segment (camera frame [m]) against the model; candidates by fitness (then RMSE),
/// at most top_k. Errors: bad params, fewer than 10 segment points, NaN point. The starts (and the refinements)
/// run on up to `threads` threads (0: one per core); the result does not depend on them.
Result<std::vector<Candidate>> icp_candidates(const std::vector<Eigen::Vector3f>& segment_points,
                                              const CandidateModel& model, const std::optional<Plane>& support,
                                              const CandidateParams& params = {}, size_t threads = 1);

/// The candidate's twins under the model's shape symmetries (T_cam_model * S for each S), same scores.
std::vector<Candidate> symmetric_twins(const Candidate& c, const CandidateModel& model);

/// A segment made ready for refine_candidate once, for many poses: its sample at params.segment_voxel_m and
/// that sample's kD-tree (the coverage's). Errors: bad params, fewer than 10 points, a NaN point.
class RefineSegment {
 public:
  static Result<RefineSegment> create(const std::vector<Eigen::Vector3f>& segment_points,
                                      const CandidateParams& params = {});
  const std::vector<Eigen::Vector3f>& sample() const;
  const KdTree& tree() const;

 private:
  struct Impl;
  std::shared_ptr<const Impl> impl_;  // the tree refers to the sample: both live here, immutable
};

/// Refines a given pose with the fine ICP settings of `params` and scores it like icp_candidates does.
Result<Candidate> refine_candidate(const std::vector<Eigen::Vector3f>& segment_points, const CandidateModel& model,
                                   const Pose& T_cam_model, const CandidateParams& params = {});
/// The same on a prepared segment (made with the same params): the very same candidate.
Result<Candidate> refine_candidate(const RefineSegment& segment, const CandidateModel& model, const Pose& T_cam_model,
                                   const CandidateParams& params = {});

}  // namespace hvs::match
