#pragma once
// Models of a BOP dataset by obj_id: ROOT/models/obj_XXXXXX.{ply,glb,gltf}, named as core/model_files.hpp says.
#include <map>
#include <set>
#include <utility>
#include <vector>
#include <string>

#include "core/bop.hpp"
#include "render/render_model.hpp"

namespace hvs::pipeline {

struct LoadedModels {
  std::map<int, Model> models;
  std::map<int, std::string> failed;  ///< obj_id -> reason (missing file, bad file)
};

/// Loads each obj_id once; failures are recorded, not fatal.
LoadedModels load_dataset_models(const BopDataset& dataset, const std::set<int>& obj_ids);

/// What loading repaired in the models (Model::notes), one "FILE: note" line each, for the commands' warnings.
std::vector<std::string> model_notes(const LoadedModels& loaded);

/// The obj_ids of every model file ROOT/models/obj_XXXXXX.{ply,glb,gltf}, ascending (empty when there is no
/// models/ folder).
std::set<int> dataset_model_ids(const BopDataset& dataset);

/// The images of a dataset that a batch command works on: every scene folder with a scene_camera.json, every
/// im_id in it; `scene` / `im_id` >= 0 keep that one only.
struct DatasetImages {
  std::map<std::pair<int, int>, BopCameraEntry> cameras;       ///< (scene_id, im_id) -> its camera
  std::vector<std::pair<std::string, std::string>> problems;  ///< (file, message): unreadable scene_camera.json
};
/// Errors (nothing can be done): the asked-for scene has no folder (NotFound); no image at all (NotFound).
Result<DatasetImages> dataset_images(const BopDataset& dataset, int scene = -1, int im_id = -1);

/// The before frame of an image (change detection): `given` when not empty, else the scene's
/// depth_before/IM.png when it exists, else "" (none).
std::string before_frame_path(const BopDataset& dataset, int scene_id, int im_id, const std::string& given = "");

/// Size of the images of (scene, im): from the depth or rgb image, else ROOT/camera.json.
Result<std::pair<int, int>> image_size(const BopDataset& dataset, int scene_id, int im_id);

}  // namespace hvs::pipeline
