#pragma once
// The one place where protobuf (proto/hvs/v1) meets hvs's core types, both ways. Requests are validated
// field by field here: every failure names the field ("frame.depth.raw.step: ..."), so the service can answer
// INVALID_ARGUMENT (or RESOURCE_EXHAUSTED for the caps) with it. Nothing here touches the device.
#include <Eigen/Core>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <variant>
#include <vector>

#include "core/frame.hpp"
#include "core/hypothesis.hpp"
#include "hvs/v1/messages.pb.h"
#include "verify/verifier.hpp"

namespace hvs::server {

/// Per-request caps (the receive-size limit is a separate, transport-level cap: ServeParams).
struct RequestLimits {
  int max_hypotheses = 1024;                 ///< hypotheses in one request
  int64_t max_pixels = int64_t{2048} * 1536;  ///< width * height of a frame (1080p fits) [px]
  int64_t max_scan_points = 2'000'000;       ///< points of one laser scan
};

/// grpc::StatusCode values that conversion produces.
enum class WireCode { InvalidArgument = 3, NotFound = 5, ResourceExhausted = 8 };

struct WireProblem {
  WireCode code = WireCode::InvalidArgument;
  std::string field;    ///< "detections[2].results[0].pose.orientation"
  std::string message;  ///< what is wrong with it
  std::string text() const { return field + ": " + message; }
};

/// A converted value or the problem with the field that stopped it.
template <typename T>
class Checked {
 public:
  Checked(T v) : v_(std::move(v)) {}           // NOLINT: implicit by design
  Checked(WireProblem p) : v_(std::move(p)) {}  // NOLINT
  bool ok() const { return v_.index() == 0; }
  explicit operator bool() const { return ok(); }
  T& operator*() { return std::get<0>(v_); }
  const T& operator*() const { return std::get<0>(v_); }
  T* operator->() { return &std::get<0>(v_); }
  const WireProblem& problem() const { return std::get<1>(v_); }

 private:
  std::variant<T, WireProblem> v_;
};

/// "7" or "obj_000007" -> 7. Errors: empty, not a number, out of [0, 2^31).
Checked<int> model_id_of(const std::string& class_id, const std::string& field);
/// "obj_000007" for 7: the class_id the server reports.
std::string class_id_of(int model_id);

Checked<Pose> pose_of(const v1::Pose& p, const std::string& field);           ///< unit quaternion required
Checked<Pose> pose_of(const v1::RigidTransform& t, const std::string& field);  ///< a rotation required
Checked<Frame> frame_of(const v1::Frame& f, const RequestLimits& limits, const std::string& field = "frame");

/// One hypothesis of a request and where it came from.
struct WireHypothesis {
  Hypothesis hypothesis;
  std::string detection_id;  ///< Detection3D.id
  int detection = 0;         ///< index into VerifyRequest.detections
  int result = 0;            ///< index into that detection's results
  std::string field;         ///< "detections[d].results[r]"
};

struct VerifyOptionsIn {
  std::string search = "exhaustive";  ///< exhaustive | greedy | ga | none
  int pixel_stride = 1;
  double clutter_weight = 0;
  std::string support = "none";
  bool return_scene_glb = false;
  std::string cascade;  ///< "" (the server's setting) | "on" | "off"
};

struct VerifyInput {
  std::string request_id;
  std::string frame_id;
  Frame frame;
  std::vector<WireHypothesis> hypotheses;  ///< flattened: detections in order, results in order
  VerifyOptionsIn options;
};

/// The whole request. Errors: INVALID_ARGUMENT (bad image, camera, pose, option; no hypotheses),
/// RESOURCE_EXHAUSTED (more than max_hypotheses or max_pixels).
Checked<VerifyInput> verify_input_of(const v1::VerifyRequest& r, const RequestLimits& limits);

struct ScorePoseInput {
  std::string request_id;
  Frame frame;
  WireHypothesis hypothesis;
  int pixel_stride = 1;
};
Checked<ScorePoseInput> score_pose_input_of(const v1::ScorePoseRequest& r, const RequestLimits& limits);

/// A Recognize request (or one message of a RecognizeStream). The stream keeps `before`, `T_cam_world` and
/// `world_model_id` from earlier messages: the `has_*` flags say which this message set.
struct RecognizeWireInput {
  std::string request_id;
  std::string frame_id;
  Frame frame;
  std::shared_ptr<const DepthImage> before;  ///< the before frame's depth, the frame's size; null = none
  bool has_before = false;
  std::optional<Pose> T_cam_world;           ///< from world_to_camera
  bool has_world_to_camera = false;
  int world_model_id = -1;                   ///< from world_class_id; -1 = none
  bool has_world = false;
  std::set<int> model_ids;                   ///< options.class_ids; empty = every model but the world
  bool return_scene_glb = false;
};
/// Errors: INVALID_ARGUMENT (bad frame or before frame, a before frame of another size, a bad pose or class id),
/// RESOURCE_EXHAUSTED (a frame above max_pixels). Whether the models exist is the service's to check (NOT_FOUND).
Checked<RecognizeWireInput> recognize_input_of(const v1::RecognizeRequest& r, const RequestLimits& limits);

struct ScanInput {
  std::string scan_id;
  std::string world_class_id;
  std::vector<Eigen::Vector3f> points;  ///< world frame [m]
  Pose sensor_pose;                     ///< sensor -> world
  double distance_threshold_m = 0.05;
  double max_range_m = 30.0;
  double cluster_tolerance_m = 0.1;
  int min_cluster_points = 10;
};
/// Reads x, y, z (FLOAT32 or FLOAT64, little-endian) of a PointCloud2. Errors: missing or overlapping fields,
/// point_step/row_step/data sizes that disagree, non-finite points (unless is_dense is false: then NaN
/// points are kept as NaN and labelled out of range by the caller), too many points.
Checked<ScanInput> scan_input_of(const v1::ScanRequest& r, const RequestLimits& limits);

// ---- core -> protobuf (responses, and the client's requests) ----------------------------------------------

void to_proto(const Pose& pose, v1::RigidTransform* out);
void to_proto(const Pose& pose, v1::Pose* out);
/// One verification. `site_names` are the model's correlation sites (may be empty).
void to_proto(const HypothesisResult& r, const WireHypothesis& from, const std::vector<std::string>& site_names,
              bool scene_search, int pixel_stride, v1::Verification* out);
void to_proto(const SceneVerification& s, const std::vector<WireHypothesis>& hyps, v1::VerifiedScene* out);

/// How the client puts images on the wire.
struct FrameEncoding {
  bool depth_png = false;  ///< 16-bit PNG in units of depth_unit_m (lossy below the unit) instead of raw 32FC1
  double depth_unit_m = 0.0001;
  bool color_png = true;   ///< PNG instead of raw rgb8
};
Status to_proto(const Frame& frame, const std::string& frame_id, const FrameEncoding& enc, v1::Frame* out);
/// A hypothesis as a one-result Detection3D (pose as RigidTransform, so it travels exactly).
void to_proto(const Hypothesis& h, const std::string& id, v1::Detection3D* out);
/// Back to a hypothesis (the client reading a response).
Checked<Hypothesis> hypothesis_of(const v1::Verification& v);
/// Points as a PointCloud2 with FLOAT32 x, y, z.
void to_proto(const std::vector<Eigen::Vector3f>& points, v1::PointCloud2* out);

}  // namespace hvs::server
