// protobuf -> core, validated field by field (server/convert.hpp); core -> protobuf is convert_out.cpp.
#include "server/convert.hpp"

#include "core/model_files.hpp"

#include <Eigen/Geometry>
#include <cmath>
#include <cstring>
#include <algorithm>
#include <limits>
#include <optional>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "core/bop.hpp"

namespace hvs::server {
namespace {

WireProblem bad(const std::string& field, const std::string& message) {
  return {WireCode::InvalidArgument, field, message};
}

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

bool all_finite(const google::protobuf::RepeatedField<double>& v) {
  for (double x : v)
    if (!std::isfinite(x)) return false;
  return true;
}

// ---- images -------------------------------------------------------------------------------------------------

enum class Kind { Depth, Color };

struct Layout {
  int channels = 1;
  int bytes_per_channel = 1;
  bool is_float = false;
  bool bgr = false;
};

Checked<Layout> layout_of(const std::string& encoding, Kind kind, const std::string& field) {
  const std::string e = lower(encoding);
  if (kind == Kind::Depth) {
    if (e == "16uc1" || e == "mono16") return Layout{1, 2, false, false};
    if (e == "32fc1") return Layout{1, 4, true, false};
    return bad(field, "unknown depth encoding '" + encoding + "' (expected 16UC1, mono16 or 32FC1)");
  }
  if (e == "rgb8") return Layout{3, 1, false, false};
  if (e == "bgr8") return Layout{3, 1, false, true};
  if (e == "rgba8") return Layout{4, 1, false, false};
  if (e == "bgra8") return Layout{4, 1, false, true};
  if (e == "mono8") return Layout{1, 1, false, false};
  return bad(field, "unknown colour encoding '" + encoding + "' (expected rgb8, bgr8, rgba8, bgra8 or mono8)");
}

/// Checks a raw image's size, step and data length; returns the row length in bytes.
Checked<size_t> check_raw(const v1::Image& im, const Layout& l, const RequestLimits& limits, const std::string& f) {
  if (im.width() == 0 || im.height() == 0)
    return bad(f, "empty image (" + std::to_string(im.width()) + "x" + std::to_string(im.height()) + ")");
  if (im.width() > static_cast<uint32_t>(Camera::kMaxSide) || im.height() > static_cast<uint32_t>(Camera::kMaxSide))
    return bad(f, "image side larger than " + std::to_string(Camera::kMaxSide) + " px");
  const int64_t px = int64_t{im.width()} * im.height();
  if (px > limits.max_pixels)
    return WireProblem{WireCode::ResourceExhausted, f,
                       std::to_string(im.width()) + "x" + std::to_string(im.height()) + " = " + std::to_string(px) +
                           " px exceeds the limit of " + std::to_string(limits.max_pixels) + " px per frame"};
  const size_t row = size_t{im.width()} * l.channels * l.bytes_per_channel;
  const size_t step = im.step() == 0 ? row : im.step();
  if (step < row)
    return bad(f + ".step", "step " + std::to_string(step) + " is shorter than a row of " + std::to_string(row) +
                                " bytes (" + std::to_string(im.width()) + " px of " + im.encoding() + ")");
  const size_t need = step * (im.height() - 1) + row;
  if (im.data().size() < need || im.data().size() > step * im.height())
    return bad(f + ".data", "holds " + std::to_string(im.data().size()) + " bytes; " + std::to_string(im.width()) +
                                "x" + std::to_string(im.height()) + " " + im.encoding() + " with step " +
                                std::to_string(step) + " needs " + std::to_string(step * im.height()));
  if (im.is_bigendian() > 1) return bad(f + ".is_bigendian", "must be 0 or 1");
  return step;
}

template <typename T>
T load_scalar(const char* p, bool swap) {
  T v;
  std::memcpy(&v, p, sizeof v);
  if (swap) {
    unsigned char b[sizeof v];
    std::memcpy(b, &v, sizeof v);
    for (size_t i = 0; i < sizeof v / 2; ++i) std::swap(b[i], b[sizeof v - 1 - i]);
    std::memcpy(&v, b, sizeof v);
  }
  return v;
}

Checked<DepthImage> depth_of(const v1::ImageData& d, double unit_m, const RequestLimits& limits,
                             const std::string& f) {
  if (d.has_compressed()) {
    const v1::CompressedImage& c = d.compressed();
    const std::string fmt = lower(c.format());
    if (fmt.find("png") == std::string::npos)
      return bad(f + ".compressed.format", "depth must be a 16-bit PNG (format 'png'), got '" + c.format() + "'");
    if (c.data().empty()) return bad(f + ".compressed.data", "empty");
    ImageLimits il;
    il.max_pixels = static_cast<uint64_t>(limits.max_pixels);
    auto img = decode_depth_image(c.data(), unit_m * 1000.0, "the image", il);
    if (!img) {
      const bool too_big = img.message().find("exceeds") != std::string::npos ||
                           img.message().find("larger") != std::string::npos;
      return WireProblem{too_big ? WireCode::ResourceExhausted : WireCode::InvalidArgument, f + ".compressed.data",
                         img.message()};
    }
    return std::move(*img);
  }
  if (!d.has_raw()) return bad(f, "missing (set raw or compressed)");
  const v1::Image& im = d.raw();
  auto l = layout_of(im.encoding(), Kind::Depth, f + ".raw.encoding");
  if (!l) return l.problem();
  auto step = check_raw(im, *l, limits, f + ".raw");
  if (!step) return step.problem();
  DepthImage out(static_cast<int>(im.width()), static_cast<int>(im.height()));
  const bool swap = im.is_bigendian() == 1;
  const char* base = im.data().data();
  for (uint32_t v = 0; v < im.height(); ++v) {
    const char* row = base + *step * v;
    for (uint32_t u = 0; u < im.width(); ++u) {
      float z;
      if (l->is_float) {
        z = load_scalar<float>(row + 4 * u, swap);
        if (std::isnan(z)) z = 0;  // ROS: NaN = no return
        if (!std::isfinite(z) || z < 0)
          return bad(f + ".raw.data", "pixel (" + std::to_string(u) + ", " + std::to_string(v) + ") holds depth " +
                                          std::to_string(z) + " (must be finite and >= 0; NaN or 0 = none)");
      } else {
        z = static_cast<float>(load_scalar<uint16_t>(row + 2 * u, swap) * unit_m);
      }
      out.at(static_cast<int>(u), static_cast<int>(v)) = z;
    }
  }
  return out;
}

Checked<ColorImage> color_of(const v1::ImageData& d, const RequestLimits& limits, const std::string& f) {
  if (d.has_compressed()) {
    const v1::CompressedImage& c = d.compressed();
    const std::string fmt = lower(c.format());
    if (fmt.find("png") == std::string::npos && fmt.find("jpeg") == std::string::npos &&
        fmt.find("jpg") == std::string::npos)
      return bad(f + ".compressed.format", "unknown colour format '" + c.format() + "' (expected png or jpeg)");
    if (c.data().empty()) return bad(f + ".compressed.data", "empty");
    ImageLimits il;
    il.max_pixels = static_cast<uint64_t>(limits.max_pixels);
    auto img = decode_color_image(c.data(), "the image", il);
    if (!img) return bad(f + ".compressed.data", img.message());
    return std::move(*img);
  }
  const v1::Image& im = d.raw();
  auto l = layout_of(im.encoding(), Kind::Color, f + ".raw.encoding");
  if (!l) return l.problem();
  auto step = check_raw(im, *l, limits, f + ".raw");
  if (!step) return step.problem();
  ColorImage out(static_cast<int>(im.width()), static_cast<int>(im.height()));
  const auto* base = reinterpret_cast<const unsigned char*>(im.data().data());
  for (uint32_t v = 0; v < im.height(); ++v) {
    const unsigned char* row = base + *step * v;
    for (uint32_t u = 0; u < im.width(); ++u) {
      const unsigned char* p = row + size_t{u} * l->channels;
      Rgb8 c = l->channels == 1 ? Rgb8{p[0], p[0], p[0]} : Rgb8{p[0], p[1], p[2]};
      if (l->bgr) std::swap(c.r, c.b);
      out.at(static_cast<int>(u), static_cast<int>(v)) = c;
    }
  }
  return out;
}

Checked<Camera> camera_of(const v1::CameraInfo& ci, const std::string& f) {
  if (ci.k_size() != 9) return bad(f + ".k", "needs 9 numbers (row-major 3x3), got " + std::to_string(ci.k_size()));
  if (!all_finite(ci.k())) return bad(f + ".k", "contains a non-finite value");
  const auto& k = ci.k();
  if (k[1] != 0 || k[3] != 0 || k[6] != 0 || k[7] != 0 || k[8] != 1)
    return bad(f + ".k", "must be [fx 0 cx; 0 fy cy; 0 0 1] (no skew)");
  for (int i = 0; i < ci.d_size(); ++i)
    if (ci.d(i) != 0)
      return bad(f + ".d", "non-zero distortion; hvs needs rectified images (d empty or all zero)");
  if (ci.width() == 0 || ci.height() == 0) return bad(f, "width and height must be set");
  if (ci.width() > static_cast<uint32_t>(Camera::kMaxSide) || ci.height() > static_cast<uint32_t>(Camera::kMaxSide))
    return bad(f, "image side larger than " + std::to_string(Camera::kMaxSide) + " px");
  auto cam = Camera::create(k[0], k[4], k[2], k[5], static_cast<int>(ci.width()), static_cast<int>(ci.height()));
  if (!cam) return bad(f + ".k", cam.message());
  return *cam;
}

Checked<VerifyOptionsIn> options_of(const v1::VerifyOptions& o, const std::string& f) {
  VerifyOptionsIn in;
  if (!o.search().empty()) {
    const std::string s = lower(o.search());
    if (s != "exhaustive" && s != "greedy" && s != "ga" && s != "none")
      return bad(f + ".search", "unknown search '" + o.search() + "' (exhaustive, greedy, ga or none)");
    in.search = s;
  }
  if (o.pixel_stride() < 0 || o.pixel_stride() > 8) return bad(f + ".pixel_stride", "must be in [0, 8] (0 = 1)");
  in.pixel_stride = o.pixel_stride() == 0 ? 1 : o.pixel_stride();
  if (!std::isfinite(o.clutter_weight()) || o.clutter_weight() < 0)
    return bad(f + ".clutter_weight", "must be finite and >= 0");
  in.clutter_weight = o.clutter_weight();
  if (!o.support().empty()) in.support = o.support();
  in.return_scene_glb = o.return_scene_glb();
  if (!o.cascade().empty()) {
    const std::string c = lower(o.cascade());
    if (c != "on" && c != "off") return bad(f + ".cascade", "unknown value '" + o.cascade() + "' (on or off)");
    in.cascade = c;
  }
  return in;
}

Checked<Hypothesis> hypothesis_of(const v1::ObjectHypothesisWithPose& h, const std::string& f) {
  Hypothesis out;
  auto id = model_id_of(h.hypothesis().class_id(), f + ".hypothesis.class_id");
  if (!id) return id.problem();
  out.model_id = *id;
  if (!std::isfinite(h.hypothesis().score())) return bad(f + ".hypothesis.score", "must be finite");
  out.prior_score = h.hypothesis().score();
  if (h.has_transform()) {
    auto p = pose_of(h.transform(), f + ".transform");
    if (!p) return p.problem();
    out.T_cam_model = *p;
  } else {
    if (!h.has_pose() || !h.pose().has_pose()) return bad(f + ".pose", "missing (set pose.pose or transform)");
    auto p = pose_of(h.pose().pose(), f + ".pose.pose");
    if (!p) return p.problem();
    out.T_cam_model = *p;
  }
  return out;
}

std::string num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.6g", v);
  return b;
}

}  // namespace

