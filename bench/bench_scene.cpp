// Scene hypotheses on the real four-object YCB-Video frame (test 2/2): how fast scene hypotheses X are scored,
// what the composition costs per frame, and how close the searches come to the exact optimum.
//   1. composition per frame: GPU evidence alone, GPU evidence + composition cells (compose.comp), GPU evidence +
//      the tiles' planes composed on the host (build_cells; a software device's default), and the CPU reference
//      (CpuRenderer tiles + score_tile + build_cells), same hypotheses, same run;
//   2. scene evaluations per second: the cells evaluated for a whole subset (evaluate_scene), the search's
//      incremental evaluation (one hypothesis flipped), and the pixel-by-pixel CPU reference (compose_reference);
//   3. search quality: random small scenes (12-18 of a pool of ground truth and perturbed poses) solved
//      exactly (exhaustive) and by greedy + local search and the GA (with and without the greedy seed):
//      gap to the optimum and time.
// Usage: bench_scene [--data DIR] [--repeats R] [--trials T] [--stride S]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <random>
#include <string>
#include <vector>

#include "core/bop.hpp"
#include "render/cpu_renderer.hpp"
#include "render/gpu_scorer.hpp"
#include "verify/gpu_backend.hpp"
#include "verify/search.hpp"
#include "verify/sites.hpp"
#include "verify/verifier.hpp"

#include "bench/timing.hpp"

using namespace hvs;

namespace {

using bench::median_seconds;

/// Ground truth plus `per_gt` perturbations of each (up to 10 degrees, 1.5 cm).
std::vector<Hypothesis> pool(const std::vector<BopGtEntry>& gt, int per_gt, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0, 1);
  std::vector<Hypothesis> out;
  for (const BopGtEntry& e : gt) out.push_back({e.obj_id, e.T_cam_model, 1});
  for (const BopGtEntry& e : gt)
    for (int k = 0; k < per_gt; ++k) {
      Pose p = e.T_cam_model;
      const Eigen::Vector3d axis = Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized();
      p.R = Eigen::AngleAxisd(0.09 * g(rng), axis).toRotationMatrix() * p.R;
      p.t += Eigen::Vector3d(g(rng), g(rng), g(rng)) * 0.008;
      out.push_back({e.obj_id, p, 0.5});
    }
  return out;
}

double now() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

}  // namespace

