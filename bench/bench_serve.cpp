// Load generator for `hvs serve` (the gRPC service): K client threads send requests back to back for T seconds
// and the benchmark reports throughput, latency percentiles, errors by status code, the server's own Timing
// (queue_s, verify_s, batch_requests) and, when it started the server itself, the server's resident memory
// before, during (sampled every second) and after the load. It then times the batch CLI (`hvs verify`) on
// the same frame and hypotheses, so that server and CLI can be compared in one run.
//
// Workloads (one frame of a BOP dataset, the first image of --hypotheses unless --scene/--im-id):
//   verify       Verify of the frame with all its hypotheses, scene search exhaustive (the CLI's default)
//   verify-none  the same with options.search = "none" (independent verdicts: mergeable)
//   score        ScorePose of one hypothesis per request, each client cycling through the hypotheses
//                (mergeable: concurrent requests on the same frame share one device batch)
//
// Clients: one channel (make_channel) shared by K threads, each with its own stub. Channels that make_channel
// builds with the same target and arguments would share one connection through gRPC's global subchannel pool
// anyway, so "one channel each" would be the same TCP connection with more bookkeeping; K concurrent streams
// on one HTTP/2 connection is also what a multi-threaded client process does.
//
// Usage:
//   bench_serve (--server HOST:PORT [--server-pid PID] | --spawn "hvs serve ARGS...")
//               --dataset ROOT --hypotheses H.csv [--workload verify|score|verify-none]
//               [--clients K[,K2,...]] [--seconds T] [--warmup N] [--token-file F] [--json out.json]
//               [--hvs PATH] [--cli-runs N] [--cli-images S] [--cli-backend gpu|cpu] [--deadline-s D]
//               [--scene S --im-id I] [--pixel-stride P]
//
// --spawn: the words of the server command (split at spaces, no quoting); a leading "hvs" is replaced by
// --hvs (default: ../app/hvs beside this binary). --port-file (a temporary file) and, when missing,
// --listen 127.0.0.1:0 are added. The server's stdout/stderr go to a log file named in the output.
// Several --clients values run one after the other against the same server (a warm-up before each).
//
// The CLI timing: `hvs verify` run --cli-runs times (default 5) on a temporary copy of the dataset whose test/
// holds the frame's scene --cli-images times (symlinks, default 5), so every process verifies the same work
// several times: the report's per-image time_s and timing.verify_s for the first image (cold: first use of
// the device in that process) and the others (warm, like a running server), medians over all runs. The
// process's wall time is reported too, but it is dominated by start-up (Vulkan instance, model load).
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <latch>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <numeric>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "core/bop.hpp"
#include "server/client.hpp"
#include "server/convert.hpp"
#include "bench/serve_process.hpp"

namespace fs = std::filesystem;
using json = nlohmann::json;
using Clock = std::chrono::steady_clock;
using namespace hvs;
using namespace hvs::bench;

namespace {

double seconds_since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

double quantile(std::vector<double> v, double q) {  // nearest rank
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  size_t i = static_cast<size_t>(std::ceil(q * static_cast<double>(v.size())));
  return v[std::clamp<size_t>(i == 0 ? 0 : i - 1, 0, v.size() - 1)];
}
double median(const std::vector<double>& v) { return quantile(v, 0.5); }
double mean(const std::vector<double>& v) {
  return v.empty() ? NAN : std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
}

const char* code_name(int c) {
  static const char* names[] = {"OK", "CANCELLED", "UNKNOWN", "INVALID_ARGUMENT", "DEADLINE_EXCEEDED", "NOT_FOUND",
                                "ALREADY_EXISTS", "PERMISSION_DENIED", "RESOURCE_EXHAUSTED", "FAILED_PRECONDITION",
                                "ABORTED", "OUT_OF_RANGE", "UNIMPLEMENTED", "INTERNAL", "UNAVAILABLE", "DATA_LOSS",
                                "UNAUTHENTICATED"};
  return c >= 0 && c <= 16 ? names[c] : "?";
}

struct Args {
  std::string server, spawn, hvs_bin, dataset, hypotheses, token_file, json_out, workload = "verify";
  std::string cli_backend;
  std::vector<int> clients{1};
  double seconds = 20, deadline_s = 120;
  int warmup = 5, cli_runs = 5, cli_images = 5, scene = -1, im_id = -1, pixel_stride = 1;
  pid_t server_pid = 0;
};

// ---- the load ---------------------------------------------------------------------------------------------

struct Work {
  std::string workload;
  v1::VerifyRequest verify;                 // verify, verify-none
  std::vector<v1::ScorePoseRequest> score;  // score: one per hypothesis
  int hypotheses = 0;
};

struct Sample {
  double latency_s = 0, queue_s = NAN, verify_s = NAN, total_s = NAN;
  int code = 0, batch_requests = 0;
};

struct Caller {
  std::unique_ptr<v1::HypothesisVerifier::Stub> stub;
  const server::ChannelOptions* co = nullptr;
  double deadline_s = 120;
  std::map<int, std::string> first_message;  // by status code

