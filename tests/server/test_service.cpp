// `hvs serve` end to end on loopback, the request side: the same results as `hvs verify`, the client
// commands, bad requests, streams and laser scans. Every server here is a real `hvs serve` process (security,
// scale-out, drain, metrics and uploads are in test_service_ops.cpp).
#include <atomic>
#include <cmath>
#include <map>
#include <thread>

#include "server/model_store.hpp"
#include "tests/server/scan_world.hpp"
#include "tests/server/service_fixture.hpp"

namespace hvs::test {
namespace {

using ::testing::HasSubstr;
using namespace hvs::server;

// ---- same results as the batch CLI ------------------------------------------------------------------------

TEST(Service, LmoThroughTheServerMatchesHvsVerify) {
  const fs::path dir = temp_dir("svc_lmo");
  auto srv = ServerProcess::start("--models " + kLmo + "/models --backend gpu", dir, "lmo");
  ASSERT_TRUE(srv->serving()) << srv->log();
  const std::string csv = kLmo + "/test/000002/gt_rows_from_bop_toolkit_im3.csv";
  const CliRun batch = run_command(std::string(HVS_CLI) + " verify --dataset " + kLmo + " --hypotheses " + csv +
                                   " --out " + (dir / "batch.csv").string() + " --no-progress");
  const CliRun client = run_command(std::string(HVS_CLI) + " client verify --server " + srv->address() +
                                    " --dataset " + kLmo + " --hypotheses " + csv + " --out " +
                                    (dir / "client.csv").string());
  EXPECT_EQ(batch.code, 1) << batch.output;  // both skip the 7 rows without a model
  EXPECT_EQ(client.code, 1) << client.output;
  EXPECT_THAT(client.output, HasSubstr("unknown obj_id 1"));
  const auto a = rows_without_time(dir / "batch.csv"), b = rows_without_time(dir / "client.csv");
  ASSERT_EQ(a.size(), 2u);  // header + the can
  EXPECT_EQ(a, b);
  EXPECT_EQ(srv->stop(), 0) << srv->log();
  fs::remove_all(dir);
}

TEST(Service, DemoSceneMatchesHvsVerifyAndReturnsAValidGlb) {
  const fs::path dir = temp_dir("svc_demo");
  auto srv = ServerProcess::start("--models " + kDemo + "/models --backend gpu", dir, "demo");
  ASSERT_TRUE(srv->serving()) << srv->log();
  for (const char* search : {"exhaustive", "none"}) {
    const std::string common = " --dataset " + kDemo + " --hypotheses " + kDemo + "/hypotheses.csv --search " + search;
    const CliRun batch = run_command(std::string(HVS_CLI) + " verify" + common + " --out " +
                                     (dir / "batch.csv").string() + " --no-progress");
    const CliRun client = run_command(std::string(HVS_CLI) + " client verify --server " + srv->address() + common +
                                      " --out " + (dir / "client.csv").string());
    ASSERT_EQ(batch.code, 0) << batch.output;
    ASSERT_EQ(client.code, 0) << client.output;
    const auto a = rows_without_time(dir / "batch.csv"), b = rows_without_time(dir / "client.csv");
    EXPECT_GE(a.size(), 5u) << search;  // header + 4 true objects at least
    EXPECT_EQ(a, b) << search;
  }
  // The response itself: ranked verdicts, the scene with its members and collisions, the .glb.
  auto stub = stub_for(srv->address());
  v1::VerifyRequest req = demo_request();
  req.mutable_options()->set_return_scene_glb(true);
  v1::VerifyResponse res;
  ASSERT_TRUE(call_verify(*stub, req, &res).ok());
  ASSERT_EQ(res.verifications_size(), 11);
  int accepted = 0;
  for (int i = 0; i < res.verifications_size(); ++i) {
    accepted += res.verifications(i).accepted();
    if (i > 0 && res.verifications(i).accepted()) {
      EXPECT_TRUE(res.verifications(i - 1).accepted());
    }
  }
  EXPECT_EQ(res.scene().members_size(), accepted);
  EXPECT_EQ(accepted, 4);
  EXPECT_GE(res.scene().collisions_size(), 2);
  EXPECT_GT(res.scene().score(), 0);
  int hue_judged = 0;
  for (const auto& v : res.verifications()) {
    EXPECT_GT(v.cues().rendered_px(), 0u);
    EXPECT_THAT(v.detection_id(), HasSubstr("line_"));
    // The hue agreement comes with the hue consistency: the share of the hue pixels that agree.
    if (v.hue_consistency() >= 0 && v.accepted()) {
      EXPECT_GT(v.cues().hue_px(), 0u);
      EXPECT_DOUBLE_EQ(v.hue_agreement(), double(v.cues().hue_agree_px()) / v.cues().hue_px());
      EXPECT_GT(v.hue_agreement(), 0.5);  // the demo's true parts are rendered from the same models
      ++hue_judged;
    }
  }
  EXPECT_GT(hue_judged, 0);
  // The cascade (on by default, verify/cascade.hpp) rejects decoys coarsely; options.cascade "off" scores every
  // hypothesis at full resolution, with the same verdicts.
  std::map<int, bool> accepted_on;
  int coarse = 0;
  for (const auto& v : res.verifications()) coarse += v.coarse_stride() > 0, accepted_on[v.index()] = v.accepted();
  EXPECT_GT(coarse, 0);
  v1::VerifyRequest off = demo_request();
  off.mutable_options()->set_cascade("off");
  v1::VerifyResponse res_off;
  ASSERT_TRUE(call_verify(*stub, off, &res_off).ok());
  ASSERT_EQ(res_off.verifications_size(), 11);
  for (const auto& v : res_off.verifications()) {
    EXPECT_EQ(v.coarse_stride(), 0) << v.index();
    EXPECT_EQ(v.accepted(), accepted_on.at(v.index())) << v.index();
  }
  ASSERT_GT(res.scene_glb().size(), 1000u);
  std::ofstream(dir / "scene.glb", std::ios::binary) << res.scene_glb();
  const CliRun val = validate_gltf((dir / "scene.glb").string());
  EXPECT_EQ(val.code, 0) << val.output;
  EXPECT_EQ(srv->stop(), 0);
  fs::remove_all(dir);
}

TEST(Service, ClientCommandsStreamScoreUploadModels) {
  const fs::path dir = temp_dir("svc_client_cmds");
  fs::create_directories(dir / "models");
  for (const auto& e : fs::directory_iterator(kDemo + "/models")) fs::copy_file(e.path(), dir / "models" / e.path().filename());
  auto srv = ServerProcess::start("--models " + (dir / "models").string() + " --backend gpu --access-log ''", dir, "cmds");
  ASSERT_TRUE(srv->serving()) << srv->log();
  const std::string client = std::string(HVS_CLI) + " client ";
  const std::string files = " --server " + srv->address() + " --dataset " + kDemo + " --hypotheses " + kDemo +
                            "/hypotheses.csv";
  // stream: 3 frames paced at 2 per second; each verified or reported skipped, never lost.
  const CliRun stream = run_command(client + "stream" + files + " --repeat 3 --fps 2");
  EXPECT_EQ(stream.code, 0) << stream.output;
  EXPECT_THAT(stream.output, HasSubstr("stream of 3 frame(s): "));
  EXPECT_THAT(stream.output, HasSubstr("frame 000001_000001_0 (#0): 4 accepted"));
  // score: every row of the file as ScorePose, with its own verdict.
  const CliRun score = run_command(client + "score" + files + " --search none");
  EXPECT_EQ(score.code, 0) << score.output;
  int accepted = 0, lines = 0;
  std::istringstream in(score.output);
  for (std::string l; std::getline(in, l);) {
    lines += l.find(" accepted ") != std::string::npos || l.find(" rejected ") != std::string::npos;
    accepted += l.find(" accepted ") != std::string::npos;
  }
  EXPECT_EQ(lines, 11) << score.output;
  EXPECT_GE(accepted, 4) << score.output;  // on their own evidence; the scene search later rejects duplicates
  // upload + models: a new model id from a file, listed with the file's SHA-256.
  const std::string glb = (dir / "obj_000007.glb").string();
  fs::copy_file(kDemo + "/models/obj_000004.glb", glb);
  const CliRun up = run_command(client + "upload --server " + srv->address() + " --model " + glb);
  EXPECT_EQ(up.code, 0) << up.output;
  EXPECT_THAT(up.output, HasSubstr("obj_000007: "));
  const CliRun models = run_command(client + "models --server " + srv->address());
  EXPECT_EQ(models.code, 0) << models.output;
  EXPECT_THAT(models.output, HasSubstr("obj_000007 glb"));
  EXPECT_THAT(models.output, HasSubstr(sha256_hex(read_text(glb))));
  const CliRun bad = run_command(client + "upload --server " + srv->address() + " --model " + kDemo + "/hypotheses.csv");
  EXPECT_EQ(bad.code, 2) << bad.output;
  EXPECT_THAT(bad.output, HasSubstr("INVALID_ARGUMENT"));
  EXPECT_EQ(srv->stop(), 0);
  fs::remove_all(dir);
}

// ---- bad requests: the right code, the field named, the server still serving -------------------------------

class ServiceBadRequests : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(temp_dir("svc_bad"));
    srv_ = ServerProcess::start("--models " + kDemo + "/models --backend cpu --max-hypotheses 16 --max-message-mb 4 "
                                "--max-pixels 400000",
                                *dir_, "bad")
               .release();
  }
  static void TearDownTestSuite() {
    EXPECT_EQ(srv_->stop(), 0) << srv_->log();
    delete srv_;
    fs::remove_all(*dir_);
    delete dir_;
  }
  void SetUp() override { ASSERT_TRUE(srv_->serving()) << srv_->log(); }

