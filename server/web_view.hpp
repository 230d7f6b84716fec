#pragma once
// The operator's live view (`hvs serve --web ADDR`): an HTTP server with the three.js page (server/web/), the
// state of the verified world as JSON, server-sent events on every update, the models as .glb, and each
// recent frame's scene .glb, overlay, depth-error map and points. The HTTP API is server/web/API.md.
#include <condition_variable>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <string>

#include "server/http_server.hpp"
#include "server/service.hpp"

namespace hvs::server {

struct WebViewParams {
  std::string address = "127.0.0.1:8080";  ///< host:port (port 0: any free one); localhost unless asked
  std::string web_dir;                     ///< the page's files (default: the source tree's server/web)
  std::string three_dir;                   ///< three.js from npm (default: the source tree's .cache/node/...)
  std::string token;                       ///< when set, every request needs it (header or ?token=)
  int max_points = 20000;                  ///< points per frame / scan sent to the page
  int keep_frames = 16;                    ///< recent frames whose files stay available
  double keepalive_s = 15;                 ///< SSE comment interval [s]
};

class WebView final : public ViewSink {
 public:
  static Result<std::unique_ptr<WebView>> start(const WebViewParams& params, ModelStore& store,
                                                Scheduler& scheduler);
  ~WebView() override;

  int port() const { return http_->port(); }
  std::string address() const { return http_->address(); }
  void stop();

  void frame_verified(const VerifyInput& in, const JobOutput& out, uint64_t sequence) override;
  void frame_recognized(const RecognizeWireInput& in, const JobOutput& out, uint64_t sequence) override;
  void scan_labelled(const ScanInput& in, const std::string& world_class_id, const v1::ScanResponse& res) override;

  /// The handler, callable without a socket (tests).
  HttpResponse handle(const HttpRequest& r);

 private:
  struct FrameRecord;
  struct ScanRecord;
  WebView() = default;
  HttpResponse state();
  HttpResponse events();
  HttpResponse model_glb(const std::string& class_id);
  HttpResponse frame_file(const std::string& key, const std::string& file);
  HttpResponse upload_model(const std::string& class_id, const std::string& body);
  HttpResponse static_file(const std::string& root, const std::string& rel);
  void bump();
  void add_frame(const VerifyInput& in, const JobOutput& out, uint64_t sequence,
                 std::shared_ptr<const pipeline::RecognizedImage> recognition, std::vector<double> scores);

  WebViewParams params_;
  ModelStore* store_ = nullptr;
  Scheduler* scheduler_ = nullptr;
  std::unique_ptr<HttpServer> http_;
  mutable std::mutex mutex_;
  std::condition_variable changed_;
  uint64_t version_ = 0;
  uint64_t next_key_ = 1;
  std::deque<std::shared_ptr<FrameRecord>> frames_;  // newest last
  std::shared_ptr<ScanRecord> scan_;
  std::map<std::pair<uint64_t, int>, std::shared_ptr<const std::string>> model_glb_;  // (set version, id)
};

}  // namespace hvs::server