  Sample call(const Work& w, size_t n, const std::string& id) {
    Sample s;
    grpc::ClientContext ctx;
    server::prepare_context(ctx, *co, deadline_s, id);
    grpc::Status st;
    const auto t0 = Clock::now();
    if (w.workload == "score") {
      v1::ScorePoseResponse res;
      st = stub->ScorePose(&ctx, w.score[n % w.score.size()], &res);
      s.latency_s = seconds_since(t0);
      if (st.ok()) {
        s.queue_s = res.timing().queue_s(), s.verify_s = res.timing().verify_s(), s.total_s = res.timing().total_s();
        s.batch_requests = res.timing().batch_requests();
      }
    } else {
      v1::VerifyResponse res;
      st = stub->Verify(&ctx, w.verify, &res);
      s.latency_s = seconds_since(t0);
      if (st.ok()) {
        s.queue_s = res.timing().queue_s(), s.verify_s = res.timing().verify_s(), s.total_s = res.timing().total_s();
        s.batch_requests = res.timing().batch_requests();
        if (res.verifications_size() != w.hypotheses) {  // a wrong answer counts as an error
          st = grpc::Status(grpc::StatusCode::DATA_LOSS, "response has " + std::to_string(res.verifications_size()) +
                                                             " verifications, the request " +
                                                             std::to_string(w.hypotheses) + " hypotheses");
        }
      }
    }
    s.code = st.error_code();
    if (!st.ok() && !first_message.count(s.code)) first_message[s.code] = st.error_message();
    return s;
  }
};

struct RssTrace {
  std::vector<std::pair<double, long>> samples;  // (s since load start, kB)
  long before = 0, after = 0, max = 0, hwm_after = 0;
};

json run_phase(const Work& w, const std::shared_ptr<grpc::Channel>& channel, const server::ChannelOptions& co,
               const Args& a, int clients, pid_t pid) {
  std::vector<Caller> callers(clients);
  for (auto& c : callers) c.stub = v1::HypothesisVerifier::NewStub(channel), c.co = &co, c.deadline_s = a.deadline_s;

  // Warm-up: every client, concurrently, so that the server's threads and arenas exist before "before".
  std::atomic<int> warm_errors{0};
  {
    std::vector<std::thread> ts;
    for (int k = 0; k < clients; ++k)
      ts.emplace_back([&, k] {
        for (int i = 0; i < a.warmup; ++i)
          if (callers[k].call(w, static_cast<size_t>(k + i), "warmup-" + std::to_string(k) + "-" + std::to_string(i))
                  .code)
            ++warm_errors;
      });
    for (auto& t : ts) t.join();
  }
  RssTrace rss;
  if (pid) std::this_thread::sleep_for(std::chrono::milliseconds(500)), rss.before = rss_kb(pid).first;

  std::vector<std::vector<Sample>> per(clients);
  std::latch start(clients + 1);
  std::atomic<bool> stop_sampling{false};
  Clock::time_point t_start;
  std::vector<std::thread> ts;
  for (int k = 0; k < clients; ++k)
    ts.emplace_back([&, k] {
      start.arrive_and_wait();
      const auto end = t_start + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(a.seconds));
      size_t n = static_cast<size_t>(k);
      for (int i = 0; Clock::now() < end; ++i, ++n)
        per[k].push_back(callers[k].call(w, n, "bench-" + std::to_string(k) + "-" + std::to_string(i)));
    });
  t_start = Clock::now();
  start.arrive_and_wait();
  std::thread sampler;
  if (pid)
    sampler = std::thread([&] {
      for (int i = 1; !stop_sampling; ++i) {
        std::this_thread::sleep_until(t_start + std::chrono::seconds(i));
        if (stop_sampling) break;
        const long kb = rss_kb(pid).first;
        rss.samples.push_back({seconds_since(t_start), kb});
        rss.max = std::max(rss.max, kb);
      }
    });
  for (auto& t : ts) t.join();
  const double elapsed = seconds_since(t_start);
  stop_sampling = true;
  if (sampler.joinable()) sampler.join();
  if (pid) {
    std::this_thread::sleep_for(std::chrono::seconds(2));  // let the last responses' buffers go
    auto [r, h] = rss_kb(pid);
    rss.after = r, rss.hwm_after = h;
    rss.max = std::max({rss.max, rss.before, rss.after});
  }

