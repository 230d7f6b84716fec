// `hvs client verify|stream|score|upload|models`: the service from the command line, with the file arguments
// of the batch commands (`hvs client verify` writes the results CSV that `hvs verify` writes).
#include <google/protobuf/util/json_util.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <thread>

#include "core/bop.hpp"
#include "core/loader_util.hpp"
#include "server/client.hpp"
#include "app/dataset_requests.hpp"
#include "app/command_util.hpp"
#include "server/convert.hpp"
#include "server/model_store.hpp"
#include "pipeline/dataset_models.hpp"

namespace fs = std::filesystem;

namespace hvs::app {
using namespace hvs::server;
namespace {

using Clock = std::chrono::steady_clock;

Result<std::string> read_file(const std::string& path, const char* what) {
  auto bytes = detail::read_file_bytes(path);
  if (!bytes) return Error{std::string(what) + " " + bytes.message()};
  return bytes;
}

RequestOptions request_options(const ClientCommandArgs& a) {
  RequestOptions o;
  o.search = a.search, o.support = a.support, o.clutter_weight = a.clutter_weight, o.pixel_stride = a.pixel_stride;
  o.depth_png = a.depth_png;
  o.cascade = a.cascade;
  o.before = a.before;
  o.world_class_id = a.world_class_id;
  o.class_ids = comma_list(a.models);
  return o;
}

Result<ChannelOptions> channel_options(const ClientCommandArgs& a) {
  ChannelOptions o;
  o.target = a.server;
  if (!a.token_file.empty()) {
    auto t = first_line_of(a.token_file, "--token-file");
    if (!t) return t.error();
    o.token = *t;
  }
  if (!a.tls_ca.empty()) {
    auto ca = read_file(a.tls_ca, "--tls-ca");
    if (!ca) return ca.error();
    o.tls_ca_pem = *ca;
  }
  o.tls_server_name = a.tls_server_name;
  return o;
}

std::string status_text(const grpc::Status& s) {
  static const char* names[] = {"OK", "CANCELLED", "UNKNOWN", "INVALID_ARGUMENT", "DEADLINE_EXCEEDED", "NOT_FOUND",
                                "ALREADY_EXISTS", "PERMISSION_DENIED", "RESOURCE_EXHAUSTED", "FAILED_PRECONDITION",
                                "ABORTED", "OUT_OF_RANGE", "UNIMPLEMENTED", "INTERNAL", "UNAVAILABLE", "DATA_LOSS",
                                "UNAUTHENTICATED"};
  const int c = s.error_code();
  return std::string(c >= 0 && c <= 16 ? names[c] : "UNKNOWN") + ": " + s.error_message();
}

/// The obj_ids the server has (ListModels), so rows of other models are skipped as `hvs verify` skips them.
Result<std::set<int>> server_models(v1::HypothesisVerifier::Stub& stub, const ChannelOptions& co) {
  grpc::ClientContext ctx;
  prepare_context(ctx, co, 30, "models");
  v1::ListModelsResponse res;
  grpc::Status st = stub.ListModels(&ctx, {}, &res);
  if (!st.ok()) return Error{"ListModels: " + status_text(st)};
  std::set<int> ids;
  for (const v1::ModelInfo& m : res.models())
    if (auto id = model_id_of(m.class_id(), "class_id")) ids.insert(*id);
  return ids;
}

/// What verify, stream and score start from: the dataset, a stub, and the images of the hypotheses file whose
/// models the server has.
struct Session {
  BopDataset dataset;
  std::unique_ptr<v1::HypothesisVerifier::Stub> stub;
  std::vector<ImageJob> jobs;
  int bad_rows = 0;
};

Result<Session> open_session(const ClientCommandArgs& a, const ChannelOptions& co) {
  Session s;
  auto ds = open_bop_dataset(a.dataset);
  if (!ds) return ds.error();
  s.dataset = std::move(*ds);
  s.stub = v1::HypothesisVerifier::NewStub(make_channel(co));
  auto known = server_models(*s.stub, co);
  if (!known) return known.error();
  auto jobs = image_jobs(a.hypotheses, a.scene, a.im_id, &*known, "hvs client", s.bad_rows);
  if (!jobs) return jobs.error();
  s.jobs = std::move(*jobs);
  return s;
}

int run_verify_remote(const ClientCommandArgs& a, const ChannelOptions& co) {
  auto session = open_session(a, co);
  if (!session) return std::fprintf(stderr, "hvs client: %s\n", session.message().c_str()), 2;
  auto& [ds, stub, jobs, bad_rows] = *session;
  std::vector<BopResultRow> rows;
  std::string report = "[";
  int failures = bad_rows, verified = 0;
  for (const ImageJob& j : jobs) {
    const std::string fid = image_frame_id(j.scene_id, j.im_id);
    const char* id = fid.c_str();
    auto req = verify_request_for(ds, j, request_options(a));
    if (!req) {
      std::fprintf(stderr, "hvs client: scene %d image %d skipped: %s\n", j.scene_id, j.im_id, req.message().c_str());
      ++failures;
      continue;
    }
    const auto t0 = Clock::now();
    v1::VerifyResponse res;
    grpc::Status st;
    for (int attempt = 0; attempt < 4; ++attempt) {  // beyond gRPC's own retries: a server that went away
      grpc::ClientContext ctx;
      prepare_context(ctx, co, a.deadline_s, id);
      res.Clear();
      st = stub->Verify(&ctx, *req, &res);
      if (st.error_code() != grpc::UNAVAILABLE) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(100 << attempt));
    }
    const double dt = std::chrono::duration<double>(Clock::now() - t0).count();
    if (!st.ok()) {
      std::fprintf(stderr, "hvs client: scene %d image %d: %s\n", j.scene_id, j.im_id, status_text(st).c_str());
      ++failures;
      continue;
    }
    ++verified;
    accepted_rows(res, j.scene_id, j.im_id, dt, rows);
    int acc = 0;
    for (const auto& v : res.verifications()) acc += v.accepted();
    std::printf("scene %d image %d: %d hypotheses, %d accepted, %.3f s (server %.3f s, device %s)\n", j.scene_id,
                j.im_id, res.verifications_size(), acc, dt, res.timing().total_s(), res.device().c_str());
    if (!a.report.empty()) {
      report += (report.size() > 1 ? ",\n" : "\n") + to_json(res);
    }
  }
  std::fflush(stdout);
  if (!a.out.empty()) {
    std::error_code ec;
    if (fs::path(a.out).has_parent_path()) fs::create_directories(fs::path(a.out).parent_path(), ec);
    if (Status s = write_bop_results(a.out, rows); !s) {
      std::fprintf(stderr, "hvs client: %s\n", s.message().c_str());
      ++failures;
    }
  }
  if (!a.report.empty()) {
    std::ofstream(a.report) << report << "\n]\n";
  }
  std::fprintf(stderr, "hvs client: %d of %zu image(s) verified, %zu accepted, %d problem(s)\n", verified,
               jobs.size(), rows.size(), failures);
  return verified == 0 ? 2 : (failures ? 1 : 0);
}

int run_stream(const ClientCommandArgs& a, const ChannelOptions& co) {
  auto session = open_session(a, co);
  if (!session) return std::fprintf(stderr, "hvs client: %s\n", session.message().c_str()), 2;
  auto& [ds, stub, jobs, bad_rows] = *session;
  std::vector<v1::VerifyRequest> frames;
  for (int rep = 0; rep < std::max(1, a.repeat); ++rep)
    for (const ImageJob& j : jobs) {
      const std::string id = image_frame_id(j.scene_id, j.im_id) + "_" + std::to_string(rep);
      auto req = verify_request_for(ds, j, request_options(a));
      if (!req) return std::fprintf(stderr, "hvs client: %s\n", req.message().c_str()), 2;
      req->set_request_id(id);
      req->mutable_frame()->mutable_header()->set_frame_id(id);
      frames.push_back(std::move(*req));
    }
  grpc::ClientContext ctx;
  prepare_context(ctx, co, a.deadline_s * static_cast<double>(frames.size()), "stream");
  auto stream = stub->VerifyStream(&ctx);
  std::thread writer([&] {
    const auto t0 = Clock::now();
    for (size_t i = 0; i < frames.size(); ++i) {
      if (a.fps > 0) std::this_thread::sleep_until(t0 + std::chrono::duration_cast<Clock::duration>(
                                                             std::chrono::duration<double>(i / a.fps)));
      if (!stream->Write(frames[i])) break;
    }
    stream->WritesDone();
  });
  v1::StreamResult r;
  size_t results = 0, skipped = 0, errors = 0;
  while (stream->Read(&r)) {
    ++results;
    skipped += r.skipped_frame_ids_size();
    if (r.error_code()) ++errors;
    int acc = 0;
    for (const auto& v : r.response().verifications()) acc += v.accepted();
    std::printf("frame %s (#%llu): %s", r.frame_id().c_str(), static_cast<unsigned long long>(r.sequence()),
                r.error_code() ? ("error " + r.error_message()).c_str() : (std::to_string(acc) + " accepted").c_str());
    if (r.skipped_frame_ids_size()) {
      std::printf("; skipped");
      for (const auto& s : r.skipped_frame_ids()) std::printf(" %s", s.c_str());
    }
    std::printf("\n");
  }
  writer.join();
  grpc::Status st = stream->Finish();
  std::fflush(stdout);
  std::fprintf(stderr, "hvs client: stream of %zu frame(s): %zu result(s), %zu skipped, %zu error(s); %s\n",
               frames.size(), results, skipped, errors, status_text(st).c_str());
  if (!st.ok()) return 2;
  return results + skipped == frames.size() && errors == 0 ? 0 : 1;
}

int run_score(const ClientCommandArgs& a, const ChannelOptions& co) {
  auto session = open_session(a, co);
  if (!session) return std::fprintf(stderr, "hvs client: %s\n", session.message().c_str()), 2;
  auto& [ds, stub, jobs, bad_rows] = *session;
  int failures = 0;
  std::printf("%5s %6s %5s  %-8s %5s %8s %8s %s\n", "line", "obj_id", "prior", "verdict", "score", "inliers",
              "conflict", "reason");
  for (const ImageJob& j : jobs) {
    auto frame = load_bop_frame(ds, j.scene_id, j.im_id);
    if (!frame) {
      std::fprintf(stderr, "hvs client: %s\n", frame.message().c_str());
      ++failures;
      continue;
    }
    v1::ScorePoseRequest base;
    FrameEncoding enc;
    enc.depth_png = a.depth_png;
    if (Status s = to_proto(*frame, "", enc, base.mutable_frame()); !s) return 2;
    base.set_pixel_stride(a.pixel_stride);
    for (const BopResultRow& r : j.rows) {
      v1::ScorePoseRequest req = base;
      req.set_request_id("line_" + std::to_string(r.line));
      req.set_class_id(std::to_string(r.hypothesis.model_id));
      to_proto(r.hypothesis.T_cam_model, req.mutable_transform());
      grpc::ClientContext ctx;
      prepare_context(ctx, co, a.deadline_s, req.request_id());
      v1::ScorePoseResponse res;
      grpc::Status st = stub->ScorePose(&ctx, req, &res);
      if (!st.ok()) {
        std::fprintf(stderr, "hvs client: line %d: %s\n", r.line, status_text(st).c_str());
        ++failures;
        continue;
      }
      const v1::Verification& v = res.verification();
      std::printf("%5d %6d %5.2f  %-8s %5.3f %8.3f %8.3f %s\n", r.line, r.hypothesis.model_id,
                  r.hypothesis.prior_score, v.accepted() ? "accepted" : "rejected", v.score(), v.inlier_fraction(),
                  v.conflict_fraction(), v.reason().c_str());
    }
  }
  return failures ? 1 : 0;
}

/// `hvs client recognize`: every image of a dataset (or --scene / --im-id) with its before frame (--before, else
/// the scene's depth_before/) or the known world (--world-class-id, drawn at the camera pose of
/// scene_camera.json) as one Recognize call each; writes the CSV `hvs recognize` writes.
int run_recognize_remote(const ClientCommandArgs& a, const ChannelOptions& co) {
  auto ds = open_bop_dataset(a.dataset);
  if (!ds) return std::fprintf(stderr, "hvs client: %s\n", ds.message().c_str()), 2;
  auto images = pipeline::dataset_images(*ds, a.scene, a.im_id);
  if (!images) return std::fprintf(stderr, "hvs client: %s\n", images.message().c_str()), 2;
  int failures = 0, done = 0;
  for (const auto& [file, message] : images->problems) {
    std::fprintf(stderr, "hvs client: %s\n", message.c_str());
    ++failures;
  }
  if (!a.before.empty() && images->cameras.size() != 1)
    return std::fprintf(stderr,
                        "hvs client: --before %s is the before frame of one image, but %zu images are selected: "
                        "choose one with --scene and --im-id\n",
                        a.before.c_str(), images->cameras.size()),
           2;
  auto stub = v1::HypothesisVerifier::NewStub(make_channel(co));
  std::vector<BopResultRow> rows;
  std::string report = "[";
  const RequestOptions ro = request_options(a);
  for (const auto& [key, cam] : images->cameras) {
    const auto [scene_id, im_id] = key;
    const std::string fid = image_frame_id(scene_id, im_id);
    const char* id = fid.c_str();
    auto req = recognize_request_for(*ds, scene_id, im_id, cam, ro);
    if (!req) {
      std::fprintf(stderr, "hvs client: scene %d image %d skipped: %s\n", scene_id, im_id, req.message().c_str());
      ++failures;
      continue;
    }
    const auto t0 = Clock::now();
    v1::RecognizeResponse res;
    grpc::Status st;
    for (int attempt = 0; attempt < 4; ++attempt) {  // beyond gRPC's own retries: a server that went away
      grpc::ClientContext ctx;
      prepare_context(ctx, co, a.deadline_s, id);
      res.Clear();
      st = stub->Recognize(&ctx, *req, &res);
      if (st.error_code() != grpc::UNAVAILABLE) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(100 << attempt));
    }
    const double dt = std::chrono::duration<double>(Clock::now() - t0).count();
    if (!st.ok()) {
      std::fprintf(stderr, "hvs client: scene %d image %d: %s\n", scene_id, im_id, status_text(st).c_str());
      ++failures;
      continue;
    }
    ++done;
    recognized_rows(res, scene_id, im_id, dt, rows);
    std::printf("scene %d image %d: %s, %d segment(s), %u candidate(s), %d object(s) recognized, %.2f s (server %.2f s, "
                "device %s)\n",
                scene_id, im_id, res.segmentation().c_str(), res.segments_size(), res.candidates(),
                res.detections_size(), dt, res.timing().total_s(), res.device().c_str());
    if (!a.report.empty()) {
      v1::RecognizeResponse shown = res;
      shown.clear_scene_glb();
      report += (report.size() > 1 ? ",\n" : "\n") + to_json(shown);
    }
  }
  std::fflush(stdout);
  if (!a.out.empty()) {
    std::error_code ec;
    if (fs::path(a.out).has_parent_path()) fs::create_directories(fs::path(a.out).parent_path(), ec);
    if (Status s = write_bop_results(a.out, rows); !s) {
      std::fprintf(stderr, "hvs client: %s\n", s.message().c_str());
      ++failures;
    }
  }
  if (!a.report.empty()) std::ofstream(a.report) << report << "\n]\n";
  std::fprintf(stderr, "hvs client: %d of %zu image(s) recognized, %zu object(s), %d problem(s)\n", done,
               images->cameras.size(), rows.size(), failures);
  return done == 0 ? 2 : (failures ? 1 : 0);
}

