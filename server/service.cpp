#include "server/service.hpp"

#include "server/service_call.hpp"

#include <openssl/crypto.h>

#include <chrono>
#include <condition_variable>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <thread>

#include "server/responses.hpp"
#include "match/cluster.hpp"
#include "match/world_segmentation.hpp"

namespace hvs::server {

using nlohmann::json;

grpc::StatusCode to_grpc(JobCode c) {
  switch (c) {
    case JobCode::Ok: return grpc::OK;
    case JobCode::InvalidArgument: return grpc::INVALID_ARGUMENT;
    case JobCode::NotFound: return grpc::NOT_FOUND;
    case JobCode::ResourceExhausted: return grpc::RESOURCE_EXHAUSTED;
    case JobCode::Unavailable: return grpc::UNAVAILABLE;
    case JobCode::DeadlineExceeded: return grpc::DEADLINE_EXCEEDED;
    case JobCode::Cancelled: return grpc::CANCELLED;
    case JobCode::Internal: return grpc::INTERNAL;
  }
  return grpc::INTERNAL;
}

grpc::StatusCode to_grpc(WireCode c) {
  switch (c) {
    case WireCode::InvalidArgument: return grpc::INVALID_ARGUMENT;
    case WireCode::NotFound: return grpc::NOT_FOUND;
    case WireCode::ResourceExhausted: return grpc::RESOURCE_EXHAUSTED;
  }
  return grpc::INVALID_ARGUMENT;
}

std::string utc_timestamp() {
  const auto now = std::chrono::system_clock::now();
  const std::time_t t = std::chrono::system_clock::to_time_t(now);
  const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(now.time_since_epoch()).count() % 1000;
  std::tm tm{};
  gmtime_r(&t, &tm);
  char b[64];
  std::snprintf(b, sizeof b, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", tm.tm_year + 1900, tm.tm_mon + 1, tm.tm_mday,
                tm.tm_hour, tm.tm_min, tm.tm_sec, static_cast<int>(ms));
  return b;
}

bool token_matches(const std::string& given, const std::string& expected) {
  const std::string a = sha256_hex(given), b = sha256_hex(expected);
  return CRYPTO_memcmp(a.data(), b.data(), a.size()) == 0;
}

void AccessLog::write(const std::string& line) {
  if (!out_) return;
  std::lock_guard lock(mutex_);
  std::fputs(line.c_str(), out_);
  std::fputc('\n', out_);
  std::fflush(out_);
}

VerifierService::VerifierService(ServiceParams params, ModelStore& store, Scheduler& scheduler,
                                 MetricsRegistry& metrics, AccessLog* log)
    : params_(std::move(params)), store_(store), scheduler_(scheduler), metrics_(metrics), log_(log) {}

grpc::Status VerifierService::admit(grpc::ServerContext* ctx) const {
  if (!params_.token.empty()) {
    const std::string auth = metadata(ctx, "authorization");
    const std::string prefix = "Bearer ";
    if (auth.empty()) return {grpc::UNAUTHENTICATED, "this server needs a bearer token (authorization metadata)"};
    if (auth.compare(0, prefix.size(), prefix) != 0 || !token_matches(auth.substr(prefix.size()), params_.token))
      return {grpc::UNAUTHENTICATED, "the bearer token is not valid"};
  }
  if (draining_) return {grpc::UNAVAILABLE, "the server is draining; retry on another server"};
  if (scheduler_.device_lost()) return {grpc::UNAVAILABLE, "the Vulkan device was lost; retry on another server"};
  return grpc::Status::OK;
}

grpc::Status VerifierService::check_models(const std::vector<WireHypothesis>& hyps) const {
  auto set = store_.current();
  for (const WireHypothesis& h : hyps)
    if (!set->find(h.hypothesis.model_id))
      return {grpc::NOT_FOUND, h.field + (h.field.empty() ? "" : ".hypothesis.") + "class_id: unknown model " +
                                   class_id_of(h.hypothesis.model_id) + " (ListModels shows what this server has)"};
  return grpc::Status::OK;
}

JobOutcome VerifierService::run_job(grpc::ServerContext* ctx, VerifyInput input) {
  Job job;
  job.input = std::move(input);
  return run_job(ctx, std::move(job));
}

JobOutcome VerifierService::run_job(grpc::ServerContext* ctx, Job job) {
  // The call's deadline on the steady clock (gRPC gives it on the system clock).
  const auto sys_deadline = ctx->deadline();
  Clock::time_point deadline = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                                  std::chrono::duration<double>(params_.default_deadline_s));
  if (sys_deadline != std::chrono::system_clock::time_point::max()) {
    const auto left = sys_deadline - std::chrono::system_clock::now();
    deadline = std::min(deadline, Clock::now() + std::chrono::duration_cast<Clock::duration>(left));
  }
  auto abandoned = std::make_shared<std::atomic<bool>>(false);
  job.deadline = deadline;
  job.cancelled = [abandoned] { return abandoned->load(); };
  std::future<JobOutcome> f = scheduler_.submit(std::move(job));
  const auto poll = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(params_.stream_idle_poll_s));
  for (;;) {
    if (f.wait_for(poll) == std::future_status::ready) return f.get();
    if (ctx->IsCancelled()) {
      abandoned->store(true);
      return {JobCode::Cancelled, "the call was cancelled", {}};
    }
    if (Clock::now() > deadline + std::chrono::seconds(1)) {  // running past the deadline: let it go
      abandoned->store(true);
      return {JobCode::DeadlineExceeded, "the deadline passed", {}};
    }
  }
}