  std::vector<double> lat, queue, verify, total, batch;
  std::map<int, int> errors;
  std::map<int, std::string> messages;
  for (int k = 0; k < clients; ++k) {
    for (const Sample& s : per[k]) {
      if (s.code) {
        ++errors[s.code];
        continue;
      }
      lat.push_back(s.latency_s), queue.push_back(s.queue_s), verify.push_back(s.verify_s), total.push_back(s.total_s);
      batch.push_back(s.batch_requests);
    }
    for (auto& [c, m] : callers[k].first_message) messages.emplace(c, m);
  }
  int n_err = 0;
  json err = json::object();
  for (auto& [c, n] : errors) err[code_name(c)] = {{"count", n}, {"first_message", messages[c]}}, n_err += n;
  json j = {{"clients", clients},
            {"workload", w.workload},
            {"hypotheses_per_request", w.workload == "score" ? 1 : w.hypotheses},
            {"seconds", elapsed},
            {"ok", lat.size()},
            {"errors", n_err},
            {"errors_by_code", err},
            {"warmup_errors", warm_errors.load()},
            {"throughput_rps", static_cast<double>(lat.size()) / elapsed},
            {"latency_s", {{"p50", quantile(lat, 0.5)}, {"p90", quantile(lat, 0.9)}, {"p99", quantile(lat, 0.99)},
                           {"mean", mean(lat)}, {"max", quantile(lat, 1.0)}}},
            {"server_queue_s_p50", median(queue)},
            {"server_verify_s_p50", median(verify)},
            {"server_verify_s_p90", quantile(verify, 0.9)},
            {"server_total_s_p50", median(total)},
            {"batch_requests_mean", mean(batch)},
            {"batch_requests_max", quantile(batch, 1.0)}};
  if (pid) {
    json samples = json::array();
    for (auto& [t, kb] : rss.samples) samples.push_back({t, kb});
    const double growth = rss.before ? 100.0 * static_cast<double>(rss.after - rss.before) / rss.before : NAN;
    j["rss_kb"] = {{"before", rss.before}, {"after", rss.after}, {"max_sampled", rss.max},
                   {"vmhwm_after", rss.hwm_after}, {"growth_pct", growth}, {"samples", samples}};
  }
  return j;
}

// ---- the batch CLI on the same work -------------------------------------------------------------------------

