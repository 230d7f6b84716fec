#pragma once
// A BOP frame with its ground truth and models, prepared as `hvs verify` prepares them, and pose perturbations
// for tests on real data (../shared/data through HVS_SHARED_DATA).
#include <gtest/gtest.h>

#include <filesystem>
#include <map>
#include <memory>
#include <string>

#include "core/bop.hpp"
#include "core/model_io.hpp"
#include "verify/sites.hpp"
#include "verify/verifier.hpp"

namespace hvs::test {

inline std::string data(const std::string& rel) { return std::string(HVS_SHARED_DATA) + "/" + rel; }

/// `T` turned by `deg` about `axis_cam` (camera frame) through the model point `centre`.
inline Pose turned(const Pose& T, const Eigen::Vector3d& centre, const Eigen::Vector3d& axis_cam, double deg) {
  const Eigen::Vector3d c = T * centre;
  const Eigen::Matrix3d Rd = Eigen::AngleAxisd(deg * M_PI / 180, axis_cam.normalized()).toRotationMatrix();
  return {Rd * T.R, Rd * (T.t - c) + c};
}

inline Pose shifted(const Pose& T, const Eigen::Vector3d& delta_cam) { return {T.R, T.t + delta_cam}; }

/// `T` moved by `metres` along the viewing ray through the model point `centre` (negative: toward the camera).
inline Pose along_ray(const Pose& T, const Eigen::Vector3d& centre, double metres) {
  return shifted(T, (T * centre).normalized() * metres);
}

/// One BOP frame with its ground truth and the models of the annotated objects, prepared like `hvs verify` does.
struct Scene {
  Frame frame;
  std::vector<BopGtEntry> gt;
  std::map<int, Model> models;
  RenderModelLibrary lib;

  static std::unique_ptr<Scene> load(const std::string& root, int scene_id, int im_id) {
    auto s = std::make_unique<Scene>();
    auto ds = open_bop_dataset(data(root));
    EXPECT_TRUE(ds.ok()) << ds.message();
    if (!ds) return s;
    auto frame = load_bop_frame(*ds, scene_id, im_id);
    auto gt = read_scene_gt(ds->scene_dir(scene_id) + "/scene_gt.json");
    EXPECT_TRUE(frame.ok() && gt.ok());
    if (!frame || !gt) return s;
    s->frame = std::move(*frame);
    std::vector<Model> models;
    for (const BopGtEntry& g : gt->at(im_id)) {
      if (!std::filesystem::exists(ds->model_path(g.obj_id))) continue;  // LM-O: only the can's mesh is here
      auto m = load_bop_model(*ds, g.obj_id);
      EXPECT_TRUE(m.ok()) << m.message();
      if (!m) continue;
      s->gt.push_back(g);
      models.push_back(std::move(*m));
    }
    // As the CLI does: models without sites get automatic ones where that is reliable (textured models only;
    // these scans carry vertex colours, so they are judged on depth and hue).
    EXPECT_TRUE(prepare_models_for_verification(models).ok());
    for (Model& m : models) {
      EXPECT_TRUE(s->lib.add(m).ok());
      s->models.emplace(m.id, std::move(m));
    }
    return s;
  }

  /// Results in request order.
  std::vector<HypothesisResult> verify(const std::vector<Hypothesis>& hyps, const Frame* other = nullptr) const {
    const VerifyParams params;
    auto backend = make_cpu_backend(lib, RenderParams{}, params.evidence);
    auto r = verify_hypotheses(*backend, other ? *other : frame, hyps, params);
    EXPECT_TRUE(r.ok()) << (r.ok() ? "" : r.message());
    std::vector<HypothesisResult> out(hyps.size());
    if (r)
      for (HypothesisResult& h : *r) out.at(h.index) = std::move(h);
    return out;
  }
};

/// The scene's ground-truth poses (first, in GT order) mixed with decoys of each: a copy 1 cm along the viewing
/// ray, a copy turned by 15 degrees about the camera's optical axis, and the next object's model at its pose.
inline std::vector<Hypothesis> ground_truth_with_decoys(const Scene& scene) {
  std::vector<Hypothesis> hyps;
  for (const BopGtEntry& g : scene.gt) hyps.push_back({g.obj_id, g.T_cam_model, 1});
  for (size_t i = 0; i < scene.gt.size(); ++i) {
    const BopGtEntry& g = scene.gt[i];
    const Eigen::Vector3d c = scene.lib.find(g.obj_id)->obb.center;
    hyps.push_back({g.obj_id, along_ray(g.T_cam_model, c, 0.01), 1});
    hyps.push_back({g.obj_id, turned(g.T_cam_model, c, Eigen::Vector3d::UnitZ(), 15), 1});
    hyps.push_back({scene.gt[(i + 1) % scene.gt.size()].obj_id, g.T_cam_model, 1});
  }
  return hyps;
}

}  // namespace hvs::test