grpc::Status VerifierService::Verify(grpc::ServerContext* ctx, const v1::VerifyRequest* req,
                                     v1::VerifyResponse* res) {
  Call call(*this, ctx, "Verify");
  if (grpc::Status st = admit(ctx); !st.ok()) return call.done(st);
  auto in = verify_input_of(*req, params_.limits);
  if (!in) return call.done(problem_status(in.problem()));
  call.extra["request_id"] = in->request_id;
  call.extra["hypotheses"] = in->hypotheses.size();
  if (grpc::Status st = check_models(in->hypotheses); !st.ok()) return call.done(st);
  const auto t0 = Clock::now();
  VerifyInput keep = *in;  // the response needs the request's ids; the job takes its own copy
  JobOutcome o = run_job(ctx, std::move(*in));
  if (o.code != JobCode::Ok) return call.done({to_grpc(o.code), o.message});
  fill_verify_response(keep, o.output, res);
  res->mutable_timing()->set_total_s(since(t0));
  call.extra["batch_requests"] = o.output.batch_requests;
  if (view_) view_->frame_verified(keep, o.output, 0);
  return call.done(grpc::Status::OK);
}

grpc::Status VerifierService::ScorePose(grpc::ServerContext* ctx, const v1::ScorePoseRequest* req,
                                        v1::ScorePoseResponse* res) {
  Call call(*this, ctx, "ScorePose");
  if (grpc::Status st = admit(ctx); !st.ok()) return call.done(st);
  auto in = score_pose_input_of(*req, params_.limits);
  if (!in) return call.done(problem_status(in.problem()));
  call.extra["request_id"] = in->request_id;
  VerifyInput vin;
  vin.request_id = in->request_id;
  vin.frame = std::move(in->frame);
  vin.hypotheses.push_back(in->hypothesis);
  vin.options.search = "none";
  vin.options.pixel_stride = in->pixel_stride;
  if (grpc::Status st = check_models(vin.hypotheses); !st.ok()) return call.done(st);
  const auto t0 = Clock::now();
  const WireHypothesis from = vin.hypotheses[0];
  JobOutcome o = run_job(ctx, std::move(vin));
  if (o.code != JobCode::Ok) return call.done({to_grpc(o.code), o.message});
  res->set_request_id(in->request_id);
  const HypothesisResult& r = o.output.results.at(0);
  const StoredModel* m = o.output.models->find(r.hypothesis.model_id);
  to_proto(r, from, m ? m->site_names : std::vector<std::string>{}, false, in->pixel_stride,
           res->mutable_verification());
  v1::Timing* t = res->mutable_timing();
  t->set_queue_s(o.output.queue_s);
  t->set_verify_s(o.output.verify_s);
  t->set_total_s(since(t0));
  t->set_batch_requests(o.output.batch_requests);
  t->set_batch_hypotheses(o.output.batch_hypotheses);
  call.extra["batch_requests"] = o.output.batch_requests;
  return call.done(grpc::Status::OK);
}

