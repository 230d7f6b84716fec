// `hvs serve` end to end on loopback, the operations side: token and TLS, three servers with one killed
// halfway, drain on SIGTERM, Prometheus metrics, the access log and model upload. Every server here is a real
// `hvs serve` process (the request side is in test_service.cpp; both build the test_service executable).
#include <sys/socket.h>
#include <sys/stat.h>
#include <netinet/in.h>
#include <arpa/inet.h>

#include <atomic>
#include <cmath>
#include <csignal>
#include <thread>

#include "server/model_store.hpp"
#include "tests/server/service_fixture.hpp"

namespace hvs::test {
namespace {

using ::testing::HasSubstr;
using namespace hvs::server;

// ---- security -------------------------------------------------------------------------------------------------

TEST(ServiceSecurity, UploadedModelsMustBeSelfContained) {
  // Issue 16: an uploaded model whose buffer uri named a server file was accepted and stored, its vertices the
  // bytes of /etc/passwd. Now every external reference is INVALID_ARGUMENT naming the field, nothing is stored,
  // no message names a server path, and the server goes on serving.
  const fs::path dir = temp_dir("svc_upload_uri");
  fs::create_directories(dir / "models");
  for (const auto& e : fs::directory_iterator(kDemo + "/models")) fs::copy_file(e.path(), dir / "models" / e.path().filename());
  auto srv = ServerProcess::start("--models " + (dir / "models").string() + " --backend cpu --access-log ''", dir, "uri");
  ASSERT_TRUE(srv->serving()) << srv->log();
  auto stub = stub_for(srv->address());
  const std::vector<std::string> files_before = folder_digest(dir / "models");
  v1::ListModelsResponse before;
  ASSERT_TRUE(call_list(*stub, &before).ok());
  const size_t passwd = fs::file_size("/etc/passwd");
  const std::string models = fs::canonical(dir / "models").string();
  auto expect_refused = [&](const std::string& format, const std::string& bytes, const std::string& field) {
    v1::ModelInfo info;
    const grpc::Status st = upload_model(*stub, "77", format, bytes, &info);
    EXPECT_EQ(st.error_code(), grpc::INVALID_ARGUMENT) << st.error_message();
    EXPECT_THAT(st.error_message(), HasSubstr(field)) << st.error_message();
    EXPECT_THAT(st.error_message(), HasSubstr("self-contained")) << st.error_message();
    for (const std::string& server_path : {std::string("/etc"), std::string("passwd"), models, dir.string()})
      EXPECT_THAT(st.error_message(), ::testing::Not(HasSubstr(server_path))) << st.error_message();
  };
  for (const std::string& uri : {std::string("../../../../../../etc/passwd"), std::string("/etc/passwd"),
                                 std::string("%2e%2e/%2e%2e/%2e%2e/%2e%2e/%2e%2e/%2e%2e/etc/passwd"),
                                 std::string("file:///etc/passwd"), std::string("obj_000001.glb")})
    for (size_t length : {passwd, size_t{36}}) expect_refused("glb", glb_with_external_buffer(uri, length), "buffers[0].uri");
  // A PLY whose texture is a file of the server's.
  expect_refused("ply",
                 "ply\nformat ascii 1.0\ncomment TextureFile ../../../../../../etc/passwd\nelement vertex 3\n"
                 "property float x\nproperty float y\nproperty float z\nproperty float s\nproperty float t\n"
                 "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
                 "0 0 0 0 0\n10 0 0 1 0\n0 10 0 0 1\n3 0 1 2\n",
                 "TextureFile");
  // The command a user runs, with the file on the client's disk.
  const std::string evil = (dir / "evil.glb").string();
  std::ofstream(evil, std::ios::binary) << glb_with_external_buffer("../../../../../../etc/passwd", passwd);
  const CliRun cli = run_command(std::string(HVS_CLI) + " client upload --server " + srv->address() + " --model " +
                                 evil + " --class-id 77");
  EXPECT_EQ(cli.code, 2) << cli.output;
  EXPECT_THAT(cli.output, HasSubstr("INVALID_ARGUMENT"));
  EXPECT_THAT(cli.output, HasSubstr("buffers[0].uri: names an external file"));
  // Nothing stored, nothing listed, and the server still verifies.
  EXPECT_EQ(folder_digest(dir / "models"), files_before);
  v1::ListModelsResponse after;
  ASSERT_TRUE(call_list(*stub, &after).ok());
  EXPECT_EQ(after.DebugString(), before.DebugString());
  v1::VerifyResponse res;
  ASSERT_TRUE(call_verify(*stub, demo_request("none"), &res).ok());
  EXPECT_EQ(res.verifications_size(), 11);
  EXPECT_EQ(srv->stop(), 0) << srv->log();
  fs::remove_all(dir);
}

TEST(ServiceSecurity, ModelsFolderFilesThatNameFilesOutsideItAreSkippedAndTheOthersLoad) {
  // A models folder on disk: a .gltf may use files beside it, never ../secret.bin, /etc/passwd, a symlink out of
  // the folder or a FIFO (which would block the server's start). Each is skipped with a clear message.
  const fs::path dir = temp_dir("svc_models_uri");
  fs::create_directories(dir / "models");
  for (const auto& e : fs::directory_iterator(kDemo + "/models")) fs::copy_file(e.path(), dir / "models" / e.path().filename());
  const std::string box = std::string(HVS_SHARED_DATA) + "/gltf_samples/BoxTextured/glTF/";
  const std::string gltf = read_text(box + "BoxTextured.gltf");
  for (const char* f : {"BoxTextured0.bin", "CesiumLogoFlat.png"}) {
    fs::copy_file(box + f, dir / "models" / f);
    fs::copy_file(box + f, dir / f);  // the same files outside the folder: a refusal is the rule's, not a missing file
  }
  auto with_buffer = [&](const std::string& name, const std::string& uri) {
    std::string text = gltf;
    const std::string from = "\"BoxTextured0.bin\"";
    text.replace(text.find(from), from.size(), "\"" + uri + "\"");
    std::ofstream(dir / "models" / name) << text;
  };
  with_buffer("obj_000010.gltf", "BoxTextured0.bin");  // beside it: loads
  with_buffer("obj_000011.gltf", "../BoxTextured0.bin");
  with_buffer("obj_000012.gltf", fs::canonical(dir).string() + "/BoxTextured0.bin");
  with_buffer("obj_000013.gltf", "/etc/passwd");
  fs::create_symlink(dir / "BoxTextured0.bin", dir / "models" / "out.bin");
  with_buffer("obj_000014.gltf", "out.bin");
  ASSERT_EQ(::mkfifo((dir / "models" / "fifo.bin").c_str(), 0600), 0);
  with_buffer("obj_000015.gltf", "fifo.bin");
  auto store = ModelStore::open((dir / "models").string());
  ASSERT_TRUE(store.ok()) << store.message();
  std::vector<int> ids;
  for (const auto& [id, m] : (*store)->current()->models) ids.push_back(id);
  EXPECT_EQ(ids, (std::vector<int>{1, 2, 3, 4, 10}));
  const std::vector<std::string>& errors = (*store)->load_errors();
  ASSERT_EQ(errors.size(), 5u);
  EXPECT_THAT(errors[0], HasSubstr("obj_000011.gltf: buffers[0].uri: '../BoxTextured0.bin' leads out of the model's folder"));
  EXPECT_THAT(errors[1], HasSubstr("obj_000012.gltf: buffers[0].uri: '" + fs::canonical(dir).string() +
                                   "/BoxTextured0.bin' is an absolute path"));
  EXPECT_THAT(errors[2], HasSubstr("obj_000013.gltf: buffers[0].uri: '/etc/passwd' is an absolute path"));
  EXPECT_THAT(errors[3], HasSubstr("obj_000014.gltf: buffers[0].uri: 'out.bin' leads out of the model's folder "
                                   "(through a symbolic link)"));
  EXPECT_THAT(errors[4], HasSubstr("obj_000015.gltf: buffers[0].uri: 'fifo.bin' is not a regular file"));
  // `hvs serve` on the same folder starts, says which were skipped, and serves the others.
  auto srv = ServerProcess::start("--models " + (dir / "models").string() + " --backend cpu --access-log ''", dir, "muri");
  ASSERT_TRUE(srv->serving()) << srv->log();
  v1::ListModelsResponse list;
  ASSERT_TRUE(call_list(*stub_for(srv->address()), &list).ok());
  EXPECT_EQ(list.models_size(), 5);
  EXPECT_EQ(srv->stop(), 0) << srv->log();
  EXPECT_THAT(srv->log(), HasSubstr("model skipped: " + (dir / "models").string() + "/obj_000011.gltf: buffers[0].uri"));
  fs::remove_all(dir);
}

TEST(ServiceSecurity, TokenAndTls) {
  const fs::path dir = temp_dir("svc_sec");
  const std::string cert = (dir / "cert.pem").string(), key = (dir / "key.pem").string();
  const CliRun gen = run_command("openssl req -x509 -newkey rsa:2048 -nodes -days 1 -subj /CN=localhost -addext "
                                 "'subjectAltName=DNS:localhost,IP:127.0.0.1' -keyout " + key + " -out " + cert);
  ASSERT_EQ(gen.code, 0) << gen.output;
  std::ofstream(dir / "token") << "s3cret-token-123\n";
  const std::string models = " --models " + kDemo + "/models --backend cpu --token-file " + (dir / "token").string();
  // Plaintext with a token.
  auto plain = ServerProcess::start(models, dir, "plain");
  ASSERT_TRUE(plain->serving()) << plain->log();
  v1::ListModelsResponse lm;
  EXPECT_EQ(call_list(*stub_for(plain->address()), &lm).error_code(), grpc::UNAUTHENTICATED);
  ChannelOptions wrong;
  wrong.token = "s3cret-token-124";
  EXPECT_EQ(call_list(*stub_for(plain->address(), wrong), &lm, wrong).error_code(), grpc::UNAUTHENTICATED);
  ChannelOptions right;
  right.token = "s3cret-token-123";
  EXPECT_TRUE(call_list(*stub_for(plain->address(), right), &lm, right).ok());
  EXPECT_EQ(lm.models_size(), 4);
  v1::VerifyResponse vr;  // every method, not only ListModels
  EXPECT_EQ(call_verify(*stub_for(plain->address()), demo_request("none"), &vr).error_code(), grpc::UNAUTHENTICATED);
  EXPECT_EQ(plain->stop(), 0);
  // TLS with a token.
  auto tls = ServerProcess::start(models + " --tls-cert " + cert + " --tls-key " + key, dir, "tls");
  ASSERT_TRUE(tls->serving()) << tls->log();
  ChannelOptions secure = right;
  secure.tls_ca_pem = read_text(cert);
  auto s1 = stub_for(tls->address(), secure);
  lm.Clear();
  const grpc::Status ok = call_list(*s1, &lm, secure);
  EXPECT_TRUE(ok.ok()) << ok.error_message();
  EXPECT_EQ(lm.models_size(), 4);
  v1::VerifyResponse res;
  EXPECT_TRUE(call_verify(*s1, demo_request("none"), &res, 120, secure).ok());
  ChannelOptions secure_no_token;
  secure_no_token.tls_ca_pem = secure.tls_ca_pem;
  EXPECT_EQ(call_list(*stub_for(tls->address(), secure_no_token), &lm, secure_no_token).error_code(),
            grpc::UNAUTHENTICATED);
  // Plaintext to the TLS server fails.
  const grpc::Status pt = call_list(*stub_for(tls->address(), right), &lm, right);
  EXPECT_FALSE(pt.ok());
  EXPECT_EQ(pt.error_code(), grpc::UNAVAILABLE) << pt.error_message();
  EXPECT_EQ(tls->stop(), 0) << tls->log();
  fs::remove_all(dir);
}

// ---- scale-out: three servers, one killed halfway -----------------------------------------------------------

TEST(ServiceScaleOut, TwoThousandRequestsOverThreeServersOneKilled) {
  const fs::path dir = temp_dir("svc_scale");
  std::vector<std::unique_ptr<ServerProcess>> servers;
  for (int i = 0; i < 3; ++i) {
    servers.push_back(ServerProcess::start("--models " + kDemo + "/models --backend cpu --access-log " +
                                               (dir / ("access" + std::to_string(i) + ".log")).string(),
                                           dir, "s" + std::to_string(i)));
    ASSERT_TRUE(servers.back()->serving()) << servers.back()->log();
  }
  ChannelOptions o;
  o.target = "ipv4:" + servers[0]->address() + "," + servers[1]->address() + "," + servers[2]->address();
  auto channel = make_channel(o);
  // A small frame (the demo at a quarter of the size: 160 x 120) so that 2,000 calls stay quick.
  v1::ScorePoseRequest req;
  {
    auto ds = open_bop_dataset(kDemo);
    ASSERT_TRUE(ds.ok());
    auto frame = load_bop_frame(*ds, 1, 1);
    ASSERT_TRUE(frame.ok());
    Frame small;
    small.camera = Camera{frame->camera.fx / 4, frame->camera.fy / 4, (frame->camera.cx - 1.5) / 4,
                          (frame->camera.cy - 1.5) / 4, 160, 120};
    small.depth = DepthImage(160, 120);
    for (int v = 0; v < 120; ++v)
      for (int u = 0; u < 160; ++u) small.depth.at(u, v) = frame->depth.at(4 * u + 1, 4 * v + 1);
    ASSERT_TRUE(to_proto(small, "small", {}, req.mutable_frame()).ok());
    auto rows = read_bop_results(kDemo + "/hypotheses.csv");
    ASSERT_TRUE(rows.ok());
    req.set_class_id(std::to_string(rows->rows[1].hypothesis.model_id));
    to_proto(rows->rows[1].hypothesis.T_cam_model, req.mutable_transform());
  }
  constexpr int kTotal = 2000, kThreads = 8;
  std::atomic<int> next{0}, ok{0}, failed{0}, retried{0};
  std::atomic<bool> killed{false};
  std::mutex err_mutex;
  std::string first_error;
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t)
    threads.emplace_back([&] {
      auto stub = v1::HypothesisVerifier::NewStub(channel);
      for (int i = next++; i < kTotal; i = next++) {
        if (i == kTotal / 2 && !killed.exchange(true)) servers[1]->stop(SIGKILL, 10);
        grpc::Status st;
        for (int attempt = 0; attempt < 6; ++attempt) {  // what `hvs client` does beyond gRPC's retries
          grpc::ClientContext ctx;
          prepare_context(ctx, o, 30, "r" + std::to_string(i));
          v1::ScorePoseResponse res;
          st = stub->ScorePose(&ctx, req, &res);
          if (st.ok() && res.verification().cues().rendered_px() == 0) st = grpc::Status(grpc::INTERNAL, "empty");
          if (st.error_code() != grpc::UNAVAILABLE) break;
          ++retried;
          std::this_thread::sleep_for(std::chrono::milliseconds(50 << attempt));
        }
        if (st.ok()) {
          ++ok;
        } else {
          ++failed;
          std::lock_guard lock(err_mutex);
          if (first_error.empty()) first_error = st.error_message();
        }
      }
    });
  for (auto& t : threads) t.join();
  EXPECT_EQ(ok, kTotal) << first_error;
  EXPECT_EQ(failed, 0) << first_error;
  // Every server took a share; the survivors answered the second half.
  std::vector<int> lines;
  for (int i = 0; i < 3; ++i) {
    std::ifstream in(dir / ("access" + std::to_string(i) + ".log"));
    int n = 0;
    std::string l;
    while (std::getline(in, l)) n += l.find("\"ScorePose\"") != std::string::npos;
    lines.push_back(n);
  }
  std::printf("served: %d %d %d (server 1 killed after request %d), %d application-level retries\n", lines[0],
              lines[1], lines[2], kTotal / 2, retried.load());
  EXPECT_GT(lines[1], 0);
  EXPECT_GT(lines[0] + lines[2], kTotal / 2);
  EXPECT_EQ(servers[0]->stop(), 0);
  EXPECT_EQ(servers[2]->stop(), 0);
  fs::remove_all(dir);
}

// ---- drain ---------------------------------------------------------------------------------------------------

TEST(ServiceDrain, SigtermFinishesInFlightRefusesNewExitsZero) {
  const fs::path dir = temp_dir("svc_drain");
  auto srv = ServerProcess::start("--models " + kDemo + "/models --backend gpu --access-log ''", dir, "drain");
  ASSERT_TRUE(srv->serving()) << srv->log();
  const std::string address = srv->address();
  v1::VerifyRequest req = demo_request("exhaustive");
  constexpr int kCalls = 6;
  std::atomic<int> ok{0}, started{0};
  std::vector<std::thread> calls;
  auto shared = stub_for(address);  // connected before the calls start
  v1::ListModelsResponse lm;
  ASSERT_TRUE(call_list(*shared, &lm).ok());
  for (int i = 0; i < kCalls; ++i)
    calls.emplace_back([&] {
      v1::VerifyResponse res;
      ++started;
      const grpc::Status st = call_verify(*shared, req, &res);
      if (st.ok() && res.verifications_size() == 11) ++ok;
      else std::printf("in-flight call: %d %s\n", st.error_code(), st.error_message().c_str());
    });
  while (started < kCalls) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // all sent, most still queued for the device
  kill(srv->pid(), SIGTERM);
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  v1::VerifyResponse late;
  const grpc::Status refused = call_verify(*stub_for(address), req, &late, 10);
  for (auto& t : calls) t.join();
  EXPECT_EQ(ok, kCalls);
  EXPECT_FALSE(refused.ok());
  EXPECT_EQ(refused.error_code(), grpc::UNAVAILABLE) << refused.error_message();
  EXPECT_EQ(srv->stop(SIGTERM), 0) << srv->log();
  EXPECT_THAT(srv->log(), HasSubstr("draining"));
  fs::remove_all(dir);
}

// ---- metrics, models ----------------------------------------------------------------------------------------

TEST(ServiceMetricsAndModels, PrometheusCountsAndUploadReplacesAModel) {
  const fs::path dir = temp_dir("svc_metrics");
  fs::create_directories(dir / "models");
  for (const auto& e : fs::directory_iterator(kDemo + "/models")) fs::copy_file(e.path(), dir / "models" / e.path().filename());
  // The metrics port: pick a free one by binding port 0 first.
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
  auto srv = ServerProcess::start("--models " + (dir / "models").string() + " --backend cpu --metrics 127.0.0.1:" +
                                      std::to_string(mport) + " --access-log " + (dir / "access.log").string(),
                                  dir, "metrics");
  ASSERT_TRUE(srv->serving()) << srv->log();
  auto stub = stub_for(srv->address());
  v1::VerifyResponse res;
  ASSERT_TRUE(call_verify(*stub, demo_request("none"), &res).ok());
  v1::VerifyRequest bad = demo_request("none");
  bad.mutable_detections(0)->mutable_results(0)->mutable_hypothesis()->set_class_id("77");
  EXPECT_EQ(call_verify(*stub, bad, &res).error_code(), grpc::NOT_FOUND);
  const std::string m = http_get(mport, "/metrics");
  EXPECT_THAT(m, HasSubstr("HTTP/1.1 200"));
  EXPECT_THAT(m, HasSubstr("text/plain; version=0.0.4"));
  EXPECT_THAT(m, HasSubstr("hvs_rpc_requests_total{code=\"OK\",method=\"Verify\"} 1"));
  EXPECT_THAT(m, HasSubstr("hvs_rpc_requests_total{code=\"NOT_FOUND\",method=\"Verify\"} 1"));
  EXPECT_THAT(m, HasSubstr("hvs_rpc_latency_seconds_count{method=\"Verify\"} 2"));
  EXPECT_THAT(m, HasSubstr("hvs_batch_hypotheses_count 1"));
  EXPECT_THAT(m, HasSubstr("hvs_queue_depth 0"));
  EXPECT_THAT(m, HasSubstr("hvs_models 4"));
  EXPECT_THAT(http_get(mport, "/nothing"), HasSubstr("404"));
  // The access log: one JSON line per RPC.
  {
    std::ifstream in(dir / "access.log");
    std::string l;
    int n = 0;
    while (std::getline(in, l)) {
      ++n;
      EXPECT_EQ(l.front(), '{');
      EXPECT_THAT(l, HasSubstr("\"method\":\"Verify\""));
    }
    EXPECT_EQ(n, 2);
  }
  // Upload: a malformed file is refused and changes nothing; a good one replaces obj 2 (as obj 3's mesh).
  v1::ListModelsResponse before;
  ASSERT_TRUE(call_list(*stub, &before).ok());
  auto upload = [&](const std::string& id, const std::string& format, const std::string& bytes, v1::ModelInfo* info) {
    grpc::ClientContext ctx;
    auto w = stub->UploadModel(&ctx, info);
    v1::ModelChunk c;
    c.mutable_header()->set_class_id(id);
    c.mutable_header()->set_format(format);
    c.mutable_header()->set_total_bytes(bytes.size());
    w->Write(c);
    for (size_t off = 0; off < bytes.size(); off += 65536) {
      v1::ModelChunk d;
      d.set_data(bytes.substr(off, 65536));
      w->Write(d);
    }
    w->WritesDone();
    return w->Finish();
  };
  v1::ModelInfo info;
  const grpc::Status broken = upload("2", "glb", "glTF\x02\0\0\0 this is not a glb", &info);
  EXPECT_EQ(broken.error_code(), grpc::INVALID_ARGUMENT);
  EXPECT_THAT(broken.error_message(), HasSubstr("data:"));
  v1::ListModelsResponse same;
  ASSERT_TRUE(call_list(*stub, &same).ok());
  EXPECT_EQ(same.DebugString(), before.DebugString());
  const std::string glb3 = read_text(kDemo + "/models/obj_000003.glb");
  ASSERT_TRUE(upload("obj_000002", "glb", glb3, &info).ok());
  EXPECT_EQ(info.sha256(), sha256_hex(glb3));
  v1::ListModelsResponse after;
  ASSERT_TRUE(call_list(*stub, &after).ok());
  ASSERT_EQ(after.models_size(), 4);
  EXPECT_EQ(after.models(1).class_id(), "obj_000002");
  EXPECT_EQ(after.models(1).sha256(), sha256_hex(glb3));
  EXPECT_EQ(after.models(2).sha256(), sha256_hex(glb3));
  EXPECT_EQ(sha256_hex(read_text(dir / "models" / "obj_000002.glb")), sha256_hex(glb3));
  // Verification uses the new set right away (the engine is rebuilt for it).
  ASSERT_TRUE(call_verify(*stub, demo_request("none"), &res).ok());
  EXPECT_EQ(res.verifications_size(), 11);
  EXPECT_EQ(srv->stop(), 0) << srv->log();
  fs::remove_all(dir);
}

}  // namespace
}  // namespace hvs::test
