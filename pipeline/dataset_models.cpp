#include "pipeline/dataset_models.hpp"

#include "core/model_files.hpp"

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>

namespace fs = std::filesystem;

namespace hvs::pipeline {

LoadedModels load_dataset_models(const BopDataset& dataset, const std::set<int>& obj_ids) {
  LoadedModels out;
  const std::string dir = (fs::path(dataset.root) / "models").string();
  for (int id : obj_ids) {
    const auto path = find_model_file(dir, id);
    Result<Model> m = path ? load_model_file(*path, id)
                           : Result<Model>(Error{"no model file " + dir + "/" + model_file_stem(id) + ".{ply,glb,gltf}",
                                                 ErrorCode::NotFound});
    if (m) out.models.emplace(id, std::move(m).value());
    else out.failed.emplace(id, m.message());
  }
  return out;
}

std::vector<std::string> model_notes(const LoadedModels& loaded) {
  std::vector<std::string> out;
  for (const auto& [id, m] : loaded.models)
    for (const std::string& note : m.notes) out.push_back(m.source_path + ": " + note);
  return out;
}

std::set<int> dataset_model_ids(const BopDataset& dataset) {
  return model_ids_in((fs::path(dataset.root) / "models").string());
}

Result<DatasetImages> dataset_images(const BopDataset& dataset, int scene, int im_id) {
  DatasetImages out;
  std::vector<int> scenes = dataset.scene_ids();
  if (scene >= 0) {
    if (std::find(scenes.begin(), scenes.end(), scene) == scenes.end())
      return Error{dataset.scene_dir(scene) + ": no such scene folder", ErrorCode::NotFound};
    scenes = {scene};
  }
  for (int s : scenes) {
    const std::string path = dataset.scene_dir(s) + "/scene_camera.json";
    if (!fs::exists(path)) {
      if (scene >= 0) out.problems.emplace_back(path, path + ": missing");
      continue;
    }
    auto cams = read_scene_camera(path);
    if (!cams) {
      out.problems.emplace_back(path, cams.message());
      continue;
    }
    for (auto& [im, cam] : *cams)
      if (im_id < 0 || im == im_id) out.cameras.emplace(std::pair{s, im}, cam);
  }
  if (out.cameras.empty()) {
    std::string what = dataset.root + ": no images";
    if (scene >= 0) what += " in scene " + std::to_string(scene);
    if (im_id >= 0) what += " with im_id " + std::to_string(im_id);
    for (const auto& [file, message] : out.problems) what += "; " + message;
    return Error{what, ErrorCode::NotFound};
  }
  return out;
}

std::string before_frame_path(const BopDataset& dataset, int scene_id, int im_id, const std::string& given) {
  if (!given.empty()) return given;
  char name[32];
  std::snprintf(name, sizeof name, "%06d.png", im_id);
  const fs::path p = fs::path(dataset.scene_dir(scene_id)) / "depth_before" / name;
  return fs::exists(p) ? p.string() : std::string();
}

Result<std::pair<int, int>> image_size(const BopDataset& dataset, int scene_id, int im_id) {
  char name[32];
  std::snprintf(name, sizeof name, "%06d", im_id);
  const fs::path scene = dataset.scene_dir(scene_id);
  for (const char* sub : {"depth", "rgb"})
    for (const char* ext : {".png", ".jpg"}) {
      const fs::path p = scene / sub / (std::string(name) + ext);
      if (!fs::exists(p)) continue;
      cv::Mat img = cv::imread(p.string(), cv::IMREAD_UNCHANGED);
      if (img.empty()) return Error{p.string() + ": cannot be decoded as an image"};
      return std::pair{img.cols, img.rows};
    }
  const fs::path cam = fs::path(dataset.root) / "camera.json";
  std::ifstream in(cam);
  if (in) {
    try {
      const auto j = nlohmann::json::parse(in);
      return std::pair{j.at("width").get<int>(), j.at("height").get<int>()};
    } catch (const std::exception& e) {
      return Error{cam.string() + ": " + e.what()};
    }
  }
  return Error{"image size of scene " + std::to_string(scene_id) + " image " + std::to_string(im_id) +
               " unknown: no depth/ or rgb/ image and no " + cam.string()};
}

}  // namespace hvs::pipeline
