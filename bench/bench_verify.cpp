// Hypotheses verified per second (render + every cue) on the real LM-O frame, for N hypotheses of the can
// around its ground-truth pose: the GPU batch path (GpuScorer: tiles rendered and scored in place, counters
// read back), the CPU reference (CpuRenderer tiles + score_tile), and a naive path (one full-frame render
// read back per hypothesis, compared on the CPU). Same hypotheses for all three, in one run.
// The cascade (verify/cascade.hpp) section: verify_hypotheses with the cascade on and off, GPU (coarse levels as
// CoarseBackend::Auto picks, and on the device) and CPU reference, for hypotheses within 30 degrees / 15 mm of the
// truth; marginal rate (5,000 vs 50 hypotheses) and the survivors.
// Usage: bench_verify [--data DIR] [--repeats R] [--max-n N] [--naive-max-n N] [--only-gpu N] [--only-cascade]
//                     [--cascade-n N] [--cascade-off 0|1] [--coarse-backend auto|device|cpu] [--first-samples N]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <functional>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "core/bop.hpp"
#include "render/cpu_renderer.hpp"
#include "render/gpu_scorer.hpp"
#include "pipeline/dataset_models.hpp"
#include "verify/cascade.hpp"
#include "verify/gpu_backend.hpp"
#include "verify/sites.hpp"
#include "verify/verifier.hpp"

#include "bench/timing.hpp"

using namespace hvs;

namespace {

using bench::median_seconds;

std::vector<Hypothesis> around(const Pose& gt, int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0, 1);
  std::vector<Hypothesis> out;
  for (int i = 0; i < n; ++i) {
    Pose p = gt;
    const Eigen::Vector3d axis = Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized();
    p.R = Eigen::AngleAxisd(0.3 * g(rng), axis).toRotationMatrix() * gt.R;
    p.t += Eigen::Vector3d(g(rng), g(rng), g(rng)) * 0.03;
    out.push_back({5, p, 0.5});
  }
  return out;
}

/// n hypotheses as a pose estimator gives them: rotated by an angle uniform in [0, max_deg] about a uniformly random
/// axis, moved uniformly within a ball of max_mm.
std::vector<Hypothesis> within(const Pose& gt, int model_id, int n, double max_deg, double max_mm, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0, 1);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<Hypothesis> out;
  for (int i = 0; i < n; ++i) {
    Pose p = gt;
    const Eigen::Vector3d axis = Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized();
    p.R = Eigen::AngleAxisd(max_deg * M_PI / 180 * u(rng), axis).toRotationMatrix() * gt.R;
    Eigen::Vector3d d;
    do d = Eigen::Vector3d(2 * u(rng) - 1, 2 * u(rng) - 1, 2 * u(rng) - 1);
    while (d.squaredNorm() > 1);
    p.t += d * max_mm * 1e-3;
    out.push_back({model_id, p, 0.5});
  }
  return out;
}

/// n hypotheses spread over the instances (model_ids[k], poses[k]), each within 30 degrees / 15 mm of its truth.
std::vector<Hypothesis> around_all(const std::vector<int>& model_ids, const std::vector<Pose>& poses, int n,
                                   unsigned seed) {
  std::vector<Hypothesis> out;
  for (size_t k = 0; k < poses.size(); ++k) {
    const int share = n / static_cast<int>(poses.size()) + (static_cast<int>(k) < n % static_cast<int>(poses.size()));
    auto part = within(poses[k], model_ids[k], share, 30, 15, seed + static_cast<unsigned>(k));
    out.insert(out.end(), part.begin(), part.end());
  }
  return out;
}