Checked<int> model_id_of(const std::string& class_id, const std::string& field) {
  if (class_id.empty()) return bad(field, "empty (expected a model id such as \"1\" or \"obj_000001\")");
  std::string digits = class_id;
  if (digits.rfind("obj_", 0) == 0) digits = digits.substr(4);
  if (digits.empty() || digits.size() > 10) return bad(field, "'" + class_id + "' is not a model id");
  int64_t v = 0;
  for (char c : digits) {
    if (c < '0' || c > '9') return bad(field, "'" + class_id + "' is not a model id (digits or obj_ + digits)");
    v = v * 10 + (c - '0');
  }
  if (v > std::numeric_limits<int32_t>::max()) return bad(field, "'" + class_id + "' is out of range");
  return static_cast<int>(v);
}

std::string class_id_of(int model_id) { return model_file_stem(model_id); }

Checked<Pose> pose_of(const v1::Pose& p, const std::string& f) {
  const auto& q = p.orientation();
  const auto& t = p.position();
  const double qv[4] = {q.x(), q.y(), q.z(), q.w()}, tv[3] = {t.x(), t.y(), t.z()};
  for (double x : qv)
    if (!std::isfinite(x)) return bad(f + ".orientation", "contains a non-finite value (NaN or Inf)");
  for (double x : tv)
    if (!std::isfinite(x)) return bad(f + ".position", "contains a non-finite value (NaN or Inf)");
  const double n = std::sqrt(qv[0] * qv[0] + qv[1] * qv[1] + qv[2] * qv[2] + qv[3] * qv[3]);
  if (std::abs(n - 1.0) > 1e-3)
    return bad(f + ".orientation", "not a unit quaternion (norm " + num(n) + "; x, y, z, w all 0 when unset)");
  Pose out;
  out.R = Eigen::Quaterniond(qv[3] / n, qv[0] / n, qv[1] / n, qv[2] / n).toRotationMatrix();
  out.t = Eigen::Vector3d(tv[0], tv[1], tv[2]);
  return out;
}

