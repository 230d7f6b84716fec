// The separating-axis OBB test against a brute-force reference on random box pairs (rotated, touching,
// nested), and the shrink factor of the physical-consistency term.
#include <gtest/gtest.h>

#include <random>

#include "verify/collision.hpp"

namespace hvs {
namespace {

std::vector<Eigen::Vector3d> corners(const WorldBox& b) {
  std::vector<Eigen::Vector3d> c;
  for (int k = 0; k < 8; ++k) {
    const Eigen::Vector3d s((k & 1) ? 1 : -1, (k & 2) ? 1 : -1, (k & 4) ? 1 : -1);
    c.push_back(b.center + b.axes * s.cwiseProduct(b.half));
  }
  return c;
}

// Does segment p-q meet the closed solid box? Slab clipping in the box's frame.
bool segment_hits_box(const Eigen::Vector3d& p, const Eigen::Vector3d& q, const WorldBox& b) {
  const Eigen::Vector3d a = b.axes.transpose() * (p - b.center), d = b.axes.transpose() * (q - p);
  double t0 = 0, t1 = 1;
  for (int i = 0; i < 3; ++i) {
    if (std::abs(d[i]) < 1e-15) {
      if (std::abs(a[i]) > b.half[i]) return false;
      continue;
    }
    double ta = (-b.half[i] - a[i]) / d[i], tb = (b.half[i] - a[i]) / d[i];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
    if (t0 > t1) return false;
  }
  return true;
}

// Two convex polyhedra meet iff an edge of one meets the other solid (the vertices of their intersection are
// vertices of one inside the other or edge/face crossings).
bool brute_force_intersect(const WorldBox& a, const WorldBox& b) {
  for (const auto& [x, y] : {std::pair{&a, &b}, std::pair{&b, &a}}) {
    const auto c = corners(*x);
    for (int i = 0; i < 8; ++i)
      for (int k = 0; k < 3; ++k) {
        const int j = i | (1 << k);
        if (j != i && segment_hits_box(c[i], c[j], *y)) return true;
      }
  }
  return false;
}

// Separation found on the 6 face normals alone (the first half of the SAT).
bool face_axes_separate(const WorldBox& a, const WorldBox& b) {
  const auto ca = corners(a), cb = corners(b);
  for (const WorldBox* box : {&a, &b})
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d n = box->axes.col(k);
      double amin = 1e30, amax = -1e30, bmin = 1e30, bmax = -1e30;
      for (const auto& p : ca) amin = std::min(amin, n.dot(p)), amax = std::max(amax, n.dot(p));
      for (const auto& p : cb) bmin = std::min(bmin, n.dot(p)), bmax = std::max(bmax, n.dot(p));
      if (amax < bmin || bmax < amin) return true;
    }
  return false;
}

Eigen::Matrix3d random_rotation(std::mt19937& rng) {
  std::normal_distribution<double> n(0, 1);
  return Eigen::Quaterniond(n(rng), n(rng), n(rng), n(rng)).normalized().toRotationMatrix();
}

TEST(Collision, SeparatingAxisTestEqualsBruteForceOnRandomRotatedPairs) {
  std::mt19937 rng(2024);
  std::uniform_real_distribution<double> size(0.01, 0.1), off(-0.15, 0.15);
  int hits = 0, misses = 0;
  for (int k = 0; k < 4000; ++k) {
    WorldBox a{{0, 0, 0}, random_rotation(rng), {size(rng), size(rng), size(rng)}};
    WorldBox b{{off(rng), off(rng), off(rng)}, random_rotation(rng), {size(rng), size(rng), size(rng)}};
    const bool ref = brute_force_intersect(a, b);
    ASSERT_EQ(boxes_intersect(a, b), ref) << "pair " << k;
    ASSERT_EQ(boxes_intersect(b, a), ref) << "pair " << k << " swapped";
    (ref ? hits : misses)++;
  }
  EXPECT_GT(hits, 500);  // both outcomes well represented
  EXPECT_GT(misses, 500);
}

TEST(Collision, EdgeOnEdgeCrossingsNeedTheCrossProductAxes) {
  // Random pairs near contact: the ones that only an edge x edge axis separates must come out disjoint.
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> size(0.01, 0.1), off(-0.12, 0.12);
  int only_edges = 0;
  for (int k = 0; k < 20000; ++k) {
    WorldBox a{{0, 0, 0}, random_rotation(rng), {size(rng), size(rng), size(rng)}};
    WorldBox b{{off(rng), off(rng), off(rng)}, random_rotation(rng), {size(rng), size(rng), size(rng)}};
    if (brute_force_intersect(a, b) || face_axes_separate(a, b)) continue;
    ++only_edges;
    ASSERT_FALSE(boxes_intersect(a, b)) << "pair " << k;
  }
  EXPECT_GT(only_edges, 20);
}

TEST(Collision, TouchingFacesIntersectAndAGapSeparates) {
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  WorldBox a{{0, 0, 0}, R, {0.05, 0.03, 0.02}};
  WorldBox touching{R * Eigen::Vector3d(0.05 + 0.04 - 1e-12, 0, 0), R, {0.04, 0.03, 0.02}};
  WorldBox gap{R * Eigen::Vector3d(0.05 + 0.04 + 1e-6, 0, 0), R, {0.04, 0.03, 0.02}};
  EXPECT_TRUE(boxes_intersect(a, touching));
  EXPECT_FALSE(boxes_intersect(a, gap));
  EXPECT_EQ(brute_force_intersect(a, gap), false);
}

TEST(Collision, NestedBoxesIntersect) {
  std::mt19937 rng(3);
  WorldBox big{{0.1, 0, 0.5}, random_rotation(rng), {0.1, 0.1, 0.1}};
  WorldBox small{big.center + Eigen::Vector3d(0.01, -0.02, 0.01), random_rotation(rng), {0.01, 0.02, 0.01}};
  EXPECT_TRUE(boxes_intersect(big, small));
  EXPECT_TRUE(boxes_intersect(small, big));
  EXPECT_TRUE(brute_force_intersect(big, small));
}

TEST(Collision, ShrinkFactorToleratesSmallOverlapsOnly) {
  OrientedBox box;
  box.half_extents = {0.05, 0.05, 0.05};
  Pose a, b5, b20;
  b5.t = {0.095, 0, 0};   // 5 % of the side overlaps
  b20.t = {0.08, 0, 0};   // 20 % overlaps
  EXPECT_TRUE(physically_consistent(box, a, box, b5));         // shrunk to 0.9 they no longer touch
  EXPECT_FALSE(physically_consistent(box, a, box, b20));
  EXPECT_FALSE(physically_consistent(box, a, box, b5, 1.0));   // unshrunk they do
}

}  // namespace
}  // namespace hvs
