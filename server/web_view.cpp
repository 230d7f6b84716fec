#include "server/web_view.hpp"

#include "core/bop.hpp"

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "pipeline/engine.hpp"
#include "pipeline/pictures.hpp"
#include "pipeline/scene_export.hpp"
#include "core/loader_util.hpp"

namespace fs = std::filesystem;

namespace hvs::server {
namespace {

using nlohmann::json;


HttpResponse json_response(int status, const json& j) {
  HttpResponse r;
  r.status = status;
  r.content_type = "application/json";
  r.headers["Cache-Control"] = "no-store";
  r.body = j.dump(-1, ' ', false, json::error_handler_t::replace);
  return r;
}

HttpResponse error(int status, const std::string& what) { return json_response(status, {{"error", what}}); }

HttpResponse bytes_response(std::string body, const char* type) {
  HttpResponse r;
  r.content_type = type;
  r.headers["Cache-Control"] = "no-store";
  r.body = std::move(body);
  return r;
}


json row_major(const Pose& p) {
  json m = json::array();
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) m.push_back(i < 3 ? (j < 3 ? p.R(i, j) : p.t(i)) : (j < 3 ? 0.0 : 1.0));
  return m;
}

double finite_or(double v, double d = 0) { return std::isfinite(v) ? v : d; }

void put_point(std::string& out, const Eigen::Vector3f& p, float r, float g, float b, float flag) {
  const float v[7] = {p.x(), p.y(), p.z(), r, g, b, flag};
  out.append(reinterpret_cast<const char*>(v), sizeof v);
}

const char* content_type_of(const std::string& path) {
  const std::string ext = fs::path(path).extension().string();
  if (ext == ".html") return "text/html; charset=utf-8";
  if (ext == ".js" || ext == ".mjs") return "text/javascript; charset=utf-8";
  if (ext == ".css") return "text/css; charset=utf-8";
  if (ext == ".json") return "application/json";
  if (ext == ".png") return "image/png";
  if (ext == ".glb") return "model/gltf-binary";
  if (ext == ".wasm") return "application/wasm";
  return "application/octet-stream";
}

/// A relative path made of plain segments only (no "..", no absolute paths, no odd characters).
bool safe_relative(const std::string& rel) {
  if (rel.empty() || rel.front() == '/' || rel.size() > 512) return false;
  for (char c : rel)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '/' || c == '.' || c == '_' || c == '-')) return false;
  std::stringstream ss(rel);
  std::string seg;
  while (std::getline(ss, seg, '/'))
    if (seg.empty() || seg == "." || seg == "..") return false;
  return true;
}

}  // namespace

struct WebView::FrameRecord {
  std::string key;
  VerifyInput input;
  JobOutput output;
  json state;          // the "frame" object of /api/state
  std::string points;  // points.bin
  std::mutex m;        // the lazily made files
  std::string overlay, depth_error, glb, picture_error;
  std::shared_ptr<const pipeline::RecognizedImage> recognition;  ///< a recognised frame: its segments
  std::vector<double> recognition_scores;  ///< per shown hypothesis of a recognised frame: its BOP score
};

struct WebView::ScanRecord {
  json state;
  std::string points;
};

Result<std::unique_ptr<WebView>> WebView::start(const WebViewParams& params, ModelStore& store, Scheduler& scheduler) {
  auto w = std::unique_ptr<WebView>(new WebView);
  w->params_ = params;
  w->store_ = &store;
  w->scheduler_ = &scheduler;
  if (!fs::exists(fs::path(params.web_dir) / "index.html"))
    return Error{"--web: the page is missing: " + (fs::path(params.web_dir) / "index.html").string()};
  if (!fs::exists(fs::path(params.three_dir) / "build" / "three.module.js"))
    return Error{"--web: three.js is missing under " + params.three_dir + " (scripts/setup.sh installs it from npm)"};
  HttpServerParams hp;
  hp.address = params.address;
  hp.max_body_bytes = size_t{256} << 20;
  auto http = HttpServer::start(hp, [p = w.get()](const HttpRequest& r) { return p->handle(r); });
  if (!http) return Error{"--web: " + http.message()};
  w->http_ = std::move(*http);
  return w;
}

WebView::~WebView() { stop(); }

void WebView::stop() {
  {
    std::lock_guard lock(mutex_);
    ++version_;  // wakes the event streams, which then see the server stopping
  }
  changed_.notify_all();
  if (http_) http_->stop();
}

void WebView::bump() {
  ++version_;
  changed_.notify_all();
}

