#pragma once
// The verified scene as a glTF 2.0 binary (.glb): every accepted object as its model at its pose, the camera,
// and optionally the observed points, with hvs's scores in each node's extras. Opens in any glTF viewer.
//
// Axes: glTF is right-handed with +Y up and cameras looking down their local -Z; hvs works in the OpenCV camera
// frame (x right, y down, z forward, metres). The root node "hvs_camera_frame" carries the fixed change of axes
// diag(1, -1, -1): its children are in the OpenCV camera frame, so an object node's matrix is exactly
// T_cam_model, and the camera node (child, matrix diag(1, -1, -1)) sits at the glTF origin looking down -Z.
// So a viewer shows the scene as the camera saw it; a reader gets T_cam_model back as
// diag(1, -1, -1) * global(node) (read_gltf_nodes in core/model_io.hpp).
#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/frame.hpp"
#include "core/model.hpp"
#include "core/pose.hpp"
#include "verify/verifier.hpp"

namespace hvs::pipeline {

struct ExportObject {
  const Model* model = nullptr;
  Pose T_cam_model;
  std::string name;        ///< node name
  nlohmann::json extras;   ///< written as extras.hvs
};

/// How an export names the hypotheses of one verification: `key` and an id per hypothesis (hvs verify: "line",
/// the CSV line; recognize: "candidate"; the service: "index", the request's order).
struct ExportNaming {
  std::string key = "index";
  std::function<int(const HypothesisResult&)> id;  ///< empty: HypothesisResult::index
  /// More extras for one object (merged over the common ones); may be empty.
  std::function<void(const HypothesisResult&, nlohmann::json&)> more;
};

/// The accepted results (rank order) as export objects, the one list every front door exports: node
/// "obj_<obj_id>_<key>_<id>", extras {<key>: id, rank, obj_id, class_id ("obj_000005"), verdict "accepted", score
/// (the verdict's), inlier_fraction, conflict_fraction, and marginal when `scene_search`} plus naming.more.
/// `model_of(obj_id)` gives the model; a result whose model it does not know (null) is left out.
std::vector<ExportObject> accepted_objects(const std::vector<HypothesisResult>& results,
                                           const std::function<const Model*(int)>& model_of,
                                           const ExportNaming& naming, bool scene_search);

struct SceneExportParams {
  bool points = true;        ///< add the observed points (from depth, coloured when the frame has colour)
  int max_points = 100000;   ///< decimated on a regular pixel grid to at most this many
};

/// The .glb bytes of the scene. `frame` gives the camera (and the points); errors name the object.
Result<std::vector<uint8_t>> encode_scene_glb(const Frame& frame, const std::vector<ExportObject>& objects,
                                              const nlohmann::json& scene_extras, const SceneExportParams& params = {});

/// One model alone as a .glb, in its model frame (metres): one node, one mesh, its material and texture.
Result<std::vector<uint8_t>> encode_model_glb(const Model& model);

/// T_cam_model of a node read back from an exported file: diag(1, -1, -1) * global.
Pose pose_from_exported(const Eigen::Matrix4d& global);

}  // namespace hvs::pipeline
