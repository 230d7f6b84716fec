// match/ benchmarks (Google Benchmark): a laser scan of 32,400 points against a synthetic building of ~10k
// triangles (WorldIndex: build once, query per scan), and change detection on a 640x480 depth pair.
// Usage: bench_match [--benchmark_repetitions=N] [--benchmark_filter=REGEX]
#include <benchmark/benchmark.h>

#include <random>

#include "match/change_detection.hpp"
#include "match/world_segmentation.hpp"

using namespace hvs;
using namespace hvs::match;

namespace {

struct Mesh {
  std::vector<Eigen::Vector3f> v;
  std::vector<uint32_t> f;
  void quad(const Eigen::Vector3f& o, const Eigen::Vector3f& e1, const Eigen::Vector3f& e2, int n1, int n2) {
    const uint32_t base = static_cast<uint32_t>(v.size());
    for (int j = 0; j <= n2; ++j)
      for (int i = 0; i <= n1; ++i) v.push_back(o + e1 * (float(i) / n1) + e2 * (float(j) / n2));
    for (int j = 0; j < n2; ++j)
      for (int i = 0; i < n1; ++i) {
        const uint32_t a = base + j * (n1 + 1) + i, b = a + 1, c = a + n1 + 1, d = c + 1;
        f.insert(f.end(), {a, b, d, a, d, c});
      }
  }
  void box(const Eigen::Vector3f& lo, const Eigen::Vector3f& hi) {
    const Eigen::Vector3f s = hi - lo, X(s.x(), 0, 0), Y(0, s.y(), 0), Z(0, 0, s.z());
    quad(lo, X, Y, 1, 1), quad(lo + Z, X, Y, 1, 1), quad(lo, X, Z, 1, 1), quad(lo + Y, X, Z, 1, 1),
        quad(lo, Y, Z, 1, 1), quad(lo + X, Y, Z, 1, 1);
  }
};

// A 24 x 16 x 3 m storey: 4 x 4 rooms of 6 x 4 m (both sides of every inner wall, wall tiles ~0.5 m),
// floor and ceiling tiles of 1 m, and 8 pieces of furniture per room.
Mesh building() {
  Mesh m;
  const float W = 24, D = 16, H = 3;
  m.quad({0, 0, 0}, {W, 0, 0}, {0, D, 0}, 24, 16);  // floor
  m.quad({0, 0, H}, {W, 0, 0}, {0, D, 0}, 24, 16);  // ceiling
  for (int i = 0; i <= 4; ++i) {                     // walls along y, each side 2 cm apart
    const float x = 6.0f * i;
    for (float dx : {-0.01f, 0.01f})
      if ((i > 0 || dx > 0) && (i < 4 || dx < 0)) m.quad({x + dx, 0, 0}, {0, D, 0}, {0, 0, H}, 32, 6);
  }
  for (int j = 0; j <= 4; ++j) {  // walls along x
    const float y = 4.0f * j;
    for (float dy : {-0.01f, 0.01f})
      if ((j > 0 || dy > 0) && (j < 4 || dy < 0)) m.quad({0, y + dy, 0}, {W, 0, 0}, {0, 0, H}, 48, 6);
  }
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> u(0.3f, 0.7f);
  for (int rx = 0; rx < 4; ++rx)
    for (int ry = 0; ry < 4; ++ry)
      for (int k = 0; k < 8; ++k) {
        const Eigen::Vector3f lo(6.0f * rx + 0.5f + 0.6f * k, 4.0f * ry + 0.3f + (k % 2) * 2.5f, 0);
        m.box(lo, lo + Eigen::Vector3f(u(rng), u(rng), 2 * u(rng)));
      }
  return m;
}

struct Scene {
  Mesh world = building();
  std::vector<Eigen::Vector3f> scan;
  Eigen::Vector3d sensor{7.5, 5.5, 1.2};
  Scene() {
    // 32,400 points (a 180 x 180 scan): 95 % on the world surfaces within 10 m of the sensor, 1 cm noise; 5 %
    // on new objects (cubes 0.3-0.8 m in the sensor's room) that the world does not contain.
    std::mt19937 rng(2);
    std::normal_distribution<float> noise(0, 0.01f);
    std::uniform_real_distribution<float> u01(0, 1);
    std::vector<size_t> near;
    for (size_t t = 0; t < world.f.size() / 3; ++t)
      if ((world.v[world.f[3 * t]].cast<double>() - sensor).norm() < 10) near.push_back(t);
    while (scan.size() < 30780) {
      const size_t t = near[rng() % near.size()];
      float a = u01(rng), b = u01(rng);
      if (a + b > 1) a = 1 - a, b = 1 - b;
      const Eigen::Vector3f p0 = world.v[world.f[3 * t]], p1 = world.v[world.f[3 * t + 1]], p2 = world.v[world.f[3 * t + 2]];
      scan.push_back(p0 + a * (p1 - p0) + b * (p2 - p0) + Eigen::Vector3f(noise(rng), noise(rng), noise(rng)));
    }
    while (scan.size() < 32400) {
      const Eigen::Vector3f c(6.5f + 4 * u01(rng), 4.5f + 3 * u01(rng), 0.5f + u01(rng));
      const float h = 0.15f + 0.25f * u01(rng);
      Eigen::Vector3f p(u01(rng) * 2 - 1, u01(rng) * 2 - 1, u01(rng) * 2 - 1);
      p[rng() % 3] = (rng() % 2) ? 1.0f : -1.0f;  // on a face of the cube
      scan.push_back(c + h * p);
    }
  }
};

const Scene& scene() {
  static const Scene s;
  return s;
}

void BM_WorldIndexBuild(benchmark::State& st) {
  const Scene& s = scene();
  for (auto _ : st) {
    auto idx = WorldIndex::build(s.world.v, s.world.f);
    benchmark::DoNotOptimize(idx);
  }
  st.counters["triangles"] = static_cast<double>(s.world.f.size() / 3);
}

void BM_SegmentScan(benchmark::State& st) {
  const Scene& s = scene();
  const auto idx = WorldIndex::build(s.world.v, s.world.f).value();
  ScanParams p;
  p.distance_threshold_m = 0.05;
  p.max_range_m = 10;
  p.exact_distance = st.range(0) != 0;
  size_t n_new = 0, valid = 0;
  for (auto _ : st) {
    auto r = segment_scan(idx, s.scan, s.sensor, p);
    n_new = r->new_points.size(), valid = r->valid_triangles;
    benchmark::DoNotOptimize(r);
  }
  st.counters["points"] = static_cast<double>(s.scan.size());
  st.counters["triangles"] = static_cast<double>(idx.triangle_count());
  st.counters["valid_tris"] = static_cast<double>(valid);
  st.counters["new_points"] = static_cast<double>(n_new);
  st.counters["points/s"] = benchmark::Counter(static_cast<double>(s.scan.size()), benchmark::Counter::kIsIterationInvariantRate);
}

void BM_ChangeDetection(benchmark::State& st) {
  const Camera cam{525, 525, 319.5, 239.5, 640, 480};
  DepthImage before(640, 480, 1.5f), after(640, 480, 1.5f);
  std::mt19937 rng(3);
  for (auto& d : before.data) d = (rng() % 50 == 0) ? 0 : d;  // 2 % dropouts
  for (int v = 150; v < 350; ++v)
    for (int u = 200; u < 400; ++u) after.at(u, v) = u < 390 ? 1.2f : 0;  // an object and its shadow
  for (auto _ : st) {
    auto r = detect_changes(before, after, cam);
    benchmark::DoNotOptimize(r);
  }
}

}  // namespace

BENCHMARK(BM_WorldIndexBuild)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_SegmentScan)->Arg(0)->Arg(1)->ArgName("exact")->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ChangeDetection)->Unit(benchmark::kMillisecond);
BENCHMARK_MAIN();