int run_upload(const ClientCommandArgs& a, const ChannelOptions& co) {
  auto bytes = read_file(a.model_file, "--model");
  if (!bytes) return std::fprintf(stderr, "hvs client: %s\n", bytes.message().c_str()), 2;
  std::string ext = fs::path(a.model_file).extension().string();
  if (!ext.empty()) ext = ext.substr(1);
  std::string class_id = a.class_id;
  if (class_id.empty()) {  // obj_000007.ply -> 7
    const std::string stem = fs::path(a.model_file).stem().string();
    class_id = stem;
  }
  auto stub = v1::HypothesisVerifier::NewStub(make_channel(co));
  grpc::ClientContext ctx;
  prepare_context(ctx, co, a.deadline_s, "upload");
  v1::ModelInfo info;
  auto w = stub->UploadModel(&ctx, &info);
  v1::ModelChunk c;
  c.mutable_header()->set_class_id(class_id);
  c.mutable_header()->set_format(ext);
  c.mutable_header()->set_total_bytes(bytes->size());
  c.mutable_header()->set_sha256(sha256_hex(*bytes));
  bool ok = w->Write(c);
  for (size_t off = 0; ok && off < bytes->size(); off += 1 << 20) {
    v1::ModelChunk d;
    d.set_data(bytes->substr(off, 1 << 20));
    ok = w->Write(d);
  }
  w->WritesDone();
  grpc::Status st = w->Finish();
  if (!st.ok()) return std::fprintf(stderr, "hvs client: upload: %s\n", status_text(st).c_str()), 2;
  std::printf("%s: %llu bytes, sha256 %s, %u vertices, %u triangles, %u sites\n", info.class_id().c_str(),
              static_cast<unsigned long long>(info.bytes()), info.sha256().c_str(), info.vertices(), info.triangles(),
              info.sites());
  return 0;
}

