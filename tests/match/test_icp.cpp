// Point-to-plane ICP on the real Stanford bunny scans (PCL test data): recovery of random rigid transforms of
// bun0, and bun0 -> bun4 cross-checked against PCL's own point-to-plane ICP; the closest-point lookup tables
// (eager and on demand) and the stall rule.
#include <gtest/gtest.h>

#include "core/normals.hpp"

#include <pcl/point_types.h>
#include <pcl/registration/icp.h>

#include <cmath>
#include <random>
#include <thread>

#include "core/kdtree.hpp"
#include "core/model_io.hpp"
#include "match/icp.hpp"

using namespace hvs;
using namespace hvs::match;

namespace {

Model load(const char* name) {
  auto m = load_pcd(std::string(HVS_SHARED_DATA) + "/pcl_test/" + name);
  if (!m) ADD_FAILURE() << m.message();
  return m ? std::move(m).value() : Model{};
}

double angle_deg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a.transpose() * b).angle() * 180 / M_PI;
}

std::vector<Eigen::Vector3f> transformed(const std::vector<Eigen::Vector3f>& pts, const Pose& T) {
  std::vector<Eigen::Vector3f> out;
  for (const auto& p : pts) out.push_back((T * p.cast<double>()).cast<float>());
  return out;
}

pcl::PointNormal point_normal(const Eigen::Vector3f& p, const Eigen::Vector3f& n) {
  pcl::PointNormal q;
  q.x = p.x(), q.y = p.y(), q.z = p.z();
  q.normal_x = n.x(), q.normal_y = n.y(), q.normal_z = n.z();
  return q;
}

}  // namespace

TEST(Icp, DefaultsAreValid) { EXPECT_TRUE(IcpParams{}.validate().ok()); }

/// 10 random rigid transforms (10-20 degrees, 2-4 cm) of bun0 registered back onto `target` (bun0 itself):
/// within 1 mm and 0.5 degrees, fitness > 0.99; with `strict`, also converged with an RMSE below 0.1 mm.
static void expect_recovers_random_transforms(const std::vector<Eigen::Vector3f>& bun0, const IcpTarget& target,
                                              unsigned seed, bool strict) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> angle(10, 20), u(-1, 1), shift(0.02, 0.04);
  IcpParams p;
  p.max_correspondence_m = 0.05;
  for (int trial = 0; trial < 10; ++trial) {
    const Eigen::Vector3d axis = Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
    const Eigen::Vector3d dir = Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
    const Pose truth{Eigen::AngleAxisd(angle(rng) * M_PI / 180, axis).toRotationMatrix(), dir * shift(rng)};
    // The source is the bunny moved by truth^-1, so truth takes it back onto the target.
    const auto source = transformed(bun0, truth.inverse());
    auto r = icp_point_to_plane(source, target, Pose{}, p);
    ASSERT_TRUE(r.ok()) << r.message();
    EXPECT_LT((r->T_target_source.t - truth.t).norm(), 0.001) << "trial " << trial;
    EXPECT_LT(angle_deg(r->T_target_source.R, truth.R), 0.5) << "trial " << trial;
    EXPECT_GT(r->fitness, 0.99);
    if (!strict) continue;
    EXPECT_TRUE(r->converged) << "trial " << trial;
    EXPECT_LT(r->inlier_rmse, 1e-4);
  }
}

TEST(Icp, RecoversRandomTransformsOfTheBunny) {
  const Model bun0 = load("bun0.pcd");
  ASSERT_EQ(bun0.positions.size(), 397u);
  auto target = IcpTarget::create(bun0.positions, bun0.normals);  // the file's own normals
  ASSERT_TRUE(target.ok()) << target.message();
  expect_recovers_random_transforms(bun0.positions, *target, 42, true);
}