  /// Sends `req`, expects `code` with `field` in the message, then checks the server still verifies.
  void expect(const v1::VerifyRequest& req, grpc::StatusCode code, const std::string& field) {
    auto stub = stub_for(srv_->address());
    v1::VerifyResponse res;
    const grpc::Status st = call_verify(*stub, req, &res);
    EXPECT_EQ(st.error_code(), code) << st.error_message();
    EXPECT_THAT(st.error_message(), HasSubstr(field));
    v1::VerifyRequest good = base();
    v1::VerifyResponse ok;
    const grpc::Status after = call_verify(*stub, good, &ok);
    EXPECT_TRUE(after.ok()) << after.error_message();
    EXPECT_EQ(ok.verifications_size(), 1);
  }
  /// The demo frame with one hypothesis (line 2 of the demo CSV: a true pose).
  static v1::VerifyRequest base() {
    v1::VerifyRequest r = demo_request("none");
    auto keep = r.detections(1);
    r.clear_detections();
    *r.add_detections() = keep;
    return r;
  }
  static inline fs::path* dir_ = nullptr;
  static inline ServerProcess* srv_ = nullptr;
};

TEST_F(ServiceBadRequests, EmptyImage) {
  v1::VerifyRequest r = base();
  v1::Image* im = r.mutable_frame()->mutable_depth()->mutable_raw();
  im->set_width(0);
  im->set_height(0);
  im->clear_data();
  expect(r, grpc::INVALID_ARGUMENT, "frame.depth.raw: empty image");
}

