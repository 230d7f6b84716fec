// `hvs serve`: the gRPC service with health, reflection, TLS, a bearer token, Prometheus metrics, an access
// log, and a graceful drain on SIGTERM.
#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/grpcpp.h>
#include <grpcpp/health_check_service_interface.h>
#include <malloc.h>
#include <signal.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <thread>

#include "core/loader_util.hpp"
#include "app/command_util.hpp"
#include "server/http_server.hpp"
#include "hvs/v1/verifier.pb.h"
#include "pipeline/params_json.hpp"
#include "server/service.hpp"
#include "server/web_view.hpp"

namespace hvs::app {
using namespace hvs::server;
namespace {

Result<std::string> read_text_file(const std::string& path, const char* what) {
  auto bytes = detail::read_file_bytes(path);
  if (!bytes) return Error{std::string(what) + " " + bytes.message()};
  return bytes;
}

constexpr const char* kServiceName = "hvs.v1.HypothesisVerifier";

}  // namespace

int run_serve(const ServeCommandArgs& a) {
  // verifier.pb.cc holds only the service's file descriptor, which server reflection serves; nothing else
  // references it, so without this the linker would drop it from the static hvs_proto library.
  [[maybe_unused]] static const void* volatile keep_descriptor = &descriptor_table_hvs_2fv1_2fverifier_2eproto;
  // glibc gives each allocating thread its own heap arena, and the renderer keeps freed heap memory mapped
  // (GpuRendererOptions::keep_heap_mapped, for lavapipe's speed): so every gRPC thread that ever held a
  // frame kept its own high-water mark. Resident memory rose 41 % over a 5-minute soak at 16 clients with
  // glibc's default arenas, 12.5 % with two, and stays flat with one, at the same throughput
  // (bench/README.md "Service"). Set before any thread starts.
  mallopt(M_ARENA_MAX, 1);
  auto fail = [](const std::string& m) {
    std::fprintf(stderr, "hvs serve: %s\n", m.c_str());
    return 2;
  };
  // SIGTERM / SIGINT are taken by sigtimedwait below: block them before any thread starts (threads inherit).
  sigset_t sigs = block_stop_signals();

  ServiceParams sp;
  sp.limits.max_hypotheses = a.max_hypotheses;
  sp.limits.max_pixels = a.max_pixels;
  if (a.max_hypotheses < 1 || a.max_pixels < 1) return fail("--max-hypotheses and --max-pixels must be >= 1");
  if (!a.token_file.empty()) {
    auto t = first_line_of(a.token_file, "--token-file");
    if (!t) return fail(t.message());
    sp.token = *t;
  }
  std::shared_ptr<grpc::ServerCredentials> creds;
  if (!a.tls_cert.empty() || !a.tls_key.empty()) {
    if (a.tls_cert.empty() || a.tls_key.empty()) return fail("--tls-cert and --tls-key go together");
    auto cert = read_text_file(a.tls_cert, "--tls-cert");
    if (!cert) return fail(cert.message());
    auto key = read_text_file(a.tls_key, "--tls-key");
    if (!key) return fail(key.message());
    grpc::SslServerCredentialsOptions o;
    o.pem_key_cert_pairs.push_back({*key, *cert});
    if (!a.tls_client_ca.empty()) {
      auto ca = read_text_file(a.tls_client_ca, "--tls-client-ca");
      if (!ca) return fail(ca.message());
      o.pem_root_certs = *ca;
      o.client_certificate_request = GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY;
    }
    creds = grpc::SslServerCredentials(o);
  } else {
    if (!a.tls_client_ca.empty()) return fail("--tls-client-ca needs --tls-cert and --tls-key");
    creds = grpc::InsecureServerCredentials();
  }

  auto store = ModelStore::open(a.models);
  if (!store) return fail(store.message());
  for (const std::string& e : (*store)->load_errors()) std::fprintf(stderr, "hvs serve: model skipped: %s\n", e.c_str());

  MetricsRegistry metrics;
  Histogram& batch_requests = metrics.histogram("hvs_batch_requests", "requests merged into one device batch", {},
                                                {1, 2, 4, 8, 16, 32, 64});
  Histogram& batch_hyps = metrics.histogram("hvs_batch_hypotheses", "hypotheses in one device batch", {},
                                            {1, 4, 16, 64, 256, 1024, 4096});
  Histogram& device_s = metrics.histogram("hvs_device_seconds", "render + score (+ search) time of one device batch");
  SchedulerParams schp;
  schp.backend = a.backend;
  schp.device = a.device;
  schp.queue_capacity = a.queue;
  schp.batch_wait_s = a.batch_wait_ms / 1000.0;
  if (!a.params.empty()) {  // validated here, before the server takes a request
    auto settings = pipeline::load_settings(a.params);
    if (!settings) return fail(settings.message());
    schp.settings = std::move(*settings);
  }
  if (!a.cascade.empty()) schp.settings.verify.cascade.enabled = a.cascade == "on";
  auto scheduler = Scheduler::start(schp, **store, [&](int reqs, int hyps, double s) {
    batch_requests.observe(reqs);
    batch_hyps.observe(hyps);
    device_s.observe(s);
  });
  if (!scheduler) return fail(scheduler.message());

  FILE* log_file = nullptr;
  if (a.access_log == "-") {
    log_file = stderr;
  } else if (!a.access_log.empty()) {
    log_file = std::fopen(a.access_log.c_str(), "a");
    if (!log_file) return fail("--access-log " + a.access_log + ": cannot be opened for appending");
  }
  AccessLog log(log_file);
  VerifierService service(sp, **store, **scheduler, metrics, log_file ? &log : nullptr);

  Gauge& queue_depth = metrics.gauge("hvs_queue_depth", "requests waiting for the device");
  Gauge& in_flight = metrics.gauge("hvs_in_flight", "RPCs being handled");
  Gauge& models_gauge = metrics.gauge("hvs_models", "models the server holds");
  Gauge& serving = metrics.gauge("hvs_serving", "1 while serving, 0 while draining or with the device lost");
  Counter& merged = metrics.counter("hvs_merged_requests_total", "requests that shared a device batch with others");
  Counter& expired = metrics.counter("hvs_jobs_expired_total",
                                     "queued requests not run because their deadline passed or the caller left");
  uint64_t expired_seen = 0;
  std::unique_ptr<HttpServer> http;
  uint64_t merged_seen = 0;  // what hvs_merged_requests_total has been given so far
  std::mutex merged_mutex;
  if (!a.metrics.empty()) {
    HttpServerParams hp;
    hp.address = a.metrics;
    auto h = HttpServer::start(hp, [&](const HttpRequest& r) {
      HttpResponse res;
      if (r.path != "/metrics") {
        res.status = 404;
        res.body = "only /metrics is served here\n";
        return res;
      }
      queue_depth.set(static_cast<double>((*scheduler)->queue_depth()));
      in_flight.set(service.in_flight());
      models_gauge.set(static_cast<double>((*store)->current()->models.size()));
      serving.set(service.draining() || (*scheduler)->device_lost() ? 0 : 1);
      {
        std::lock_guard lock(merged_mutex);
        const uint64_t m = (*scheduler)->stats().merged_requests;
        merged.inc(static_cast<double>(m - merged_seen));
        merged_seen = m;
        const uint64_t e = (*scheduler)->stats().jobs_expired;
        expired.inc(static_cast<double>(e - expired_seen));
        expired_seen = e;
      }
      res.content_type = kMetricsContentType;
      res.body = metrics.exposition();
      return res;
    });
    if (!h) return fail("--metrics: " + h.message());
    http = std::move(*h);
  }

  std::unique_ptr<WebView> web;
  if (!a.web.empty()) {
    WebViewParams wp;
    wp.address = a.web;
    wp.web_dir = a.web_dir.empty() ? HVS_WEB_DIR : a.web_dir;
    wp.three_dir = a.three_dir.empty() ? HVS_THREE_DIR : a.three_dir;
    wp.token = sp.token;
    auto w = WebView::start(wp, **store, **scheduler);
    if (!w) return fail(w.message());
    web = std::move(*w);
    service.set_view(web.get());
    if (!a.web_port_file.empty()) {
      const std::string tmp = a.web_port_file + ".tmp";
      std::ofstream(tmp) << web->port() << "\n";
      std::rename(tmp.c_str(), a.web_port_file.c_str());
    }
  }

  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  int port = 0;
  builder.AddListeningPort(a.listen, creds, &port);
  builder.SetMaxReceiveMessageSize(a.max_message_mb << 20);
  if (a.max_connection_age_s > 0) {
    builder.AddChannelArgument(GRPC_ARG_MAX_CONNECTION_AGE_MS, static_cast<int>(a.max_connection_age_s * 1000));
    builder.AddChannelArgument(GRPC_ARG_MAX_CONNECTION_AGE_GRACE_MS, static_cast<int>(a.drain_timeout_s * 1000));
  }
  builder.RegisterService(&service);
  std::unique_ptr<grpc::Server> server = builder.BuildAndStart();
  if (!server || port == 0) return fail("cannot listen on " + a.listen + " (address in use or not valid?)");
  auto* health = server->GetHealthCheckService();
  health->SetServingStatus(true);
  health->SetServingStatus(kServiceName, true);
  if (!a.port_file.empty()) {
    const std::string tmp = a.port_file + ".tmp";
    std::ofstream(tmp) << port << "\n";
    std::rename(tmp.c_str(), a.port_file.c_str());
  }
  const std::string host = a.listen.substr(0, a.listen.rfind(':'));
  std::fprintf(stderr, "hvs serve: listening on %s:%d (%s%s), %zu model(s), device %s%s%s\n", host.c_str(), port,
               a.tls_cert.empty() ? "plaintext" : "TLS",
               a.tls_client_ca.empty() ? "" : ", client certificates required", (*store)->current()->models.size(),
               (*scheduler)->device().c_str(), sp.token.empty() ? "" : ", bearer token required",
               http ? (", metrics on http://" + http->address() + "/metrics").c_str() : "");
  if (web) std::fprintf(stderr, "hvs serve: web view on http://%s/%s\n", web->address().c_str(),
                        sp.token.empty() ? "" : "?token=<token>");
  std::fflush(stderr);

  // Wait for SIGTERM / SIGINT; meanwhile report a lost device as NOT_SERVING.
  int sig = 0;
  bool lost_reported = false;
  for (;;) {
    timespec ts{0, 200'000'000};
    sig = sigtimedwait(&sigs, nullptr, &ts);
    if (sig == SIGTERM || sig == SIGINT) break;
    if ((*scheduler)->device_lost() && !lost_reported) {
      health->SetServingStatus(false);
      health->SetServingStatus(kServiceName, false);
      std::fprintf(stderr, "hvs serve: the Vulkan device was lost: NOT_SERVING\n");
      lost_reported = true;
    }
  }
  std::fprintf(stderr, "hvs serve: %s: draining (%d call(s) in flight, up to %.0f s)\n",
               sig == SIGTERM ? "SIGTERM" : "SIGINT", service.in_flight(), a.drain_timeout_s);
  std::fflush(stderr);
  health->SetServingStatus(false);
  health->SetServingStatus(kServiceName, false);
  service.set_draining();
  const auto deadline = std::chrono::system_clock::now() +
                        std::chrono::milliseconds(static_cast<long>(a.drain_timeout_s * 1000));
  // The calls in flight finish while the server still listens, and it keeps listening for at least kLinger (as
  // a load balancer or a client's resolver takes a moment to see it leave): a call that arrives meanwhile gets
  // the service's UNAVAILABLE ("draining; retry on another server"), which clients retry elsewhere, rather than
  // the CANCELLED that gRPC gives calls caught by its own shutdown.
  constexpr std::chrono::milliseconds kLinger{500};
  const auto linger_until = std::min(deadline, std::chrono::system_clock::now() + kLinger);
  while ((service.in_flight() > 0 || std::chrono::system_clock::now() < linger_until) &&
         std::chrono::system_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  server->Shutdown(deadline);
  (*scheduler)->drain();
  if (http) http->stop();
  if (web) {
    service.set_view(nullptr);
    web->stop();
  }
  std::fprintf(stderr, "hvs serve: drained, exiting\n");
  if (log_file && log_file != stderr) std::fclose(log_file);
  return 0;
}

}  // namespace hvs::app