json run_cli(const Args& a, const std::vector<BopResultRow>& rows, const std::string& search,
             const std::string& backend) {
  json out = {{"runs", a.cli_runs}, {"images_per_run", a.cli_images}, {"search", search}, {"backend", backend}};
  // Two temporary folders: `data` (the dataset: symlinks to its models etc. and to the scene, read only) and
  // `work` (everything written: the hypotheses of the copies, results, reports), so that nothing is ever
  // written through a symlink into the real dataset.
  char tmpl[] = "/tmp/bench_serve_cli_XXXXXX";
  if (!mkdtemp(tmpl)) return std::perror("mkdtemp"), out;
  const fs::path top = tmpl, dir = top / "data", work = top / "work", root = fs::absolute(a.dataset);
  std::error_code ec;
  fs::create_directories(dir / "test");
  fs::create_directories(work);
  for (const auto& e : fs::directory_iterator(root))
    if (e.path().filename() != "test") fs::create_symlink(e.path(), dir / e.path().filename(), ec);
  char scene_dir[16];
  std::snprintf(scene_dir, sizeof scene_dir, "%06d", rows.front().scene_id);
  std::vector<BopResultRow> copies;
  for (int s = 1; s <= a.cli_images; ++s) {
    char name[16];
    std::snprintf(name, sizeof name, "%06d", s);
    fs::create_directory_symlink(root / "test" / scene_dir, dir / "test" / name, ec);
    for (BopResultRow r : rows) r.scene_id = s, copies.push_back(r);
  }
  const std::string hyp = (work / "hypotheses.csv").string();
  if (Status st = write_bop_results(hyp, copies); !st) {
    std::fprintf(stderr, "bench_serve: %s\n", st.message().c_str());
    return out;
  }
  std::vector<double> wall, cold_time, cold_verify, warm_time, warm_verify;
  for (int run = 0; run < a.cli_runs; ++run) {
    const std::string report = (work / ("report" + std::to_string(run) + ".json")).string();
    std::vector<std::string> words = {a.hvs_bin,   "verify",     "--dataset",  dir.string(), "--hypotheses",
                                      hyp,         "--out",      (work / "r.csv").string(),   "--report",
                                      report,      "--no-progress", "--backend", backend,     "--search",
                                      search,      "--pixel-stride", std::to_string(a.pixel_stride)};
    const auto t0 = Clock::now();
    const pid_t pid = fork();
    if (pid == 0) {
      const int nul = open("/dev/null", O_WRONLY);
      if (nul >= 0) dup2(nul, 1), dup2(nul, 2);
      std::vector<char*> argv;
      for (auto& w : words) argv.push_back(w.data());
      argv.push_back(nullptr);
      execv(argv[0], argv.data());
      _exit(127);
    }
    int st = 0;
    waitpid(pid, &st, 0);
    wall.push_back(seconds_since(t0));
    if (!WIFEXITED(st) || WEXITSTATUS(st) != 0) {
      std::fprintf(stderr, "bench_serve: hvs verify run %d exited with status %d\n", run, st);
      out["failed_runs"] = out.value("failed_runs", 0) + 1;
      continue;
    }
    std::ifstream in(report);
    json r = json::parse(in, nullptr, false);
    if (r.is_discarded()) continue;
    int i = 0;
    for (const json& im : r["images"]) {
      const double t = im.value("time_s", NAN), v = im["timing"].value("verify_s", NAN);
      (i++ == 0 ? cold_time : warm_time).push_back(t);
      (i == 1 ? cold_verify : warm_verify).push_back(v);
    }
  }
  fs::remove_all(top, ec);  // removes the symlinks, not what they point to
  out["wall_s_median"] = median(wall);
  out["cold_image_time_s_median"] = median(cold_time);
  out["cold_image_verify_s_median"] = median(cold_verify);
  out["warm_image_time_s_median"] = median(warm_time);
  out["warm_image_verify_s_median"] = median(warm_verify);
  out["warm_images"] = warm_time.size();
  return out;
}

// ---- main -------------------------------------------------------------------------------------------------

