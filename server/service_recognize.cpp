// Recognize and RecognizeStream: frames without hypotheses, through the same queue, device worker, token,
// deadlines and metrics as Verify (server/service.cpp); the recognition itself is pipeline::recognize_image.
#include "server/responses.hpp"
#include "server/service.hpp"
#include "server/service_call.hpp"

namespace hvs::server {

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
  fill_recognize_response(in, o.output, res);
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
