// Fault and soak tests of `hvs serve` (HARDENING.md "Server"): a client that leaves mid-stream, deadlines
// shorter than the work, a flood beyond the queue, a device that does not exist, model files that change or
// vanish on disk while served, and a short soak (16 clients, 0 errors, resident memory bounded).
#include <atomic>
#include <thread>

#include "server/model_store.hpp"
#include "tests/server/service_fixture.hpp"

namespace hvs::test {
namespace {

using ::testing::HasSubstr;
using namespace hvs::server;

long rss_kb(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("VmRSS:", 0) == 0) return std::stol(line.substr(6));
  return -1;
}

int count_lines_with(const fs::path& log, const std::string& what) {
  std::ifstream in(log);
  std::string l;
  int n = 0;
  while (std::getline(in, l)) n += l.find(what) != std::string::npos;
  return n;
}

TEST(ServerFaults, ClientLeavesMidStreamAndTheServerGoesOn) {
  const fs::path dir = temp_dir("fault_leave");
  auto srv = ServerProcess::start("--models " + kDemo + "/models --backend gpu --access-log " +
                                      (dir / "access.log").string(), dir, "leave");
  ASSERT_TRUE(srv->serving()) << srv->log();
  auto stub = stub_for(srv->address());
  v1::VerifyRequest frame = demo_request("exhaustive");
  {
    grpc::ClientContext ctx;
    auto s = stub->VerifyStream(&ctx);
    for (int i = 0; i < 5; ++i) ASSERT_TRUE(s->Write(frame));
    v1::StreamResult r;
    ASSERT_TRUE(s->Read(&r));  // one result, then the site goes away with frames still pending
    ctx.TryCancel();
    (void)s->Finish();
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  v1::VerifyResponse res;
  const grpc::Status st = call_verify(*stub, demo_request("none"), &res);
  EXPECT_TRUE(st.ok()) << st.error_message();
  EXPECT_EQ(res.verifications_size(), 11);
  EXPECT_EQ(srv->stop(), 0) << srv->log();
  EXPECT_EQ(count_lines_with(dir / "access.log", "\"method\":\"VerifyStream\""), 1);
  EXPECT_EQ(count_lines_with(dir / "access.log", "\"code\":\"CANCELLED\""), 1);
  fs::remove_all(dir);
}

TEST(ServerFaults, DeadlineShorterThanTheWorkAndQueuedWorkNotRun) {
  const fs::path dir = temp_dir("fault_deadline");
  const int mport = 19000 + getpid() % 20000;
  auto srv = ServerProcess::start("--models " + kDemo + "/models --backend gpu --access-log '' --metrics 127.0.0.1:" +
                                      std::to_string(mport), dir, "deadline");
  ASSERT_TRUE(srv->serving()) << srv->log();
  auto stub = stub_for(srv->address());
  // Ten scene searches at once, each ~50-150 ms on lavapipe, all with a 150 ms deadline: the first ones finish,
  // the queued rest expire before they reach the device and are not run.
  std::atomic<int> ok{0}, expired{0}, other{0};
  std::vector<std::thread> calls;
  const v1::VerifyRequest req = demo_request("exhaustive");
  for (int i = 0; i < 10; ++i)
    calls.emplace_back([&] {
      v1::VerifyResponse res;
      const grpc::Status st = call_verify(*stub, req, &res, 0.15);
      if (st.ok()) ++ok;
      else if (st.error_code() == grpc::DEADLINE_EXCEEDED) ++expired;
      else ++other;
    });
  for (auto& t : calls) t.join();
  EXPECT_GT(expired, 0);
  EXPECT_EQ(other, 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));  // let the worker drain what is left
  const CliRun m = run_command("curl -s http://127.0.0.1:" + std::to_string(mport) + "/metrics");
  // Batches run + jobs skipped as expired account for every call; at least one was skipped.
  EXPECT_THAT(m.output, HasSubstr("hvs_jobs_expired_total"));
  EXPECT_THAT(m.output, ::testing::Not(HasSubstr("hvs_jobs_expired_total 0\n"))) << m.output;
  v1::VerifyResponse res;
  EXPECT_TRUE(call_verify(*stub, req, &res).ok());  // and normal work goes on
  EXPECT_EQ(srv->stop(), 0);
  std::printf("deadline 150 ms x 10 calls: %d ok, %d DEADLINE_EXCEEDED\n", ok.load(), expired.load());
  fs::remove_all(dir);
}

TEST(ServerFaults, FloodBeyondTheQueueThenRecovery) {
  const fs::path dir = temp_dir("fault_flood");
  auto srv = ServerProcess::start("--models " + kDemo + "/models --backend gpu --access-log '' --queue 2", dir, "flood");
  ASSERT_TRUE(srv->serving()) << srv->log();
  auto stub = stub_for(srv->address());
  const v1::VerifyRequest req = demo_request("exhaustive");
  std::atomic<int> ok{0}, exhausted{0}, other{0};
  std::string message;
  std::mutex mm;
  std::vector<std::thread> calls;
  for (int i = 0; i < 24; ++i)
    calls.emplace_back([&] {
      v1::VerifyResponse res;
      const grpc::Status st = call_verify(*stub, req, &res);
      if (st.ok()) ++ok;
      else if (st.error_code() == grpc::RESOURCE_EXHAUSTED) {
        ++exhausted;
        std::lock_guard lock(mm);
        message = st.error_message();
      } else ++other;
    });
  for (auto& t : calls) t.join();
  EXPECT_GT(exhausted, 0);
  EXPECT_GT(ok, 0);
  EXPECT_EQ(other, 0);
  EXPECT_THAT(message, HasSubstr("queue is full"));
  for (int i = 0; i < 3; ++i) {  // recovery: one at a time, all served
    v1::VerifyResponse res;
    EXPECT_TRUE(call_verify(*stub, req, &res).ok());
  }
  EXPECT_EQ(srv->stop(), 0);
  std::printf("flood of 24 with --queue 2: %d ok, %d RESOURCE_EXHAUSTED\n", ok.load(), exhausted.load());
  fs::remove_all(dir);
}

TEST(ServerFaults, DeviceThatDoesNotExistIsAClearStartupError) {
  const fs::path dir = temp_dir("fault_device");
  auto srv = ServerProcess::start("--models " + kDemo + "/models --backend gpu --device no-such-gpu-9000", dir, "dev");
  EXPECT_FALSE(srv->serving());
  EXPECT_EQ(srv->stop(), 2);
  EXPECT_THAT(srv->log(), HasSubstr("no-such-gpu-9000"));
  EXPECT_THAT(srv->log(), HasSubstr("hvs serve:"));
  fs::remove_all(dir);
}

TEST(ServerFaults, ModelFilesChangingOrVanishingOnDiskWhileServed) {
  const fs::path dir = temp_dir("fault_files");
  fs::create_directories(dir / "models");
  for (const auto& e : fs::directory_iterator(kDemo + "/models")) fs::copy_file(e.path(), dir / "models" / e.path().filename());
  auto srv = ServerProcess::start("--models " + (dir / "models").string() + " --backend gpu --access-log ''", dir, "files");
  ASSERT_TRUE(srv->serving()) << srv->log();
  auto stub = stub_for(srv->address());
  v1::VerifyResponse before, after;
  ASSERT_TRUE(call_verify(*stub, demo_request(), &before).ok());
  v1::ListModelsResponse l0, l1;
  ASSERT_TRUE(call_list(*stub, &l0).ok());
  fs::remove(dir / "models" / "obj_000001.glb");  // gone
  std::ofstream(dir / "models" / "obj_000002.glb", std::ios::trunc) << "not a model any more";  // changed
  ASSERT_TRUE(call_verify(*stub, demo_request(), &after).ok());
  ASSERT_TRUE(call_list(*stub, &l1).ok());
  // What is served is what was loaded: the same verdicts, the same hashes.
  EXPECT_EQ(l0.DebugString(), l1.DebugString());
  ASSERT_EQ(before.verifications_size(), after.verifications_size());
  for (int i = 0; i < before.verifications_size(); ++i) {
    EXPECT_EQ(before.verifications(i).index(), after.verifications(i).index());
    EXPECT_EQ(before.verifications(i).accepted(), after.verifications(i).accepted());
    EXPECT_DOUBLE_EQ(before.verifications(i).score(), after.verifications(i).score());
  }
  EXPECT_EQ(srv->stop(), 0);
  // A restart reports the broken file and serves the rest.
  auto again = ServerProcess::start("--models " + (dir / "models").string() + " --backend cpu", dir, "restart");
  ASSERT_TRUE(again->serving()) << again->log();
  EXPECT_THAT(again->log(), HasSubstr("model skipped"));
  EXPECT_THAT(again->log(), HasSubstr("obj_000002.glb"));
  v1::ListModelsResponse l2;
  ASSERT_TRUE(call_list(*stub_for(again->address()), &l2).ok());
  EXPECT_EQ(l2.models_size(), 2);  // 3 and 4
  EXPECT_EQ(again->stop(), 0);
  if (HasFailure()) std::printf("%s\n", again->log().c_str());
  fs::remove_all(dir);
}

/// The CI-sized soak (bench_serve records the 5-minute one): 16 clients, 20 s, no errors, memory bounded.
TEST(ServerSoak, SixteenClientsNoErrorsMemoryBounded) {
  const fs::path dir = temp_dir("soak");
  auto srv = ServerProcess::start("--models " + kDemo + "/models --backend gpu --access-log ''", dir, "soak");
  ASSERT_TRUE(srv->serving()) << srv->log();
  ChannelOptions o;
  o.target = srv->address();
  auto channel = make_channel(o);
  const v1::VerifyRequest req = demo_request("exhaustive");
  auto run_for = [&](double seconds, std::atomic<int>& ok, std::atomic<int>& failed) {
    std::vector<std::thread> clients;
    const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(static_cast<int>(seconds * 1000));
    for (int c = 0; c < 16; ++c)
      clients.emplace_back([&] {
        auto stub = v1::HypothesisVerifier::NewStub(channel);
        while (std::chrono::steady_clock::now() < until) {
          v1::VerifyResponse res;
          const grpc::Status st = call_verify(*stub, req, &res, 60);
          (st.ok() && res.verifications_size() == 11 ? ok : failed)++;
        }
      });
    for (auto& t : clients) t.join();
  };
  std::atomic<int> warm_ok{0}, warm_failed{0}, ok{0}, failed{0};
  run_for(5, warm_ok, warm_failed);  // warm-up: arenas, caches, gRPC threads
  const long before = rss_kb(srv->pid());
  run_for(20, ok, failed);
  const long after = rss_kb(srv->pid());
  std::printf("soak: %d calls OK, %d failed; RSS %.1f -> %.1f MB (%+.1f %%)\n", ok.load(), failed.load(),
              before / 1024.0, after / 1024.0, 100.0 * (after - before) / before);
  EXPECT_EQ(failed, 0);
  EXPECT_EQ(warm_failed, 0);
  EXPECT_GT(ok, 50);
  EXPECT_LT(after, before * 1.05) << "resident memory grew more than 5 %";
  EXPECT_EQ(srv->stop(), 0);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace hvs::test
