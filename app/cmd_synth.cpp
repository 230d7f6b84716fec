// `hvs synth`: the RGB-D images of a BOP scene rendered from its ground truth (scene_gt.json) with a
// Kinect-like sensor model (app/synth.hpp), written into the scene's rgb/ and depth/ folders.
#include <cstdio>
#include <filesystem>
#include <set>

#include "app/commands.hpp"
#include "pipeline/dataset_models.hpp"
#include "app/synth.hpp"
#include "render/cpu_renderer.hpp"

namespace fs = std::filesystem;

namespace hvs::app {
using namespace hvs::pipeline;

int run_synth(const SynthCommandArgs& args) {
  auto dataset = open_bop_dataset(args.dataset);
  if (!dataset) return std::fprintf(stderr, "hvs synth: %s\n", dataset.message().c_str()), 2;
  int failures = 0, written = 0;
  auto fail = [&](const std::string& why) {
    std::fprintf(stderr, "hvs synth: %s\n", why.c_str());
    ++failures;
  };

  std::vector<int> scenes = dataset->scene_ids();
  if (args.scene >= 0) scenes = {args.scene};
  for (int scene : scenes) {
    const std::string dir = dataset->scene_dir(scene);
    auto gt = read_scene_gt(dir + "/scene_gt.json");
    if (!gt) {
      fail(gt.message());
      continue;
    }
    auto cams = read_scene_camera(dir + "/scene_camera.json");
    if (!cams) {
      fail(cams.message());
      continue;
    }
    std::set<int> ids;
    for (const auto& [im, list] : *gt)
      for (const BopGtEntry& e : list) ids.insert(e.obj_id);
    LoadedModels loaded = load_dataset_models(*dataset, ids);
    RenderModelLibrary library;
    for (const auto& [id, m] : loaded.models)
      if (Status s = library.add(m); !s) loaded.failed.emplace(id, s.message());
    RenderParams unshaded;
    unshaded.ambient = 1.0f;  // albedo only: the sensor model does the lighting
    CpuRenderer renderer(library, unshaded);

    for (const auto& [im, list] : *gt) {
      if (args.im_id >= 0 && im != args.im_id) continue;
      const std::string what = dir + " image " + std::to_string(im);
      auto cam = cams->find(im);
      if (cam == cams->end()) {
        fail(what + ": no entry in " + dir + "/scene_camera.json");
        continue;
      }
      std::vector<Hypothesis> objects;
      for (const BopGtEntry& e : list) {
        if (auto f = loaded.failed.find(e.obj_id); f != loaded.failed.end()) {
          fail(what + ": obj_id " + std::to_string(e.obj_id) + ": " + f->second);
          objects.clear();
          break;
        }
        objects.push_back({e.obj_id, e.T_cam_model, 1.0});
      }
      if (objects.size() != list.size()) continue;
      Camera camera = cam->second.camera;
      if (camera.width <= 0) {
        auto size = image_size(*dataset, scene, im);
        if (!size) {
          fail(what + ": " + size.message());
          continue;
        }
        camera.width = size->first, camera.height = size->second;
      }
      std::optional<TableParams> table;
      if (args.table) {
        if (!cam->second.T_cam_world) {
          fail(what + ": --table needs the camera pose (cam_R_w2c, cam_t_w2c) in scene_camera.json");
          continue;
        }
        table = TableParams{};
      }
      SensorParams sensor;
      sensor.seed = args.seed + static_cast<uint32_t>(scene * 100003 + im);
      if (args.clean) {
        sensor.depth_sigma_m = 0, sensor.edge_dropout = 0, sensor.holes = 0, sensor.dropout = 0;
        sensor.projector_baseline_m = 0, sensor.color_sigma = 0, sensor.grazing_deg = 90;
      }
      const Eigen::Vector3d light(args.light[0], args.light[1], args.light[2]);
      auto frame = synthesize_frame(renderer, camera, objects, cam->second.T_cam_world, table, light, sensor);
      if (!frame) {
        fail(what + ": " + frame.message());
        continue;
      }
      char name[32];
      std::snprintf(name, sizeof name, "%06d.png", im);
      // The frame, and with --before the empty scene: the same random stream, so the table's noise, holes and
      // colour noise are identical wherever the objects do not change what the sensor sees.
      auto write = [&](const Frame& f, const std::string& suffix, size_t n_objects) {
        std::error_code ec;
        fs::create_directories(fs::path(dir) / ("rgb" + suffix), ec);
        fs::create_directories(fs::path(dir) / ("depth" + suffix), ec);
        const std::string rgb = dir + "/rgb" + suffix + "/" + name, depth = dir + "/depth" + suffix + "/" + name;
        Status s1 = write_color_png(rgb, f.color);
        Status s2 = write_depth_png(depth, f.depth, cam->second.depth_scale);
        if (!s1 || !s2) return fail(!s1 ? s1.message() : s2.message()), false;
        long valid = 0;
        for (float d : f.depth.data) valid += d > 0;
        std::printf("%s, %s: %dx%d, %zu object(s), %.1f%% pixels with depth\n", rgb.c_str(), depth.c_str(),
                    camera.width, camera.height, n_objects, 100.0 * valid / f.depth.data.size());
        return true;
      };
      if (!write(*frame, "", objects.size())) continue;
      if (args.before) {
        auto empty = synthesize_frame(renderer, camera, {}, cam->second.T_cam_world, table, light, sensor);
        if (!empty) {
          fail(what + " (before): " + empty.message());
          continue;
        }
        if (!write(*empty, "_before", 0)) continue;
      }
      ++written;
    }
  }
  std::fprintf(stderr, "hvs synth: %d frame(s) written, %d problem(s)\n", written, failures);
  return failures == 0 ? (written > 0 ? 0 : 2) : (written > 0 ? 1 : 2);
}

}  // namespace hvs::app