grpc::Status VerifierService::VerifyStream(grpc::ServerContext* ctx,
                                           grpc::ServerReaderWriter<v1::StreamResult, v1::VerifyRequest>* stream) {
  Call call(*this, ctx, "VerifyStream");
  if (grpc::Status st = admit(ctx); !st.ok()) return call.done(st);
  // The reader keeps only the newest frame that is not being verified: latest frame wins.
  struct Slot {
    std::mutex m;
    std::condition_variable cv;
    std::optional<std::pair<uint64_t, v1::VerifyRequest>> latest;
    std::vector<std::string> skipped;
    bool done = false;
  } slot;
  auto frame_name = [](const v1::VerifyRequest& r, uint64_t seq) {
    const std::string& id = r.frame().header().frame_id();
    return id.empty() ? "#" + std::to_string(seq) : id;
  };
  std::thread reader([&] {
    uint64_t seq = 0;
    v1::VerifyRequest r;
    while (stream->Read(&r)) {
      std::lock_guard lock(slot.m);
      if (slot.latest) slot.skipped.push_back(frame_name(slot.latest->second, slot.latest->first));
      slot.latest.emplace(seq++, std::move(r));
      r.Clear();
      slot.cv.notify_one();
    }
    std::lock_guard lock(slot.m);
    slot.done = true;
    slot.cv.notify_one();
  });
  uint64_t frames = 0, skipped_total = 0, failed = 0;
  grpc::Status result = grpc::Status::OK;
  Counter& skipped_counter =
      metrics_.counter("hvs_stream_frames_skipped_total", "VerifyStream frames skipped (latest frame wins)");
  for (;;) {
    std::pair<uint64_t, v1::VerifyRequest> next;
    std::vector<std::string> skipped;
    {
      std::unique_lock lock(slot.m);
      slot.cv.wait(lock, [&] { return slot.latest.has_value() || slot.done; });
      if (!slot.latest) break;
      next = std::move(*slot.latest);
      slot.latest.reset();
      skipped.swap(slot.skipped);
    }
    if (draining_) {  // end the stream so the site reconnects to another server
      result = {grpc::UNAVAILABLE, "the server is draining; reconnect to another server"};
      ctx->TryCancel();
      break;
    }
    v1::StreamResult out;
    out.set_sequence(next.first);
    out.set_frame_id(frame_name(next.second, next.first));
    for (std::string& s : skipped) out.add_skipped_frame_ids(std::move(s));
    skipped_total += out.skipped_frame_ids_size();
    skipped_counter.inc(out.skipped_frame_ids_size());
    auto in = verify_input_of(next.second, params_.limits);
    grpc::Status frame_status = grpc::Status::OK;
    JobOutcome o;
    if (!in) {
      frame_status = problem_status(in.problem());
    } else if (grpc::Status st = check_models(in->hypotheses); !st.ok()) {
      frame_status = st;
    } else {
      const auto t0 = Clock::now();
      VerifyInput keep = *in;
      o = run_job(ctx, std::move(*in));
      if (o.code == JobCode::Ok) {
        fill_verify_response(keep, o.output, out.mutable_response());
        out.mutable_response()->mutable_timing()->set_total_s(since(t0));
        if (view_) view_->frame_verified(keep, o.output, next.first);
      } else {
        frame_status = {to_grpc(o.code), o.message};
      }
    }
    if (!frame_status.ok()) {
      ++failed;
      out.set_error_code(frame_status.error_code());
      out.set_error_message(frame_status.error_message());
      if (o.code == JobCode::Cancelled || ctx->IsCancelled()) break;
    }
    ++frames;
    if (!stream->Write(out)) break;
  }
  bool reader_done;
  {
    std::lock_guard lock(slot.m);
    reader_done = slot.done;
  }
  if (!reader_done) {  // we stopped first (client gone, write failed, draining): unblock the reader
    if (result.ok()) result = {grpc::CANCELLED, "the stream ended early (the client went away)"};
    ctx->TryCancel();
  } else if (ctx->IsCancelled() && result.ok()) {
    result = {grpc::CANCELLED, "the client cancelled the stream"};
  }
  reader.join();
  call.extra["frames"] = frames;
  call.extra["skipped"] = skipped_total;
  call.extra["failed_frames"] = failed;
  return call.done(result);
}