TEST(Icp, LookupTableFindsNearlyTheNearestPoint) {
  // Two ways of filling the table, each chosen where it is cheaper: splatting the 397 points of bun0 into a fine
  // grid with a wide margin, and a kD-tree search per cell for the 35,947 vertices of the full bunny mesh.
  auto full = load_model(std::string(HVS_SHARED_DATA) + "/stanford_bunny_ply/bun_zipper_full_opencv_cnn3dobj.ply");
  ASSERT_TRUE(full.ok()) << full.message();
  struct Case {
    Model m;
    double cell, margin;
    int min_same;  // of 2000 queries, answered with the very nearest point (often where points are sparse)
  };
  for (const Case& k : {Case{load("bun0.pcd"), 0.002, 0.02, 1000}, Case{*full, 0.004, 0.01, 100}}) {
    const auto& pts = k.m.positions;
    auto exact = IcpTarget::create(pts, k.m.normals);
    ASSERT_TRUE(exact.ok()) << exact.message();
    auto table = exact->with_lookup(k.cell, k.margin);
    ASSERT_TRUE(table.ok()) << table.message();
    EXPECT_TRUE(table->has_lookup());
    EXPECT_FALSE(exact->has_lookup());
    std::mt19937 rng(7);
    std::uniform_int_distribution<size_t> pick(0, pts.size() - 1);
    const float h = static_cast<float>(0.95 * k.margin / std::sqrt(3.0));  // queries within the margin of a point
    std::uniform_real_distribution<float> u(-h, h);
    int same = 0;
    for (int n = 0; n < 2000; ++n) {
      const Eigen::Vector3f q = pts[pick(rng)] + Eigen::Vector3f(u(rng), u(rng), u(rng));
      size_t i_exact, i_table;
      float d2_exact, d2_table;
      ASSERT_TRUE(exact->nearest(q, i_exact, d2_exact));
      ASSERT_TRUE(table->nearest(q, i_table, d2_table)) << pts.size() << " points, query " << n;
      EXPECT_NEAR(d2_table, (pts[i_table] - q).squaredNorm(), 1e-9);
      // The table's point is the nearest to q's cell centre, at most a cell diagonal farther than the nearest.
      EXPECT_LE(std::sqrt(d2_table), std::sqrt(d2_exact) + k.cell * std::sqrt(3.0) + 1e-6);
      same += i_table == i_exact;
    }
    EXPECT_GT(same, k.min_same) << pts.size() << " points";
    size_t i;
    float d2;
    EXPECT_FALSE(table->nearest(Eigen::Vector3f(1, 1, 1), i, d2));  // far outside: nothing
    EXPECT_TRUE(exact->nearest(Eigen::Vector3f(1, 1, 1), i, d2));
    EXPECT_FALSE(exact->with_lookup(0, k.margin).ok());
    EXPECT_FALSE(exact->with_lookup(k.cell, -1).ok());
  }
}

