// Recognize and RecognizeStream: frames without hypotheses, through the same queue, device worker, token,
// deadlines and metrics as Verify (server/service.cpp); the recognition itself is pipeline::recognize_image.
#include <Eigen/Geometry>

#include "pipeline/scene_export.hpp"
#include "server/service.hpp"
#include "server/service_call.hpp"

namespace hvs::server {
namespace {

using nlohmann::json;

void vector_to_proto(const Eigen::Vector3d& v, v1::Vector3* out) {
  out->set_x(v.x());
  out->set_y(v.y());
  out->set_z(v.z());
}

/// The recognition as the wire's response: the recognised objects as Detection3D with their cues, the scene,
/// the segments, the support plane and the timings.
void fill_recognize(const RecognizeWireInput& in, const JobOutput& out, v1::RecognizeResponse* res) {
  const pipeline::RecognizedImage& im = *out.recognition;
  res->set_request_id(in.request_id);
  res->set_frame_id(in.frame_id);
  res->set_device(out.device);
  res->set_segmentation(im.method);
  res->set_candidates(static_cast<uint32_t>(im.candidates.size()));
  for (const std::string& w : im.warnings) res->add_warnings(w);
  static const std::vector<std::string> no_sites;
  for (const HypothesisResult& r : im.results) {
    if (!r.verdict.accepted) continue;
    const pipeline::CandidateRecord& c = im.candidates[r.index];
    const StoredModel* m = out.models->find(r.hypothesis.model_id);
    v1::Detection3D* d = res->add_detections();
    d->set_id("candidate_" + std::to_string(r.index));
    d->mutable_header()->set_frame_id(in.frame_id);
    v1::ObjectHypothesisWithPose* h = d->add_results();
    h->mutable_hypothesis()->set_class_id(class_id_of(r.hypothesis.model_id));
    h->mutable_hypothesis()->set_score(c.score);
    to_proto(r.hypothesis.T_cam_model, h->mutable_pose()->mutable_pose());
    to_proto(r.hypothesis.T_cam_model, h->mutable_transform());
    if (m) {  // the model's box at the pose
      const OrientedBox& box = m->model.obb;
      Pose center;
      center.R = r.hypothesis.T_cam_model.R * box.axes;
      center.t = r.hypothesis.T_cam_model * box.center;
      to_proto(center, d->mutable_bbox()->mutable_center());
      vector_to_proto(2 * box.half_extents, d->mutable_bbox()->mutable_size());
    }
    WireHypothesis from;
    from.hypothesis = r.hypothesis;
    from.detection_id = d->id();
    to_proto(r, from, m ? m->site_names : no_sites, true, 1, res->add_verifications());
  }
  if (im.verification.scene) {
    const pipeline::SceneRecord& s = *im.verification.scene;
    v1::VerifiedScene* vs = res->mutable_scene();
    for (int i : s.members) vs->add_members(i);
    vs->set_score(s.score);
    v1::SceneTerms* t = vs->mutable_terms();
    t->set_explained(s.terms.explained);
    t->set_conflict(s.terms.conflict);
    t->set_clutter(s.terms.clutter);
    t->set_duplicity(s.terms.duplicity);
    t->set_floating(s.terms.floating);
    t->set_consistent(s.terms.consistent);
    for (const Collision& sc : s.collisions) {
      v1::Collision* c = vs->add_collisions();
      c->set_a(sc.a);
      c->set_b(sc.b);
      if (std::isfinite(sc.depth_m)) c->set_depth_m(sc.depth_m);
    }
    vs->set_evaluations(s.evaluations);
    vs->set_search_s(s.search_s);
    if (s.support) {
      vs->set_has_support(true);
      vector_to_proto(s.support->normal, vs->mutable_support_normal());
      vs->set_support_offset(s.support->d);
    }
  }
  for (size_t k = 0; k < im.segments.size(); ++k) {
    const match::Segment& g = im.segments[k];
    v1::Segment* s = res->add_segments();
    s->set_id(static_cast<int>(k));
    s->set_pixels(static_cast<uint32_t>(g.pixels.size()));
    s->set_points(static_cast<uint32_t>(g.points.size()));
    s->mutable_rect()->set_x_offset(static_cast<uint32_t>(g.rect.u0));
    s->mutable_rect()->set_y_offset(static_cast<uint32_t>(g.rect.v0));
    s->mutable_rect()->set_width(static_cast<uint32_t>(g.rect.width));
    s->mutable_rect()->set_height(static_cast<uint32_t>(g.rect.height));
    if (k < im.centroids.size()) vector_to_proto(im.centroids[k], s->mutable_centroid());
    s->set_left_over_from(k < im.parents.size() ? im.parents[k] : -1);
  }
  if (im.plane) {
    res->set_has_support(true);
    vector_to_proto(im.plane->normal, res->mutable_support_normal());
    res->set_support_offset(im.plane->d);
  }
  v1::RecognizeTiming* t = res->mutable_timing();
  t->set_queue_s(out.queue_s);
  t->set_segment_s(im.segment_s);
  t->set_candidates_s(im.candidates_s);
  t->set_verify_s(im.verify_s);
  if (in.return_scene_glb) {
    pipeline::ExportNaming naming;
    naming.key = "candidate";
    naming.more = [&](const HypothesisResult& r, json& ex) {
      ex["score"] = im.candidates[r.index].score;
      ex["segment"] = im.candidates[r.index].segment;
    };
    const std::vector<pipeline::ExportObject> objects = pipeline::accepted_objects(
        im.results,
        [&](int id) -> const Model* {
          const StoredModel* m = out.models->find(id);
          return m ? &m->model : nullptr;
        },
        naming, true);
    json sx = {{"frame_id", in.frame_id}, {"request_id", in.request_id}, {"accepted", objects.size()},
               {"segments", im.segments.size()}, {"candidates", im.candidates.size()}};
    if (im.verification.scene) sx["scene_score"] = im.verification.scene->score;
    if (auto bytes = pipeline::encode_scene_glb(in.frame, objects, sx)) res->set_scene_glb(bytes->data(), bytes->size());
  }
}

}  // namespace

grpc::Status VerifierService::recognize_one(grpc::ServerContext* ctx, const RecognizeWireInput& in,
                                            v1::RecognizeResponse* res, uint64_t sequence) {
  // The models asked for and the world must be there now; the worker checks again against the set it runs with.
  auto set = store_.current();
  for (int id : in.model_ids)
    if (!set->find(id))
      return {grpc::NOT_FOUND, "options.class_ids: unknown model " + class_id_of(id) +
                                   " (ListModels shows what this server has)"};
  if (in.world_model_id >= 0 && !set->find(in.world_model_id))
    return {grpc::NOT_FOUND, "world_class_id: unknown model " + class_id_of(in.world_model_id) +
                                 " (upload the world with UploadModel first)"};
  const auto t0 = Clock::now();
  Job job;
  job.recognize = std::make_shared<const RecognizeWireInput>(in);
  JobOutcome o = run_job(ctx, std::move(job));
  if (o.code != JobCode::Ok) return {to_grpc(o.code), o.message};
  fill_recognize(in, o.output, res);
  res->mutable_timing()->set_total_s(since(t0));
  if (view_) view_->frame_recognized(in, o.output, sequence);
  return grpc::Status::OK;
}

grpc::Status VerifierService::Recognize(grpc::ServerContext* ctx, const v1::RecognizeRequest* req,
                                        v1::RecognizeResponse* res) {
  Call call(*this, ctx, "Recognize");
  if (grpc::Status st = admit(ctx); !st.ok()) return call.done(st);
  auto in = recognize_input_of(*req, params_.limits);
  if (!in) return call.done(problem_status(in.problem()));
  call.extra["request_id"] = in->request_id;
  grpc::Status st = recognize_one(ctx, *in, res, 0);
  if (st.ok()) call.extra["objects"] = res->detections_size();
  return call.done(st);
}

grpc::Status VerifierService::RecognizeStream(
    grpc::ServerContext* ctx, grpc::ServerReaderWriter<v1::RecognizeStreamResult, v1::RecognizeRequest>* stream) {
  Call call(*this, ctx, "RecognizeStream");
  if (grpc::Status st = admit(ctx); !st.ok()) return call.done(st);
  // What the site sent once and every later frame uses: its before frame, its world and the camera's pose in it.
  std::shared_ptr<const DepthImage> before;
  std::optional<Pose> T_cam_world;
  int world = -1;
  uint64_t seq = 0, failed = 0;
  grpc::Status result = grpc::Status::OK;
  v1::RecognizeRequest req;
  while (stream->Read(&req)) {
    if (draining_) {  // end the stream so the site reconnects to another server
      result = {grpc::UNAVAILABLE, "the server is draining; reconnect to another server"};
      break;
    }
    v1::RecognizeStreamResult out;
    out.set_sequence(seq);
    const std::string& id = req.frame().header().frame_id();
    out.set_frame_id(id.empty() ? "#" + std::to_string(seq) : id);
    grpc::Status frame_status;
    auto in = recognize_input_of(req, params_.limits);
    if (!in) {
      frame_status = problem_status(in.problem());
    } else {
      if (in->has_before) before = in->before;
      else in->before = before;
      if (in->has_world_to_camera) T_cam_world = in->T_cam_world;
      else in->T_cam_world = T_cam_world;
      if (in->has_world) world = in->world_model_id;
      else in->world_model_id = world;
      if (in->before && (in->before->width != in->frame.depth.width || in->before->height != in->frame.depth.height))
        frame_status = {grpc::INVALID_ARGUMENT,
                        "before.depth: the before frame sent earlier in the stream is " +
                            std::to_string(in->before->width) + "x" + std::to_string(in->before->height) +
                            " but this frame is " + std::to_string(in->frame.depth.width) + "x" +
                            std::to_string(in->frame.depth.height)};
      else
        frame_status = recognize_one(ctx, *in, out.mutable_response(), seq);
    }
    if (!frame_status.ok()) {
      ++failed;
      out.clear_response();
      out.set_error_code(frame_status.error_code());
      out.set_error_message(frame_status.error_message());
      if (frame_status.error_code() == grpc::CANCELLED || ctx->IsCancelled()) break;
    }
    ++seq;
    req.Clear();
    if (!stream->Write(out)) break;
  }
  if (ctx->IsCancelled() && result.ok()) result = {grpc::CANCELLED, "the client cancelled the stream"};
  call.extra["frames"] = seq;
  call.extra["failed_frames"] = failed;
  return call.done(result);
}

}  // namespace hvs::server
