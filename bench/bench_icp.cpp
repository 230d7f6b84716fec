// ICP per start and per (segment, model) pair (Google Benchmark), hvs against PCL on the same clouds: the real
// Stanford bunny mesh (../shared/data/stanford_bunny_ply, 35,947 vertices, metres) as the model, sampled to
// ~2k points with normals, and as the segment its camera-facing vertices 0.6 m in front of a camera, sampled to
// ~5k points. One start = 5 ICP iterations (pairing distance 3 cm) from the true pose turned by 10 degrees and
// shifted by 1 cm, the coarse stage of every start of match::icp_candidates.
// Usage: bench_icp [--benchmark_repetitions=N] [--benchmark_filter=REGEX]
#include <benchmark/benchmark.h>
#include <pcl/point_types.h>
#include <pcl/registration/icp.h>

#include <Eigen/Geometry>
#include <cstdio>
#include <cstdlib>

#include "core/model_io.hpp"
#include "match/candidates.hpp"
#include "match/icp.hpp"

using namespace hvs;
using namespace hvs::match;

namespace {

struct Clouds {
  Model mesh;
  std::vector<Eigen::Vector3f> model, model_normals;  // model frame
  std::vector<Eigen::Vector3f> segment;               // camera frame
  Pose truth;                                         // model -> camera
  Pose start;                                         // T_model_cam to start from (segment -> model)
};

std::vector<int> sample_to(const std::vector<Eigen::Vector3f>& pts, size_t target) {
  double lo = 1e-4, hi = 0.05;  // voxel side by bisection to about `target` points
  std::vector<int> best;
  for (int k = 0; k < 30; ++k) {
    const double mid = 0.5 * (lo + hi);
    best = voxel_subsample(pts, mid);
    if (best.size() > target) lo = mid;
    else hi = mid;
  }
  return best;
}

const Clouds& clouds() {
  static const Clouds once = [] {
    Clouds c;
    auto m = load_model(std::string(HVS_SHARED_DATA) + "/stanford_bunny_ply/bun_zipper_full_opencv_cnn3dobj.ply");
    if (!m) {
      std::fprintf(stderr, "bench_icp: %s\n", m.message().c_str());
      std::exit(1);
    }
    c.mesh = std::move(m).value();
    for (int i : sample_to(c.mesh.positions, 2000))
      c.model.push_back(c.mesh.positions[i]), c.model_normals.push_back(c.mesh.normals[i]);
    c.truth = {Eigen::AngleAxisd(2.2, Eigen::Vector3d(0.3, 1, 0.2).normalized()).toRotationMatrix(),
               Eigen::Vector3d(0.02, -0.01, 0.6)};
    std::vector<Eigen::Vector3f> facing;
    for (size_t i = 0; i < c.mesh.positions.size(); ++i) {
      const Eigen::Vector3d x = c.truth * c.mesh.positions[i].cast<double>();
      if ((c.truth.R * c.mesh.normals[i].cast<double>()).dot(x) < 0) facing.push_back(x.cast<float>());
    }
    for (int i : sample_to(facing, 5000)) c.segment.push_back(facing[i]);
    const Pose off{Eigen::AngleAxisd(10 * M_PI / 180, Eigen::Vector3d(1, -1, 0.5).normalized()).toRotationMatrix(),
                   Eigen::Vector3d(0.01, 0, 0)};
    c.start = (c.truth * off).inverse();
    std::fprintf(stderr, "bench_icp: model sample %zu points, segment %zu points\n", c.model.size(), c.segment.size());
    return c;
  }();
  return once;
}

IcpParams start_params() {
  IcpParams p;
  p.max_correspondence_m = 0.03;
  p.max_iterations = 5;
  p.rotation_epsilon_rad = 1e-12, p.translation_epsilon_m = 1e-12;  // all 5 iterations, always
  return p;
}

void BM_IcpStart_Hvs(benchmark::State& state) {
  const Clouds& c = clouds();
  auto exact = IcpTarget::create(c.model, c.model_normals);
  auto target = state.range(0) ? exact->with_lookup(0.002, 0.03) : exact;
  const IcpParams p = start_params();
  double fitness = 0;
  for (auto _ : state) {
    auto r = icp_point_to_plane(c.segment, *target, c.start, p);
    fitness = r->fitness;
    benchmark::DoNotOptimize(r);
  }
  state.counters["fitness"] = fitness;
  state.counters["segment_pts"] = static_cast<double>(c.segment.size());
  state.counters["model_pts"] = static_cast<double>(c.model.size());
}
BENCHMARK(BM_IcpStart_Hvs)->ArgName("lookup")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

template <class Icp, class Point>
void pcl_start(benchmark::State& state, bool with_normals) {
  const Clouds& c = clouds();
  typename pcl::PointCloud<Point>::Ptr src(new pcl::PointCloud<Point>), tgt(new pcl::PointCloud<Point>);
  auto fill = [&](pcl::PointCloud<Point>& cloud, const std::vector<Eigen::Vector3f>& pts,
                  const std::vector<Eigen::Vector3f>* normals) {
    for (size_t i = 0; i < pts.size(); ++i) {
      Point q;
      q.x = pts[i].x(), q.y = pts[i].y(), q.z = pts[i].z();
      if constexpr (std::is_same_v<Point, pcl::PointNormal>) {
        const Eigen::Vector3f n = normals ? (*normals)[i] : Eigen::Vector3f::UnitZ();
        q.normal_x = n.x(), q.normal_y = n.y(), q.normal_z = n.z();
      }
      cloud.push_back(q);
    }
  };
  fill(*src, c.segment, nullptr);
  fill(*tgt, c.model, &c.model_normals);
  (void)with_normals;
  Icp icp;
  icp.setInputTarget(tgt);  // the target's kD-tree is built here, once, as hvs builds its target once
  icp.setInputSource(src);
  icp.setMaximumIterations(5);
  icp.setMaxCorrespondenceDistance(0.03);
  icp.setTransformationEpsilon(1e-20);
  icp.setEuclideanFitnessEpsilon(-1);
  Eigen::Matrix4f guess = Eigen::Matrix4f::Identity();
  guess.topLeftCorner<3, 3>() = c.start.R.cast<float>();
  guess.topRightCorner<3, 1>() = c.start.t.cast<float>();
  pcl::PointCloud<Point> out;
  for (auto _ : state) {
    icp.align(out, guess);
    benchmark::DoNotOptimize(out);
  }
  state.counters["fitness_score"] = icp.getFitnessScore(0.03 * 0.03);
}

// PCL's default ICP (point-to-point, SVD) and its point-to-plane variant, kD-trees from FLANN.
void BM_IcpStart_PclDefault(benchmark::State& state) {
  pcl_start<pcl::IterativeClosestPoint<pcl::PointXYZ, pcl::PointXYZ>, pcl::PointXYZ>(state, false);
}
void BM_IcpStart_PclPointToPlane(benchmark::State& state) {
  pcl_start<pcl::IterativeClosestPointWithNormals<pcl::PointNormal, pcl::PointNormal>, pcl::PointNormal>(state, true);
}
BENCHMARK(BM_IcpStart_PclDefault)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_IcpStart_PclPointToPlane)->Unit(benchmark::kMillisecond);

// One (segment, model) pair as hvs recognize runs it: match::icp_candidates without a support plane (the 24
// rotations of the cube group, 5 coarse iterations each on the 8 mm sample, the best refined on the 4 mm one).
void BM_PairCandidates(benchmark::State& state) {
  const Clouds& c = clouds();
  CandidateModelParams mp;
  if (!state.range(0)) mp.lookup_cell_m = 0;
  auto model = CandidateModel::create(c.mesh, mp);
  if (!model) {
    state.SkipWithError(model.message().c_str());
    return;
  }
  double fitness = 0;
  for (auto _ : state) {
    auto r = icp_candidates(c.segment, *model, std::nullopt);
    fitness = r && !r->empty() ? r->front().fitness : 0;
    benchmark::DoNotOptimize(r);
  }
  state.counters["best_fitness"] = fitness;
}
BENCHMARK(BM_PairCandidates)->ArgName("lookup")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
