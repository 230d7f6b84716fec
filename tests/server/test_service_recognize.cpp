// Recognize and RecognizeStream end to end on real `hvs serve` processes: `hvs client recognize` gives the rows
// of `hvs recognize` on every dataset with models (the demo with its before frame, LM-O, both YCB-V frames, the
// PCL milk carton); a stream with its before frame sent once gives the rows of separate calls and goes on past a
// bad frame; bad requests get their codes and the server keeps serving; token, deadline and metrics as Verify.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>

#include <thread>

#include "tests/server/service_fixture.hpp"

namespace hvs::test {
namespace {

using ::testing::HasSubstr;
namespace fs = std::filesystem;

/// scene_id,im_id,obj_id,R,t of a results CSV (score and time dropped: they are checked apart, or vary).
std::vector<std::string> pose_rows(const fs::path& csv) {
  std::vector<std::string> out;
  std::ifstream in(csv);
  for (std::string line; std::getline(in, line);) {
    std::vector<std::string> f;
    std::stringstream ss(line);
    for (std::string x; std::getline(ss, x, ',');) f.push_back(x);
    if (f.size() != 7) continue;
    out.push_back(f[0] + "," + f[1] + "," + f[2] + "," + f[4] + "," + f[5]);
  }
  return out;
}

struct RecognizeCase {
  const char* name;
  std::string dataset;
  int min_rows;  ///< what `hvs recognize` finds there (tests/app/test_cli_recognize*.cpp check the poses)
};

void PrintTo(const RecognizeCase& c, std::ostream* os) { *os << c.name; }

class ClientRecognize : public ::testing::TestWithParam<RecognizeCase> {};

TEST_P(ClientRecognize, GivesTheRowsOfHvsRecognize) {
  const RecognizeCase& c = GetParam();
  const fs::path dir = temp_dir(std::string("client_recognize_") + c.name);
  auto srv = ServerProcess::start("--models " + c.dataset + "/models --backend cpu --access-log ''", dir, c.name);
  ASSERT_TRUE(srv->serving()) << srv->log();
  const CliRun remote = run_cli("client recognize --server " + srv->address() + " --dataset " + c.dataset +
                                " --out " + (dir / "client.csv").string() + " --report " + (dir / "client.json").string());
  EXPECT_EQ(remote.code, 0) << remote.output;
  const CliRun local = run_cli("recognize --dataset " + c.dataset + " --out " + (dir / "cli.csv").string() +
                               " --backend cpu --no-progress");
  EXPECT_EQ(local.code, 0) << local.output;
  const auto a = pose_rows(dir / "client.csv"), b = pose_rows(dir / "cli.csv");
  EXPECT_GE(static_cast<int>(b.size()), c.min_rows) << local.output;
  EXPECT_EQ(a, b) << remote.output << "\n" << local.output;
  // The scores too: the server computes what the command line computes.
  std::vector<std::string> sa = rows_without_time(dir / "client.csv"), sb = rows_without_time(dir / "cli.csv");
  EXPECT_EQ(sa, sb);
  // The report holds one response per image with its segments and detections.
  const std::string report = read_text(dir / "client.json");
  EXPECT_THAT(report, HasSubstr("\"segmentation\""));
  EXPECT_THAT(report, HasSubstr("\"detections\""));
  EXPECT_EQ(srv->stop(), 0) << srv->log();
  fs::remove_all(dir);
}

INSTANTIATE_TEST_SUITE_P(
    Datasets, ClientRecognize,
    ::testing::Values(RecognizeCase{"demo", kDemo, 4},
                      RecognizeCase{"lmo", std::string(HVS_SHARED_DATA) + "/bop_lmo_sample", 1},
                      RecognizeCase{"ycbv", std::string(HVS_SHARED_DATA) + "/ycbv_sample", 7},
                      RecognizeCase{"milk", std::string(HVS_SHARED_DATA) + "/pcl_milk_bop", 1}),
    [](const auto& param_info) { return std::string(param_info.param.name); });

/// obj_id + pose of each detection, as text (exact doubles).
std::vector<std::string> detection_rows(const v1::RecognizeResponse& r) {
  std::vector<std::string> out;
  for (const v1::Detection3D& d : r.detections()) {
    std::ostringstream os;
    os.precision(17);
    os << d.results(0).hypothesis().class_id() << " " << d.results(0).hypothesis().score();
    for (double x : d.results(0).transform().r()) os << " " << x;
    for (double x : d.results(0).transform().t()) os << " " << x;
    out.push_back(os.str());
  }
  return out;
}

class RecognizeService : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(temp_dir("svc_recognize"));
    srv_ = ServerProcess::start("--models " + kDemo + "/models --backend cpu --max-pixels 400000 --access-log ''",
                                *dir_, "recognize")
               .release();
  }
  static void TearDownTestSuite() {
    EXPECT_EQ(srv_->stop(), 0) << srv_->log();
    delete srv_;
    fs::remove_all(*dir_);
    delete dir_;
  }
  void SetUp() override { ASSERT_TRUE(srv_->serving()) << srv_->log(); }
  static grpc::Status call(const v1::RecognizeRequest& req, v1::RecognizeResponse* res, double deadline_s = 120) {
    auto stub = stub_for(srv_->address());
    grpc::ClientContext ctx;
    server::prepare_context(ctx, {}, deadline_s);
    return stub->Recognize(&ctx, req, res);
  }
  /// `req` gets `code` with `field` in the message, and the server still recognises the demo afterwards.
  void expect(const v1::RecognizeRequest& req, grpc::StatusCode code, const std::string& field) {
    v1::RecognizeResponse res;
    const grpc::Status st = call(req, &res);
    EXPECT_EQ(st.error_code(), code) << st.error_message();
    EXPECT_THAT(st.error_message(), HasSubstr(field));
    v1::RecognizeResponse ok;
    const grpc::Status after = call(demo_recognize_request(0, true, "after"), &ok);
    EXPECT_TRUE(after.ok()) << after.error_message();
    EXPECT_EQ(ok.detections_size(), 4);
  }
  static inline fs::path* dir_ = nullptr;
  static inline ServerProcess* srv_ = nullptr;
};

