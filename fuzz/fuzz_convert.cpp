// libFuzzer target: the service's request conversion (server/convert.hpp), the code every network byte goes
// through. The first input byte picks the message (VerifyRequest, ScorePoseRequest, ScanRequest,
// RecognizeRequest); the rest is
// merged as protobuf wire data onto a small valid request of that type, so mutations land near valid requests
// and reach the deep checks (image layouts, steps, encodings, poses, point fields), not only the parser.
#include <cmath>
#include <cstdlib>

#include "server/convert.hpp"

namespace {

using namespace hvs;
using namespace hvs::server;

v1::Frame base_frame() {
  Frame f;
  f.camera = Camera{20, 20, 3.5, 2.5, 8, 6};
  f.depth = DepthImage(8, 6, 0.5f);
  f.color = ColorImage(8, 6, Rgb8{10, 20, 30});
  v1::Frame p;
  FrameEncoding enc;
  enc.color_png = false;
  (void)to_proto(f, "f", enc, &p);
  return p;
}

void check_frame(const Frame& f) {  // what the service relies on after a successful conversion
  if (!f.validate()) std::abort();
  for (float z : f.depth.data)
    if (!std::isfinite(z) || z < 0) std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  static const v1::Frame frame = base_frame();
  const std::string wire(reinterpret_cast<const char*>(data + 1), size - 1);
  RequestLimits limits;
  limits.max_pixels = 1 << 16;  // keeps each run small; the caps themselves are exercised too
  limits.max_hypotheses = 64;
  limits.max_scan_points = 1 << 14;
  switch (data[0] % 4) {
    case 0: {
      v1::VerifyRequest r;
      *r.mutable_frame() = frame;
      Hypothesis h;
      h.model_id = 1;
      h.T_cam_model.t = Eigen::Vector3d(0, 0, 0.5);
      to_proto(h, "d", r.add_detections());
      if (!r.MergeFromString(wire)) return 0;
      auto in = verify_input_of(r, limits);
      if (in) {
        check_frame(in->frame);
        if (in->hypotheses.empty() || static_cast<int>(in->hypotheses.size()) > limits.max_hypotheses) std::abort();
        for (const WireHypothesis& w : in->hypotheses)
          if (!w.hypothesis.T_cam_model.validate()) std::abort();
      } else if (in.problem().field.empty() && in.problem().message.empty()) {
        std::abort();  // every refusal names something
      }
      break;
    }
    case 1: {
      v1::ScorePoseRequest r;
      *r.mutable_frame() = frame;
      r.set_class_id("1");
      to_proto(Pose{}, r.mutable_transform());
      if (!r.MergeFromString(wire)) return 0;
      auto in = score_pose_input_of(r, limits);
      if (in) check_frame(in->frame);
      break;
    }
    case 3: {
      v1::RecognizeRequest r;
      *r.mutable_frame() = frame;
      *r.mutable_before() = frame;
      if (!r.MergeFromString(wire)) return 0;
      auto in = recognize_input_of(r, limits);
      if (in) {
        check_frame(in->frame);
        if (in->before && (in->before->width != in->frame.depth.width || in->before->height != in->frame.depth.height))
          std::abort();  // a before frame of another size must have been refused
        if (in->T_cam_world && !in->T_cam_world->validate()) std::abort();
      } else if (in.problem().field.empty() && in.problem().message.empty()) {
        std::abort();
      }
      break;
    }
    default: {
      v1::ScanRequest r;
      to_proto(std::vector<Eigen::Vector3f>{{1, 2, 3}, {4, 5, 6}}, r.mutable_cloud());
      to_proto(Pose{}, r.mutable_sensor_pose());
      if (!r.MergeFromString(wire)) return 0;
      auto in = scan_input_of(r, limits);
      if (in && static_cast<int64_t>(in->points.size()) > limits.max_scan_points) std::abort();
      break;
    }
  }
  return 0;
}