TEST(Icp, LookupTableFilledOnDemandAnswersLikeTheEagerOne) {
  // The full bunny mesh at 4 mm cells is filled eagerly by a kD-tree search per cell: the on-demand table
  // searches the same cells, so it gives the very same point, also with two threads asking at once.
  auto full = load_model(std::string(HVS_SHARED_DATA) + "/stanford_bunny_ply/bun_zipper_full_opencv_cnn3dobj.ply");
  ASSERT_TRUE(full.ok()) << full.message();
  auto exact = IcpTarget::create(full->positions, full->normals);
  ASSERT_TRUE(exact.ok()) << exact.message();
  auto eager = exact->with_lookup(0.004, 0.01);
  auto lazy = exact->with_lookup(0.004, 0.01, IcpTarget::Fill::OnDemand);
  ASSERT_TRUE(eager.ok() && lazy.ok());
  EXPECT_TRUE(lazy->has_lookup());
  const auto& pts = full->positions;
  std::mt19937 rng(11);
  std::uniform_int_distribution<size_t> pick(0, pts.size() - 1);
  const float h = static_cast<float>(0.95 * 0.01 / std::sqrt(3.0));  // queries within the margin of a point
  std::uniform_real_distribution<float> u(-h, h);
  std::vector<Eigen::Vector3f> queries;
  for (int n = 0; n < 20000; ++n) queries.push_back(pts[pick(rng)] + Eigen::Vector3f(u(rng), u(rng), u(rng)));
  queries.push_back(Eigen::Vector3f(1, 1, 1));  // outside: nothing from either
  queries.push_back(Eigen::Vector3f(std::nanf(""), 0, 0));
  std::vector<long> from_lazy(queries.size(), -2);
  std::vector<std::thread> threads;
  for (int t = 0; t < 2; ++t)  // both threads walk all queries, from opposite ends: cells are searched by either
    threads.emplace_back([&, t] {
      for (size_t k = 0; k < queries.size(); ++k) {
        const size_t q = t ? queries.size() - 1 - k : k;
        size_t i;
        float d2;
        const long got = lazy->nearest(queries[q], i, d2) ? static_cast<long>(i) : -1;
        if (t == 0) from_lazy[q] = got;
      }
    });
  for (auto& th : threads) th.join();
  int differ = 0, found = 0;
  for (size_t q = 0; q < queries.size(); ++q) {
    size_t i;
    float d2;
    const long want = eager->nearest(queries[q], i, d2) ? static_cast<long>(i) : -1;
    differ += want != from_lazy[q];
    found += want >= 0;
  }
  EXPECT_EQ(differ, 0);
  EXPECT_EQ(found, 20000);
  // The table's answers in ICP: the bunny's random transforms are recovered through it too.
  const Model bun0 = load("bun0.pcd");
  auto small = IcpTarget::create(bun0.positions, bun0.normals);
  ASSERT_TRUE(small.ok());
  auto small_lazy = small->with_lookup(0.002, 0.05, IcpTarget::Fill::OnDemand);
  ASSERT_TRUE(small_lazy.ok());
  expect_recovers_random_transforms(bun0.positions, *small_lazy, 44, false);
}

TEST(Icp, BoundedNearestIsTheNearestWithinTheBound) {
  // Random points plus points on a 1 cm lattice (equal distances from lattice-aligned queries): against a brute
  // force over the points, nearest_within gives nearest()'s very point when that is closer than the bound, and
  // nothing otherwise.
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-0.05f, 0.05f);
  std::vector<Eigen::Vector3f> pts;
  for (int n = 0; n < 3000; ++n) pts.emplace_back(u(rng), u(rng), u(rng));
  for (int x = -3; x <= 3; ++x)
    for (int y = -3; y <= 3; ++y) pts.emplace_back(0.01f * x, 0.01f * y, 0.08f);
  const KdTree tree(pts);
  std::uniform_real_distribution<float> wide(-0.1f, 0.12f);
  int found = 0, missed = 0;
  for (int n = 0; n < 4000; ++n) {
    const Eigen::Vector3f q = n % 4 ? Eigen::Vector3f(wide(rng), wide(rng), wide(rng))
                                    : Eigen::Vector3f(0.005f * (n % 13 - 6), 0.005f * (n % 7 - 3), 0.08f + 0.001f * (n % 5));
    const float bound2 = n % 3 == 0 ? 1e-4f : 4e-4f;
    size_t i_all, i_within;
    float d2_all, d2_within;
    ASSERT_TRUE(tree.nearest(q, i_all, d2_all));
    float best = 1e30f;
    for (const auto& p : pts) best = std::min(best, (p - q).squaredNorm());
    ASSERT_NEAR(d2_all, best, 1e-6f * best);  // the tree sums the squares in its own order
    const bool within = tree.nearest_within(q, bound2, i_within, d2_within);
    if (std::abs(best - bound2) < 1e-6f * bound2) continue;  // at the bound, rounding decides
    ASSERT_EQ(within, best < bound2) << "query " << n;
    if (within) {
      EXPECT_EQ(i_within, i_all) << "query " << n;
      EXPECT_EQ(d2_within, d2_all);
    }
    (within ? found : missed)++;
  }
  EXPECT_GT(found, 500);  // both outcomes occur
  EXPECT_GT(missed, 500);
}

