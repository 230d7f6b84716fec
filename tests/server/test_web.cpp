// `hvs serve --web`: the operator's view over HTTP (server/web/API.md) on a real server, and the page in
// headless Chromium (tools/node/browser_check.mjs): ready marker, objects, highlighted points, live update.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <thread>

#include "server/model_store.hpp"
#include "tests/server/service_fixture.hpp"

namespace hvs::test {
namespace {

using ::testing::HasSubstr;
using namespace hvs::server;
using nlohmann::json;

struct HttpReply {
  int status = 0;
  std::string head, body;
};

/// One HTTP/1.1 request on a fresh connection; the reply until the server closes (or `max_wait_ms`).
HttpReply http(int port, const std::string& method, const std::string& target, const std::string& body = "",
               const std::string& headers = "", int max_wait_ms = 20000) {
  HttpReply r;
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  timeval tv{max_wait_ms / 1000, (max_wait_ms % 1000) * 1000};
  setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(port));
  inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
  if (connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) return close(fd), r;
  const std::string req = method + " " + target + " HTTP/1.1\r\nHost: x\r\n" + headers +
                          "Content-Length: " + std::to_string(body.size()) + "\r\n\r\n" + body;
  (void)!write(fd, req.data(), req.size());
  std::string out;
  char buf[65536];
  ssize_t n;
  while ((n = read(fd, buf, sizeof buf)) > 0) out.append(buf, static_cast<size_t>(n));
  close(fd);
  const auto end = out.find("\r\n\r\n");
  if (end == std::string::npos) return r;
  r.head = out.substr(0, end);
  r.body = out.substr(end + 4);
  std::sscanf(r.head.c_str(), "HTTP/1.%*d %d", &r.status);
  return r;
}

int read_port(const fs::path& f) {
  int p = 0;
  for (int i = 0; i < 200 && p == 0; ++i) {
    std::ifstream in(f);
    in >> p;
    if (p == 0) std::this_thread::sleep_for(std::chrono::milliseconds(25));
  }
  return p;
}

class WebView : public ::testing::Test {
 protected:
  void start(const std::string& extra = "") {
    dir_ = temp_dir("web_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::create_directories(dir_ / "models");
    for (const auto& e : fs::directory_iterator(kDemo + "/models"))
      fs::copy_file(e.path(), dir_ / "models" / e.path().filename());
    srv_ = ServerProcess::start("--models " + (dir_ / "models").string() + " --backend gpu --access-log '' --web " +
                                    "127.0.0.1:0 --web-port-file " + (dir_ / "view.port").string() + " " + extra,
                                dir_, "web");
    ASSERT_TRUE(srv_->serving()) << srv_->log();
    web_ = read_port(dir_ / "view.port");
    ASSERT_GT(web_, 0);
  }
  void TearDown() override {
    if (srv_) {
      EXPECT_EQ(srv_->stop(), 0) << srv_->log();
    }
    fs::remove_all(dir_);
  }
  /// Verifies the demo frame through gRPC (the frame the page then shows).
  void verify_demo(const ChannelOptions& o = {}, const std::string& frame_id = "demo") {
    auto stub = stub_for(srv_->address(), o);
    v1::VerifyRequest req = demo_request();
    req.mutable_frame()->mutable_header()->set_frame_id(frame_id);
    v1::VerifyResponse res;
    const grpc::Status st = call_verify(*stub, req, &res, 120, o);
    ASSERT_TRUE(st.ok()) << st.error_message();
  }
  fs::path dir_;
  std::unique_ptr<ServerProcess> srv_;
  int web_ = 0;
};

TEST_F(WebView, StateFilesAndBadRequests) {
  start();
  HttpReply s = http(web_, "GET", "/api/state");
  ASSERT_EQ(s.status, 200) << s.head;
  json j = json::parse(s.body);
  EXPECT_TRUE(j["frame"].is_null());
  EXPECT_EQ(j["models"].size(), 4u);
  verify_demo();
  j = json::parse(http(web_, "GET", "/api/state").body);
  const json& f = j["frame"];
  ASSERT_FALSE(f.is_null());
  EXPECT_EQ(f["frame_id"], "demo");
  ASSERT_EQ(f["objects"].size(), 11u);
  int accepted = 0;
  for (const json& o : f["objects"]) {
    accepted += o["accepted"].get<bool>();
    EXPECT_EQ(o["T_cam_model"].size(), 16u);
  }
  EXPECT_EQ(accepted, 4);
  const std::string key = f["key"];
  // The frame's files: points (7 floats each, as many as the state says), pictures, scene .glb.
  HttpReply pts = http(web_, "GET", f["points_url"].get<std::string>());
  EXPECT_EQ(pts.status, 200);
  EXPECT_EQ(pts.body.size(), f["points"].get<size_t>() * 7 * 4);
  EXPECT_LE(f["points"].get<int>(), 20000);
  for (const char* file : {"overlay.png", "depth_error.png"}) {
    HttpReply png = http(web_, "GET", "/api/frames/" + key + "/" + file);
    EXPECT_EQ(png.status, 200) << png.body;
    EXPECT_EQ(png.body.substr(1, 3), "PNG") << file;
  }
  HttpReply glb = http(web_, "GET", "/api/frames/" + key + "/scene.glb");
  ASSERT_EQ(glb.status, 200);
  std::ofstream(dir_ / "scene.glb", std::ios::binary) << glb.body;
  EXPECT_EQ(validate_gltf((dir_ / "scene.glb").string()).code, 0);
  HttpReply model = http(web_, "GET", "/api/models/obj_000003.glb");
  EXPECT_EQ(model.status, 200);
  EXPECT_EQ(model.body.substr(0, 4), "glTF");
  EXPECT_THAT(http(web_, "GET", "/three/build/three.module.js").head, HasSubstr("text/javascript"));
  EXPECT_THAT(http(web_, "GET", "/").body, HasSubstr("hvs-viewer"));
  // Bad requests: the right status, the server still serving.
  EXPECT_EQ(http(web_, "GET", "/api/frames/f999/overlay.png").status, 404);
  EXPECT_EQ(http(web_, "GET", "/api/frames/" + key + "/nothing.txt").status, 404);
  EXPECT_EQ(http(web_, "GET", "/api/models/obj_000042.glb").status, 404);
  EXPECT_EQ(http(web_, "GET", "/three/../../../etc/passwd").status, 404);
  EXPECT_EQ(http(web_, "GET", "/web/..%2f..%2fCMakeLists.txt").status, 404);
  EXPECT_EQ(http(web_, "DELETE", "/api/state").status, 405);
  const std::string before = http(web_, "GET", "/api/models/obj_000002.glb").body;
  HttpReply bad = http(web_, "POST", "/api/models/2", std::string("glTF\x02\0\0\0\x40\0\0\0broken", 18));
  EXPECT_EQ(bad.status, 400);
  EXPECT_THAT(bad.body, HasSubstr("error"));
  EXPECT_EQ(http(web_, "GET", "/api/models/obj_000002.glb").body, before);  // nothing changed
  // A good upload replaces the model and shows up in the state.
  const std::string glb3 = http(web_, "GET", "/api/models/obj_000003.glb").body;
  HttpReply up = http(web_, "POST", "/api/models/2", glb3);
  ASSERT_EQ(up.status, 200) << up.body;
  EXPECT_EQ(json::parse(up.body)["sha256"], sha256_hex(glb3));
  EXPECT_EQ(http(web_, "GET", "/api/models/obj_000002.glb").body, glb3);
  verify_demo();  // and the gRPC side goes on
  EXPECT_EQ(json::parse(http(web_, "GET", "/api/state").body)["frame"]["frame_id"], "demo");
}

TEST_F(WebView, UploadsMustBeSelfContainedAndRoutesStayInTheirFolders) {
  // Issue 16 through the web view: POST /api/models/<id> goes through the same self-contained load as UploadModel.
  start();
  const std::vector<std::string> files_before = folder_digest(dir_ / "models");
  const std::string state_before = json::parse(http(web_, "GET", "/api/state").body)["models"].dump();
  const std::string models = fs::canonical(dir_ / "models").string();
  for (const std::string& uri : {std::string("../../../../../../etc/passwd"), std::string("/etc/passwd"),
                                 std::string("obj_000001.glb"), std::string("%2e%2e/%2e%2e/etc/passwd")}) {
    HttpReply r = http(web_, "POST", "/api/models/77", glb_with_external_buffer(uri, fs::file_size("/etc/passwd")));
    EXPECT_EQ(r.status, 400) << r.body;
    EXPECT_THAT(r.body, HasSubstr("buffers[0].uri: names an external file")) << r.body;
    for (const std::string& server_path : {std::string("/etc"), models, dir_.string()})
      EXPECT_THAT(r.body, ::testing::Not(HasSubstr(server_path))) << r.body;
  }
  EXPECT_EQ(folder_digest(dir_ / "models"), files_before);
  EXPECT_EQ(json::parse(http(web_, "GET", "/api/state").body)["models"].dump(), state_before);
  EXPECT_EQ(http(web_, "GET", "/api/models/obj_000077.glb").status, 404);
  // Routes that name files: the page's folder and three.js only, plain segments, never a way out.
  for (const char* target : {"/web/../../../../etc/passwd", "/web/%2e%2e/%2e%2e/etc/passwd", "/three//etc/passwd",
                             "/three/build/../../../../etc/passwd", "/web/./index.html", "/api/frames/../../etc/passwd",
                             "/api/frames/f1/../../../etc/passwd", "/api/models/..%2f..%2fobj_000001.glb"}) {
    HttpReply r = http(web_, "GET", target);
    EXPECT_EQ(r.status, 404) << target << ": " << r.body;
    EXPECT_THAT(r.body, ::testing::Not(HasSubstr("root:"))) << target;
  }
  verify_demo();  // still serving
}

/// Reads an event stream until `needle` arrives or `max_wait_ms` passes (the stream itself never ends).
std::string read_events_until(int port, const std::string& needle, int max_wait_ms) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  timeval tv{0, 200 * 1000};
  setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(port));
  inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
  std::string out;
  if (connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) return close(fd), out;
  const std::string req = "GET /api/events HTTP/1.1\r\nHost: x\r\n\r\n";
  (void)!write(fd, req.data(), req.size());
  const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(max_wait_ms);
  char buf[4096];
  while (out.find(needle) == std::string::npos && std::chrono::steady_clock::now() < until) {
    const ssize_t n = read(fd, buf, sizeof buf);
    if (n > 0) out.append(buf, static_cast<size_t>(n));
    else if (n == 0) break;
  }
  close(fd);
  return out;
}