TEST_F(RecognizeService, TheDemoWithItsBeforeFrameAndOnTheSupportPlane) {
  v1::RecognizeRequest req = demo_recognize_request(0, true, "demo");
  req.mutable_options()->set_return_scene_glb(true);
  v1::RecognizeResponse res;
  ASSERT_TRUE(call(req, &res).ok());
  EXPECT_EQ(res.request_id(), "demo");
  EXPECT_EQ(res.segmentation(), "change_detection");
  EXPECT_EQ(res.segments_size(), 4);
  EXPECT_EQ(res.detections_size(), 4);
  EXPECT_EQ(res.verifications_size(), 4);
  EXPECT_GT(res.candidates(), 4u);
  EXPECT_TRUE(res.has_support());
  EXPECT_TRUE(res.scene().members_size() == 4);
  for (const v1::Verification& v : res.verifications()) {
    EXPECT_TRUE(v.accepted());
    EXPECT_GT(v.cues().inlier_px(), 0u);
  }
  for (const v1::Detection3D& d : res.detections()) {
    EXPECT_THAT(d.id(), HasSubstr("candidate_"));
    EXPECT_GT(d.bbox().size().x(), 0);
  }
  EXPECT_GT(res.timing().total_s(), 0);
  EXPECT_EQ(res.scene_glb().substr(0, 4), "glTF");
  // A subset of the models: only those are reported.
  req.clear_options();
  req.mutable_options()->add_class_ids("obj_000004");
  ASSERT_TRUE(call(req, &res).ok());
  ASSERT_GE(res.detections_size(), 1);
  for (const v1::Detection3D& d : res.detections()) EXPECT_EQ(d.results(0).hypothesis().class_id(), "obj_000004");
  // Without the before frame: the support plane.
  ASSERT_TRUE(call(demo_recognize_request(0, false, "plane"), &res).ok());
  EXPECT_EQ(res.segmentation(), "plane");
  EXPECT_EQ(res.detections_size(), 4);
}

