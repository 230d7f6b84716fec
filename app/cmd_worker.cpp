// `hvs worker`: a stateless worker of the capture sites' queue (server/queue_worker.hpp): the models, the
// device scheduler and the settings of `hvs serve`, jobs from NATS JetStream instead of gRPC calls, Prometheus
// metrics, and a graceful drain on SIGTERM (the jobs in flight finish and are acknowledged, then exit 0).
#include <malloc.h>
#include <signal.h>

#include <cstdio>
#include <fstream>

#include "app/command_util.hpp"
#include "pipeline/params_json.hpp"
#include "server/http_server.hpp"
#include "server/queue_worker.hpp"

namespace hvs::app {
using namespace hvs::server;

int run_worker(const WorkerCommandArgs& a) {
  mallopt(M_ARENA_MAX, 1);  // as `hvs serve` (app/cmd_serve.cpp): resident memory stays flat over many threads
  auto fail = [](const std::string& m) {
    std::fprintf(stderr, "hvs worker: %s\n", m.c_str());
    return 2;
  };
  sigset_t sigs = block_stop_signals();

  QueueWorkerParams wp;
  if (Status s = queue_credentials(a.queue, wp.jobs); !s) return fail(s.message());
  wp.jobs.role = queue::Role::Worker;
  wp.jobs.ack_wait_s = a.ack_wait_s;
  wp.jobs.max_deliver = a.max_deliver;
  wp.jobs.source_domains = a.edge_sites;
  wp.concurrency = a.concurrency;
  wp.name = a.name;
  wp.limits.max_pixels = a.max_pixels;
  wp.limits.max_hypotheses = a.max_hypotheses;
  if (Status s = wp.validate(); !s) return fail(s.message());

  auto store = ModelStore::open(a.models);
  if (!store) return fail(store.message());
  for (const std::string& e : (*store)->load_errors()) std::fprintf(stderr, "hvs worker: model skipped: %s\n", e.c_str());
  SchedulerParams schp;
  schp.backend = a.backend;
  schp.device = a.device;
  schp.queue_capacity = std::max(64, 2 * a.concurrency);
  if (!a.params.empty()) {
    auto settings = pipeline::load_settings(a.params);
    if (!settings) return fail(settings.message());
    schp.settings = std::move(*settings);
  }
  MetricsRegistry metrics;
  auto scheduler = Scheduler::start(schp, **store);
  if (!scheduler) return fail(scheduler.message());
  auto worker = QueueWorker::start(wp, **store, **scheduler, metrics);
  if (!worker) return fail(worker.message());

  std::unique_ptr<HttpServer> http;
  if (!a.metrics.empty()) {
    HttpServerParams hp;
    hp.address = a.metrics;
    Gauge& models = metrics.gauge("hvs_models", "models the worker holds");
    auto h = HttpServer::start(hp, [&](const HttpRequest& r) {
      HttpResponse res;
      if (r.path != "/metrics") {
        res.status = 404;
        res.body = "only /metrics is served here\n";
        return res;
      }
      models.set(static_cast<double>((*store)->current()->models.size()));
      res.content_type = kMetricsContentType;
      res.body = metrics.exposition();
      return res;
    });
    if (!h) return fail("--metrics: " + h.message());
    http = std::move(*h);
    if (!a.metrics_port_file.empty()) {
      const std::string tmp = a.metrics_port_file + ".tmp";
      std::ofstream(tmp) << http->port() << "\n";
      std::rename(tmp.c_str(), a.metrics_port_file.c_str());
    }
  }
  std::fprintf(stderr, "hvs worker %s: pulling jobs from %s (stream %s, consumer %s), %d at a time, %zu model(s), "
               "device %s%s\n",
               (*worker)->name().c_str(), a.queue.nats.c_str(), wp.jobs.stream.c_str(), wp.jobs.durable.c_str(),
               a.concurrency, (*store)->current()->models.size(), (*scheduler)->device().c_str(),
               http ? (", metrics on http://" + http->address() + "/metrics").c_str() : "");
  if ((*worker)->consumer_max_deliver() != a.max_deliver)
    std::fprintf(stderr, "hvs worker: the consumer %s exists with max_deliver %d, which it keeps (--max-deliver %d "
                 "and --ack-wait-s apply when the first worker makes it)\n",
                 wp.jobs.durable.c_str(), (*worker)->consumer_max_deliver(), a.max_deliver);
  std::fflush(stderr);

  int sig = 0;
  while (sig != SIGTERM && sig != SIGINT) {
    timespec ts{0, 200'000'000};
    sig = sigtimedwait(&sigs, nullptr, &ts);
  }
  std::fprintf(stderr, "hvs worker: %s: draining (%d job(s) in flight)\n", sig == SIGTERM ? "SIGTERM" : "SIGINT",
               (*worker)->in_flight());
  std::fflush(stderr);
  (*worker)->drain();
  (*worker)->join();
  (*scheduler)->drain();
  if (http) http->stop();
  std::fprintf(stderr, "hvs worker: drained, exiting\n");
  return 0;
}

}  // namespace hvs::app