int main(int argc, char** argv) {
  std::string data = HVS_SHARED_DATA;
  int repeats = 5, trials = 60, stride = 1;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--data")) data = argv[i + 1];
    else if (!std::strcmp(argv[i], "--repeats")) repeats = std::max(1, std::atoi(argv[i + 1]));
    else if (!std::strcmp(argv[i], "--trials")) trials = std::max(1, std::atoi(argv[i + 1]));
    else if (!std::strcmp(argv[i], "--stride")) stride = std::clamp(std::atoi(argv[i + 1]), 1, 8);
  }
  auto ds = open_bop_dataset(data + "/ycbv_sample");
  if (!ds) return std::fprintf(stderr, "bench_scene: %s\n", ds.message().c_str()), 2;
  auto frame = load_bop_frame(*ds, 2, 2);
  auto gt_all = read_scene_gt(ds->scene_dir(2) + "/scene_gt.json");
  if (!frame || !gt_all) return std::fprintf(stderr, "bench_scene: cannot load the YCB-V sample\n"), 2;
  const std::vector<BopGtEntry> gt = gt_all->at(2);
  std::vector<Model> models;
  for (const BopGtEntry& e : gt) {
    auto m = load_bop_model(*ds, e.obj_id);
    if (!m) return std::fprintf(stderr, "bench_scene: %s\n", m.message().c_str()), 2;
    models.push_back(std::move(*m));
  }
  if (!prepare_models_for_verification(models)) return 2;
  RenderModelLibrary lib;
  for (const Model& m : models)
    if (!lib.add(m)) return 2;
  auto obs = prepare_observed(*frame, stride);
  auto ctx = vk::Context::create();
  if (!obs || !ctx) return std::fprintf(stderr, "bench_scene: no observed frame or Vulkan context\n"), 2;
  auto scorer = GpuScorer::create(**ctx, lib);
  GpuRendererOptions on_host;  // the composition of a software device's default (GpuRendererOptions::compose_on)
  on_host.compose_on = GpuRendererOptions::ComposeOn::Host;
  GpuRendererOptions on_device;
  on_device.compose_on = GpuRendererOptions::ComposeOn::Device;
  auto host_scorer = GpuScorer::create(**ctx, lib, {}, {}, on_host);
  auto device_scorer = GpuScorer::create(**ctx, lib, {}, {}, on_device);
  if (!scorer || !host_scorer || !device_scorer)
    return std::fprintf(stderr, "bench_scene: %s\n", (scorer ? host_scorer ? device_scorer : host_scorer : scorer).message().c_str()), 2;
  const EvidenceParams evidence;
  const ComposeParams compose;
  std::printf("device: %s; YCB-V test 2/2 (640x480, pixel stride %d), 4 objects; median of %d runs\n\n",
              (*ctx)->info().name.c_str(), stride, repeats);

  // 1. Composition per frame.
  std::printf("### Composition per frame\n\n| hypotheses | path | time [ms] | ratio vs GPU evidence alone |\n"
              "|---:|---|---:|---:|\n");
  CpuRenderer cpu_renderer(lib);
  for (int per_gt : {4, 24}) {
    const auto hyps = pool(gt, per_gt, 7 + per_gt);
    for (auto* s : {&*scorer, &*host_scorer, &*device_scorer}) (void)(*s)->score_scene(*obs, hyps, compose);  // uploads
    const double te = median_seconds(repeats, [&] { (void)(*scorer)->score(*obs, hyps); });
    const double tg = median_seconds(repeats, [&] { (void)(*device_scorer)->score_scene(*obs, hyps, compose); });
    const double th = median_seconds(repeats, [&] { (void)(*host_scorer)->score_scene(*obs, hyps, compose); });
    const double tc = median_seconds(std::max(1, repeats / 2), [&] {
      auto tiles = cpu_renderer.render_tiles(obs->camera, hyps);
      for (size_t i = 0; i < hyps.size(); ++i)
        (void)score_tile(*obs, (*tiles)[i], hyps[i].T_cam_model, {}, true, evidence);
      (void)build_cells(*obs, *tiles, hyps, lib, evidence, compose);
    });
    const size_t n = hyps.size();
    std::printf("| %zu | GPU evidence alone | %.1f | 1.00 |\n", n, te * 1e3);
    std::printf("| %zu | GPU evidence + composition cells (compose.comp) | %.1f | %.2f |\n", n, tg * 1e3, tg / te);
    std::printf("| %zu | GPU evidence + planes read back, cells on the host (build_cells) | %.1f | %.2f |\n", n,
                th * 1e3, th / te);
    std::printf("| %zu | CPU reference: tiles, evidence, cells | %.1f | %.2f |\n", n, tc * 1e3, tc / te);
  }

  // 2. Scene evaluations per second on one large group: 4 GT + 12 perturbations, every hypothesis a candidate.
  const auto hyps = pool(gt, 3, 11);
  auto se = (*scorer)->score_scene(*obs, hyps, compose);
  if (!se) return std::fprintf(stderr, "bench_scene: %s\n", se.message().c_str()), 2;
  SceneParams all;
  all.candidates_must_pass = false;
  std::vector<uint32_t> rendered(hyps.size());
  for (size_t i = 0; i < hyps.size(); ++i) rendered[i] = se->evidence[i].rendered_px;
  auto pb = make_scene_problem(se->cells, hyps, lib, std::vector<uint8_t>(hyps.size(), 1), rendered, all, std::nullopt);
  if (!pb) return std::fprintf(stderr, "bench_scene: %s\n", pb.message().c_str()), 2;
  size_t biggest = 0;
  for (const auto& g : pb->groups) biggest = std::max(biggest, g.size());
  std::printf("\n### Scene evaluations per second\n\n%zu hypotheses, %zu cells (%zu entries), largest group %zu, "
              "%zu collisions\n\n| evaluation | evaluations/s | ratio vs pixel reference |\n|---|---:|---:|\n",
              hyps.size(), pb->cells.cells.size(), pb->cells.entries.size(), biggest, pb->collisions.size());
  std::mt19937 rng(5);
  std::vector<std::vector<uint8_t>> subsets(2000, std::vector<uint8_t>(hyps.size()));
  for (auto& s : subsets)
    for (auto& b : s) b = rng() & 1u;
  auto tiles = (*scorer)->renderer().render_tiles(obs->camera, hyps);
  if (!tiles) return 2;
  double sink = 0;
  const int ref_n = 20;
  const double t_ref = median_seconds(std::max(1, repeats / 2), [&] {
    for (int k = 0; k < ref_n; ++k)
      sink += compose_reference(*obs, *tiles, hyps, lib, evidence, *pb, subsets[k]).explained;
  });
  const double t_full = median_seconds(repeats, [&] {
    for (const auto& s : subsets) sink += evaluate_scene(*pb, s).explained;
  });
  SearchParams exact;
  exact.method = SearchMethod::Exhaustive;
  exact.max_exhaustive = 30;
  exact.max_exhaustive_work = 1e300;
  exact.max_evaluations = uint64_t{1} << 30;
  uint64_t evals = 0;
  const double t_inc = median_seconds(repeats, [&] {
    auto r = search_scene(*pb, exact);
    evals = r ? r->evaluations : 0;
  });
  const double ref_rate = ref_n / t_ref;
  std::printf("| pixel-by-pixel CPU reference (compose_reference) | %.0f | 1 |\n", ref_rate);
  std::printf("| cells, whole subset (evaluate_scene) | %.0f | %.0f |\n", subsets.size() / t_full,
              subsets.size() / t_full / ref_rate);
  std::printf("| cells, incremental: exhaustive Gray-code enumeration, %llu subsets | %.0f | %.0f |\n",
              static_cast<unsigned long long>(evals), evals / t_inc, evals / t_inc / ref_rate);

  // 3. Search quality on random small scenes drawn from a pool of 4 GT + 32 perturbations.
  const auto big = pool(gt, 8, 21);
  auto sb = (*scorer)->score_scene(*obs, big, compose);
  if (!sb) return std::fprintf(stderr, "bench_scene: %s\n", sb.message().c_str()), 2;
  std::vector<uint32_t> rendered_big(big.size());
  for (size_t i = 0; i < big.size(); ++i) rendered_big[i] = sb->evidence[i].rendered_px;
  struct Stat {
    std::vector<double> gap, time;
    int optimal = 0, exact_groups = 0, groups = 0;
  };
  std::map<std::string, Stat> stats;
  SceneParams chosen;  // candidates = the drawn subset
  std::uniform_int_distribution<int> size_of(12, 18);
  int solved = 0;
  for (int t = 0; t < trials; ++t) {
    std::vector<int> order(big.size());
    for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
    std::shuffle(order.begin(), order.end(), rng);
    std::vector<uint8_t> pick(big.size(), 0);
    const int k = size_of(rng);
    for (int i = 0; i < k; ++i) pick[order[i]] = 1;
    auto p = make_scene_problem(sb->cells, big, lib, pick, rendered_big, chosen, std::nullopt);
    if (!p) continue;
    SearchParams sp;
    sp.max_exhaustive = 30;
    sp.max_exhaustive_work = 1e300;
    sp.max_evaluations = uint64_t{1} << 30;
    sp.seed = 100 + t;
    sp.method = SearchMethod::Exhaustive;
    const double t0 = now();
    auto ex = search_scene(*p, sp);
    const double t_ex = now() - t0;
    if (!ex) continue;
    ++solved;
    stats["exhaustive (exact)"].time.push_back(t_ex);
    stats["exhaustive (exact)"].gap.push_back(0);
    stats["exhaustive (exact)"].optimal++;
    {  // the defaults: exact where cheap, else the GA
      SearchParams d;
      d.seed = sp.seed;
      const double a = now();
      auto r = search_scene(*p, d);
      const double dt = now() - a;
      if (r) {
        const double gap = ex->score > 0 ? (ex->score - r->score) / ex->score : 0.0;
        Stat& st = stats["default (exact where cheap, else GA)"];
        st.gap.push_back(gap);
        st.time.push_back(dt);
        st.optimal += gap < 1e-9;
        for (const GroupStats& g : r->groups) st.exact_groups += g.exact, st.groups++;
      }
    }
    for (int variant = 0; variant < 3; ++variant) {
      SearchParams q = sp;
      q.method = variant == 0 ? SearchMethod::Greedy : SearchMethod::Genetic;
      q.ga_seed_greedy = variant == 1;
      q.max_evaluations = 200000;
      const char* name = variant == 0 ? "greedy + local search" : variant == 1 ? "GA seeded with greedy" : "GA alone";
      const double a = now();
      auto r = search_scene(*p, q);
      const double dt = now() - a;
      if (!r) continue;
      const double gap = ex->score > 0 ? (ex->score - r->score) / ex->score : 0.0;
      Stat& st = stats[name];
      st.gap.push_back(gap);
      st.time.push_back(dt);
      st.optimal += gap < 1e-9;
    }
  }
  auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v.empty() ? 0.0 : v[v.size() / 2];
  };
  std::printf("\n### Search quality: %d random scenes of 12-18 candidates (pool of %zu)\n\n"
              "| search | optimal | mean gap | worst gap | median time [ms] | worst time [ms] |\n"
              "|---|---:|---:|---:|---:|---:|\n",
              solved, big.size());
  for (const char* name : {"exhaustive (exact)", "default (exact where cheap, else GA)", "greedy + local search",
                           "GA seeded with greedy", "GA alone"}) {
    const Stat& s = stats[name];
    if (s.gap.empty()) continue;
    double mean = 0, worst = 0;
    for (double g : s.gap) mean += g, worst = std::max(worst, g);
    mean /= s.gap.size();
    std::printf("| %s | %d / %zu | %.3f %% | %.3f %% | %.2f | %.2f |\n", name, s.optimal, s.gap.size(), 100 * mean,
                100 * worst, 1e3 * median(s.time), 1e3 * *std::max_element(s.time.begin(), s.time.end()));
    if (s.groups) std::printf("|  (groups solved exactly by the default: %d of %d) | | | | | |\n", s.exact_groups, s.groups);
  }
  return sink == 42.4242 ? 1 : 0;
}
