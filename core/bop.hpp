#pragma once
// BOP dataset reader (scenewise layout, ECOSYSTEM.md §1.1) and the BOP19 results CSV (§1.2).
// Millimetres exist only at this edge: everything returned is in metres.
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/frame.hpp"
#include "core/hypothesis.hpp"
#include "core/model_io.hpp"

namespace hvs {

/// Rotations read from BOP files (scene_gt.json, scene_camera.json, results CSV) are accepted while
/// |R^T R - I| <= this, and then replaced by the nearest rotation (Pose::orthonormalized). Real ground truth
/// needs the slack: LM-O's, stored with 8 digits, deviates by up to 2e-3.
constexpr double kBopRotationTolerance = 1e-2;

/// One entry of models_info.json, converted to metres.
struct BopModelInfo {
  int obj_id = 0;
  double diameter = 0;                                 ///< [m]
  Eigen::Vector3d min = Eigen::Vector3d::Zero();       ///< bbox min corner [m]
  Eigen::Vector3d size = Eigen::Vector3d::Zero();      ///< bbox size [m]
};

/// One entry of scene_camera.json.
struct BopCameraEntry {
  Camera camera;               ///< intrinsics; width/height from the images (or camera.json) when known
  double depth_scale = 1.0;    ///< raw depth PNG value * depth_scale = millimetres
  std::optional<Pose> T_cam_world;  ///< from cam_R_w2c / cam_t_w2c when present [m]
};

/// One ground-truth instance of scene_gt.json.
struct BopGtEntry {
  int obj_id = 0;
  Pose T_cam_model;  ///< [m]
};

/// A BOP dataset on disk. `split_dir` is e.g. ROOT/test; models are read from ROOT/models.
struct BopDataset {
  std::string root;
  std::string split = "test";
  std::map<int, BopModelInfo> models_info;  ///< may be empty when models_info.json is absent

  std::string split_dir() const { return root + "/" + split; }
  std::string scene_dir(int scene_id) const;   ///< ROOT/SPLIT/{scene_id:06d}
  std::string model_path(int obj_id) const;    ///< ROOT/models/obj_{obj_id:06d}.ply
  /// Scene ids present under the split folder, sorted.
  std::vector<int> scene_ids() const;
};

/// Opens ROOT: checks that it exists and reads models/models_info.json when present.
Result<BopDataset> open_bop_dataset(const std::string& root, const std::string& split = "test");

/// scene_camera.json of a scene, keyed by im_id.
Result<std::map<int, BopCameraEntry>> read_scene_camera(const std::string& path);
/// scene_gt.json of a scene, keyed by im_id.
Result<std::map<int, std::vector<BopGtEntry>>> read_scene_gt(const std::string& path);
/// models_info.json, keyed by obj_id.
Result<std::map<int, BopModelInfo>> read_models_info(const std::string& path);

/// Bounds on an image read from a file or from bytes. The sizes are checked on the file's header (PNG, JPEG
/// or TIFF; other formats are refused) before anything is decoded, so a small file cannot ask for a huge buffer.
struct ImageLimits {
  int max_side = Camera::kMaxSide;                 ///< largest width or height [px]
  uint64_t max_pixels = uint64_t{1} << 26;         ///< largest width * height [px] (64 Mpx)
  uint64_t max_file_bytes = uint64_t{1} << 30;     ///< largest encoded image [bytes]
};

/// 16-bit depth PNG -> float metres (raw * depth_scale / 1000; 0 stays 0).
Result<DepthImage> read_depth_png(const std::string& path, double depth_scale, const ImageLimits& limits = {});
/// 8-bit RGB PNG/JPEG (grey images are expanded) -> RGB8.
Result<ColorImage> read_color_image(const std::string& path, const ImageLimits& limits = {});
/// The same decoders on an encoded image in memory (a frame from the network); errors start with `what`.
Result<DepthImage> decode_depth_image(std::string_view bytes, double depth_scale, const std::string& what,
                                      const ImageLimits& limits = {});
Result<ColorImage> decode_color_image(std::string_view bytes, const std::string& what, const ImageLimits& limits = {});
/// Writes float metres as a 16-bit PNG in millimetres (value / depth_scale), 0 = empty.
Status write_depth_png(const std::string& path, const DepthImage& depth, double depth_scale = 1.0);
Status write_color_png(const std::string& path, const ColorImage& color);
/// The same as PNG bytes in memory (for a server that sends them).
Result<std::string> encode_color_png(const ColorImage& color);

/// Loads one frame: camera from scene_camera.json, depth/ and rgb/ images ({im_id:06d}.png, or .jpg for rgb).
/// Width/height of the camera come from the depth image; a colour image of another size is an error.
Result<Frame> load_bop_frame(const BopDataset& dataset, int scene_id, int im_id);

/// Loads ROOT/models/obj_{obj_id:06d}.ply (millimetres) as model `obj_id`.
Result<Model> load_bop_model(const BopDataset& dataset, int obj_id);

/// One row of a BOP19 results CSV: scene_id,im_id,obj_id,score,R,t,time.
struct BopResultRow {
  int scene_id = 0;
  int im_id = 0;
  Hypothesis hypothesis;  ///< model_id = obj_id, prior_score = score, T_cam_model in metres
  double time = -1;       ///< seconds for the whole image, -1 = unknown
  int line = 0;           ///< 1-based line number in the file (0 when not read from a file)
};

/// A row that could not be used, with the reason.
struct CsvRowError {
  int line = 0;
  std::string message;  ///< names the file, the line and the problem
};

struct BopResults {
  std::vector<BopResultRow> rows;   ///< good rows in file order
  std::vector<CsvRowError> errors;  ///< bad rows, skipped (wrong field count, NaN, non-orthonormal R, ...)
};

/// Reads a results CSV. Fails only when the file cannot be read or its header is wrong; bad rows are
/// reported in `errors` and the remaining rows are still returned.
Result<BopResults> read_bop_results(const std::string& path, size_t max_rows = 10'000'000);
/// Writes rows in the BOP19 format (header included; R row-major, t in mm, no commas inside fields).
Status write_bop_results(const std::string& path, const std::vector<BopResultRow>& rows);

}  // namespace hvs
