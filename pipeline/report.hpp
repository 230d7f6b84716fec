#pragma once
// What `hvs verify` did, as plain records, and their report.json form (README.md, "report.json").
#include <nlohmann/json.hpp>

#include <optional>
#include <string>
#include <vector>

#include "verify/verifier.hpp"

namespace hvs::pipeline {

/// One row of the hypotheses CSV that named a valid pose: verified, or the reason it could not be.
struct HypothesisRecord {
  int line = 0;                             ///< 1-based line in the hypotheses CSV
  Hypothesis hypothesis;                    ///< as read: obj_id, prior score, pose [m]
  std::optional<HypothesisResult> result;   ///< evidence and verdict, when verified
  std::string error;                        ///< why it was not verified (unknown obj_id, image skipped)
  std::vector<std::string> site_names;      ///< names of the model's correlation sites
  bool scene_search = false;                ///< the result comes from a scene search
  std::vector<int> collides_with_lines;     ///< CSV lines of the hypotheses it collides with
};

/// The scene search of one image (verify_scene), with hypotheses named by their CSV line.
struct SceneRecord {
  double score = 0;              ///< Score(X*) [frame px]
  SceneTerms terms;              ///< of X*
  std::vector<int> members;      ///< CSV lines of X*
  std::vector<std::vector<int>> groups;             ///< CSV lines per independent group
  std::vector<Collision> collisions;                ///< pairs (CSV lines) that may not be members together
  std::vector<GroupStats> group_stats;              ///< members as CSV lines
  uint64_t evaluations = 0;
  double search_s = 0;
  std::optional<Plane> support;
};

struct ImageRecord {
  int scene_id = 0;
  int im_id = 0;
  bool verified = false;
  std::string error;        ///< why the image was skipped (missing file, size mismatch, ...)
  double time_s = -1;       ///< load + verify wall time: the BOP `time` of this image's rows [s]
  double load_s = 0;        ///< reading depth and colour [s]
  double verify_s = 0;      ///< rendering, evidence and verdicts [s]
  double overlay_s = 0;     ///< writing the overlay images [s]
  std::vector<std::string> outputs;  ///< files written for this image (overlays)
  std::vector<HypothesisRecord> hypotheses;  ///< CSV order
  std::optional<SceneRecord> scene;          ///< with a scene search
};

/// A problem with an input; `line` > 0 for CSV rows, scene/image >= 0 when known.
struct ReportError {
  std::string file;
  int line = 0;
  int scene_id = -1;
  int im_id = -1;
  std::string message;  ///< names the file or row
};

struct RunReport {
  std::string dataset, hypotheses_csv, results_csv, backend, device;
  VerifyParams params;
  std::string search = "none";
  SceneParams scene_params;
  SearchParams search_params;
  std::vector<ImageRecord> images;
  std::vector<ReportError> errors;
  int csv_rows = 0;           ///< data rows in the hypotheses CSV (good and bad)
  double models_s = 0;        ///< loading models and choosing correlation sites [s]
  double wall_s = 0;          ///< the whole run [s]
  nlohmann::json settings;    ///< every setting the run used (pipeline/params_json.hpp), null when not given
};

const char* visibility_name(SiteVisibility v);  ///< "visible", "outside_frame", "self_occluded", ...

/// Writes the report as indented JSON.
Status write_report(const std::string& path, const RunReport& report);

// The pieces of the report, for other commands' reports (`hvs recognize`).
nlohmann::json pose_json(const Pose& T_cam_model);  ///< {cam_R_m2c (9, row-major), cam_t_m2c (3, mm)}
nlohmann::json image_json(const ImageRecord& image);     ///< one entry of `images[]`
nlohmann::json error_json(const ReportError& error);     ///< one entry of `errors[]`
nlohmann::json verify_params_json(const VerifyParams& params);  ///< `params`
nlohmann::json scene_params_json(const SceneParams& scene, const SearchParams& search);  ///< `scene_params`
Status write_json(const std::string& path, const nlohmann::json& doc);  ///< indented, with a final newline

}  // namespace hvs::pipeline