grpc::Status VerifierService::ScanStream(grpc::ServerContext* ctx,
                                         grpc::ServerReaderWriter<v1::ScanResponse, v1::ScanRequest>* stream) {
  Call call(*this, ctx, "ScanStream");
  if (grpc::Status st = admit(ctx); !st.ok()) return call.done(st);
  std::string world_id;
  std::optional<match::WorldIndex> world;
  std::shared_ptr<const ModelSet> world_set;
  uint64_t seq = 0, points = 0;
  v1::ScanRequest req;
  while (stream->Read(&req)) {
    v1::ScanResponse out;
    out.set_sequence(seq++);
    out.set_scan_id(req.scan_id());
    auto fail = [&](grpc::StatusCode code, const std::string& msg) {
      out.set_error_code(code);
      out.set_error_message(msg);
    };
    const auto t0 = Clock::now();
    auto in = scan_input_of(req, params_.limits);
    if (!in) {
      fail(to_grpc(in.problem().code), in.problem().text());
    } else {
      if (!in->world_class_id.empty() && in->world_class_id != world_id) {  // a (new) world
        auto id = model_id_of(in->world_class_id, "world_class_id");
        auto set = store_.current();
        const StoredModel* m = id ? set->find(*id) : nullptr;
        if (!id) {
          fail(grpc::INVALID_ARGUMENT, id.problem().text());
        } else if (!m) {
          fail(grpc::NOT_FOUND, "world_class_id: unknown model " + in->world_class_id);
        } else if (m->model.indices.empty()) {
          fail(grpc::INVALID_ARGUMENT, "world_class_id: " + in->world_class_id + " is a point set, not a mesh");
        } else {
          auto w = match::WorldIndex::build(m->model.positions, m->model.indices);
          if (!w) {
            fail(grpc::INVALID_ARGUMENT, "world_class_id: " + w.message());
          } else {
            world = std::move(*w);
            world_id = in->world_class_id;
            world_set = set;
          }
        }
      }
      if (out.error_code() == 0 && !world) {
        fail(grpc::FAILED_PRECONDITION, "world_class_id: the first scan must name the world model");
      }
      if (out.error_code() == 0) {
        match::ScanParams sp;
        sp.distance_threshold_m = in->distance_threshold_m;
        sp.max_range_m = in->max_range_m;
        // Non-finite points (is_dense false) are out of range: kept out of the segmentation.
        std::vector<int> finite;
        std::vector<Eigen::Vector3f> pts;
        for (size_t i = 0; i < in->points.size(); ++i)
          if (in->points[i].allFinite()) {
            finite.push_back(static_cast<int>(i));
            pts.push_back(in->points[i]);
          }
        std::string labels(in->points.size(), '\2');
        std::vector<Eigen::Vector3f> new_pts;
        std::vector<uint32_t> new_idx;
        if (!pts.empty()) {
          auto r = match::segment_scan(*world, pts, in->sensor_pose.t, sp);
          if (!r) {
            fail(grpc::INVALID_ARGUMENT, r.message());
          } else {
            for (size_t k = 0; k < pts.size(); ++k) {
              const float d = r->distance[k];
              labels[finite[k]] = std::isnan(d) ? '\2' : (r->is_new[k] ? '\1' : '\0');
              if (r->is_new[k]) {
                new_pts.push_back(pts[k]);
                new_idx.push_back(static_cast<uint32_t>(finite[k]));
              }
            }
          }
        }
        if (out.error_code() == 0) {
          match::ClusterParams cp;
          cp.tolerance_m = in->cluster_tolerance_m;
          cp.min_points = static_cast<size_t>(in->min_cluster_points);
          auto clusters = match::euclidean_clusters(new_pts, cp);
          if (!clusters) {
            fail(grpc::INVALID_ARGUMENT, clusters.message());
          } else {
            out.set_labels(std::move(labels));
            out.set_new_points(static_cast<uint32_t>(new_pts.size()));
            for (const std::vector<int>& c : *clusters) {
              v1::PointCluster* pc = out.add_clusters();
              Eigen::Vector3d sum = Eigen::Vector3d::Zero();
              Eigen::Vector3f lo = new_pts[c[0]], hi = new_pts[c[0]];
              for (int k : c) {
                pc->add_point_indices(new_idx[k]);
                sum += new_pts[k].cast<double>();
                lo = lo.cwiseMin(new_pts[k]);
                hi = hi.cwiseMax(new_pts[k]);
              }
              sum /= static_cast<double>(c.size());
              pc->mutable_centroid()->set_x(sum.x());
              pc->mutable_centroid()->set_y(sum.y());
              pc->mutable_centroid()->set_z(sum.z());
              pc->mutable_min()->set_x(lo.x());
              pc->mutable_min()->set_y(lo.y());
              pc->mutable_min()->set_z(lo.z());
              pc->mutable_max()->set_x(hi.x());
              pc->mutable_max()->set_y(hi.y());
              pc->mutable_max()->set_z(hi.z());
            }
            points += in->points.size();
          }
        }
      }
    }
    out.set_segment_s(since(t0));
    if (view_ && in && out.error_code() == 0) view_->scan_labelled(*in, world_id, out);
    if (!stream->Write(out)) break;
    req.Clear();
  }
  call.extra["scans"] = seq;
  call.extra["points"] = points;
  if (ctx->IsCancelled()) return call.done({grpc::CANCELLED, "the client cancelled the stream"});
  return call.done(grpc::Status::OK);
}

