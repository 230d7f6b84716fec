#pragma once
// A global candidate generator for segments where the ICP starts do not converge: point-pair features
// (Drost et al. 2010) voted through PCL's PPFRegistration, the winning pose refined by ICP.
#include <memory>
#include <vector>

#include "match/candidates.hpp"

namespace hvs::match {

struct PpfParams {
  double model_voxel_fraction = 0.04;      ///< model sample spacing, x model diameter
  double scene_voxel_fraction = 0.04;      ///< segment sample spacing, x model diameter
  double angle_step_rad = 0.2094;          ///< feature angle discretisation (12 deg)
  double distance_step_fraction = 0.04;    ///< feature distance discretisation, x model diameter
  int scene_reference_sampling = 2;        ///< every n-th segment point is a reference point
  double position_cluster_fraction = 0.1;  ///< poses closer than this (x diameter) ...
  double rotation_cluster_rad = 0.5236;    ///< ... and this (30 deg) vote together
  int normal_neighbours = 12;              ///< PCA neighbourhood of the segment normals

  Status validate() const;
};

/// The model's point-pair feature hash table, built once per model (PCL types stay in the .cpp).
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

/// The best-voted PPF pose of the segment (camera frame [m], normals by PCA towards the camera), refined with
/// refine_candidate(model, icp_params); one candidate (generator = PointPairFeatures) or none.
/// Errors: bad params, fewer than 10 segment points, NaN point, models of different ids.
Result<std::vector<Candidate>> ppf_candidates(const std::vector<Eigen::Vector3f>& segment_points, const PpfModel& ppf,
                                              const CandidateModel& model, const CandidateParams& icp_params = {});

}  // namespace hvs::match