TEST_F(ServiceBadRequests, DepthSizeDiffersFromCamera) {
  v1::VerifyRequest r = base();
  v1::Image* im = r.mutable_frame()->mutable_depth()->mutable_raw();
  im->set_width(320);
  im->set_height(240);
  im->set_step(320 * 4);
  im->set_data(std::string(320 * 240 * 4, '\0'));
  expect(r, grpc::INVALID_ARGUMENT, "frame.depth: image is 320x240 but camera_info says 640x480");
}

TEST_F(ServiceBadRequests, DataShorterThanTheImage) {
  v1::VerifyRequest r = base();
  r.mutable_frame()->mutable_depth()->mutable_raw()->mutable_data()->resize(1000);
  expect(r, grpc::INVALID_ARGUMENT, "frame.depth.raw.data");
}

TEST_F(ServiceBadRequests, UnknownEncoding) {
  v1::VerifyRequest r = base();
  r.mutable_frame()->mutable_depth()->mutable_raw()->set_encoding("bgr16");
  expect(r, grpc::INVALID_ARGUMENT, "frame.depth.raw.encoding: unknown depth encoding 'bgr16'");
  v1::VerifyRequest c = base();
  c.mutable_frame()->mutable_color()->mutable_compressed()->set_format("webp");
  expect(c, grpc::INVALID_ARGUMENT, "frame.color.compressed.format");
}