void WebView::frame_verified(const VerifyInput& in, const JobOutput& out, uint64_t sequence) {
  add_frame(in, out, sequence, nullptr, {});
}

void WebView::frame_recognized(const RecognizeWireInput& in, const JobOutput& out, uint64_t sequence) {
  // Shown as a verified frame of its recognised objects (the other candidates are not drawn), with the
  // segments in its overlay.
  const pipeline::RecognizedImage& im = *out.recognition;
  VerifyInput vin;
  vin.request_id = in.request_id;
  vin.frame_id = in.frame_id;
  vin.frame = in.frame;
  JobOutput vout = out;
  vout.results.clear();
  vout.scene.reset();
  std::vector<double> scores;  // per shown hypothesis: its share of the pixels (the BOP score of recognize)
  for (const HypothesisResult& r : im.results) {
    if (!r.verdict.accepted) continue;
    scores.push_back(im.candidates[r.index].score);
    WireHypothesis w;
    w.hypothesis = r.hypothesis;
    w.detection_id = "candidate_" + std::to_string(r.index);
    HypothesisResult shown = r;
    shown.index = static_cast<int>(vin.hypotheses.size());
    shown.collides_with.clear();
    vin.hypotheses.push_back(std::move(w));
    vout.results.push_back(std::move(shown));
  }
  add_frame(vin, vout, sequence, out.recognition, std::move(scores));
}

void WebView::add_frame(const VerifyInput& in, const JobOutput& out, uint64_t sequence,
                        std::shared_ptr<const pipeline::RecognizedImage> recognition, std::vector<double> scores) {
  auto rec = std::make_shared<FrameRecord>();
  rec->input = in;
  rec->output = out;
  rec->recognition = recognition;
  rec->recognition_scores = std::move(scores);
  const Frame& f = in.frame;
  const Camera& c = f.camera;
  // Points on a regular pixel grid, at most max_points.
  long valid = 0;
  for (float z : f.depth.data) valid += z > 0;
  int step = 1;
  while (params_.max_points > 0 && valid / (static_cast<long>(step) * step) > params_.max_points) ++step;
  size_t n = 0;
  for (int v = 0; v < c.height; v += step)
    for (int u = 0; u < c.width; u += step) {
      const float z = f.depth.at(u, v);
      if (!(z > 0)) continue;
      const Eigen::Vector3f p(static_cast<float>((u - c.cx) / c.fx * z), static_cast<float>((v - c.cy) / c.fy * z), z);
      const Rgb8 col = f.color.empty() ? Rgb8{180, 180, 180} : f.color.at(u, v);
      put_point(rec->points, p, col.r / 255.0f, col.g / 255.0f, col.b / 255.0f, 0);
      ++n;
    }
  json objects = json::array();
  for (size_t rank = 0; rank < out.results.size(); ++rank) {
    const HypothesisResult& r = out.results[rank];
    const StoredModel* m = out.models->find(r.hypothesis.model_id);
    json sites = json::array();
    for (const SiteEvidence& s : r.evidence.sites)
      sites.push_back({{"name", m && s.site >= 0 && s.site < static_cast<int>(m->site_names.size()) ? m->site_names[s.site] : ""},
                       {"visible", s.visible()}, {"ncc", s.ncc}, {"u", s.u}, {"v", s.v}});
    const std::string cid = class_id_of(r.hypothesis.model_id);
    objects.push_back({{"index", r.index},
                       {"rank", rank},
                       {"class_id", cid},
                       {"detection_id", in.hypotheses[r.index].detection_id},
                       {"model_url", "/api/models/" + cid + ".glb"},
                       {"T_cam_model", row_major(r.hypothesis.T_cam_model)},
                       {"accepted", r.verdict.accepted},
                       {"reason", reason_name(r.verdict.reason)},
                       {"detail", r.verdict.detail},
                       {"score", r.verdict.score},
                       {"marginal", finite_or(r.marginal)},
                       {"inlier_fraction", r.verdict.inlier_fraction},
                       {"conflict_fraction", r.verdict.conflict_fraction},
                       {"min_site_ncc", r.verdict.min_site_ncc},
                       {"sites", sites}});
  }
  std::lock_guard lock(mutex_);
  rec->key = "f" + std::to_string(next_key_++);
  const std::string base = "/api/frames/" + rec->key;
  rec->state = {{"key", rec->key},
                {"kind", recognition ? "recognize" : "verify"},
                {"frame_id", in.frame_id},
                {"request_id", in.request_id},
                {"sequence", sequence},
                {"time", utc_timestamp()},
                {"camera", {{"fx", c.fx}, {"fy", c.fy}, {"cx", c.cx}, {"cy", c.cy}, {"width", c.width}, {"height", c.height}}},
                {"scene_score", out.scene ? json(out.scene->search.score) : json(nullptr)},
                {"objects", objects},
                {"points_url", base + "/points.bin"},
                {"points", n},
                {"overlay_url", base + "/overlay.png"},
                {"depth_error_url", base + "/depth_error.png"},
                {"glb_url", base + "/scene.glb"}};
  if (recognition) {
    rec->state["segmentation"] = recognition->method;
    rec->state["segments"] = recognition->segments.size();
    rec->state["candidates"] = recognition->candidates.size();
    if (recognition->verification.scene) rec->state["scene_score"] = recognition->verification.scene->score;
  }
  frames_.push_back(std::move(rec));
  while (static_cast<int>(frames_.size()) > params_.keep_frames) frames_.pop_front();
  bump();
}