TEST(Icp, LookupTableCellsBeyondTheReachHoldNoneWhicheverTheFill) {
  // bun0's 397 points are splatted into the eager table; the on-demand table searches each cell with the
  // kD-tree bounded by the same reach (margin + half a cell diagonal). Over queries anywhere in the grid (most
  // of them far from every point) both give the same answer, a point or none; a query farther than the reach
  // plus half a cell diagonal from every point finds none, one within the margin of a point finds one.
  const Model bun0 = load("bun0.pcd");
  auto exact = IcpTarget::create(bun0.positions, bun0.normals);
  ASSERT_TRUE(exact.ok()) << exact.message();
  const double cell = 0.004, margin = 0.01;
  auto eager = exact->with_lookup(cell, margin);
  auto lazy = exact->with_lookup(cell, margin, IcpTarget::Fill::OnDemand);
  ASSERT_TRUE(eager.ok() && lazy.ok());
  Eigen::Vector3f lo = bun0.positions.front(), hi = lo;
  for (const auto& p : bun0.positions) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
  std::mt19937 rng(9);
  const float m = static_cast<float>(margin);
  std::uniform_real_distribution<float> ux(lo.x() - m, hi.x() + m), uy(lo.y() - m, hi.y() + m), uz(lo.z() - m, hi.z() + m);
  const double half_diagonal = cell * std::sqrt(3.0) / 2;
  int differ = 0, none = 0, some = 0;
  for (int n = 0; n < 20000; ++n) {
    const Eigen::Vector3f q(ux(rng), uy(rng), uz(rng));
    size_t i_eager, i_lazy, i_exact;
    float d2;
    const long a = eager->nearest(q, i_eager, d2) ? static_cast<long>(i_eager) : -1;
    const long b = lazy->nearest(q, i_lazy, d2) ? static_cast<long>(i_lazy) : -1;
    differ += a != b;
    ASSERT_TRUE(exact->nearest(q, i_exact, d2));
    const double d = std::sqrt(d2);
    if (d > margin + 2 * half_diagonal + 1e-6) {
      EXPECT_EQ(b, -1) << "query " << n << " at " << d << " m";
    }
    if (d < margin - 2 * half_diagonal) {
      EXPECT_GE(b, 0) << "query " << n << " at " << d << " m";
    }
    (b < 0 ? none : some)++;
  }
  EXPECT_EQ(differ, 0);
  EXPECT_GT(none, 1000);
  EXPECT_GT(some, 1000);
}

