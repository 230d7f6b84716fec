// server/job_queue.hpp against real nats-server processes (Debian's, JetStream on, file storage in a temporary
// folder) on loopback ports, started and killed by the tests themselves.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <set>
#include <string>
#include <thread>

#include "hvs/v1/messages.pb.h"
#include "server/convert.hpp"
#include "server/job_queue.hpp"
#include "tests/support/nats_server.hpp"

extern char** environ;

namespace hvs::queue {
namespace {

using test::free_port;
using test::NatsServer;

namespace fs = std::filesystem;
using ::testing::HasSubstr;

struct JobQueueOnNats : ::testing::Test {
  fs::path store = fs::temp_directory_path() / ("hvs_test_nats_" + std::to_string(getpid()) + "_" +
                                                ::testing::UnitTest::GetInstance()->current_test_info()->name());
  int port = free_port();
  std::unique_ptr<NatsServer> server;
  void SetUp() override {
    fs::remove_all(store);
    fs::create_directories(store);
    server = std::make_unique<NatsServer>(port, store);
  }
  void TearDown() override {
    server.reset();
    fs::remove_all(store);
  }
  JobQueueParams params() const {
    JobQueueParams p;
    p.url = server->url();
    p.ack_wait_s = 1;
    p.timeout_s = 3;
    return p;
  }
};

TEST_F(JobQueueOnNats, JobsArePulledOnceAndARepublishedIdStoresNothing) {
  auto q = JobQueue::open(params());
  ASSERT_TRUE(q.ok()) << q.message();
  for (const char* id : {"site-a/1/0/h1", "site-a/1/1/h2", "site-a/1/2/h3"}) {
    auto p = (*q)->publish("hvs.jobs.site-a", std::string("frame ") + id, id);
    ASSERT_TRUE(p.ok()) << p.message();
    EXPECT_FALSE(p->duplicate);
  }
  auto again = (*q)->publish("hvs.jobs.site-a", "frame site-a/1/0/h1", "site-a/1/0/h1");  // a site run again
  ASSERT_TRUE(again.ok()) << again.message();
  EXPECT_TRUE(again->duplicate);
  EXPECT_EQ((*q)->pending().value(), 3u);
  auto jobs = (*q)->fetch(10, 2.0);
  ASSERT_TRUE(jobs.ok()) << jobs.message();
  ASSERT_EQ(jobs->size(), 3u);
  std::set<std::string> ids;
  for (Job& j : *jobs) {
    ids.insert(j.msg_id());
    EXPECT_EQ(j.subject(), "hvs.jobs.site-a");
    EXPECT_EQ(j.data(), "frame " + j.msg_id());
    EXPECT_EQ(j.delivered(), 1u);
    EXPECT_TRUE(j.ack().ok());
    EXPECT_FALSE(j.ack().ok());  // answered once
  }
  EXPECT_EQ(ids.size(), 3u);
  EXPECT_EQ((*q)->pending().value(), 0u);  // a work queue deletes what is acknowledged
  auto none = (*q)->fetch(1, 0.3);
  ASSERT_TRUE(none.ok()) << none.message();
  EXPECT_TRUE(none->empty());
}

TEST_F(JobQueueOnNats, AJobLeftUnansweredIsRedeliveredAfterAckWaitToAnotherWorker) {
  auto site = JobQueue::open(params());
  ASSERT_TRUE(site.ok()) << site.message();
  ASSERT_TRUE((*site)->publish("hvs.jobs.site-a", "frame", "site-a/1/0/h").ok());
  {
    auto worker = JobQueue::open(params());  // a worker that takes the job and dies with it
    ASSERT_TRUE(worker.ok()) << worker.message();
    auto jobs = (*worker)->fetch(1, 2.0);
    ASSERT_TRUE(jobs.ok()) << jobs.message();
    ASSERT_EQ(jobs->size(), 1u);
  }
  auto other = JobQueue::open(params());
  ASSERT_TRUE(other.ok()) << other.message();
  auto later = (*other)->fetch(1, 4.0);  // ack_wait_s = 1
  ASSERT_TRUE(later.ok()) << later.message();
  ASSERT_EQ(later->size(), 1u);
  EXPECT_EQ(later->front().msg_id(), "site-a/1/0/h");
  EXPECT_EQ(later->front().delivered(), 2u);
  EXPECT_TRUE(later->front().ack().ok());
}

TEST_F(JobQueueOnNats, A1080pRgbdFrameGoesThroughAndAnOversizedOneIsAClearError) {
  // A 1920 x 1080 frame as hvs site sends it: raw float depth and PNG colour, here noise that PNG cannot shrink
  // (the worst case, about 14 MB), with one hypothesis.
  Frame f;
  f.camera = {1400, 1400, 959.5, 539.5, 1920, 1080};
  f.depth = DepthImage(1920, 1080);
  f.color = ColorImage(1920, 1080);
  uint32_t seed = 12345;
  for (size_t i = 0; i < f.depth.data.size(); ++i) {
    seed = seed * 1664525u + 1013904223u;
    f.depth.data[i] = 0.5f + static_cast<float>(seed >> 8) * 1e-8f;
    f.color.data[i] = {static_cast<uint8_t>(seed >> 24), static_cast<uint8_t>(seed >> 16), static_cast<uint8_t>(seed >> 8)};
  }
  v1::QueueJob job;
  job.set_job_id("site-a/1/0/big");
  ASSERT_TRUE(server::to_proto(f, "big", server::FrameEncoding{}, job.mutable_verify()->mutable_frame()).ok());
  Hypothesis h;
  h.model_id = 1;
  h.T_cam_model.t = {0, 0, 0.6};
  server::to_proto(h, "line_2", job.mutable_verify()->add_detections());
  std::string bytes;
  job.SerializeToString(&bytes);
  ASSERT_GT(bytes.size(), 12u << 20);
  auto q = JobQueue::open(params());
  ASSERT_TRUE(q.ok()) << q.message();
  EXPECT_EQ((*q)->max_payload(), 32 << 20);  // what deploy/nats/hub.conf sets (the tests' server too)
  auto p = (*q)->publish("hvs.jobs.site-a", bytes, job.job_id());
  ASSERT_TRUE(p.ok()) << p.message();
  auto got = (*q)->fetch(1, 5);
  ASSERT_TRUE(got.ok()) << got.message();
  ASSERT_EQ(got->size(), 1u);
  v1::QueueJob back;
  ASSERT_TRUE(back.ParseFromString(got->front().data()));
  auto in = server::verify_input_of(back.verify(), server::RequestLimits{});
  ASSERT_TRUE(in.ok()) << in.problem().text();
  EXPECT_EQ(in->frame.depth.width, 1920);
  EXPECT_EQ(in->frame.color.height, 1080);
  EXPECT_EQ(in->frame.depth.data, f.depth.data);
  EXPECT_EQ(in->frame.color.data[777].r, f.color.data[777].r);
  EXPECT_TRUE(got->front().ack().ok());
  // Above the server's limit: refused before sending, naming both sizes.
  auto big = (*q)->publish("hvs.jobs.site-a", std::string(40u << 20, 'x'), "site-a/1/1/huge");
  ASSERT_FALSE(big.ok());
  EXPECT_EQ(big.error().code, ErrorCode::ResourceExhausted);
  EXPECT_THAT(big.message(), HasSubstr("41943040 bytes but the server takes at most 33554432"));
  EXPECT_EQ((*q)->pending().value(), 0u);
}

TEST_F(JobQueueOnNats, JobsSurviveTheServerKilledAndRestartedOnItsStore) {
  {
    auto q = JobQueue::open(params());
    ASSERT_TRUE(q.ok()) << q.message();
    for (int i = 0; i < 5; ++i) ASSERT_TRUE((*q)->publish("hvs.jobs.site-a", "frame", "id" + std::to_string(i)).ok());
  }
  server->stop(SIGKILL);
  server->start();
  auto q = JobQueue::open(params());
  ASSERT_TRUE(q.ok()) << q.message();
  auto jobs = (*q)->fetch(10, 2.0);
  ASSERT_TRUE(jobs.ok()) << jobs.message();
  EXPECT_EQ(jobs->size(), 5u);
  for (Job& j : *jobs) EXPECT_TRUE(j.ack().ok());
}

TEST(JobQueuePermissions, ASiteMayPublishItsOwnJobsOnlyWithTheShippedAccounts) {
  // deploy/nats/hub.conf as shipped, its secrets and store from the environment.
  const fs::path store = fs::temp_directory_path() / ("hvs_test_nats_accounts_" + std::to_string(getpid()));
  fs::remove_all(store);
  fs::create_directories(store);
  setenv("HVS_NATS_STORE", store.c_str(), 1);
  setenv("HVS_WORKER_PASSWORD", "worker-secret", 1);
  setenv("HVS_SITE_A_PASSWORD", "a-secret", 1);
  setenv("HVS_SITE_B_PASSWORD", "b-secret", 1);
  setenv("HVS_LEAF_SITE_A_PASSWORD", "leaf-secret", 1);
  setenv("HVS_NATS_LEAF_PORT", std::to_string(free_port()).c_str(), 1);
  {
    NatsServer server(free_port(), store, std::string(HVS_SOURCE_DIR) + "/deploy/nats/hub.conf");
    JobQueueParams p;
    p.url = server.url();
    p.timeout_s = 1;
    p.user = "worker", p.password = "worker-secret";
    auto worker = JobQueue::open(p);  // creates the stream and the consumer
    ASSERT_TRUE(worker.ok()) << worker.message();
    p.role = Role::Site;
    p.user = "site-a", p.password = "a-secret";
    p.inbox_prefix = "_INBOX.site-a";  // the only replies site A may subscribe to
    auto site_a = JobQueue::open(p);
    ASSERT_TRUE(site_a.ok()) << site_a.message();
    auto own = (*site_a)->publish("hvs.jobs.site-a", "frame", "site-a/1/0/h");
    ASSERT_TRUE(own.ok()) << own.message();
    auto theirs = (*site_a)->publish("hvs.jobs.site-b", "frame", "site-b/1/0/h");
    ASSERT_FALSE(theirs.ok());
    std::printf("site A publishing to B: %s\n", theirs.message().c_str());
    EXPECT_EQ(theirs.error().code, ErrorCode::InvalidArgument);
    EXPECT_THAT(theirs.message(), HasSubstr("permission denied"));
    EXPECT_THAT(theirs.message(), HasSubstr("hvs.jobs.site-b"));
    EXPECT_EQ((*worker)->pending().value(), 1u);  // nothing of B's was stored
    auto jobs = (*worker)->fetch(5, 2.0);
    ASSERT_TRUE(jobs.ok()) << jobs.message();
    ASSERT_EQ(jobs->size(), 1u);
    EXPECT_EQ(jobs->front().subject(), "hvs.jobs.site-a");
    EXPECT_TRUE(jobs->front().ack().ok());
    // The read side: a result for B, in B's consumer made by the worker. Site A cannot pull it, neither through
    // B's consumer nor by listening on B's subject; its own consumer has nothing of B's.
    JobQueueParams rp = p;
    rp.role = Role::Worker;
    rp.user = "worker", rp.password = "worker-secret";
    rp.inbox_prefix.clear();
    rp.stream = "HVS_RESULTS", rp.subjects = "hvs.results.>", rp.durable = "";
    auto results = JobQueue::open(rp);
    ASSERT_TRUE(results.ok()) << results.message();
    ASSERT_TRUE((*results)->ensure_consumer("site-b", "hvs.results.site-b").ok());
    ASSERT_TRUE((*results)->ensure_consumer("site-a", "hvs.results.site-a").ok());
    ASSERT_TRUE((*results)->publish("hvs.results.site-b", "result of B", "site-b/1/0/h").ok());
    JobQueueParams ap = p;
    ap.stream = "HVS_RESULTS", ap.subjects = "hvs.results.>";
    ap.durable = "site-b", ap.filter_subject = "hvs.results.site-b";
    auto a_reads_b = JobQueue::open(ap);
    ASSERT_TRUE(a_reads_b.ok()) << a_reads_b.message();
    auto stolen = (*a_reads_b)->fetch(5, 1.0);
    ASSERT_FALSE(stolen.ok());
    std::printf("site A reading B's results: %s\n", stolen.message().c_str());
    EXPECT_THAT(stolen.message(), HasSubstr("permission denied"));
    ap.durable = "site-a", ap.filter_subject = "hvs.results.site-a";
    auto a_reads_a = JobQueue::open(ap);
    ASSERT_TRUE(a_reads_a.ok()) << a_reads_a.message();
    auto own_results = (*a_reads_a)->fetch(5, 1.0);
    ASSERT_TRUE(own_results.ok()) << own_results.message();
    EXPECT_TRUE(own_results->empty());
    EXPECT_EQ((*results)->pending().value(), 1u);  // B's result is still there for B
    // A site cannot administer the stream: opened as a worker, site A gets the server's refusal.
    p.role = Role::Worker;
    p.durable = "site-a-consumer";
    EXPECT_FALSE(JobQueue::open(p).ok());
    // A wrong password: no connection.
    p.role = Role::Site;
    p.password = "wrong";
    auto refused = JobQueue::open(p);
    ASSERT_FALSE(refused.ok());
    EXPECT_THAT(refused.message(), HasSubstr("connecting to " + p.url));
  }
  fs::remove_all(store);
}

TEST(JobQueueSettings, BadSettingsAndAnUnreachableServerAreClearErrors) {
  JobQueueParams p;
  p.stream = "has.dot";
  EXPECT_THAT(JobQueue::open(p).message(), HasSubstr("stream must be a name"));
  p = {};
  p.max_deliver = 0;
  EXPECT_THAT(JobQueue::open(p).message(), HasSubstr("max_deliver must be >= 1"));
  p = {};
  p.url = "nats://127.0.0.1:" + std::to_string(free_port());  // nothing listens there
  p.timeout_s = 0.5;
  auto q = JobQueue::open(p);
  ASSERT_FALSE(q.ok());
  EXPECT_THAT(q.message(), HasSubstr("connecting to " + p.url));
}

}  // namespace
}  // namespace hvs::queue