TEST_F(RecognizeService, StreamWithTheBeforeFrameSentOnceGivesTheRowsOfSeparateCallsAndGoesOnPastABadFrame) {
  // The label box only (options.class_ids): a quarter of the candidate work, so that the 100 recognitions stay
  // short under the sanitizers too; the before frame and the frames are the demo's.
  constexpr int kFrames = 50, kBad = 17;
  auto request = [](int i, bool with_before) {
    v1::RecognizeRequest r = demo_recognize_request(static_cast<unsigned>(i + 1), with_before, "f" + std::to_string(i));
    r.mutable_options()->add_class_ids("obj_000004");
    return r;
  };
  std::vector<std::vector<std::string>> separate(kFrames);
  for (int i = 0; i < kFrames; ++i) {
    if (i == kBad) continue;
    v1::RecognizeResponse res;
    const grpc::Status st = call(request(i, true), &res);
    ASSERT_TRUE(st.ok()) << i << ": " << st.error_message();
    EXPECT_EQ(res.detections_size(), 1) << i;  // the label box, in every capture
    separate[i] = detection_rows(res);
  }
  auto stub = stub_for(srv_->address());
  grpc::ClientContext ctx;
  server::prepare_context(ctx, {}, 600);
  auto stream = stub->RecognizeStream(&ctx);
  std::thread writer([&] {
    for (int i = 0; i < kFrames; ++i) {
      v1::RecognizeRequest req = request(i, i == 0);
      if (i == kBad) req.mutable_frame()->mutable_depth()->mutable_raw()->set_encoding("bgr16");  // a bad frame
      if (!stream->Write(req)) break;
    }
    stream->WritesDone();
  });
  v1::RecognizeStreamResult r;
  int n = 0;
  while (stream->Read(&r)) {
    ASSERT_EQ(r.sequence(), static_cast<uint64_t>(n));
    EXPECT_EQ(r.frame_id(), "f" + std::to_string(n));
    if (n == kBad) {
      EXPECT_EQ(r.error_code(), grpc::INVALID_ARGUMENT);
      EXPECT_THAT(r.error_message(), HasSubstr("frame.depth.raw.encoding"));
    } else {
      EXPECT_EQ(r.error_code(), 0) << r.error_message();
      EXPECT_EQ(r.response().segmentation(), "change_detection") << n;  // the before frame of message 0
      EXPECT_EQ(detection_rows(r.response()), separate[n]) << "frame " << n;
    }
    ++n;
  }
  writer.join();
  EXPECT_TRUE(stream->Finish().ok());
  EXPECT_EQ(n, kFrames);
}