/// Rows of the cascade table for one frame: the GPU backend with its coarse levels on the CPU reference (the
/// default on a software device) and on the device itself, the CPU reference; cascade on and off; 50 and 5,000
/// hypotheses.
void cascade_rows(const char* name, const Frame& frame, const std::vector<int>& model_ids,
                  const std::vector<Pose>& poses, EvidenceBackend& gpu, EvidenceBackend& cpu, int repeats,
                  uint32_t first_samples) {
  const auto few = around_all(model_ids, poses, 50, 11), many = around_all(model_ids, poses, 5000, 12);
  struct Config {
    EvidenceBackend* backend;
    CoarseBackend coarse;
    const char* label;
  };
  const bool same = &gpu.coarse_backend(CoarseBackend::Auto) == &gpu;
  const Config configs[] = {
      {&gpu, CoarseBackend::Auto, same ? "GPU (auto: every level)" : "GPU (auto: coarse levels on the CPU reference)"},
      {&gpu, CoarseBackend::Device, "GPU, every level on the device"},
      {&cpu, CoarseBackend::Auto, "CPU reference"}};
  for (const Config& config : configs) {
    EvidenceBackend* b = config.backend;
    for (bool on : {true, false}) {
      if (!on && config.coarse != CoarseBackend::Auto) continue;  // without the cascade there are no coarse levels
      VerifyParams vp;
      vp.cascade.enabled = on;
      vp.cascade.first_samples = first_samples;
      vp.cascade.coarse_backend = config.coarse;
      size_t accepted = 0;
      auto run = [&](const std::vector<Hypothesis>& h) {
        auto r = verify_hypotheses(*b, frame, h, vp);
        if (!r) return (void)std::fprintf(stderr, "bench_verify: %s\n", r.message().c_str());
        accepted = 0;
        for (const HypothesisResult& x : *r) accepted += x.verdict.accepted;
      };
      run(few);  // warm-up
      const double t50 = median_seconds(repeats, [&] { run(few); });
      const double t5k = median_seconds(repeats, [&] { run(many); });
      const CascadeOutcome c = run_cascade(*b, frame, many, vp);
      std::string levels;
      for (size_t k = 0; k < c.scored.size(); ++k)
        if (c.scored[k])
          levels += (levels.empty() ? "" : ", ") + std::to_string(c.scored[k]) + " -> " +
                    std::to_string(c.scored[k] - c.rejected[k]);
      std::printf("| %s | %s | %s | %.1f | %.1f | %.0f | %zu | %.3f (%s) |\n", name,
                  on || b == &cpu ? config.label : "GPU", on ? "on" : "off", t50 * 1e3, t5k * 1e3,
                  4950 / (t5k - t50), accepted, static_cast<double>(c.survivors.size()) / many.size(),
                  on ? levels.c_str() : "-");
    }
  }
}

/// The naive path: the whole frame rendered for one hypothesis, read back, compared pixel by pixel.
long naive_compare(GpuRenderer& r, const ObservedFrame& obs, const Hypothesis& h, float th) {
  auto full = r.render_full(obs.camera, {h});
  if (!full) return 0;
  long inliers = 0;
  for (size_t i = 0; i < full->depth.data.size(); ++i) {
    const float d = full->depth.data[i], o = obs.depth.data[i];
    if (d > 0 && o > 0 && std::abs(d - o) < th) ++inliers;
  }
  return inliers;
}

}  // namespace