TEST(Icp, StallRuleStopsAnUpdateCycleThatNoLongerImprovesTheFit) {
  // A can of radius 3 cm seen from one side (a noisy scan of its front half) against the can's 4 mm sample
  // through a 2 mm lookup table: the turn about its axis is free, the table's closest points jump from cell
  // to cell, and the updates stay above the epsilons while the fit no longer improves. Without the stall rule
  // that runs to the cap; with it, it stops early.
  std::mt19937 rng(5);
  std::normal_distribution<float> noise(0, 0.0005f);
  std::uniform_real_distribution<float> ua(-1.3f, 1.3f), uz(-0.05f, 0.05f);
  std::vector<Eigen::Vector3f> tp, tn, src;
  const float r = 0.03f;
  for (int k = 0; k < 48; ++k)
    for (int j = 0; j <= 25; ++j) {
      const float a = 2 * static_cast<float>(M_PI) * k / 48;
      tp.emplace_back(r * std::cos(a), r * std::sin(a), -0.05f + 0.004f * j);
      tn.emplace_back(std::cos(a), std::sin(a), 0);
    }
  for (int n = 0; n < 1500; ++n) {
    const float a = ua(rng), z = uz(rng);
    src.emplace_back((r + noise(rng)) * std::cos(a), (r + noise(rng)) * std::sin(a), z + noise(rng));
  }
  auto exact = IcpTarget::create(tp, tn);
  ASSERT_TRUE(exact.ok()) << exact.message();
  auto target = exact->with_lookup(0.002, 0.01);
  ASSERT_TRUE(target.ok()) << target.message();
  IcpParams p;
  p.max_correspondence_m = 0.01;
  p.max_iterations = 60;
  const Pose start{Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitZ()).toRotationMatrix(), {0.002, 0.001, 0.001}};
  p.rotation_epsilon_rad = 1e-4, p.translation_epsilon_m = 1e-5;  // recognize's refinement
  auto free_run = icp_point_to_plane(src, *target, start, p);
  ASSERT_TRUE(free_run.ok()) << free_run.message();
  EXPECT_FALSE(free_run->converged);
  EXPECT_FALSE(free_run->stalled);
  EXPECT_EQ(free_run->iterations, 60);
  p.stall_iterations = 5;
  auto stalled = icp_point_to_plane(src, *target, start, p);
  ASSERT_TRUE(stalled.ok()) << stalled.message();
  EXPECT_TRUE(stalled->stalled);
  EXPECT_FALSE(stalled->converged);
  EXPECT_LT(stalled->iterations, 30);
  EXPECT_GT(stalled->fitness, 0.9);  // still on the can
  // On the bunny, which converges, the rule changes nothing.
  const Model bun0 = load("bun0.pcd");
  auto bunny = IcpTarget::create(bun0.positions, bun0.normals);
  ASSERT_TRUE(bunny.ok());
  IcpParams q;
  q.max_correspondence_m = 0.05;
  const Pose moved{Eigen::AngleAxisd(0.2, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix(), {0.02, -0.01, 0.01}};
  const auto source = transformed(bun0.positions, moved.inverse());
  auto plain = icp_point_to_plane(source, *bunny, Pose{}, q);
  q.stall_iterations = 5;
  auto with_rule = icp_point_to_plane(source, *bunny, Pose{}, q);
  ASSERT_TRUE(plain.ok() && with_rule.ok());
  EXPECT_TRUE(with_rule->converged);
  EXPECT_FALSE(with_rule->stalled);
  EXPECT_EQ(with_rule->iterations, plain->iterations);
  EXPECT_LT((with_rule->T_target_source.t - moved.t).norm(), 0.001);
  // Bad values are named.
  IcpParams bad;
  bad.stall_iterations = -1;
  EXPECT_NE(bad.validate().message().find("stall_iterations"), std::string::npos);
  bad.stall_iterations = 3, bad.stall_fraction = 1.5;
  EXPECT_NE(bad.validate().message().find("stall_fraction"), std::string::npos);
}

TEST(Icp, RecoversRandomTransformsOfTheBunnyThroughTheLookupTable) {
  const Model bun0 = load("bun0.pcd");
  auto exact = IcpTarget::create(bun0.positions, bun0.normals);
  ASSERT_TRUE(exact.ok()) << exact.message();
  auto target = exact->with_lookup(0.002, 0.05);
  ASSERT_TRUE(target.ok()) << target.message();
  expect_recovers_random_transforms(bun0.positions, *target, 43, false);
}

