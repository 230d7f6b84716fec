#pragma once
// The `hvs` subcommands. Each returns the process exit code: 0 all good, 1 some inputs failed
// (reported on stderr, the rest processed), 2 nothing could be done.
#include <cstdint>
#include <string>
#include <vector>

namespace hvs::app {

struct RenderCommandArgs {
  std::string dataset;     ///< BOP dataset root
  std::string hypotheses;  ///< BOP results CSV
  std::string out;         ///< output folder
  std::string renderer = "gpu";  ///< gpu | cpu
  std::string device;      ///< Vulkan device name substring
  bool progress = true;
};

struct VerifyCommandArgs {
  std::string dataset;     ///< BOP dataset root
  std::string hypotheses;  ///< BOP results CSV (the hypotheses)
  std::string out;         ///< results CSV: the accepted hypotheses, score = verification score
  std::string report;      ///< report.json (every hypothesis, evidence, verdicts, timing, errors); empty = none
  std::string overlays;    ///< folder for the overlay and depth-error PNGs; empty = none
  std::string export_glb;  ///< folder for the verified scenes as .glb (app/scene_export.hpp); empty = none
  int scene = -1;          ///< only this scene_id; -1 = all
  int im_id = -1;          ///< only this im_id; -1 = all
  std::string backend = "gpu";  ///< gpu (Vulkan) | cpu (reference)
  std::string device;      ///< Vulkan device name substring
  int pixel_stride = 1;    ///< VerifyParams::pixel_stride: score every n-th pixel
  /// Scene search (verify/search.hpp): none = independent verdicts; exhaustive (default, the measured best:
  /// exact where cheap, the GA beyond), greedy, ga.
  std::string search = "exhaustive";
  double clutter_weight = 0;      ///< SceneParams::clutter_weight (use with a support plane)
  std::string support = "none";  ///< support plane: none | estimate | "nx,ny,nz,d" (camera frame, n up, metres)
  bool progress = true;
};

struct RecognizeCommandArgs {
  std::string dataset;     ///< BOP dataset root: every image of every scene with a scene_camera.json
  std::string world;       ///< glTF/glb of the fixed surroundings (world frame of cam_R_w2c/cam_t_w2c, else the
                           ///< camera frame); empty = none
  std::string before;      ///< depth PNG of the scene before the objects came (one image); empty = depth_before/
  std::string out;         ///< results CSV: the recognised objects (members of the best scene), BOP19 format
  std::string report;      ///< report.json; empty = none
  std::string overlays;    ///< folder for the overlay PNGs; empty = none
  std::string export_glb;  ///< folder for the recognised scenes as .glb (app/scene_export.hpp); empty = none
  int scene = -1;          ///< only this scene_id; -1 = all
  int im_id = -1;          ///< only this im_id; -1 = all
  std::string backend = "gpu";  ///< gpu (Vulkan) | cpu (reference)
  std::string device;      ///< Vulkan device name substring
  std::string models;      ///< obj_ids to look for, "1,3"; empty = every model of the dataset
  bool progress = true;
};

struct SynthCommandArgs {
  std::string dataset;     ///< BOP dataset root whose scene_gt.json is rendered
  int scene = -1;          ///< only this scene_id; -1 = all
  int im_id = -1;          ///< only this im_id; -1 = all
  bool table = false;      ///< a table top at world z = 0 under the objects (needs cam_R_w2c / cam_t_w2c)
  bool clean = false;      ///< no sensor noise, no holes (for tests)
  /// Also the "before" frame: the same scene without its objects (the empty table), same sensor and seed, into
  /// rgb_before/ and depth_before/ (for change detection, `hvs recognize`).
  bool before = false;
  uint32_t seed = 1;       ///< random seed (combined with scene and image id)
  std::vector<double> light = {-0.35, -0.30, 1.10};  ///< point light position, world frame [m]
};

int run_render(const RenderCommandArgs& args);
int run_verify(const VerifyCommandArgs& args);
int run_recognize(const RecognizeCommandArgs& args);
int run_synth(const SynthCommandArgs& args);
int run_devices();

}  // namespace hvs::app
