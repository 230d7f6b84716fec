#pragma once
// A global candidate generator for segments where the ICP starts do not converge: point-pair features
// (Drost, Ulrich, Navab, Ilic, "Model globally, match locally", CVPR 2010), the best-voted pose clusters
// refined by ICP. Own implementation: PCL 1.13's PPFRegistration writes one element past its accumulator
// rows (aux_size = floor(2 pi / step), bins up to that value) and corrupts the heap.
#include <memory>
#include <vector>

#include "match/candidates.hpp"

namespace hvs::match {

struct PpfParams {
  double model_voxel_fraction = 0.04;      ///< model sample spacing, x model diameter
  double scene_voxel_fraction = 0.04;      ///< segment sample spacing, x model diameter
  double angle_step_rad = 0.2094;          ///< feature angle discretisation (12 deg)
  double distance_step_fraction = 0.04;    ///< feature distance discretisation, x model diameter
  int scene_reference_sampling = 5;        ///< every n-th segment point is a reference point (Drost et al.: 1/5)
  double position_cluster_fraction = 0.1;  ///< poses closer than this (x diameter) ...
  double rotation_cluster_rad = 0.5236;    ///< ... and this (30 deg) vote together
  int normal_neighbours = 12;              ///< PCA neighbourhood of the segment normals
  int max_candidates = 3;                  ///< pose clusters (most votes first) refined and returned

  Status validate() const;
};

/// The model's point-pair feature table (every ordered pair of its voxel sample), built once per model.
class PpfModel {
 public:
  /// Errors: bad params, a model without normals or with fewer than 10 sampled points.
  static Result<PpfModel> create(const Model& model, const PpfParams& params = {});
  int model_id() const { return model_id_; }
  double diameter() const { return diameter_; }
  const PpfParams& params() const { return params_; }

  struct Impl;
  const Impl& impl() const { return *impl_; }

 private:
  int model_id_ = 0;
  double diameter_ = 0;
  PpfParams params_;
  std::shared_ptr<const Impl> impl_;
};

/// Drost's voting over the segment (camera frame [m], normals by PCA towards the camera): every
/// scene_reference_sampling-th point is a reference, paired with the points within one model diameter; the
/// pose of each reference's best (model point, angle) cell is clustered with the others; the max_candidates
/// clusters with most votes are refined with refine_candidate(icp_params) and returned best fitness first
/// (generator = PointPairFeatures).
/// Errors: bad params, fewer than 10 segment points, NaN point, models of different ids. The voting and the
/// refinements run on up to `threads` threads (0: one per core); the result does not depend on them.
Result<std::vector<Candidate>> ppf_candidates(const std::vector<Eigen::Vector3f>& segment_points, const PpfModel& ppf,
                                              const CandidateModel& model, const CandidateParams& icp_params = {},
                                              size_t threads = 1);

}  // namespace hvs::match
