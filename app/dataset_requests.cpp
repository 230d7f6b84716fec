#include "app/dataset_requests.hpp"

#include <google/protobuf/util/json_util.h>

#include <cstdio>
#include <map>
#include <sstream>

#include "pipeline/dataset_models.hpp"
#include "server/convert.hpp"

namespace hvs::app {
using namespace hvs::server;

Result<std::vector<ImageJob>> image_jobs(const std::string& path, int scene, int im_id, const std::set<int>* known,
                                         const char* who, int& bad_rows) {
  auto csv = read_bop_results(path);
  if (!csv) return csv.error();
  for (const CsvRowError& e : csv->errors) std::fprintf(stderr, "%s: skipped %s\n", who, e.message.c_str());
  bad_rows = static_cast<int>(csv->errors.size());
  std::map<std::pair<int, int>, ImageJob> images;
  for (const BopResultRow& r : csv->rows) {
    if ((scene >= 0 && r.scene_id != scene) || (im_id >= 0 && r.im_id != im_id)) continue;
    if (known && !known->count(r.hypothesis.model_id)) {
      std::fprintf(stderr, "%s: %s line %d: unknown obj_id %d: the server has no such model; skipped\n", who,
                   path.c_str(), r.line, r.hypothesis.model_id);
      ++bad_rows;
      continue;
    }
    ImageJob& j = images[{r.scene_id, r.im_id}];
    j.scene_id = r.scene_id, j.im_id = r.im_id;
    j.rows.push_back(r);
  }
  std::vector<ImageJob> out;
  for (auto& [k, j] : images) out.push_back(std::move(j));
  if (out.empty()) return Error{path + ": no usable hypotheses for the images asked for"};
  return out;
}

std::vector<std::string> comma_list(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream in(text);
  for (std::string item; std::getline(in, item, ',');) out.push_back(item);
  return out;
}

std::string image_frame_id(int scene_id, int im_id) {
  char id[64];
  std::snprintf(id, sizeof id, "%06d_%06d", scene_id, im_id);
  return id;
}

Result<v1::VerifyRequest> verify_request_for(const BopDataset& ds, const ImageJob& j, const RequestOptions& o) {
  auto frame = load_bop_frame(ds, j.scene_id, j.im_id);
  if (!frame) return frame.error();
  const std::string frame_id = image_frame_id(j.scene_id, j.im_id);
  v1::VerifyRequest req;
  req.set_request_id(frame_id);
  FrameEncoding enc;
  enc.depth_png = o.depth_png;
  if (Status s = to_proto(*frame, frame_id, enc, req.mutable_frame()); !s) return s.error();
  for (const BopResultRow& r : j.rows) to_proto(r.hypothesis, "line_" + std::to_string(r.line), req.add_detections());
  v1::VerifyOptions* vo = req.mutable_options();
  vo->set_search(o.search);
  vo->set_pixel_stride(o.pixel_stride);
  vo->set_cascade(o.cascade);
  vo->set_clutter_weight(o.clutter_weight);
  vo->set_support(o.support);
  return req;
}

Result<v1::RecognizeRequest> recognize_request_for(const BopDataset& ds, int scene_id, int im_id,
                                                   const BopCameraEntry& cam, const RequestOptions& o) {
  const std::string id = image_frame_id(scene_id, im_id);
  auto frame = load_bop_frame(ds, scene_id, im_id);
  if (!frame) return frame.error();
  v1::RecognizeRequest req;
  req.set_request_id(id);
  FrameEncoding enc;
  enc.depth_png = o.depth_png;
  if (Status s = to_proto(*frame, id, enc, req.mutable_frame()); !s) return s.error();
  const std::string before_path = pipeline::before_frame_path(ds, scene_id, im_id, o.before);
  if (!before_path.empty()) {
    auto depth = read_depth_png(before_path, cam.depth_scale);
    if (!depth) return Error{before_path + ": " + depth.message(), depth.error().code};
    Frame before;
    before.camera = frame->camera;
    before.depth = std::move(*depth);
    if (Status s = to_proto(before, id + "_before", enc, req.mutable_before()); !s)
      return Error{before_path + ": " + s.message(), s.error().code};
  }
  if (!o.world_class_id.empty()) {
    req.set_world_class_id(o.world_class_id);
    if (cam.T_cam_world) to_proto(*cam.T_cam_world, req.mutable_world_to_camera());
  }
  for (const std::string& c : o.class_ids) req.mutable_options()->add_class_ids(c);
  return req;
}

void accepted_rows(const v1::VerifyResponse& res, int scene_id, int im_id, double time_s,
                   std::vector<BopResultRow>& out) {
  for (const v1::Verification& v : res.verifications()) {
    if (!v.accepted()) continue;
    auto h = hypothesis_of(v);
    if (!h) continue;
    BopResultRow row;
    row.scene_id = scene_id, row.im_id = im_id, row.time = time_s;
    row.hypothesis = *h;
    row.hypothesis.prior_score = v.result_score();
    out.push_back(row);
  }
}

void recognized_rows(const v1::RecognizeResponse& res, int scene_id, int im_id, double time_s,
                     std::vector<BopResultRow>& out) {
  for (const v1::Detection3D& d : res.detections()) {
    if (d.results_size() == 0) continue;
    const v1::ObjectHypothesisWithPose& h = d.results(0);
    auto id = model_id_of(h.hypothesis().class_id(), "class_id");
    auto pose = pose_of(h.transform(), "transform");
    if (!id || !pose) continue;
    BopResultRow row;
    row.scene_id = scene_id, row.im_id = im_id, row.time = time_s;
    row.hypothesis.model_id = *id;
    row.hypothesis.T_cam_model = *pose;
    row.hypothesis.prior_score = h.hypothesis().score();
    out.push_back(row);
  }
}

std::string to_json(const google::protobuf::Message& m) {
  std::string js;
  google::protobuf::util::JsonPrintOptions jo;
  jo.preserve_proto_field_names = true;
  (void)google::protobuf::util::MessageToJsonString(m, &js, jo);
  return js;
}

}  // namespace hvs::app