TEST_F(WebView, RecognisedFramesAreShownLiveAsVerifiedOnes) {
  start();
  std::string events;
  std::thread reader([&] { events = read_events_until(web_, "event: update", 240000); });
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  auto stub = stub_for(srv_->address());
  grpc::ClientContext ctx;
  server::prepare_context(ctx, {}, 120);
  v1::RecognizeResponse res;
  const grpc::Status st = stub->Recognize(&ctx, demo_recognize_request(0, true, "site-frame"), &res);
  ASSERT_TRUE(st.ok()) << st.error_message();
  ASSERT_EQ(res.detections_size(), 4);
  reader.join();
  EXPECT_THAT(events, HasSubstr("event: update"));
  const json f = json::parse(http(web_, "GET", "/api/state").body)["frame"];
  ASSERT_FALSE(f.is_null());
  EXPECT_EQ(f["kind"], "recognize");
  EXPECT_EQ(f["frame_id"], "site-frame");
  EXPECT_EQ(f["segmentation"], "change_detection");
  EXPECT_EQ(f["segments"], 4);
  ASSERT_EQ(f["objects"].size(), 4u);
  for (const json& o : f["objects"]) EXPECT_TRUE(o["accepted"].get<bool>());
  const std::string key = f["key"];
  for (const char* file : {"overlay.png", "depth_error.png"}) {
    HttpReply png = http(web_, "GET", "/api/frames/" + key + "/" + file);
    EXPECT_EQ(png.status, 200) << png.body;
    EXPECT_EQ(png.body.substr(1, 3), "PNG") << file;
  }
  HttpReply glb = http(web_, "GET", "/api/frames/" + key + "/scene.glb");
  ASSERT_EQ(glb.status, 200);
  std::ofstream(dir_ / "recognized.glb", std::ios::binary) << glb.body;
  EXPECT_EQ(validate_gltf((dir_ / "recognized.glb").string()).code, 0);
}