Checked<Pose> pose_of(const v1::RigidTransform& t, const std::string& f) {
  if (t.r_size() != 9) return bad(f + ".r", "needs 9 numbers (row-major rotation), got " + std::to_string(t.r_size()));
  if (t.t_size() != 3) return bad(f + ".t", "needs 3 numbers [m], got " + std::to_string(t.t_size()));
  if (!all_finite(t.r())) return bad(f + ".r", "contains a non-finite value (NaN or Inf)");
  if (!all_finite(t.t())) return bad(f + ".t", "contains a non-finite value (NaN or Inf)");
  const Pose p = Pose::from_row_major(t.r().data(), t.t().data());
  if (Status s = p.validate(); !s) return bad(f + ".r", s.message());
  return p;
}

Checked<Frame> frame_of(const v1::Frame& in, const RequestLimits& limits, const std::string& f) {
  if (!in.has_camera_info()) return bad(f + ".camera_info", "missing");
  auto cam = camera_of(in.camera_info(), f + ".camera_info");
  if (!cam) return cam.problem();
  if (int64_t{cam->width} * cam->height > limits.max_pixels)
    return WireProblem{WireCode::ResourceExhausted, f + ".camera_info",
                       std::to_string(cam->width) + "x" + std::to_string(cam->height) +
                           " exceeds the limit of " + std::to_string(limits.max_pixels) + " px per frame"};
  if (!std::isfinite(in.depth_unit_m()) || in.depth_unit_m() < 0)
    return bad(f + ".depth_unit_m", "must be finite and >= 0 (0 = 0.001)");
  const double unit = in.depth_unit_m() == 0 ? 0.001 : in.depth_unit_m();
  if (!in.has_depth()) return bad(f + ".depth", "missing (every frame needs depth)");
  auto depth = depth_of(in.depth(), unit, limits, f + ".depth");
  if (!depth) return depth.problem();
  Frame out;
  out.camera = *cam;
  out.depth = std::move(*depth);
  if (out.depth.width != cam->width || out.depth.height != cam->height)
    return bad(f + ".depth", "image is " + std::to_string(out.depth.width) + "x" + std::to_string(out.depth.height) +
                                 " but camera_info says " + std::to_string(cam->width) + "x" +
                                 std::to_string(cam->height));
  if (in.has_color() && (in.color().has_raw() || in.color().has_compressed())) {
    auto color = color_of(in.color(), limits, f + ".color");
    if (!color) return color.problem();
    out.color = std::move(*color);
    if (out.color.width != cam->width || out.color.height != cam->height)
      return bad(f + ".color", "image is " + std::to_string(out.color.width) + "x" +
                                   std::to_string(out.color.height) + " but camera_info says " +
                                   std::to_string(cam->width) + "x" + std::to_string(cam->height));
  }
  if (Status s = out.validate(); !s) return bad(f, s.message());
  return out;
}