void WebView::scan_labelled(const ScanInput& in, const std::string& world_class_id, const v1::ScanResponse& res) {
  auto rec = std::make_shared<ScanRecord>();
  const std::string& labels = res.labels();
  const size_t total = std::min(labels.size(), in.points.size());
  size_t new_total = 0;
  for (size_t i = 0; i < total; ++i) new_total += labels[i] == 1;
  const size_t cap = static_cast<size_t>(std::max(params_.max_points, 1));
  const size_t keep_new = std::min(new_total, cap);
  const size_t rest_cap = cap - keep_new, rest_total = total - new_total;
  const double rest_step = rest_total > rest_cap ? static_cast<double>(rest_total) / std::max<size_t>(rest_cap, 1) : 1.0;
  size_t shown = 0, shown_new = 0, rest_seen = 0;
  double next_rest = 0;
  for (size_t i = 0; i < total; ++i) {
    const Eigen::Vector3f& p = in.points[i];
    if (!p.allFinite() || labels[i] == 2) continue;
    if (labels[i] == 1) {
      if (shown_new >= keep_new) continue;
      put_point(rec->points, p, 1.0f, 0.45f, 0.0f, 1);
      ++shown_new, ++shown;
    } else {
      if (rest_cap == 0) continue;
      if (static_cast<double>(rest_seen++) + 1e-9 < next_rest) continue;
      next_rest += rest_step;
      put_point(rec->points, p, 0.55f, 0.6f, 0.7f, 0);
      ++shown;
    }
  }
  json clusters = json::array();
  for (const v1::PointCluster& c : res.clusters())
    clusters.push_back({{"centroid", {c.centroid().x(), c.centroid().y(), c.centroid().z()}},
                        {"min", {c.min().x(), c.min().y(), c.min().z()}},
                        {"max", {c.max().x(), c.max().y(), c.max().z()}},
                        {"points", c.point_indices_size()}});
  std::string world;
  if (auto id = model_id_of(world_class_id, "world")) world = class_id_of(*id);
  rec->state = {{"scan_id", in.scan_id},
                {"sequence", res.sequence()},
                {"time", utc_timestamp()},
                {"world_class_id", world},
                {"world_url", world.empty() ? json(nullptr) : json("/api/models/" + world + ".glb")},
                {"T_world_sensor", row_major(in.sensor_pose)},
                {"points_url", "/api/scan/points.bin"},
                {"points", shown},
                {"new_points", shown_new},
                {"new_points_total", new_total},
                {"points_total", total},
                {"clusters", clusters}};
  std::lock_guard lock(mutex_);
  scan_ = std::move(rec);
  bump();
}