int usage() {
  std::fprintf(stderr,
               "usage: bench_serve (--server HOST:PORT [--server-pid PID] | --spawn \"hvs serve ARGS...\") --dataset "
               "ROOT --hypotheses H.csv [--workload verify|score|verify-none] [--clients K[,K...]] [--seconds T] "
               "[--warmup N] [--token-file F] [--json out.json] [--hvs PATH] [--cli-runs N] [--cli-images S] "
               "[--cli-backend gpu|cpu] [--deadline-s D] [--scene S --im-id I] [--pixel-stride P]\n");
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  Args a;
  {
    std::error_code ec;
    const fs::path self = fs::read_symlink("/proc/self/exe", ec);
    a.hvs_bin = ec ? "build/app/hvs" : (self.parent_path().parent_path() / "app" / "hvs").string();
  }
  for (int i = 1; i < argc; ++i) {
    const std::string k = argv[i];
    auto val = [&]() -> std::string {
      if (i + 1 >= argc) std::fprintf(stderr, "bench_serve: %s needs a value\n", k.c_str()), std::exit(usage());
      return argv[++i];
    };
    if (k == "--server") a.server = val();
    else if (k == "--server-pid") a.server_pid = std::atoi(val().c_str());
    else if (k == "--spawn") a.spawn = val();
    else if (k == "--hvs") a.hvs_bin = val();
    else if (k == "--dataset") a.dataset = val();
    else if (k == "--hypotheses") a.hypotheses = val();
    else if (k == "--token-file") a.token_file = val();
    else if (k == "--json") a.json_out = val();
    else if (k == "--workload") a.workload = val();
    else if (k == "--seconds") a.seconds = std::atof(val().c_str());
    else if (k == "--deadline-s") a.deadline_s = std::atof(val().c_str());
    else if (k == "--warmup") a.warmup = std::atoi(val().c_str());
    else if (k == "--cli-runs") a.cli_runs = std::atoi(val().c_str());
    else if (k == "--cli-images") a.cli_images = std::max(1, std::atoi(val().c_str()));
    else if (k == "--cli-backend") a.cli_backend = val();
    else if (k == "--scene") a.scene = std::atoi(val().c_str());
    else if (k == "--im-id") a.im_id = std::atoi(val().c_str());
    else if (k == "--pixel-stride") a.pixel_stride = std::atoi(val().c_str());
    else if (k == "--clients") {
      a.clients.clear();
      for (const auto& c : split(val(), ',')) a.clients.push_back(std::max(1, std::atoi(c.c_str())));
    } else if (k == "-h" || k == "--help") return usage(), 0;
    else return std::fprintf(stderr, "bench_serve: unknown argument %s\n", k.c_str()), usage();
  }
  if (a.server.empty() == a.spawn.empty() || a.dataset.empty() || a.hypotheses.empty() || a.clients.empty())
    return usage();
  if (a.workload != "verify" && a.workload != "verify-none" && a.workload != "score")
    return std::fprintf(stderr, "bench_serve: --workload must be verify, verify-none or score\n"), 2;

  // The frame and its hypotheses.
  auto ds = open_bop_dataset(a.dataset);
  if (!ds) return std::fprintf(stderr, "bench_serve: %s\n", ds.message().c_str()), 2;
  auto csv = read_bop_results(a.hypotheses);
  if (!csv) return std::fprintf(stderr, "bench_serve: %s\n", csv.message().c_str()), 2;

  server::ChannelOptions co;
  if (!a.token_file.empty()) {
    std::ifstream in(a.token_file);
    std::getline(in, co.token);
    while (!co.token.empty() && (co.token.back() == '\r' || co.token.back() == ' ')) co.token.pop_back();
    if (co.token.empty()) return std::fprintf(stderr, "bench_serve: --token-file %s: no token\n", a.token_file.c_str()), 2;
  }

  Spawned spawned;
  std::string backend = "gpu";
  if (!a.spawn.empty()) {
    if (!spawn_server(a.spawn, a.hvs_bin, spawned, backend)) {
      double s = 0;
      stop_server(spawned, s);
      return 1;
    }
    co.target = spawned.target;
  } else {
    co.target = a.server;
  }
  if (!a.cli_backend.empty()) backend = a.cli_backend;
  const pid_t pid = spawned.pid ? spawned.pid : a.server_pid;
  auto channel = server::make_channel(co);

  // Only hypotheses of models the server has (as `hvs client verify` and `hvs verify` skip the others).
  std::set<int> known;
  {
    auto stub = v1::HypothesisVerifier::NewStub(channel);
    grpc::ClientContext ctx;
    server::prepare_context(ctx, co, 30, "models");
    v1::ListModelsResponse res;
    grpc::Status st = stub->ListModels(&ctx, {}, &res);
    if (!st.ok()) {
      std::fprintf(stderr, "bench_serve: ListModels: %s: %s\n", code_name(st.error_code()), st.error_message().c_str());
      double s = 0;
      stop_server(spawned, s);
      return 1;
    }
    for (const auto& m : res.models())
      if (auto id = server::model_id_of(m.class_id(), "class_id")) known.insert(*id);
  }
  std::vector<BopResultRow> rows;
  for (const BopResultRow& r : csv->rows) {
    if (a.scene >= 0 && r.scene_id != a.scene) continue;
    if (a.im_id >= 0 && r.im_id != a.im_id) continue;
    if (!rows.empty() && (r.scene_id != rows.front().scene_id || r.im_id != rows.front().im_id)) continue;
    if (known.count(r.hypothesis.model_id)) rows.push_back(r);
  }
  if (rows.empty()) {
    std::fprintf(stderr, "bench_serve: no hypotheses of the server's models for the image asked for\n");
    double s = 0;
    stop_server(spawned, s);
    return 1;
  }
  auto frame = load_bop_frame(*ds, rows.front().scene_id, rows.front().im_id);
  if (!frame) return std::fprintf(stderr, "bench_serve: %s\n", frame.message().c_str()), 2;

  Work w;
  w.workload = a.workload;
  w.hypotheses = static_cast<int>(rows.size());
  char frame_id[64];
  std::snprintf(frame_id, sizeof frame_id, "%06d_%06d", rows.front().scene_id, rows.front().im_id);
  v1::Frame pf;
  if (Status st = server::to_proto(*frame, frame_id, server::FrameEncoding{}, &pf); !st)
    return std::fprintf(stderr, "bench_serve: %s\n", st.message().c_str()), 2;
  *w.verify.mutable_frame() = pf;
  for (const BopResultRow& r : rows) server::to_proto(r.hypothesis, "line_" + std::to_string(r.line), w.verify.add_detections());
  w.verify.mutable_options()->set_search(a.workload == "verify" ? "exhaustive" : "none");
  w.verify.mutable_options()->set_pixel_stride(a.pixel_stride);
  for (const BopResultRow& r : rows) {
    v1::ScorePoseRequest s;
    *s.mutable_frame() = pf;
    s.set_class_id(server::class_id_of(r.hypothesis.model_id));
    server::to_proto(r.hypothesis.T_cam_model, s.mutable_transform());
    s.set_pixel_stride(a.pixel_stride);
    w.score.push_back(std::move(s));
  }
  std::printf("workload %s: frame %s (%dx%d, request %.2f MB), %d hypotheses; %.0f s per phase, warm-up %d call(s) "
              "per client\n",
              a.workload.c_str(), frame_id, frame->camera.width, frame->camera.height,
              static_cast<double>(a.workload == "score" ? w.score[0].ByteSizeLong() : w.verify.ByteSizeLong()) / 1e6,
              w.hypotheses, a.seconds, a.warmup);
  std::fflush(stdout);

  json result = {{"workload", a.workload}, {"target", co.target}, {"frame", frame_id}, {"hypotheses", w.hypotheses},
                 {"spawn", a.spawn}, {"phases", json::array()}};
  std::printf("\n| clients | ok | errors | req/s | p50 [ms] | p90 [ms] | p99 [ms] | server verify_s p50 [ms] | "
              "server queue_s p50 [ms] | mean batch_requests | RSS before/after/max [MB] | growth |\n"
              "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|\n");
  std::fflush(stdout);
  for (int k : a.clients) {
    json j = run_phase(w, channel, co, a, k, pid);
    std::string rss = "-", growth = "-";
    if (j.contains("rss_kb")) {
      char b[96];
      std::snprintf(b, sizeof b, "%.1f / %.1f / %.1f", j["rss_kb"]["before"].get<double>() / 1024,
                    j["rss_kb"]["after"].get<double>() / 1024, j["rss_kb"]["max_sampled"].get<double>() / 1024);
      rss = b;
      std::snprintf(b, sizeof b, "%+.1f %%", j["rss_kb"]["growth_pct"].get<double>());
      growth = b;
    }
    std::printf("| %d | %d | %d | %.2f | %.1f | %.1f | %.1f | %.1f | %.1f | %.2f | %s | %s |\n", k,
                j["ok"].get<int>(), j["errors"].get<int>(), j["throughput_rps"].get<double>(),
                1e3 * j["latency_s"]["p50"].get<double>(), 1e3 * j["latency_s"]["p90"].get<double>(),
                1e3 * j["latency_s"]["p99"].get<double>(), 1e3 * j["server_verify_s_p50"].get<double>(),
                1e3 * j["server_queue_s_p50"].get<double>(), j["batch_requests_mean"].get<double>(), rss.c_str(),
                growth.c_str());
    for (auto& [code, e] : j["errors_by_code"].items())
      std::printf("|  | errors %s: %d, first: %s |\n", code.c_str(), e["count"].get<int>(),
                  e["first_message"].get<std::string>().c_str());
    if (j["warmup_errors"].get<int>()) std::printf("|  | warm-up errors: %d |\n", j["warmup_errors"].get<int>());
    std::fflush(stdout);
    result["phases"].push_back(j);
  }

  if (spawned.pid) {
    double stop_s = 0;
    const int code = stop_server(spawned, stop_s);
    result["server_exit"] = {{"code", code}, {"after_sigterm_s", stop_s}, {"log", spawned.log}};
    std::printf("\nserver: SIGTERM -> exit %d after %.2f s (log %s)\n", code, stop_s, spawned.log.c_str());
  }

  if (a.cli_runs > 0) {
    const std::string search = a.workload == "verify" ? "exhaustive" : "none";
    json cli = run_cli(a, rows, search, backend);
    result["cli"] = cli;
    std::printf("\nbatch CLI: hvs verify --backend %s --search %s, %d run(s) x %d copies of the frame: wall %.3f s per "
                "process; per image time_s cold %.1f ms, warm %.1f ms; verify_s cold %.1f ms, warm %.1f ms (medians)\n",
                backend.c_str(), search.c_str(), a.cli_runs, a.cli_images, cli.value("wall_s_median", NAN),
                1e3 * cli.value("cold_image_time_s_median", NAN), 1e3 * cli.value("warm_image_time_s_median", NAN),
                1e3 * cli.value("cold_image_verify_s_median", NAN), 1e3 * cli.value("warm_image_verify_s_median", NAN));
    // Same units on both sides: one request's latency against the CLI's time for the whole frame (for score, a
    // request is one of the frame's poses), the server's verify_s against the CLI's verify_s (same work only
    // for verify / verify-none), and hypotheses per second.
    const double cli_t = cli.value("warm_image_time_s_median", NAN), cli_v = cli.value("warm_image_verify_s_median", NAN);
    const double cli_hps = w.hypotheses / cli_t;
    const int per_req = a.workload == "score" ? 1 : w.hypotheses;
    std::printf("| clients | p50 latency / CLI warm time_s | server verify_s p50 / CLI warm verify_s | hypotheses/s: "
                "server / CLI (%.0f/s) |\n|---:|---:|---:|---:|\n",
                cli_hps);
    for (auto& j : result["phases"]) {
      const double lat = j["latency_s"]["p50"].get<double>(), sv = j["server_verify_s_p50"].get<double>();
      const double hps = j["throughput_rps"].get<double>() * per_req;
      j["ratio_latency_vs_cli"] = lat / cli_t;
      j["ratio_verify_vs_cli"] = sv / cli_v;
      j["hypotheses_per_s"] = hps;
      j["ratio_hypotheses_per_s_vs_cli"] = hps / cli_hps;
      std::printf("| %d | %.2f | %.2f%s | %.2f |\n", j["clients"].get<int>(), lat / cli_t, sv / cli_v,
                  a.workload == "score" ? " (1 pose vs the frame's)" : "", hps / cli_hps);
    }
    result["cli"]["hypotheses_per_s"] = cli_hps;
  }
  if (!a.json_out.empty()) std::ofstream(a.json_out) << result.dump(2) << "\n";
  int errors = 0;
  for (const auto& j : result["phases"]) errors += j["errors"].get<int>();
  return errors ? 1 : 0;
}
