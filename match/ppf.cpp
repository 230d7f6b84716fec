#include "match/ppf.hpp"

#include <pcl/features/ppf.h>
#include <pcl/point_types.h>
#include <pcl/registration/ppf_registration.h>

#include <cmath>

namespace hvs::match {

struct PpfModel::Impl {
  pcl::PointCloud<pcl::PointNormal>::Ptr cloud{new pcl::PointCloud<pcl::PointNormal>};
  pcl::PPFHashMapSearch::Ptr hash;
};

namespace {

pcl::PointNormal point_normal(const Eigen::Vector3f& p, const Eigen::Vector3f& n) {
  pcl::PointNormal q;
  q.x = p.x(), q.y = p.y(), q.z = p.z();
  q.normal_x = n.x(), q.normal_y = n.y(), q.normal_z = n.z();
  return q;
}

}  // namespace

Status PpfParams::validate() const {
  for (auto [what, v] : {std::pair{"ppf: model_voxel_fraction", model_voxel_fraction},
                         {"ppf: scene_voxel_fraction", scene_voxel_fraction},
                         {"ppf: angle_step_rad", angle_step_rad},
                         {"ppf: distance_step_fraction", distance_step_fraction},
                         {"ppf: position_cluster_fraction", position_cluster_fraction},
                         {"ppf: rotation_cluster_rad", rotation_cluster_rad}})
    if (Status s = detail::require_positive(what, v); !s) return s;
  if (scene_reference_sampling < 1) return Error{"ppf: scene_reference_sampling must be >= 1"};
  if (normal_neighbours < 3) return Error{"ppf: normal_neighbours must be >= 3"};
  return Status::Ok();
}

Result<PpfModel> PpfModel::create(const Model& model, const PpfParams& p) {
  if (Status s = p.validate(); !s) return s.error();
  if (model.normals.size() != model.positions.size() || !(model.diameter > 0))
    return Error{"ppf: model " + std::to_string(model.id) + " needs one normal per vertex and a diameter"};
  auto impl = std::make_shared<Impl>();
  for (int i : voxel_subsample(model.positions, p.model_voxel_fraction * model.diameter))
    impl->cloud->push_back(point_normal(model.positions[i], model.normals[i]));
  if (impl->cloud->size() < 10) return Error{"ppf: the model sample has fewer than 10 points"};
  // Features of every ordered point pair of the model, stored in PCL's hash map.
  pcl::PointCloud<pcl::PPFSignature>::Ptr features(new pcl::PointCloud<pcl::PPFSignature>);
  pcl::PPFEstimation<pcl::PointNormal, pcl::PointNormal, pcl::PPFSignature> est;
  est.setInputCloud(impl->cloud);
  est.setInputNormals(impl->cloud);
  est.compute(*features);
  impl->hash.reset(new pcl::PPFHashMapSearch(static_cast<float>(p.angle_step_rad),
                                             static_cast<float>(p.distance_step_fraction * model.diameter)));
  impl->hash->setInputFeatureCloud(features);
  PpfModel m;
  m.model_id_ = model.id, m.diameter_ = model.diameter, m.params_ = p;
  m.impl_ = std::move(impl);
  return m;
}

Result<std::vector<Candidate>> ppf_candidates(const std::vector<Eigen::Vector3f>& segment_points, const PpfModel& ppf,
                                              const CandidateModel& model, const CandidateParams& icp_params) {
  if (Status s = icp_params.validate(); !s) return s.error();
  if (ppf.model_id() != model.model_id)
    return Error{"ppf: the PPF model is model " + std::to_string(ppf.model_id()) + " but the ICP model is " +
                 std::to_string(model.model_id)};
  if (segment_points.size() < 10) return Error{"ppf: the segment has " + std::to_string(segment_points.size()) + " points (need >= 10)"};
  for (size_t i = 0; i < segment_points.size(); ++i)
    if (!segment_points[i].allFinite()) return Error{"ppf: segment point " + std::to_string(i) + " is not finite"};
  const PpfParams& p = ppf.params();
  std::vector<Eigen::Vector3f> seg;
  for (int i : voxel_subsample(segment_points, p.scene_voxel_fraction * ppf.diameter())) seg.push_back(segment_points[i]);
  if (seg.size() < 10) return std::vector<Candidate>{};
  const auto normals = pca_normals(seg, p.normal_neighbours, Eigen::Vector3f::Zero());
  pcl::PointCloud<pcl::PointNormal>::Ptr scene(new pcl::PointCloud<pcl::PointNormal>);
  for (size_t i = 0; i < seg.size(); ++i) scene->push_back(point_normal(seg[i], normals[i]));

  // Source = model, target = scene: the final transformation is T_cam_model.
  pcl::PPFRegistration<pcl::PointNormal, pcl::PointNormal> reg;
  reg.setSceneReferencePointSamplingRate(static_cast<unsigned>(p.scene_reference_sampling));
  reg.setPositionClusteringThreshold(static_cast<float>(p.position_cluster_fraction * ppf.diameter()));
  reg.setRotationClusteringThreshold(static_cast<float>(p.rotation_cluster_rad));
  reg.setSearchMethod(ppf.impl().hash);
  reg.setInputSource(ppf.impl().cloud);
  reg.setInputTarget(scene);
  pcl::PointCloud<pcl::PointNormal> aligned;
  reg.align(aligned);
  const Eigen::Matrix4d T = reg.getFinalTransformation().cast<double>();
  if (!T.allFinite()) return std::vector<Candidate>{};
  Pose pose{T.block<3, 3>(0, 0), T.block<3, 1>(0, 3)};
  pose = pose.orthonormalized();
  auto refined = refine_candidate(segment_points, model, pose, icp_params);
  if (!refined) return refined.error();
  refined->generator = Generator::PointPairFeatures;
  return std::vector<Candidate>{*refined};
}

}  // namespace hvs::match
