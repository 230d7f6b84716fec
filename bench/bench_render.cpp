// Renders per second: the Vulkan batch renderer (tiles, instanced) against the CPU reference renderer and a
// naive path (one full-frame 640x480 render and readback per hypothesis), in one run, same poses.
// Usage: bench_render [--data DIR] [--repeats R] [--max-n N]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "core/model_io.hpp"
#include "render/cpu_renderer.hpp"
#include "render/gpu_renderer.hpp"

#include "bench/timing.hpp"

using namespace hvs;

namespace {

const Camera kCam{572.4114, 573.57043, 325.2611, 242.04899, 640, 480};

std::vector<Hypothesis> poses(int model, int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> ux(-0.25, 0.25), uz(0.6, 1.4), ua(-M_PI, M_PI);
  std::vector<Hypothesis> out;
  for (int i = 0; i < n; ++i) {
    Hypothesis h;
    h.model_id = model;
    h.T_cam_model.R = (Eigen::AngleAxisd(ua(rng), Eigen::Vector3d::UnitZ()) *
                       Eigen::AngleAxisd(ua(rng), Eigen::Vector3d::UnitY()) *
                       Eigen::AngleAxisd(ua(rng), Eigen::Vector3d::UnitX()))
                          .toRotationMatrix();
    const double z = uz(rng);
    h.T_cam_model.t = {ux(rng) * z, ux(rng) * 0.75 * z, z};
    out.push_back(h);
  }
  return out;
}

using bench::median_seconds;

long tile_pixels(const std::vector<TileRender>& tiles) {
  long n = 0;
  for (const auto& t : tiles) n += t.roi.area();
  return n;
}

/// Mean triangles drawn per hypothesis (after the level-of-detail choice).
double mean_triangles(const RenderModelLibrary& lib, int model, const std::vector<TileRender>& tiles) {
  double n = 0;
  for (const auto& t : tiles) n += lib.find(model)->levels[t.level].indices.size() / 3.0;
  return tiles.empty() ? 0 : n / tiles.size();
}

}  // namespace

int main(int argc, char** argv) {
  std::string data = HVS_SHARED_DATA;
  int repeats = 3, max_n = 1000, atlas = 2048;
  double lod_px = RenderParams{}.max_error_px;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--data")) data = argv[i + 1];
    else if (!std::strcmp(argv[i], "--repeats")) repeats = std::max(1, std::atoi(argv[i + 1]));
    else if (!std::strcmp(argv[i], "--max-n")) max_n = std::atoi(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--atlas")) atlas = std::atoi(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--lod-px")) lod_px = std::atof(argv[i + 1]);
  }
  ModelLoadOptions can_o;
  can_o.id = 5;
  can_o.units = LengthUnit::Millimetre;
  auto can = load_ply(data + "/bop_lmo_sample/models/obj_000005.ply", can_o);
  ModelLoadOptions bun_o;
  bun_o.id = 3;
  auto bunny = load_ply(data + "/stanford_bunny_ply/bun_zipper_full_opencv_cnn3dobj.ply", bun_o);
  if (!can || !bunny) {
    std::fprintf(stderr, "bench_render: %s\n", (!can ? can.message() : bunny.message()).c_str());
    return 2;
  }
  RenderModelLibrary lib;
  if (!lib.add(*can) || !lib.add(*bunny)) return 2;
  auto ctx = vk::Context::create();
  if (!ctx) return std::fprintf(stderr, "bench_render: %s\n", ctx.message().c_str()), 2;
  RenderParams params;
  params.max_error_px = lod_px;
  GpuRendererOptions gopt;
  gopt.atlas_size = atlas;
  auto gpu = GpuRenderer::create(**ctx, lib, params, gopt);
  if (!gpu) return std::fprintf(stderr, "bench_render: %s\n", gpu.message().c_str()), 2;
  CpuRenderer cpu(lib, params);

  std::printf("device: %s; frame 640x480; median of %d runs\n\n", (*ctx)->info().name.c_str(), repeats);
  for (int id : {5, 3}) {
    std::printf("levels of model %d (triangles, error mm):", id);
    for (const auto& L : lib.find(id)->levels) std::printf(" %zu/%.2f", L.indices.size() / 3, L.error_m * 1e3);
    std::printf("\n");
  }
  std::printf("\n| model | N | path | time [ms] | renders/s | tile Mpx/s | ratio vs batch | tris/hyp |\n");
  std::printf("|---|---:|---|---:|---:|---:|---:|---:|\n");
  struct M {
    const char* name;
    int id;
    size_t tris;
  } models[] = {{"LM-O can (45.7k tris)", 5, can->triangle_count()}, {"bunny (69.5k tris)", 3, bunny->triangle_count()}};
  for (const M& m : models) {
    for (int n : {1, 10, 100, 1000}) {
      if (n > max_n) break;
      const auto hyps = poses(m.id, n, 1234 + n);
      (void)(*gpu)->render_tiles(kCam, hyps);  // warm-up: uploads the model
      long px = 0;
      double tris = 0;
      const double t_batch = median_seconds(repeats, [&] {
        auto r = (*gpu)->render_tiles(kCam, hyps);
        px = r ? tile_pixels(*r) : 0;
        tris = r ? mean_triangles(lib, m.id, *r) : 0;
      });
      long cpx = 0;
      const double t_cpu = median_seconds(repeats, [&] {
        auto r = cpu.render_tiles(kCam, hyps);
        cpx = r ? tile_pixels(*r) : 0;
      });
      const double t_naive = median_seconds(repeats, [&] {
        for (const auto& h : hyps) (void)(*gpu)->render_full(kCam, {h});
      });
      auto row = [&](const char* path, double t, double pixels) {
        std::printf("| %s | %d | %s | %.2f | %.0f | %.1f | %.2f | %.0f |\n", m.name, n, path, t * 1e3, n / t,
                    pixels / t / 1e6, t / t_batch, tris);
      };
      row("batch (Vulkan tiles)", t_batch, px);
      row("CPU reference", t_cpu, cpx);
      row("naive (full frame each)", t_naive, 640.0 * 480.0 * n);
    }
  }
  return 0;
}
