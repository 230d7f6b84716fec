// libFuzzer target: the BOP JSON files. Every input goes through all three readers (scene_camera.json,
// scene_gt.json, models_info.json): they share the JSON layer and differ in what they ask of each entry.
#include <cmath>

#include "core/bop.hpp"
#include "fuzz/fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static hvs::fuzz::InputFile file("input.json");
  const std::string& path = file.write(data, size);
  if (auto cams = hvs::read_scene_camera(path))
    for (const auto& [id, c] : *cams)
      if (id < 0 || !(c.camera.fx > 0) || !(c.depth_scale > 0)) std::abort();
  if (auto gt = hvs::read_scene_gt(path))
    for (const auto& [id, list] : *gt)
      for (const auto& e : list)
        if (id < 0 || e.obj_id < 0 || !e.T_cam_model.R.allFinite()) std::abort();
  if (auto info = hvs::read_models_info(path))
    for (const auto& [id, i] : *info)
      if (id < 0 || !(i.diameter >= 0)) std::abort();
  return 0;
}