HttpResponse WebView::handle(const HttpRequest& r) {
  if (!params_.token.empty()) {
    std::string given = query_param(r, "token");
    if (auto it = r.headers.find("authorization"); it != r.headers.end() && it->second.rfind("Bearer ", 0) == 0)
      given = it->second.substr(7);
    if (given.empty()) return error(401, "this server needs its token: ?token=... or Authorization: Bearer ...");
    if (!token_matches(given, params_.token)) return error(401, "the token is not valid");
  }
  const std::string& p = r.path;
  const bool get = r.method == "GET" || r.method == "HEAD";
  if (p.rfind("/api/models/", 0) == 0 && r.method == "POST") return upload_model(p.substr(12), r.body);
  if (!get) return error(405, r.method + " " + p + ": only GET (and POST /api/models/<class_id>) are served");
  if (p == "/" || p == "/index.html") return static_file(params_.web_dir, "index.html");
  if (p.rfind("/web/", 0) == 0) return static_file(params_.web_dir, p.substr(5));
  if (p.rfind("/three/", 0) == 0) return static_file(params_.three_dir, p.substr(7));
  if (p == "/api/state") return state();
  if (p == "/api/events") return events();
  if (p.rfind("/api/models/", 0) == 0) {
    std::string id = p.substr(12);
    if (id.size() < 5 || id.substr(id.size() - 4) != ".glb") return error(404, p + ": expected /api/models/<class_id>.glb");
    return model_glb(id.substr(0, id.size() - 4));
  }
  if (p.rfind("/api/frames/", 0) == 0) {
    const std::string rest = p.substr(12);
    const auto slash = rest.find('/');
    if (slash == std::string::npos) return error(404, p + ": expected /api/frames/<key>/<file>");
    return frame_file(rest.substr(0, slash), rest.substr(slash + 1));
  }
  if (p == "/api/scan/points.bin") {
    std::lock_guard lock(mutex_);
    if (!scan_) return error(404, "no scan has been labelled yet");
    return bytes_response(scan_->points, "application/octet-stream");
  }
  return error(404, p + ": not found");
}

HttpResponse WebView::static_file(const std::string& root, const std::string& rel) {
  if (!safe_relative(rel)) return error(404, "/" + rel + ": not a servable path");
  const fs::path path = fs::path(root) / rel;
  if (!fs::is_regular_file(path)) return error(404, "/" + rel + ": not found");
  auto bytes = detail::read_file_bytes(path.string());
  if (!bytes) return error(500, "/" + rel + ": cannot be read");  // the message would name the server's folder
  HttpResponse res = bytes_response(std::move(*bytes), content_type_of(rel));
  res.headers["Cache-Control"] = "no-cache";
  return res;
}

HttpResponse WebView::state() {
  std::lock_guard lock(mutex_);
  json j = {{"version", version_}, {"frame", nullptr}, {"scan", nullptr}};
  if (!frames_.empty()) j["frame"] = frames_.back()->state;
  if (scan_) j["scan"] = scan_->state;
  json models = json::array();
  for (const auto& [id, m] : store_->current()->models)
    models.push_back({{"class_id", class_id_of(id)}, {"sha256", m.sha256}, {"url", "/api/models/" + class_id_of(id) + ".glb"}});
  j["models"] = models;
  return json_response(200, j);
}

HttpResponse WebView::events() {
  HttpResponse r;
  r.content_type = "text/event-stream";
  r.headers["Cache-Control"] = "no-store";
  r.stream = true;
  r.streamer = [this](const ChunkWriter& write) {
    uint64_t sent;
    {
      std::lock_guard lock(mutex_);
      sent = version_;
    }
    if (!write("retry: 1000\nevent: hello\ndata: {\"version\": " + std::to_string(sent) + "}\n\n")) return false;
    auto last = std::chrono::steady_clock::now();
    for (;;) {
      uint64_t now_version;
      {
        std::unique_lock lock(mutex_);
        changed_.wait_for(lock, std::chrono::milliseconds(500), [&] { return version_ != sent; });
        now_version = version_;
      }
      if (http_->stopping()) return true;
      if (now_version != sent) {
        sent = now_version;
        if (!write("event: update\ndata: {\"version\": " + std::to_string(sent) + "}\n\n")) return false;
        last = std::chrono::steady_clock::now();
      } else if (std::chrono::steady_clock::now() - last > std::chrono::duration<double>(params_.keepalive_s)) {
        if (!write(": keepalive\n\n")) return false;
        last = std::chrono::steady_clock::now();
      } else if (!write("")) {
        return false;
      }
    }
  };
  return r;
}

HttpResponse WebView::model_glb(const std::string& class_id) {
  auto id = model_id_of(class_id, "class_id");
  if (!id) return error(404, "/api/models/" + class_id + ".glb: " + id.problem().message);
  auto set = store_->current();
  const StoredModel* m = set->find(*id);
  if (!m) return error(404, "/api/models/" + class_id + ".glb: unknown model " + class_id_of(*id));
  {
    std::lock_guard lock(mutex_);
    if (auto it = model_glb_.find({set->version, *id}); it != model_glb_.end())
      return bytes_response(*it->second, "model/gltf-binary");
  }
  std::string bytes;
  if (m->glb) {
    bytes = *m->glb;
  } else {
    auto b = pipeline::encode_model_glb(m->model);
    if (!b) return error(500, b.message());
    bytes.assign(b->begin(), b->end());
  }
  auto shared = std::make_shared<const std::string>(std::move(bytes));
  std::lock_guard lock(mutex_);
  model_glb_[{set->version, *id}] = shared;
  return bytes_response(*shared, "model/gltf-binary");
}

