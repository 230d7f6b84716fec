#include "pipeline/dataset_models.hpp"

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include <cstdio>
#include <filesystem>
#include <fstream>

namespace fs = std::filesystem;

namespace hvs::pipeline {

LoadedModels load_dataset_models(const BopDataset& dataset, const std::set<int>& obj_ids) {
  LoadedModels out;
  for (int id : obj_ids) {
    char stem[32];
    std::snprintf(stem, sizeof stem, "obj_%06d", id);
    const fs::path dir = fs::path(dataset.root) / "models";
    Result<Model> m = Error{"no model file " + (dir / stem).string() + ".{ply,glb,gltf}"};
    if (fs::exists(dir / (std::string(stem) + ".ply"))) {
      m = load_bop_model(dataset, id);
    } else {
      for (const char* ext : {".glb", ".gltf"}) {
        const fs::path p = dir / (std::string(stem) + ext);
        if (!fs::exists(p)) continue;
        ModelLoadOptions o;
        o.id = id;
        m = load_gltf(p.string(), o);
        break;
      }
    }
    if (m) out.models.emplace(id, std::move(m).value());
    else out.failed.emplace(id, m.message());
  }
  return out;
}

std::set<int> dataset_model_ids(const BopDataset& dataset) {
  std::set<int> ids;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(fs::path(dataset.root) / "models", ec)) {
    const std::string name = e.path().filename().string(), ext = e.path().extension().string();
    if (ext != ".ply" && ext != ".glb" && ext != ".gltf") continue;
    int id = -1;
    char tail = 0;
    if (name.size() == 10 + ext.size() && std::sscanf(name.c_str(), "obj_%6d%c", &id, &tail) == 2 && tail == '.' &&
        id >= 0)
      ids.insert(id);
  }
  return ids;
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