TEST(Icp, Bun0ToBun4MatchesPcl) {
  const Model bun0 = load("bun0.pcd"), bun4 = load("bun4.pcd");
  // The same PCA normals (12 neighbours) for both implementations.
  const auto n4 = estimate_normals(bun4.positions, 12);
  auto target = IcpTarget::create(bun4.positions, n4);
  ASSERT_TRUE(target.ok());
  IcpParams p;
  p.max_correspondence_m = 0.05;
  p.max_iterations = 100;
  p.rotation_epsilon_rad = 1e-7;
  p.translation_epsilon_m = 1e-8;
  auto ours = icp_point_to_plane(bun0.positions, *target, Pose{}, p);
  ASSERT_TRUE(ours.ok()) << ours.message();

  pcl::PointCloud<pcl::PointNormal>::Ptr src(new pcl::PointCloud<pcl::PointNormal>), tgt(new pcl::PointCloud<pcl::PointNormal>);
  for (size_t i = 0; i < bun0.positions.size(); ++i) {
    src->push_back(point_normal(bun0.positions[i], bun0.normals[i]));
  }
  for (size_t i = 0; i < bun4.positions.size(); ++i) {
    tgt->push_back(point_normal(bun4.positions[i], n4[i]));
  }
  pcl::IterativeClosestPointWithNormals<pcl::PointNormal, pcl::PointNormal> icp;
  icp.setInputSource(src);
  icp.setInputTarget(tgt);
  icp.setMaxCorrespondenceDistance(0.05);
  icp.setMaximumIterations(100);
  icp.setTransformationEpsilon(1e-12);
  icp.setEuclideanFitnessEpsilon(1e-12);
  pcl::PointCloud<pcl::PointNormal> aligned;
  icp.align(aligned);
  ASSERT_TRUE(icp.hasConverged());
  const Eigen::Matrix4d ref = icp.getFinalTransformation().cast<double>();
  const double dt = (ours->T_target_source.t - ref.block<3, 1>(0, 3)).norm();
  const double dr = angle_deg(ours->T_target_source.R, ref.block<3, 3>(0, 0));
  RecordProperty("translation_difference_mm", std::to_string(dt * 1000));
  RecordProperty("rotation_difference_deg", std::to_string(dr));
  std::printf("bun0->bun4: ours t=(%.4f %.4f %.4f) fitness %.3f rmse %.5f it %d; PCL t=(%.4f %.4f %.4f); |dt| %.3f mm, dR %.3f deg\n",
              ours->T_target_source.t.x(), ours->T_target_source.t.y(), ours->T_target_source.t.z(), ours->fitness,
              ours->inlier_rmse, ours->iterations, ref(0, 3), ref(1, 3), ref(2, 3), dt * 1000, dr);
  // Both minimise the same point-to-plane objective over the same pairs rule: the same minimum.
  EXPECT_LT(dt, 0.001);
  EXPECT_LT(dr, 0.2);
  // And the registration is not the identity: bun4 is the scan 45 degrees around.
  EXPECT_GT(Eigen::AngleAxisd(ours->T_target_source.R).angle() * 180 / M_PI, 2.0);
}

TEST(Icp, BadInput) {
  auto t = IcpTarget::create({{0, 0, 0}, {1, 0, 0}});
  ASSERT_FALSE(t.ok());
  EXPECT_NE(t.message().find("at least 3 points"), std::string::npos) << t.message();
  auto t2 = IcpTarget::create({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}, {{0, 0, 1}});
  ASSERT_FALSE(t2.ok());
  EXPECT_NE(t2.message().find("1 normals for 3 points"), std::string::npos) << t2.message();
  auto tg = IcpTarget::create({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}});
  ASSERT_TRUE(tg.ok()) << tg.message();
  auto e1 = icp_point_to_plane({}, *tg, Pose{});
  ASSERT_FALSE(e1.ok());
  EXPECT_NE(e1.message().find("source has no points"), std::string::npos);
  auto e2 = icp_point_to_plane({{0, std::numeric_limits<float>::infinity(), 0}}, *tg, Pose{});
  ASSERT_FALSE(e2.ok());
  EXPECT_NE(e2.message().find("source point 0 is not finite"), std::string::npos) << e2.message();
  IcpParams p;
  p.max_correspondence_m = 0;
  auto e3 = icp_point_to_plane({{0, 0, 0}}, *tg, Pose{}, p);
  ASSERT_FALSE(e3.ok());
  EXPECT_NE(e3.message().find("max_correspondence_m must be finite and > 0"), std::string::npos) << e3.message();
  Pose skew;
  skew.R(0, 1) = 0.5;
  auto e4 = icp_point_to_plane({{0, 0, 0}}, *tg, skew);
  ASSERT_FALSE(e4.ok());
  EXPECT_NE(e4.message().find("initial pose"), std::string::npos) << e4.message();
}