TEST_F(RecognizeService, BadRequestsGetTheirCodeNamingTheField) {
  // A before frame of another size.
  v1::RecognizeRequest req = demo_recognize_request(0, false, "bad");
  {
    Frame small;
    small.camera = Camera{286.2, 286.8, 162.6, 121.0, 320, 240};
    small.depth = DepthImage(320, 240, 0.6f);
    ASSERT_TRUE(server::to_proto(small, "before", {}, req.mutable_before()).ok());
  }
  expect(req, grpc::INVALID_ARGUMENT, "before.depth: the before frame is 320x240 but the frame is 640x480");
  // An unknown world, an unknown model, a world id that is not a number.
  req = demo_recognize_request(0, false, "bad");
  req.set_world_class_id("obj_000077");
  expect(req, grpc::NOT_FOUND, "world_class_id: unknown model obj_000077");
  req.set_world_class_id("building");
  expect(req, grpc::INVALID_ARGUMENT, "world_class_id");
  req = demo_recognize_request(0, false, "bad");
  req.mutable_options()->add_class_ids("99");
  expect(req, grpc::NOT_FOUND, "options.class_ids: unknown model obj_000099");
  // A NaN camera pose.
  req = demo_recognize_request(0, false, "bad");
  server::to_proto(Pose{}, req.mutable_world_to_camera());
  req.mutable_world_to_camera()->set_t(2, std::nan(""));
  expect(req, grpc::INVALID_ARGUMENT, "world_to_camera.t: contains a non-finite value");
  // No frame, and a frame above the server's pixel limit (--max-pixels 400000).
  expect(v1::RecognizeRequest{}, grpc::INVALID_ARGUMENT, "frame: missing");
  req = demo_recognize_request(0, false, "big");
  {
    Frame big;
    big.camera = Camera{572, 572, 400, 300, 800, 600};
    big.depth = DepthImage(800, 600, 0.6f);
    req.clear_frame();
    ASSERT_TRUE(server::to_proto(big, "big", {}, req.mutable_frame()).ok());
  }
  expect(req, grpc::RESOURCE_EXHAUSTED, "frame.camera_info: 800x600 exceeds the limit of 400000 px per frame");
}

TEST_F(RecognizeService, ADeadlineShorterThanTheWorkIsDeadlineExceeded) {
  v1::RecognizeResponse res;
  const grpc::Status st = call(demo_recognize_request(0, true, "late"), &res, 0.001);
  EXPECT_EQ(st.error_code(), grpc::DEADLINE_EXCEEDED) << st.error_message();
  ASSERT_TRUE(call(demo_recognize_request(0, true, "after"), &res).ok());
}

TEST(RecognizeServiceOps, TokenAndMetricsAsVerify) {
  const fs::path dir = temp_dir("svc_recognize_ops");
  std::ofstream(dir / "token") << "site-token-9\n";
  int mport = 0;
  {
    const int fd = socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ASSERT_EQ(bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
    socklen_t len = sizeof a;
    getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
    mport = ntohs(a.sin_port);
    close(fd);
  }
  auto srv = ServerProcess::start("--models " + kDemo + "/models --backend cpu --access-log '' --token-file " +
                                      (dir / "token").string() + " --metrics 127.0.0.1:" + std::to_string(mport),
                                  dir, "ops");
  ASSERT_TRUE(srv->serving()) << srv->log();
  v1::RecognizeResponse res;
  {
    auto stub = stub_for(srv->address());
    grpc::ClientContext ctx;
    EXPECT_EQ(stub->Recognize(&ctx, demo_recognize_request(0, true, "x"), &res).error_code(), grpc::UNAUTHENTICATED);
  }
  server::ChannelOptions o;
  o.token = "site-token-9";
  auto stub = stub_for(srv->address(), o);
  grpc::ClientContext ctx;
  server::prepare_context(ctx, o, 120);
  ASSERT_TRUE(stub->Recognize(&ctx, demo_recognize_request(0, true, "x"), &res).ok());
  EXPECT_EQ(res.detections_size(), 4);
  // The client command with the token file, and the metrics it leaves.
  const CliRun cli = run_cli("client recognize --server " + srv->address() + " --token-file " + (dir / "token").string() +
                             " --dataset " + kDemo + " --out " + (dir / "r.csv").string());
  EXPECT_EQ(cli.code, 0) << cli.output;
  const std::string metrics = http_get(mport, "/metrics");
  EXPECT_THAT(metrics, HasSubstr("hvs_rpc_requests_total{code=\"OK\",method=\"Recognize\"} 2"));
  EXPECT_THAT(metrics, HasSubstr("hvs_rpc_requests_total{code=\"UNAUTHENTICATED\",method=\"Recognize\"} 1"));
  EXPECT_THAT(metrics, HasSubstr("hvs_rpc_latency_seconds_count{method=\"Recognize\"}"));
  EXPECT_EQ(srv->stop(), 0) << srv->log();
  fs::remove_all(dir);
}

}  // namespace
}  // namespace hvs::test