Checked<VerifyInput> verify_input_of(const v1::VerifyRequest& r, const RequestLimits& limits) {
  VerifyInput in;
  in.request_id = r.request_id();
  if (!r.has_frame()) return bad("frame", "missing");
  in.frame_id = r.frame().header().frame_id();
  auto opts = options_of(r.options(), "options");
  if (!opts) return opts.problem();
  in.options = *opts;
  int64_t n = 0;
  for (const auto& d : r.detections()) n += d.results_size();
  if (n == 0) return bad("detections", "no hypotheses (each Detection3D needs at least one entry in results)");
  if (n > limits.max_hypotheses)
    return WireProblem{WireCode::ResourceExhausted, "detections",
                       std::to_string(n) + " hypotheses exceed the limit of " +
                           std::to_string(limits.max_hypotheses) + " per request"};
  for (int d = 0; d < r.detections_size(); ++d)
    for (int k = 0; k < r.detections(d).results_size(); ++k) {
      WireHypothesis w;
      w.field = "detections[" + std::to_string(d) + "].results[" + std::to_string(k) + "]";
      auto h = hypothesis_of(r.detections(d).results(k), w.field);
      if (!h) return h.problem();
      w.hypothesis = *h;
      w.detection_id = r.detections(d).id();
      w.detection = d, w.result = k;
      in.hypotheses.push_back(std::move(w));
    }
  auto frame = frame_of(r.frame(), limits);
  if (!frame) return frame.problem();
  in.frame = std::move(*frame);
  return in;
}