HttpResponse WebView::frame_file(const std::string& key, const std::string& file) {
  std::shared_ptr<FrameRecord> rec;
  {
    std::lock_guard lock(mutex_);
    for (const auto& f : frames_)
      if (f->key == key) rec = f;
  }
  if (!rec) return error(404, "/api/frames/" + key + ": unknown frame (the server keeps the last " +
                                  std::to_string(params_.keep_frames) + ")");
  if (file == "points.bin") return bytes_response(rec->points, "application/octet-stream");
  std::lock_guard lock(rec->m);
  if (file == "scene.glb") {
    if (rec->glb.empty()) {
      const std::vector<pipeline::ExportObject> objects = pipeline::accepted_objects(
          rec->output.results,
          [&](int id) -> const Model* {
            const StoredModel* m = rec->output.models->find(id);
            return m ? &m->model : nullptr;
          },
          {}, rec->output.scene.has_value());
      json sx = {{"frame_id", rec->input.frame_id}, {"accepted", objects.size()}};
      if (rec->output.scene) sx["scene_score"] = rec->output.scene->search.score;
      auto bytes = pipeline::encode_scene_glb(rec->input.frame, objects, sx);
      if (!bytes) return error(500, "scene.glb: " + bytes.message());
      rec->glb.assign(bytes->begin(), bytes->end());
    }
    return bytes_response(rec->glb, "model/gltf-binary");
  }
  if (file == "overlay.png" || file == "depth_error.png") {
    if (rec->overlay.empty() && rec->picture_error.empty()) {  // rendered once, on the device worker
      auto done = scheduler_->post([&](pipeline::Engine& engine, const ModelSet&) -> Status {
        std::vector<Hypothesis> hyps;
        for (const WireHypothesis& h : rec->input.hypotheses) hyps.push_back(h.hypothesis);
        VerifyParams vp;
        vp.pixel_stride = rec->input.options.pixel_stride;
        auto pictures = pipeline::verification_pictures(*engine.renderer, rec->input.frame, hyps,
                                                        rec->output.results, vp);
        if (!pictures) return pictures.error();
        if (rec->recognition) {  // the recognition's own overlay: its segments and objects
          const pipeline::RecognizedImage& im = *rec->recognition;
          std::vector<std::vector<int>> segments;
          for (const match::Segment& g : im.segments) segments.push_back(g.pixels);
          auto overlay = pipeline::recognition_overlay(*engine.renderer, rec->input.frame, hyps, rec->output.results,
                                                       rec->recognition_scores, segments, vp.min_site_ncc);
          if (!overlay) return overlay.error();
          pictures->overlay = std::move(*overlay);
        }
        auto overlay = encode_color_png(pictures->overlay);
        if (!overlay) return overlay.error();
        auto depth_error = encode_color_png(pictures->depth_error);
        if (!depth_error) return depth_error.error();
        rec->overlay = std::move(*overlay);
        rec->depth_error = std::move(*depth_error);
        return {};
      });
      if (Status st = done.get(); !st) rec->picture_error = st.message();
    }
    if (!rec->picture_error.empty()) return error(500, file + ": " + rec->picture_error);
    return bytes_response(file == "overlay.png" ? rec->overlay : rec->depth_error, "image/png");
  }
  return error(404, "/api/frames/" + key + "/" + file + ": not found (scene.glb, overlay.png, depth_error.png, points.bin)");
}

HttpResponse WebView::upload_model(const std::string& class_id, const std::string& body) {
  auto id = model_id_of(class_id, "class_id");
  if (!id) return error(400, "POST /api/models/" + class_id + ": " + id.problem().message);
  if (body.empty()) return error(400, "POST /api/models/" + class_id + ": the body (a .glb file) is empty");
  auto stored = store_->add(*id, "glb", body);
  if (!stored) return error(400, "POST /api/models/" + class_id + ": " + stored.message());
  {
    std::lock_guard lock(mutex_);
    bump();
  }
  return json_response(200, {{"class_id", class_id_of(*id)}, {"sha256", stored->sha256}, {"bytes", stored->bytes},
                             {"vertices", stored->model.vertex_count()}, {"triangles", stored->model.triangle_count()}});
}

}  // namespace hvs::server
