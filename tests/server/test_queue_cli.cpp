// `hvs worker` and `hvs site` end to end (issue 20): real nats-server, worker and site processes on loopback,
// the 16 scenes of ../shared/data/hv_synthetic_dev, the CPU backend. The site's CSV must be the batch
// command's, whatever is killed and restarted meanwhile.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <chrono>
#include <cstdlib>
#include <fstream>
#include <map>
#include <regex>
#include <string>
#include <thread>

#include "hvs/v1/messages.pb.h"
#include "server/job_queue.hpp"
#include "tests/support/cli.hpp"
#include "tests/support/http.hpp"
#include "tests/support/nats_server.hpp"

namespace hvs::test {
namespace {

using ::testing::HasSubstr;

const std::string kData = std::string(HVS_SHARED_DATA) + "/hv_synthetic_dev";
const std::string kDataset = kData + "/dataset";
const std::string kHypotheses = kData + "/hypotheses.csv";

/// One value of a Prometheus exposition (`series` as written, labels included); -1 when absent.
double metric(const std::string& exposition, const std::string& series) {
  std::istringstream in(exposition);
  for (std::string line; std::getline(in, line);)
    if (line.rfind(series + " ", 0) == 0) return std::atof(line.c_str() + series.size() + 1);
  return -1;
}

/// A running `hvs worker` with its metrics port.
struct Worker {
  std::unique_ptr<BackgroundProcess> process;
  int metrics_port = 0;
  std::string metrics() const { return metrics_port ? http_get(metrics_port, "/metrics") : ""; }
};

struct QueueCli : ::testing::Test {
  fs::path dir = temp_dir(std::string("queue_cli_") + ::testing::UnitTest::GetInstance()->current_test_info()->name());
  int port = free_port();
  std::unique_ptr<NatsServer> nats;
  void SetUp() override {
    fs::create_directories(dir / "nats");
    nats = std::make_unique<NatsServer>(port, dir / "nats");
  }
  void TearDown() override {
    nats.reset();
    fs::remove_all(dir);
  }
  Worker start_worker(const std::string& name, const std::string& extra = "") {
    Worker w;
    const fs::path port_file = dir / (name + ".port");
    w.process = std::make_unique<BackgroundProcess>(
        std::string(HVS_CLI) + " worker --nats " + nats->url() + " --models " + kDataset + "/models --backend cpu" +
            " --name " + name + " --metrics 127.0.0.1:0 --metrics-port-file " + port_file.string() + " " + extra,
        dir / (name + ".log"));
    for (int i = 0; i < 600 && w.metrics_port == 0 && w.process->running(); ++i) {
      std::ifstream in(port_file);
      in >> w.metrics_port;
      if (!w.metrics_port) std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    EXPECT_GT(w.metrics_port, 0) << w.process->log();
    return w;
  }
  std::string site_args(const std::string& out, bool verify, const std::string& extra = "") const {
    return " site --nats " + nats->url() + " --site site-a --dataset " + kDataset +
           (verify ? " --hypotheses " + kHypotheses : std::string()) + " --out " + (dir / out).string() +
           " --no-progress " + extra;
  }
  /// `hvs verify` (or `hvs recognize`) on the same images: the rows the site must end with.
  std::vector<std::string> batch_rows(bool verify) {
    const fs::path out = dir / (verify ? "batch_verify.csv" : "batch_recognize.csv");
    const CliRun r = run_cli(verify ? "verify --dataset " + kDataset + " --hypotheses " + kHypotheses + " --out " +
                                          out.string() + " --backend cpu --no-progress"
                                    : "recognize --dataset " + kDataset + " --out " + out.string() +
                                          " --backend cpu --no-progress");
    EXPECT_EQ(r.code, 0) << r.output;
    return rows_without_time(out);
  }
};

/// Waits until `pred` holds (polling), at most `timeout_s`.
template <typename F>
bool eventually(F pred, double timeout_s) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(static_cast<int>(timeout_s * 1e3));
  while (std::chrono::steady_clock::now() < until) {
    if (pred()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return pred();
}

TEST_F(QueueCli, TwoWorkersGiveTheSiteTheRowsOfHvsVerifyAndOfHvsRecognize) {
  Worker a = start_worker("worker-a"), b = start_worker("worker-b");
  const CliRun v = run_cli(site_args("verify.csv", true, "--report " + (dir / "verify.json").string()));
  ASSERT_EQ(v.code, 0) << v.output;
  EXPECT_THAT(v.output, HasSubstr("16 job(s): 16 published"));
  const auto rows = rows_without_time(dir / "verify.csv");
  EXPECT_EQ(rows, batch_rows(true));
  EXPECT_EQ(rows.size(), 56u);  // the header and the 55 accepted hypotheses
  // Both workers took jobs, and each job was answered once.
  const double done_a = metric(a.metrics(), "hvs_worker_jobs_total{outcome=\"done\"}");
  const double done_b = metric(b.metrics(), "hvs_worker_jobs_total{outcome=\"done\"}");
  EXPECT_EQ(done_a + done_b, 16);
  EXPECT_GT(done_a, 0);
  EXPECT_GT(done_b, 0);
  // The report holds each result with the worker that answered it.
  const std::string report = [&] {
    std::ifstream in(dir / "verify.json");
    std::ostringstream ss;
    ss << in.rdbuf();
    return ss.str();
  }();
  EXPECT_NE(report.find("\"worker\":\"worker-a\""), std::string::npos);
  EXPECT_NE(report.find("\"worker\":\"worker-b\""), std::string::npos);
  EXPECT_NE(report.find("\"deliveries\":1"), std::string::npos);
  // Run again: the journal has every result, so nothing is published and the CSV is the same.
  const CliRun again = run_cli(site_args("verify.csv", true));
  ASSERT_EQ(again.code, 0) << again.output;
  EXPECT_THAT(again.output, HasSubstr("0 published, 0 queued before, 16 answered before"));
  EXPECT_EQ(rows_without_time(dir / "verify.csv"), rows);

  // Without hypotheses: recognition with the before frames, as `hvs recognize`.
  const CliRun r = run_cli(site_args("recognize.csv", false));
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_EQ(rows_without_time(dir / "recognize.csv"), batch_rows(false));
  // SIGTERM drains: exit 0.
  EXPECT_EQ(a.process->stop(SIGTERM), 0) << a.process->log();
  EXPECT_THAT(a.process->log(), HasSubstr("drained"));
}

TEST_F(QueueCli, AWorkerKilledWithAJobInFlightLosesNothingAndDuplicatesNothing) {
  const auto expected = batch_rows(true);
  Worker a = start_worker("worker-a", "--ack-wait-s 2");  // makes the consumer: a killed job is back after 2 s
  BackgroundProcess site(std::string(HVS_CLI) + site_args("verify.csv", true, "--timeout-s 120"), dir / "site.log");
  // Kill A while it works on a job, after it answered a few.
  ASSERT_TRUE(eventually(
      [&] {
        const std::string m = a.metrics();
        return metric(m, "hvs_worker_jobs_total{outcome=\"done\"}") >= 3 && metric(m, "hvs_worker_in_flight") == 1;
      },
      120))
      << a.process->log();
  EXPECT_EQ(a.process->stop(SIGKILL), 128 + SIGKILL);
  Worker b = start_worker("worker-b");
  ASSERT_EQ(site.wait(180), 0) << site.log() << b.process->log();
  EXPECT_EQ(rows_without_time(dir / "verify.csv"), expected);  // every image once: 0 lost, 0 duplicated rows
  EXPECT_GE(metric(b.metrics(), "hvs_worker_jobs_redelivered_total"), 1) << b.metrics();
}

TEST_F(QueueCli, SigtermDrainsAWorkerItsJobInFlightIsAnsweredNotRedelivered) {
  const auto expected = batch_rows(true);
  Worker a = start_worker("worker-a", "--ack-wait-s 2");
  BackgroundProcess site(std::string(HVS_CLI) + site_args("verify.csv", true, "--timeout-s 120"), dir / "site.log");
  ASSERT_TRUE(eventually(
      [&] {
        const std::string m = a.metrics();
        return metric(m, "hvs_worker_jobs_total{outcome=\"done\"}") >= 2 && metric(m, "hvs_worker_in_flight") == 1;
      },
      120))
      << a.process->log();
  EXPECT_EQ(a.process->stop(SIGTERM), 0) << a.process->log();  // finishes, publishes and acks its job first
  EXPECT_THAT(a.process->log(), HasSubstr("drained, exiting"));
  Worker b = start_worker("worker-b");
  ASSERT_EQ(site.wait(180), 0) << site.log() << b.process->log();
  EXPECT_EQ(rows_without_time(dir / "verify.csv"), expected);
  EXPECT_EQ(metric(b.metrics(), "hvs_worker_jobs_redelivered_total"), 0);  // nothing was left unanswered
}

TEST_F(QueueCli, NatsKilledAndRestartedOnItsStoreMidRunLosesNothing) {
  const auto expected = batch_rows(true);
  Worker w = start_worker("worker", "--ack-wait-s 5");
  BackgroundProcess site(std::string(HVS_CLI) + site_args("verify.csv", true, "--timeout-s 120"), dir / "site.log");
  ASSERT_TRUE(eventually(
      [&] { return metric(w.metrics(), "hvs_worker_jobs_total{outcome=\"done\"}") >= 3; }, 120))
      << w.process->log();
  ASSERT_THAT(site.log(), HasSubstr("16 published"));  // every job was stored before the crash
  nats->stop(SIGKILL);
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  nats->start();
  ASSERT_EQ(site.wait(180), 0) << site.log() << w.process->log();
  EXPECT_EQ(rows_without_time(dir / "verify.csv"), expected);
}

TEST_F(QueueCli, ASiteThatPublishedWithNoWorkerCollectsEverythingWhenRunAgain) {
  // Before any worker ran there is no stream to take the jobs: a clear error.
  const CliRun none = run_cli(site_args("verify.csv", true, "--timeout-s 2"));
  EXPECT_EQ(none.code, 2) << none.output;
  EXPECT_THAT(none.output, HasSubstr("no JetStream stream takes hvs.jobs.site-a"));
  {  // the first worker makes the streams; then no worker runs
    Worker setup = start_worker("setup");
    EXPECT_EQ(setup.process->stop(SIGTERM), 0);
  }
  // No worker: the site publishes, waits 2 s, says what is outstanding and exits 3.
  const CliRun first = run_cli(site_args("verify.csv", true, "--timeout-s 2"));
  EXPECT_EQ(first.code, 3) << first.output;
  EXPECT_THAT(first.output, HasSubstr("16 published"));
  EXPECT_THAT(first.output, HasSubstr("16 still outstanding: run again to collect them"));
  Worker w = start_worker("worker");
  const CliRun second = run_cli(site_args("verify.csv", true, "--timeout-s 120"));
  ASSERT_EQ(second.code, 0) << second.output;
  EXPECT_THAT(second.output, HasSubstr("0 published, 16 queued before"));  // nothing published twice
  EXPECT_EQ(rows_without_time(dir / "verify.csv"), batch_rows(true));
  EXPECT_EQ(metric(w.metrics(), "hvs_worker_jobs_total{outcome=\"done\"}"), 16);  // nothing run twice
}

TEST_F(QueueCli, PoisonJobsAreAnsweredWithAnErrorAndAcknowledged) {
  // A worker without the models of the dataset: every job names a model it lacks.
  fs::create_directories(dir / "no_models");
  Worker w;
  {
    const fs::path port_file = dir / "w.port";
    w.process = std::make_unique<BackgroundProcess>(
        std::string(HVS_CLI) + " worker --nats " + nats->url() + " --models " + (dir / "no_models").string() +
            " --backend cpu --metrics 127.0.0.1:0 --metrics-port-file " + port_file.string(),
        dir / "w.log");
    ASSERT_TRUE(eventually([&] { return std::ifstream(port_file) >> w.metrics_port && w.metrics_port > 0; }, 30));
  }
  const CliRun r = run_cli(site_args("verify.csv", true, "--scene 1 --timeout-s 60"));
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_THAT(r.output, HasSubstr("scene 1 image 0: error 5: verify.detections"));
  EXPECT_THAT(r.output, HasSubstr("unknown model"));
  EXPECT_EQ(metric(w.metrics(), "hvs_worker_jobs_total{outcome=\"failed\"}"), 1);
  EXPECT_EQ(metric(w.metrics(), "hvs_worker_jobs_redelivered_total"), 0);
}

TEST_F(QueueCli, AMessageThatIsNoJobAndAJobNamingAnotherSiteAreAnsweredWithErrors) {
  Worker w = start_worker("worker");
  queue::JobQueueParams p;
  p.url = nats->url();
  p.role = queue::Role::Site;
  auto q = queue::JobQueue::open(p);
  ASSERT_TRUE(q.ok()) << q.message();
  ASSERT_TRUE((*q)->publish("hvs.jobs.site-a", "not a protobuf \xff\xff\xff", "site-a/junk").ok());
  v1::QueueJob other;
  other.set_job_id("site-b/1/0/h");
  other.set_site("site-b");  // on site A's subject: its result must not go to B
  other.mutable_recognize();
  std::string bytes;
  other.SerializeToString(&bytes);
  ASSERT_TRUE((*q)->publish("hvs.jobs.site-a", bytes, "site-b/1/0/h").ok());
  // Both answers land in site A's results, acknowledged once each.
  queue::JobQueueParams rp = p;
  rp.stream = "HVS_RESULTS", rp.subjects = "hvs.results.>", rp.durable = "site-a",
  rp.filter_subject = "hvs.results.site-a";
  auto results = queue::JobQueue::open(rp);
  ASSERT_TRUE(results.ok()) << results.message();
  std::map<std::string, v1::QueueResult> got;
  ASSERT_TRUE(eventually(
      [&] {
        auto r = (*results)->fetch(2, 0.5);
        if (r.ok())
          for (queue::Job& m : *r) {
            v1::QueueResult res;
            EXPECT_TRUE(res.ParseFromString(m.data()));
            got[res.job_id()] = res;
            EXPECT_TRUE(m.ack().ok());
          }
        return got.size() == 2;
      },
      60))
      << w.process->log();
  EXPECT_EQ(got["site-a/junk"].error_code(), 3);
  EXPECT_THAT(got["site-a/junk"].error_message(), HasSubstr("is not an hvs.v1.QueueJob"));
  EXPECT_EQ(got["site-b/1/0/h"].error_code(), 7);
  EXPECT_THAT(got["site-b/1/0/h"].error_message(),
              HasSubstr("the job names site site-b but was published on hvs.jobs.site-a"));
  EXPECT_EQ(metric(w.metrics(), "hvs_worker_jobs_total{outcome=\"failed\"}"), 2);
  EXPECT_EQ(metric(w.metrics(), "hvs_worker_jobs_redelivered_total"), 0);
}

TEST_F(QueueCli, AJobOnItsLastDeliveryIsAnsweredAbortedNotRunAgain) {
  // The consumer allows 2 deliveries with a 1 s ack wait; the site's one job is taken once by a "worker" that
  // dies with it (fetched, never answered).
  queue::JobQueueParams p;
  p.url = nats->url();
  p.ack_wait_s = 1;
  p.max_deliver = 2;
  auto dying = queue::JobQueue::open(p);
  ASSERT_TRUE(dying.ok()) << dying.message();
  const CliRun first = run_cli(site_args("verify.csv", true, "--scene 1 --timeout-s 1"));
  ASSERT_EQ(first.code, 3) << first.output;
  {
    auto taken = (*dying)->fetch(1, 5);
    ASSERT_TRUE(taken.ok()) << taken.message();
    ASSERT_EQ(taken->size(), 1u);
  }  // dropped unanswered: redelivered after 1 s, for the last time
  Worker w = start_worker("worker");
  const CliRun second = run_cli(site_args("verify.csv", true, "--scene 1 --timeout-s 60"));
  EXPECT_EQ(second.code, 1) << second.output;
  EXPECT_THAT(second.output, HasSubstr("scene 1 image 0: error 10: delivered 2 times without an answer (max_deliver)"));
  EXPECT_EQ(metric(w.metrics(), "hvs_worker_jobs_max_deliver_total"), 1);
  EXPECT_THAT(w.process->log(), HasSubstr("exists with max_deliver 2, which it keeps"));
  EXPECT_EQ(metric(w.metrics(), "hvs_worker_jobs_redelivered_total"), 1);
}

TEST(QueueCliAccounts, ASiteCannotPublishAsAnotherSiteWithTheShippedAccounts) {
  const fs::path dir = temp_dir("queue_cli_accounts");
  setenv("HVS_NATS_STORE", dir.c_str(), 1);
  setenv("HVS_WORKER_PASSWORD", "worker-secret", 1);
  setenv("HVS_SITE_A_PASSWORD", "a-secret", 1);
  setenv("HVS_SITE_B_PASSWORD", "b-secret", 1);
  setenv("HVS_LEAF_SITE_A_PASSWORD", "leaf-secret", 1);
  setenv("HVS_NATS_LEAF_PORT", std::to_string(free_port()).c_str(), 1);
  std::ofstream(dir / "a.pw") << "a-secret\n";
  std::ofstream(dir / "worker.pw") << "worker-secret\n";
  {
    NatsServer nats(free_port(), dir, std::string(HVS_SOURCE_DIR) + "/deploy/nats/hub.conf");
    BackgroundProcess worker(std::string(HVS_CLI) + " worker --nats " + nats.url() + " --user worker --password-file " +
                                 (dir / "worker.pw").string() + " --models " + kDataset + "/models --backend cpu",
                             dir / "worker.log");
    ASSERT_TRUE(eventually([&] { return worker.log().find("pulling jobs") != std::string::npos; }, 60)) << worker.log();
    const std::string common = " site --nats " + nats.url() + " --user site-a --password-file " +
                               (dir / "a.pw").string() + " --dataset " + kDataset + " --hypotheses " + kHypotheses +
                               " --scene 1 --no-progress --out " + (dir / "out.csv").string();
    const CliRun as_b = run_cli(common + " --site site-b --timeout-s 1");
    EXPECT_EQ(as_b.code, 2) << as_b.output;
    EXPECT_THAT(as_b.output, HasSubstr("permission denied"));
    EXPECT_THAT(as_b.output, HasSubstr("hvs.jobs.site-b"));
    // Its own site: published, verified, and its results read through its own consumer and inbox only.
    const CliRun as_a = run_cli(common + " --site site-a --timeout-s 60");
    EXPECT_EQ(as_a.code, 0) << as_a.output << worker.log();
    EXPECT_THAT(as_a.output, HasSubstr("1 published"));
    EXPECT_THAT(as_a.output, HasSubstr("1 of 1 image(s) answered (0 with an error)"));
  }
  fs::remove_all(dir);
}

TEST(QueueCliEdge, ALeafNodeSiteStoresFramesWhileTheHubIsDownAndGetsEveryResultBack) {
  // The shipped hub and leaf-node configurations, with their secrets, stores and ports from the environment.
  const fs::path dir = temp_dir("queue_cli_edge");
  fs::create_directories(dir / "hub");
  fs::create_directories(dir / "leaf");
  const int hub_port = free_port(), leaf_port = free_port(), leafnode_port = free_port();
  setenv("HVS_NATS_STORE", (dir / "hub").c_str(), 1);
  setenv("HVS_EDGE_STORE", (dir / "leaf").c_str(), 1);
  setenv("HVS_WORKER_PASSWORD", "worker-secret", 1);
  setenv("HVS_SITE_A_PASSWORD", "a-secret", 1);
  setenv("HVS_SITE_B_PASSWORD", "b-secret", 1);
  setenv("HVS_LEAF_SITE_A_PASSWORD", "leaf-secret", 1);
  setenv("HVS_NATS_LEAF_PORT", std::to_string(leafnode_port).c_str(), 1);
  setenv("HVS_HUB_LEAF_URL", ("nats-leaf://leaf-site-a:leaf-secret@127.0.0.1:" + std::to_string(leafnode_port)).c_str(), 1);
  std::ofstream(dir / "worker.pw") << "worker-secret\n";
  const std::string deploy = std::string(HVS_SOURCE_DIR) + "/deploy/nats/";
  {
    NatsServer hub(hub_port, dir / "hub", deploy + "hub.conf");
    NatsServer leaf(leaf_port, dir / "leaf", deploy + "leaf-site.conf");
    BackgroundProcess worker(std::string(HVS_CLI) + " worker --nats " + hub.url() + " --user worker --password-file " +
                                 (dir / "worker.pw").string() + " --models " + kDataset +
                                 "/models --backend cpu --edge-site site-a",
                             dir / "worker.log");
    ASSERT_TRUE(eventually([&] { return worker.log().find("pulling jobs") != std::string::npos; }, 60)) << worker.log();
    const CliRun one = run_cli("verify --dataset " + kDataset + " --hypotheses " + kHypotheses + " --scene 1 --out " +
                               (dir / "one.csv").string() + " --backend cpu --no-progress");
    ASSERT_EQ(one.code, 0) << one.output;
    const auto one_rows = rows_without_time(dir / "one.csv");  // the header and scene 1's accepted rows
    ASSERT_GT(one_rows.size(), 1u);

    hub.stop(SIGTERM);  // the hub is away: the leaf keeps the site's frames
    const std::string site = std::string(" site --nats ") + leaf.url() + " --site site-a --hub-domain hub --dataset " +
                             kDataset + " --hypotheses " + kHypotheses + " --scene 1 --repeat 20 --no-progress --out " +
                             (dir / "edge.csv").string();
    const CliRun away = run_cli(site + " --timeout-s 3");
    EXPECT_EQ(away.code, 3) << away.output;
    EXPECT_THAT(away.output, HasSubstr("20 job(s): 20 published"));
    EXPECT_THAT(away.output, HasSubstr("20 still outstanding"));

    hub.start();  // the link returns: the hub sources the leaf's stream, the worker verifies
    const CliRun back = run_cli(site + " --timeout-s 120");
    ASSERT_EQ(back.code, 0) << back.output << worker.log();
    EXPECT_THAT(back.output, HasSubstr("0 published, 20 queued before"));
    EXPECT_THAT(back.output, HasSubstr("20 of 20 image(s) answered (0 with an error)"));
    const auto rows = rows_without_time(dir / "edge.csv");
    ASSERT_EQ(rows.size(), 1 + 20 * (one_rows.size() - 1));
    for (size_t i = 1; i < rows.size(); ++i) EXPECT_EQ(rows[i], one_rows[1 + (i - 1) % (one_rows.size() - 1)]);
  }
  fs::remove_all(dir);
}

}  // namespace
}  // namespace hvs::test
