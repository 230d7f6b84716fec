#pragma once
// A BOP dataset's images as hvs.v1 requests, and responses back as BOP result rows: what the commands that
// send frames elsewhere share (`hvs client` to a server, `hvs site` to the work queue), so both write the CSV
// that `hvs verify` / `hvs recognize` write.
#include <set>
#include <string>
#include <vector>

#include "core/bop.hpp"
#include "hvs/v1/messages.pb.h"

namespace hvs::app {

/// One image of a hypotheses file with its rows (in file order), as `hvs verify` groups them.
struct ImageJob {
  int scene_id = 0, im_id = 0;
  std::vector<BopResultRow> rows;
};

/// The rows of a hypotheses CSV grouped by image, in (scene_id, im_id) order; `scene` / `im_id` >= 0 keep that
/// one only. Bad rows, and rows whose obj_id is not in `known` (when given), are reported on stderr as
/// "<who>: ..." and counted in `bad_rows`. Error when no row is left.
Result<std::vector<ImageJob>> image_jobs(const std::string& csv, int scene, int im_id, const std::set<int>* known,
                                         const char* who, int& bad_rows);

/// How the frames are sent and what the verifier is asked to do with them.
struct RequestOptions {
  std::string search = "exhaustive", support = "none";
  double clutter_weight = 0;
  int pixel_stride = 1;
  std::string cascade;              ///< VerifyOptions.cascade: "" (the server's), "on" or "off"
  bool depth_png = false;           ///< depth as 16-bit PNG (0.1 mm) instead of raw float
  std::string before;               ///< recognize: a before depth PNG for the one image; "" = the scene's depth_before/
  std::string world_class_id;       ///< recognize: the known world, a model the server has
  std::vector<std::string> class_ids;  ///< recognize: only these models; empty = all
};

/// "1,3" -> {"1", "3"} (the --models flags); "" -> {}.
std::vector<std::string> comma_list(const std::string& text);

/// "000001_000003": the frame and request id of an image.
std::string image_frame_id(int scene_id, int im_id);

/// A Verify request of one image with its hypotheses (detection ids "line_<csv line>").
Result<v1::VerifyRequest> verify_request_for(const BopDataset& ds, const ImageJob& j, const RequestOptions& o);

/// A Recognize request of one image: its before frame (o.before, else the scene's depth_before/ when present)
/// or the known world at the camera pose of scene_camera.json.
Result<v1::RecognizeRequest> recognize_request_for(const BopDataset& ds, int scene_id, int im_id,
                                                   const BopCameraEntry& cam, const RequestOptions& o);

/// Accepted verifications as BOP rows (what `hvs verify --out` writes).
void accepted_rows(const v1::VerifyResponse& res, int scene_id, int im_id, double time_s,
                   std::vector<BopResultRow>& out);

/// The recognised objects of a response as BOP rows (what `hvs recognize --out` writes).
void recognized_rows(const v1::RecognizeResponse& res, int scene_id, int im_id, double time_s,
                     std::vector<BopResultRow>& out);

/// A message as one JSON object (field names as in the .proto), for the commands' --report.
std::string to_json(const google::protobuf::Message& m);

}  // namespace hvs::app