TEST_F(WebView, EventsAfterEveryFrame) {
  start();
  // An event stream, read on a thread while two frames are verified.
  std::string events;
  std::thread reader([&] { events = http(web_, "GET", "/api/events", "", "", 4000).body; });
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  verify_demo({}, "one");
  verify_demo({}, "two");
  reader.join();  // the read times out after 4 s: the stream stays open
  EXPECT_THAT(events, HasSubstr("event: hello"));
  size_t updates = 0;
  for (size_t p = events.find("event: update"); p != std::string::npos; p = events.find("event: update", p + 1))
    ++updates;
  EXPECT_EQ(updates, 2u) << events;
}

TEST_F(WebView, TokenGuardsThePageAndItsEvents) {
  const fs::path tok = temp_dir("web_token_file") / "token";
  std::ofstream(tok) << "page-token-7\n";
  start("--token-file " + tok.string());
  EXPECT_EQ(http(web_, "GET", "/").status, 401);
  EXPECT_EQ(http(web_, "GET", "/api/state").status, 401);
  EXPECT_EQ(http(web_, "GET", "/api/events").status, 401);
  EXPECT_EQ(http(web_, "GET", "/api/state?token=wrong").status, 401);
  EXPECT_EQ(http(web_, "GET", "/api/state?token=page-token-7").status, 200);
  EXPECT_EQ(http(web_, "GET", "/api/state", "", "Authorization: Bearer page-token-7\r\n").status, 200);
  EXPECT_EQ(http(web_, "GET", "/?token=page-token-7").status, 200);
  fs::remove_all(tok.parent_path());
}