TEST_F(ServiceBadRequests, NanPose) {
  v1::VerifyRequest r = base();
  r.mutable_detections(0)->mutable_results(0)->mutable_transform()->set_t(1, std::nan(""));
  expect(r, grpc::INVALID_ARGUMENT, "detections[0].results[0].transform.t: contains a non-finite value");
  v1::VerifyRequest q = base();  // the ROS pose form, without the hvs transform
  q.mutable_detections(0)->mutable_results(0)->clear_transform();
  q.mutable_detections(0)->mutable_results(0)->mutable_pose()->mutable_pose()->mutable_orientation()->set_w(
      std::nan(""));
  expect(q, grpc::INVALID_ARGUMENT, "detections[0].results[0].pose.pose.orientation");
}

TEST_F(ServiceBadRequests, NonOrthonormalRotationAndNonUnitQuaternion) {
  v1::VerifyRequest r = base();
  auto* t = r.mutable_detections(0)->mutable_results(0)->mutable_transform();
  for (int i = 0; i < 3; ++i) t->set_r(i, t->r(i) * 1.2);
  expect(r, grpc::INVALID_ARGUMENT, "detections[0].results[0].transform.r: rotation is not orthonormal");
  v1::VerifyRequest q = base();
  q.mutable_detections(0)->mutable_results(0)->clear_transform();
  auto* o = q.mutable_detections(0)->mutable_results(0)->mutable_pose()->mutable_pose()->mutable_orientation();
  o->set_x(0), o->set_y(0), o->set_z(0), o->set_w(0);
  expect(q, grpc::INVALID_ARGUMENT, "detections[0].results[0].pose.pose.orientation: not a unit quaternion");
}

TEST_F(ServiceBadRequests, UnknownModel) {
  v1::VerifyRequest r = base();
  r.mutable_detections(0)->mutable_results(0)->mutable_hypothesis()->set_class_id("obj_000099");
  expect(r, grpc::NOT_FOUND, "detections[0].results[0].hypothesis.class_id: unknown model obj_000099");
  v1::VerifyRequest s = base();
  s.mutable_detections(0)->mutable_results(0)->mutable_hypothesis()->set_class_id("can");
  expect(s, grpc::INVALID_ARGUMENT, "detections[0].results[0].hypothesis.class_id: 'can' is not a model id");
}

TEST_F(ServiceBadRequests, TooManyHypothesesAndNone) {
  v1::VerifyRequest r = base();
  for (int i = 0; i < 16; ++i) *r.add_detections() = r.detections(0);
  expect(r, grpc::RESOURCE_EXHAUSTED, "detections: 17 hypotheses exceed the limit of 16");
  v1::VerifyRequest e = base();
  e.clear_detections();
  expect(e, grpc::INVALID_ARGUMENT, "detections: no hypotheses");
}

TEST_F(ServiceBadRequests, TooManyPixelsAndOversizedMessage) {
  v1::VerifyRequest r = base();  // 640 x 480 = 307,200 px fits 400,000; 800 x 600 does not
  v1::CameraInfo* ci = r.mutable_frame()->mutable_camera_info();
  ci->set_width(800), ci->set_height(600);
  expect(r, grpc::RESOURCE_EXHAUSTED, "frame.camera_info: 800x600 exceeds the limit of 400000 px");
  v1::VerifyRequest big = base();  // 5 MiB of colour bytes > the 4 MiB receive limit
  big.mutable_frame()->mutable_color()->mutable_raw()->set_data(std::string(5 << 20, '\1'));
  expect(big, grpc::RESOURCE_EXHAUSTED, "larger than max");
}

TEST_F(ServiceBadRequests, BadOptionsAndCamera) {
  v1::VerifyRequest r = base();
  r.mutable_options()->set_search("simulated_annealing");
  expect(r, grpc::INVALID_ARGUMENT, "options.search: unknown search");
  v1::VerifyRequest c = base();
  c.mutable_options()->set_cascade("sometimes");
  expect(c, grpc::INVALID_ARGUMENT, "options.cascade: unknown value 'sometimes' (on or off)");
  v1::VerifyRequest k = base();
  k.mutable_frame()->mutable_camera_info()->set_k(1, 3.0);
  expect(k, grpc::INVALID_ARGUMENT, "frame.camera_info.k: must be [fx 0 cx; 0 fy cy; 0 0 1]");
  v1::VerifyRequest d = base();
  d.mutable_frame()->mutable_camera_info()->set_d(0, 0.1);
  expect(d, grpc::INVALID_ARGUMENT, "frame.camera_info.d: non-zero distortion");
  v1::VerifyRequest png = base();
  png.mutable_frame()->mutable_depth()->mutable_compressed()->set_format("png");
  png.mutable_frame()->mutable_depth()->mutable_compressed()->set_data("\x89PNG\r\n\x1a\n garbage");
  expect(png, grpc::INVALID_ARGUMENT, "frame.depth.compressed.data");
}