int run_models(const ClientCommandArgs&, const ChannelOptions& co) {
  auto stub = v1::HypothesisVerifier::NewStub(make_channel(co));
  grpc::ClientContext ctx;
  prepare_context(ctx, co, 30, "models");
  v1::ListModelsResponse res;
  grpc::Status st = stub->ListModels(&ctx, {}, &res);
  if (!st.ok()) return std::fprintf(stderr, "hvs client: models: %s\n", status_text(st).c_str()), 2;
  for (const v1::ModelInfo& m : res.models())
    std::printf("%s %s %llu bytes %u vertices %u triangles %u sites sha256 %s\n", m.class_id().c_str(),
                m.format().c_str(), static_cast<unsigned long long>(m.bytes()), m.vertices(), m.triangles(), m.sites(),
                m.sha256().c_str());
  return 0;
}

}  // namespace

int run_client(const ClientCommandArgs& a) {
  auto co = channel_options(a);
  if (!co) return std::fprintf(stderr, "hvs client: %s\n", co.message().c_str()), 2;
  if (a.action == "verify") return run_verify_remote(a, *co);
  if (a.action == "stream") return run_stream(a, *co);
  if (a.action == "score") return run_score(a, *co);
  if (a.action == "upload") return run_upload(a, *co);
  if (a.action == "models") return run_models(a, *co);
  if (a.action == "recognize") return run_recognize_remote(a, *co);
  std::fprintf(stderr, "hvs client: unknown action '%s'\n", a.action.c_str());
  return 2;
}

}  // namespace hvs::app
