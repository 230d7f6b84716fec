#pragma once
// What `hvs verify` did, as plain records, and their report.json form (README.md, "report.json").
#include <optional>
#include <string>
#include <vector>

#include "verify/verifier.hpp"

namespace hvs::app {

/// One row of the hypotheses CSV that named a valid pose: verified, or the reason it could not be.
struct HypothesisRecord {
  int line = 0;                             ///< 1-based line in the hypotheses CSV
  Hypothesis hypothesis;                    ///< as read: obj_id, prior score, pose [m]
  std::optional<HypothesisResult> result;   ///< evidence and verdict, when verified
  std::string error;                        ///< why it was not verified (unknown obj_id, image skipped)
  std::vector<std::string> site_names;      ///< names of the model's correlation sites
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
  std::vector<ImageRecord> images;
  std::vector<ReportError> errors;
  int csv_rows = 0;           ///< data rows in the hypotheses CSV (good and bad)
  double models_s = 0;        ///< loading models and choosing correlation sites [s]
  double wall_s = 0;          ///< the whole run [s]
};

const char* visibility_name(SiteVisibility v);  ///< "visible", "outside_frame", "self_occluded", ...

/// Writes the report as indented JSON.
Status write_report(const std::string& path, const RunReport& report);

}  // namespace hvs::app