Checked<RecognizeWireInput> recognize_input_of(const v1::RecognizeRequest& r, const RequestLimits& limits) {
  RecognizeWireInput in;
  in.request_id = r.request_id();
  if (!r.has_frame()) return bad("frame", "missing");
  in.frame_id = r.frame().header().frame_id();
  auto frame = frame_of(r.frame(), limits);
  if (!frame) return frame.problem();
  in.frame = std::move(*frame);
  if (r.has_before()) {
    v1::Frame before = r.before();
    if (!before.has_camera_info()) *before.mutable_camera_info() = r.frame().camera_info();  // the same camera
    auto b = frame_of(before, limits, "before");
    if (!b) return b.problem();
    if (b->depth.width != in.frame.depth.width || b->depth.height != in.frame.depth.height)
      return bad("before.depth", "the before frame is " + std::to_string(b->depth.width) + "x" +
                                     std::to_string(b->depth.height) + " but the frame is " +
                                     std::to_string(in.frame.depth.width) + "x" + std::to_string(in.frame.depth.height));
    in.before = std::make_shared<const DepthImage>(std::move(b->depth));
    in.has_before = true;
  }
  if (r.has_world_to_camera()) {
    auto T = pose_of(r.world_to_camera(), "world_to_camera");
    if (!T) return T.problem();
    in.T_cam_world = *T;
    in.has_world_to_camera = true;
  }
  if (!r.world_class_id().empty()) {
    auto id = model_id_of(r.world_class_id(), "world_class_id");
    if (!id) return id.problem();
    in.world_model_id = *id;
    in.has_world = true;
  }
  for (int i = 0; i < r.options().class_ids_size(); ++i) {
    auto id = model_id_of(r.options().class_ids(i), "options.class_ids[" + std::to_string(i) + "]");
    if (!id) return id.problem();
    in.model_ids.insert(*id);
  }
  in.return_scene_glb = r.options().return_scene_glb();
  return in;
}

Checked<ScorePoseInput> score_pose_input_of(const v1::ScorePoseRequest& r, const RequestLimits& limits) {
  ScorePoseInput in;
  in.request_id = r.request_id();
  auto id = model_id_of(r.class_id(), "class_id");
  if (!id) return id.problem();
  in.hypothesis.hypothesis.model_id = *id;
  in.hypothesis.field = "";
  if (r.has_transform()) {
    auto p = pose_of(r.transform(), "transform");
    if (!p) return p.problem();
    in.hypothesis.hypothesis.T_cam_model = *p;
  } else if (r.has_pose()) {
    auto p = pose_of(r.pose(), "pose");
    if (!p) return p.problem();
    in.hypothesis.hypothesis.T_cam_model = *p;
  } else {
    return bad("pose", "missing (set transform or pose)");
  }
  if (r.pixel_stride() < 0 || r.pixel_stride() > 8) return bad("pixel_stride", "must be in [0, 8] (0 = 1)");
  in.pixel_stride = r.pixel_stride() == 0 ? 1 : r.pixel_stride();
  if (!r.has_frame()) return bad("frame", "missing");
  auto frame = frame_of(r.frame(), limits);
  if (!frame) return frame.problem();
  in.frame = std::move(*frame);
  return in;
}