// ---- streaming ----------------------------------------------------------------------------------------------

TEST(ServiceStream, HundredFramesInOrderNoneLost) {
  const fs::path dir = temp_dir("svc_stream");
  auto srv = ServerProcess::start("--models " + kDemo + "/models --backend gpu --access-log ''", dir, "stream");
  ASSERT_TRUE(srv->serving()) << srv->log();
  auto stub = stub_for(srv->address());
  v1::VerifyRequest frame = demo_request("none");
  // (a) A site that waits for each result: every frame verified, in order, nothing skipped.
  {
    grpc::ClientContext ctx;
    auto s = stub->VerifyStream(&ctx);
    for (int i = 0; i < 100; ++i) {
      frame.mutable_frame()->mutable_header()->set_frame_id("f" + std::to_string(i));
      ASSERT_TRUE(s->Write(frame));
      v1::StreamResult r;
      ASSERT_TRUE(s->Read(&r));
      EXPECT_EQ(r.frame_id(), "f" + std::to_string(i));
      EXPECT_EQ(r.sequence(), static_cast<uint64_t>(i));
      EXPECT_EQ(r.skipped_frame_ids_size(), 0);
      EXPECT_EQ(r.error_code(), 0) << r.error_message();
      EXPECT_EQ(r.response().verifications_size(), 11);
    }
    s->WritesDone();
    v1::StreamResult extra;
    EXPECT_FALSE(s->Read(&extra));
    const grpc::Status st = s->Finish();
    EXPECT_TRUE(st.ok()) << st.error_message();
  }
  // (b) A site faster than the server (scene search, frames sent back to back): the server skips frames and
  // reports them; every frame is either verified or reported, once, in order; the last one is verified.
  {
    v1::VerifyRequest slow = demo_request("exhaustive");
    grpc::ClientContext ctx;
    auto s = stub->VerifyStream(&ctx);
    std::thread writer([&] {
      for (int i = 0; i < 100; ++i) {
        slow.mutable_frame()->mutable_header()->set_frame_id("g" + std::to_string(i));
        if (!s->Write(slow)) break;
      }
      s->WritesDone();
    });
    std::vector<std::string> seen;
    int verified = 0, skipped = 0;
    uint64_t last_seq = 0;
    v1::StreamResult r;
    while (s->Read(&r)) {
      for (const auto& id : r.skipped_frame_ids()) seen.push_back(id), ++skipped;
      seen.push_back(r.frame_id());
      ++verified;
      EXPECT_TRUE(verified == 1 || r.sequence() > last_seq);
      last_seq = r.sequence();
      EXPECT_EQ(r.error_code(), 0) << r.error_message();
    }
    writer.join();
    EXPECT_TRUE(s->Finish().ok());
    ASSERT_EQ(seen.size(), 100u);
    for (int i = 0; i < 100; ++i) EXPECT_EQ(seen[i], "g" + std::to_string(i));
    EXPECT_GT(skipped, 0);
    EXPECT_EQ(last_seq, 99u);
    std::printf("fast site: %d verified, %d skipped\n", verified, skipped);
  }
  EXPECT_EQ(srv->stop(), 0);
  fs::remove_all(dir);
}

// ---- laser scans against a known world --------------------------------------------------------------------