/// The page in headless Chromium: ready, 4 verified objects shown, no console errors; then a scan with new
/// points is streamed and the page shows it live (the highlighted points appear). Screenshots are kept in
/// build/test-artifacts/.
TEST_F(WebView, PageInHeadlessChromiumShowsTheVerifiedWorldLive) {
  start();
  verify_demo();
  const fs::path art = fs::path(HVS_BINARY_DIR) / "test-artifacts";
  fs::create_directories(art);
  // The live step: a scan of a room with one new box, streamed while the page is open.
  const std::string scan_cmd = std::string(HVS_BROWSER_SCAN_TOOL) + " " + srv_->address();
  // And offline: the frame's saved scene opened from a file in the same page.
  const std::string key = json::parse(http(web_, "GET", "/api/state").body)["frame"]["key"];
  const HttpReply glb = http(web_, "GET", "/api/frames/" + key + "/scene.glb");
  ASSERT_EQ(glb.status, 200);
  std::ofstream(dir_ / "saved_scene.glb", std::ios::binary) << glb.body;
  const std::string cmd = "node " + std::string(HVS_SOURCE_DIR) + "/tools/node/browser_check.mjs --url http://127.0.0.1:" +
                          std::to_string(web_) + "/ --expect-objects 4 --expect-highlighted 0 --screenshot " +
                          (art / "web_view.png").string() + " --timeout-s 90 --then-command '" + scan_cmd +
                          "' --then-expect-objects 4 --then-expect-highlighted 1:20000 --open-glb " +
                          (dir_ / "saved_scene.glb").string() + " --expect-objects 4";
  const CliRun r = run_command(cmd);
  EXPECT_EQ(r.code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("\"ok\":true"));
  EXPECT_TRUE(fs::exists(art / "web_view.png"));
}

}  // namespace
}  // namespace hvs::test