Checked<ScanInput> scan_input_of(const v1::ScanRequest& r, const RequestLimits& limits) {
  ScanInput in;
  in.scan_id = r.scan_id();
  in.world_class_id = r.world_class_id();
  auto check_pos = [](double v, double def, const char* name, double& out) -> std::optional<WireProblem> {
    if (!std::isfinite(v) || v < 0) return bad(name, "must be finite and >= 0 (0 = default)");
    out = v == 0 ? def : v;
    return std::nullopt;
  };
  if (auto p = check_pos(r.distance_threshold_m(), 0.05, "distance_threshold_m", in.distance_threshold_m)) return *p;
  if (auto p = check_pos(r.max_range_m(), 30.0, "max_range_m", in.max_range_m)) return *p;
  if (auto p = check_pos(r.cluster_tolerance_m(), 0.1, "cluster_tolerance_m", in.cluster_tolerance_m)) return *p;
  if (r.min_cluster_points() > 1'000'000) return bad("min_cluster_points", "must be <= 1000000");
  in.min_cluster_points = r.min_cluster_points() == 0 ? 10 : static_cast<int>(r.min_cluster_points());
  if (!r.has_sensor_pose()) return bad("sensor_pose", "missing");
  auto pose = pose_of(r.sensor_pose(), "sensor_pose");
  if (!pose) return pose.problem();
  in.sensor_pose = *pose;

  const v1::PointCloud2& c = r.cloud();
  const std::string f = "cloud";
  const int64_t n = int64_t{c.width()} * c.height();
  if (n == 0) return bad(f, "empty cloud (width x height = 0)");
  if (n > limits.max_scan_points)
    return WireProblem{WireCode::ResourceExhausted, f,
                       std::to_string(n) + " points exceed the limit of " + std::to_string(limits.max_scan_points)};
  if (c.is_bigendian()) return bad(f + ".is_bigendian", "big-endian clouds are not supported");
  int offset[3] = {-1, -1, -1}, size[3] = {0, 0, 0};
  const char* names[3] = {"x", "y", "z"};
  for (int i = 0; i < c.fields_size(); ++i) {
    const v1::PointField& pf = c.fields(i);
    for (int a = 0; a < 3; ++a) {
      if (pf.name() != names[a]) continue;
      if (pf.datatype() != 7 && pf.datatype() != 8)
        return bad(f + ".fields[" + std::to_string(i) + "].datatype", "x, y, z must be FLOAT32 (7) or FLOAT64 (8)");
      if (pf.count() > 1)
        return bad(f + ".fields[" + std::to_string(i) + "].count", "x, y, z must have count 1");
      offset[a] = static_cast<int>(std::min<uint32_t>(pf.offset(), 1u << 20));
      size[a] = pf.datatype() == 7 ? 4 : 8;
    }
  }
  for (int a = 0; a < 3; ++a)
    if (offset[a] < 0) return bad(f + ".fields", std::string("no field named '") + names[a] + "'");
  const uint64_t step = c.point_step();
  for (int a = 0; a < 3; ++a)
    if (uint64_t(offset[a]) + size[a] > step)
      return bad(f + ".point_step", "point_step " + std::to_string(step) + " is too short for field " + names[a] +
                                         " at offset " + std::to_string(offset[a]));
  const uint64_t row = uint64_t{c.row_step()} == 0 ? step * c.width() : c.row_step();
  if (row < step * c.width())
    return bad(f + ".row_step", "row_step " + std::to_string(row) + " is shorter than width x point_step");
  const uint64_t need = row * (c.height() - 1) + step * c.width();
  if (c.data().size() < need)
    return bad(f + ".data", "holds " + std::to_string(c.data().size()) + " bytes, needs " + std::to_string(need));
  in.points.resize(static_cast<size_t>(n));
  const char* base = c.data().data();
  size_t k = 0;
  for (uint32_t v = 0; v < c.height(); ++v)
    for (uint32_t u = 0; u < c.width(); ++u, ++k) {
      const char* p = base + row * v + step * u;
      float xyz[3];
      for (int a = 0; a < 3; ++a)
        xyz[a] = size[a] == 4 ? load_scalar<float>(p + offset[a], false)
                              : static_cast<float>(load_scalar<double>(p + offset[a], false));
      if (c.is_dense() && !(std::isfinite(xyz[0]) && std::isfinite(xyz[1]) && std::isfinite(xyz[2])))
        return bad(f + ".data", "point " + std::to_string(k) + " is not finite but is_dense is set");
      in.points[k] = Eigen::Vector3f(xyz[0], xyz[1], xyz[2]);
    }
  return in;
}

Checked<Hypothesis> hypothesis_of(const v1::Verification& v) {
  Hypothesis h;
  auto id = model_id_of(v.class_id(), "class_id");
  if (!id) return id.problem();
  h.model_id = *id;
  auto p = pose_of(v.transform(), "transform");
  if (!p) return p.problem();
  h.T_cam_model = *p;
  h.prior_score = v.prior_score();
  return h;
}

}  // namespace hvs::server