int main(int argc, char** argv) {
  std::string data = HVS_SHARED_DATA;
  int repeats = 3, max_n = 10000, naive_max = 1000, only_gpu = 0, cascade_n = 0, cascade_off = 0;
  uint32_t first_samples = CascadeParams{}.first_samples;
  CoarseBackend coarse = CascadeParams{}.coarse_backend;
  bool only_cascade = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--only-cascade") {
      only_cascade = true;
      continue;
    }
    if (i + 1 >= argc) break;
    const char* v = argv[++i];
    if (a == "--data") data = v;
    else if (a == "--repeats") repeats = std::max(1, std::atoi(v));
    else if (a == "--max-n") max_n = std::atoi(v);
    else if (a == "--naive-max-n") naive_max = std::atoi(v);
    else if (a == "--only-gpu") only_gpu = std::atoi(v);
    else if (a == "--cascade-n") cascade_n = std::atoi(v);
    else if (a == "--cascade-off") cascade_off = std::atoi(v);
    else if (a == "--first-samples") first_samples = static_cast<uint32_t>(std::atoi(v));
    else if (a == "--coarse-backend") {
      auto b = parse_coarse_backend(v);
      if (!b) return std::fprintf(stderr, "bench_verify: --coarse-backend auto|device|cpu, got %s\n", v), 2;
      coarse = *b;
    }
  }
  auto ds = open_bop_dataset(data + "/bop_lmo_sample");
  if (!ds) return std::fprintf(stderr, "bench_verify: %s\n", ds.message().c_str()), 2;
  auto frame = load_bop_frame(*ds, 2, 3);
  auto gt = read_scene_gt(ds->scene_dir(2) + "/scene_gt.json");
  auto can = load_bop_model(*ds, 5);
  if (!frame || !gt || !can) return std::fprintf(stderr, "bench_verify: cannot load the LM-O sample\n"), 2;
  can->sites = select_sites(*can);
  RenderModelLibrary lib;
  if (!lib.add(*can)) return 2;
  Pose gt_pose;
  for (const auto& e : gt->at(3))
    if (e.obj_id == 5) gt_pose = e.T_cam_model;
  auto obs = prepare_observed(*frame);
  if (!obs) return std::fprintf(stderr, "bench_verify: %s\n", obs.message().c_str()), 2;
  auto ctx = vk::Context::create();
  if (!ctx) return std::fprintf(stderr, "bench_verify: %s\n", ctx.message().c_str()), 2;
  auto scorer = GpuScorer::create(**ctx, lib);
  if (!scorer) return std::fprintf(stderr, "bench_verify: %s\n", scorer.message().c_str()), 2;

  if (only_gpu > 0) {  // for peak-memory runs under /usr/bin/time -v
    const auto hyps = around(gt_pose, only_gpu, 99);
    const double t = median_seconds(1, [&] { (void)(*scorer)->score(*obs, hyps); });
    std::printf("GPU batch, N = %d: %.3f s, %.0f hypotheses/s, %d pages\n", only_gpu, t, only_gpu / t,
                (*scorer)->last_stats().pages);
    return 0;
  }
  auto cpu = make_cpu_backend(lib, {}, {});
  auto gpu = make_gpu_backend(**ctx, lib, {}, {});
  if (!gpu) return std::fprintf(stderr, "bench_verify: %s\n", gpu.message().c_str()), 2;
  if (cascade_n > 0) {  // for peak-memory runs of verify_hypotheses under /usr/bin/time -v
    VerifyParams vp;
    vp.cascade.enabled = cascade_off == 0;
    vp.cascade.first_samples = first_samples;
    vp.cascade.coarse_backend = coarse;
    const auto hyps = within(gt_pose, 5, cascade_n, 30, 15, 77);
    size_t accepted = 0;
    const double t = median_seconds(1, [&] {
      auto r = verify_hypotheses(**gpu, *frame, hyps, vp);
      if (r) accepted = std::count_if(r->begin(), r->end(), [](const HypothesisResult& x) { return x.verdict.accepted; });
    });
    std::printf("verify_hypotheses, GPU, cascade %s (coarse levels: %s), N = %d: %.3f s, %.0f hypotheses/s, %zu "
                "accepted\n",
                vp.cascade.enabled ? "on" : "off", coarse_backend_name(coarse), cascade_n, t, cascade_n / t, accepted);
    return 0;
  }
  {
    std::printf("device: %s; hypotheses within 30 deg / 15 mm of the truth; verify_hypotheses (prepare + evidence + "
                "verdicts); median of %d runs\n\n",
                (*ctx)->info().name.c_str(), repeats);
    std::printf("| frame | backend | cascade | 50 hyps [ms] | 5,000 hyps [ms] | marginal hypotheses/s | accepted | "
                "survivors of the coarse levels |\n|---|---|---|---:|---:|---:|---:|---:|\n");
    const std::vector<Pose> can_gt{gt_pose};
    cascade_rows("LM-O can", *frame, {5}, can_gt, **gpu, *cpu, repeats, first_samples);
    // The demo's four models at their true poses in the demo frame.
    auto demo_ds = open_bop_dataset(std::string(HVS_SOURCE_DIR) + "/assets/demo");
    auto demo_frame = demo_ds ? load_bop_frame(*demo_ds, 1, 1) : Result<Frame>(Error{"no demo"});
    auto demo_gt = demo_ds ? read_scene_gt(demo_ds->scene_dir(1) + "/scene_gt.json")
                           : Result<std::map<int, std::vector<BopGtEntry>>>(Error{"no demo"});
    if (!demo_frame || !demo_gt) return std::fprintf(stderr, "bench_verify: cannot load the demo\n"), 2;
    std::set<int> ids;
    std::vector<int> model_ids;
    std::vector<Pose> poses;
    for (const BopGtEntry& e : demo_gt->at(1)) ids.insert(e.obj_id), model_ids.push_back(e.obj_id), poses.push_back(e.T_cam_model);
    auto loaded = pipeline::load_dataset_models(*demo_ds, ids);
    std::vector<Model> demo_models;
    for (auto& [id, m] : loaded.models) demo_models.push_back(std::move(m));
    if (auto prepared = prepare_models_for_verification(demo_models); !prepared)
      return std::fprintf(stderr, "bench_verify: %s\n", prepared.message().c_str()), 2;
    RenderModelLibrary demo_lib;
    for (const Model& m : demo_models)
      if (!demo_lib.add(m)) return 2;
    auto demo_cpu = make_cpu_backend(demo_lib, {}, {});
    auto demo_gpu = make_gpu_backend(**ctx, demo_lib, {}, {});
    if (!demo_gpu) return std::fprintf(stderr, "bench_verify: %s\n", demo_gpu.message().c_str()), 2;
    cascade_rows("demo, 4 models", *demo_frame, model_ids, poses, **demo_gpu, *demo_cpu, repeats,
                 first_samples);
    std::printf("\n");
    if (only_cascade) return 0;
  }
  std::printf("device: %s; LM-O scene 2 image 3 (640x480), can (%zu triangles, %zu sites); median of %d runs\n\n",
              (*ctx)->info().name.c_str(), can->triangle_count(), can->sites.size(), repeats);
  std::printf("| N | path | time [ms] | hypotheses/s | ratio vs GPU batch |\n|---:|---|---:|---:|---:|\n");
  for (int n : {10, 100, 1000, 10000}) {
    if (n > max_n) break;
    const auto hyps = around(gt_pose, n, 1000 + n);
    (void)(*scorer)->score(*obs, hyps);  // warm-up (model upload)
    const double tg = median_seconds(repeats, [&] { (void)(*scorer)->score(*obs, hyps); });
    const double tc = median_seconds(repeats, [&] { (void)cpu->score(*obs, hyps); });
    auto row = [&](const char* path, double t) {
      std::printf("| %d | %s | %.1f | %.0f | %.2f |\n", n, path, t * 1e3, n / t, t / tg);
    };
    row("GPU batch (tiles, in-place compute)", tg);
    for (int stride : {2, 3, 4, 8}) {  // VerifyParams::pixel_stride: every stride-th pixel scored
      auto sampled = prepare_observed(*frame, stride);
      if (!sampled) continue;
      (void)(*scorer)->score(*sampled, hyps);
      const double ts = median_seconds(repeats, [&] { (void)(*scorer)->score(*sampled, hyps); });
      row(("GPU batch, pixel stride " + std::to_string(stride)).c_str(), ts);
      if (stride >= 4) {
        const double tcs = median_seconds(repeats, [&] { (void)cpu->score(*sampled, hyps); });
        row(("CPU reference, pixel stride " + std::to_string(stride)).c_str(), tcs);
      }
    }
    row("CPU reference", tc);
    if (n <= naive_max) {
      const double tn = median_seconds(repeats, [&] {
        for (const auto& h : hyps) (void)naive_compare((*scorer)->renderer(), *obs, h, 0.01f);
      });
      row("naive (full frame per hypothesis)", tn);
    }
  }
  return 0;
}