TEST(ServiceScan, FiftyScansLabelledAndNewObjectsFound) {
  const fs::path dir = temp_dir("svc_scan");
  fs::create_directories(dir / "models");
  auto srv = ServerProcess::start("--models " + (dir / "models").string() + " --backend cpu --access-log ''", dir,
                                  "scan");
  ASSERT_TRUE(srv->serving()) << srv->log();
  auto stub = stub_for(srv->address());
  // The world arrives by upload, as a site would send it.
  const Box room{{0, 0, 0}, {10, 8, 3}};
  const std::string ply = room_ply(room);
  {
    grpc::ClientContext ctx;
    v1::ModelInfo info;
    auto w = stub->UploadModel(&ctx, &info);
    v1::ModelChunk c;
    c.mutable_header()->set_class_id("900");
    c.mutable_header()->set_format("ply");
    c.mutable_header()->set_total_bytes(ply.size());
    c.mutable_header()->set_sha256(sha256_hex(ply));
    ASSERT_TRUE(w->Write(c));
    v1::ModelChunk d;
    d.set_data(ply);
    ASSERT_TRUE(w->Write(d));
    w->WritesDone();
    const grpc::Status st = w->Finish();
    ASSERT_TRUE(st.ok()) << st.error_message();
    EXPECT_EQ(info.triangles(), 12u);
    EXPECT_EQ(info.sha256(), sha256_hex(ply));
  }
  // Two new objects on the floor, not in the world model.
  const std::vector<Box> objects = {{{3.0, 2.0, 0.0}, {3.6, 2.5, 0.8}}, {{6.5, 5.0, 0.0}, {7.0, 5.4, 1.2}}};
  grpc::ClientContext ctx;
  auto s = stub->ScanStream(&ctx);
  const int kScans = 50, kAz = 360, kEl = 90;  // 32,400 rays per scan
  std::vector<std::vector<int>> truth(kScans);
  std::thread writer([&] {
    for (int k = 0; k < kScans; ++k) {
      const Eigen::Vector3d sensor(1.5 + 0.12 * k, 4.0 + 0.5 * std::sin(0.2 * k), 0.5);
      std::vector<int> on_box;
      const std::vector<Eigen::Vector3f> pts = cast_scan(sensor, room, objects, kAz, kEl, &on_box);
      // A point on an object counts as new when it is clear of the floor (the threshold is 5 cm).
      for (size_t i = 0; i < pts.size(); ++i) truth[k].push_back(on_box[i] ? (pts[i].z() > 0.06f ? 1 : -1) : 0);
      v1::ScanRequest r;
      r.set_scan_id("scan" + std::to_string(k));
      if (k == 0) r.set_world_class_id("900");
      to_proto(pts, r.mutable_cloud());
      to_proto(Pose{Eigen::Matrix3d::Identity(), sensor}, r.mutable_sensor_pose());
      r.set_cluster_tolerance_m(0.3);
      r.set_min_cluster_points(20);
      if (!s->Write(r)) break;
    }
    s->WritesDone();
  });
  int responses = 0;
  int cluster_hist[5] = {0, 0, 0, 0, 0};
  v1::ScanResponse res;
  while (s->Read(&res)) {
    const int k = responses++;
    ASSERT_EQ(res.error_code(), 0) << res.error_message();
    ASSERT_EQ(res.labels().size(), static_cast<size_t>(kAz * kEl));
    EXPECT_EQ(res.scan_id(), "scan" + std::to_string(k));
    int wrong = 0, new_truth = 0;
    for (size_t i = 0; i < res.labels().size(); ++i) {
      const int want = truth[k][i];
      if (want < 0) continue;  // object points within 6 cm of the floor may go either way
      new_truth += want;
      wrong += (res.labels()[i] == 1) != (want == 1);
    }
    EXPECT_EQ(wrong, 0) << "scan " << k;
    EXPECT_GT(new_truth, 100);
    // Every cluster lies on one of the objects (one object may show as two clusters where the other hides
    // its middle), and each object is found in every scan.
    std::vector<int> found(objects.size(), 0);
    for (const v1::PointCluster& c : res.clusters()) {
      const Eigen::Vector3d m(c.centroid().x(), c.centroid().y(), c.centroid().z());
      int on = -1;
      for (size_t b = 0; b < objects.size(); ++b)
        if ((m.array() >= objects[b].lo.array() - 0.05).all() && (m.array() <= objects[b].hi.array() + 0.05).all())
          on = static_cast<int>(b);
      EXPECT_GE(on, 0) << "scan " << k << ": a cluster at " << m.transpose() << " is on no object";
      if (on >= 0) ++found[on];
    }
    EXPECT_GE(found[0], 1) << "scan " << k;
    EXPECT_GE(found[1], 1) << "scan " << k;
    ++cluster_hist[std::min<int>(res.clusters_size(), 4)];
  }
  writer.join();
  EXPECT_TRUE(s->Finish().ok());
  EXPECT_EQ(responses, kScans);
  std::printf("scans with 2 / 3 / 4+ clusters: %d / %d / %d\n", cluster_hist[2], cluster_hist[3], cluster_hist[4]);
  EXPECT_EQ(srv->stop(), 0) << srv->log();
  fs::remove_all(dir);
}

}  // namespace
}  // namespace hvs::test