grpc::Status VerifierService::UploadModel(grpc::ServerContext* ctx, grpc::ServerReader<v1::ModelChunk>* reader,
                                          v1::ModelInfo* res) {
  Call call(*this, ctx, "UploadModel");
  if (grpc::Status st = admit(ctx); !st.ok()) return call.done(st);
  v1::ModelChunk chunk;
  if (!reader->Read(&chunk)) return call.done({grpc::INVALID_ARGUMENT, "header: the stream is empty"});
  if (!chunk.has_header()) return call.done({grpc::INVALID_ARGUMENT, "header: the first chunk must be the header"});
  const v1::ModelHeader h = chunk.header();
  auto id = model_id_of(h.class_id(), "header.class_id");
  if (!id) return call.done(problem_status(id.problem()));
  if (h.format() != "ply" && h.format() != "glb")
    return call.done({grpc::INVALID_ARGUMENT, "header.format: must be \"ply\" or \"glb\", got \"" + h.format() + "\""});
  const uint64_t limit = uint64_t{256} << 20;
  if (h.total_bytes() > limit)
    return call.done({grpc::RESOURCE_EXHAUSTED, "header.total_bytes: " + std::to_string(h.total_bytes()) +
                                                    " bytes exceed the limit of " + std::to_string(limit)});
  std::string bytes;
  while (reader->Read(&chunk)) {
    if (chunk.has_header()) return call.done({grpc::INVALID_ARGUMENT, "header: sent twice"});
    if (bytes.size() + chunk.data().size() > limit)
      return call.done({grpc::RESOURCE_EXHAUSTED, "data: more than " + std::to_string(limit) + " bytes"});
    bytes += chunk.data();
  }
  if (ctx->IsCancelled()) return call.done({grpc::CANCELLED, "the upload was cancelled"});
  if (h.total_bytes() != 0 && h.total_bytes() != bytes.size())
    return call.done({grpc::INVALID_ARGUMENT, "header.total_bytes: says " + std::to_string(h.total_bytes()) +
                                                  " but " + std::to_string(bytes.size()) + " arrived"});
  const std::string digest = sha256_hex(bytes);
  if (!h.sha256().empty() && h.sha256() != digest)
    return call.done({grpc::INVALID_ARGUMENT, "header.sha256: the data hashes to " + digest + ", not " + h.sha256()});
  call.extra["class_id"] = h.class_id();
  call.extra["bytes"] = bytes.size();
  auto stored = store_.add(*id, h.format(), bytes);
  if (!stored) return call.done({grpc::INVALID_ARGUMENT, "data: " + stored.message()});
  res->set_class_id(class_id_of(*id));
  res->set_sha256(stored->sha256);
  res->set_bytes(stored->bytes);
  res->set_vertices(static_cast<uint32_t>(stored->model.vertex_count()));
  res->set_triangles(static_cast<uint32_t>(stored->model.triangle_count()));
  res->set_sites(static_cast<uint32_t>(stored->model.sites.size()));
  res->set_format(stored->format);
  const Eigen::Vector3d size = 2.0 * stored->model.obb.half_extents.cast<double>();
  res->mutable_box_size()->set_x(size.x());
  res->mutable_box_size()->set_y(size.y());
  res->mutable_box_size()->set_z(size.z());
  return call.done(grpc::Status::OK);
}

grpc::Status VerifierService::ListModels(grpc::ServerContext* ctx, const v1::ListModelsRequest*,
                                         v1::ListModelsResponse* res) {
  Call call(*this, ctx, "ListModels");
  if (grpc::Status st = admit(ctx); !st.ok()) return call.done(st);
  auto set = store_.current();
  for (const auto& [id, s] : set->models) {
    v1::ModelInfo* m = res->add_models();
    m->set_class_id(class_id_of(id));
    m->set_sha256(s.sha256);
    m->set_bytes(s.bytes);
    m->set_vertices(static_cast<uint32_t>(s.model.vertex_count()));
    m->set_triangles(static_cast<uint32_t>(s.model.triangle_count()));
    m->set_sites(static_cast<uint32_t>(s.model.sites.size()));
    m->set_format(s.format);
    const Eigen::Vector3d size = 2.0 * s.model.obb.half_extents.cast<double>();
    m->mutable_box_size()->set_x(size.x());
    m->mutable_box_size()->set_y(size.y());
    m->mutable_box_size()->set_z(size.z());
  }
  return call.done(grpc::Status::OK);
}

}  // namespace hvs::server
