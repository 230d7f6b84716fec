#pragma once
// Models of a BOP dataset by obj_id: ROOT/models/obj_XXXXXX.{ply,glb,gltf}, named as core/model_files.hpp says.
#include <map>
#include <set>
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

/// The obj_ids of every model file ROOT/models/obj_XXXXXX.{ply,glb,gltf}, ascending (empty when there is no
/// models/ folder).
std::set<int> dataset_model_ids(const BopDataset& dataset);

/// Size of the images of (scene, im): from the depth or rgb image, else ROOT/camera.json.
Result<std::pair<int, int>> image_size(const BopDataset& dataset, int scene_id, int im_id);

}  // namespace hvs::pipeline
