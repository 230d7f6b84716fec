// Known-world segmentation against brute force: (a) a camera frame against the world depth ray-cast by brute
// force, (b) a laser scan against a small room, every point compared with every reachable triangle.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <random>

#include "match/world_segmentation.hpp"

using namespace hvs;
using namespace hvs::match;

namespace {

struct Mesh {
  std::vector<Eigen::Vector3f> v;
  std::vector<uint32_t> f;
  // An axis-aligned quad split into n x n cells of 2 triangles: corner o, edges e1, e2.
  void quad(const Eigen::Vector3f& o, const Eigen::Vector3f& e1, const Eigen::Vector3f& e2, int n) {
    const uint32_t base = static_cast<uint32_t>(v.size());
    for (int j = 0; j <= n; ++j)
      for (int i = 0; i <= n; ++i) v.push_back(o + e1 * (float(i) / n) + e2 * (float(j) / n));
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        const uint32_t a = base + j * (n + 1) + i, b = a + 1, c = a + n + 1, d = c + 1;
        f.insert(f.end(), {a, b, d, a, d, c});
      }
  }
  // A closed axis-aligned box [lo, hi].
  void box(const Eigen::Vector3f& lo, const Eigen::Vector3f& hi, int n) {
    const Eigen::Vector3f s = hi - lo;
    const Eigen::Vector3f X(s.x(), 0, 0), Y(0, s.y(), 0), Z(0, 0, s.z());
    quad(lo, X, Y, n), quad(lo + Z, X, Y, n), quad(lo, X, Z, n), quad(lo + Y, X, Z, n), quad(lo, Y, Z, n),
        quad(lo + X, Y, Z, n);
  }
};

// Nearest hit along the ray o + s d (s > 0) over every triangle (Moller-Trumbore); 0 when none.
float ray_cast(const Mesh& m, const Eigen::Vector3f& d) {
  float best = 0;
  for (size_t t = 0; t < m.f.size(); t += 3) {
    const Eigen::Vector3f a = m.v[m.f[t]], b = m.v[m.f[t + 1]], c = m.v[m.f[t + 2]];
    const Eigen::Vector3f e1 = b - a, e2 = c - a, p = d.cross(e2);
    const float det = e1.dot(p);
    if (std::abs(det) < 1e-12f) continue;
    const Eigen::Vector3f s = -a;
    const float u = s.dot(p) / det;
    const Eigen::Vector3f q = s.cross(e1);
    const float w = d.dot(q) / det;
    if (u < 0 || w < 0 || u + w > 1) continue;
    const float dist = e2.dot(q) / det;
    if (dist > 0 && (best == 0 || dist < best)) best = dist;
  }
  return best;
}

// Depth image of the mesh by brute-force ray casting from the camera origin.
DepthImage render(const Mesh& m, const Camera& cam) {
  DepthImage img(cam.width, cam.height);
  for (int v = 0; v < cam.height; ++v)
    for (int u = 0; u < cam.width; ++u) {
      const Eigen::Vector3f d((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1);
      img.at(u, v) = ray_cast(m, d);  // d has z = 1, so the ray parameter is the depth
    }
  return img;
}

}  // namespace

TEST(WorldSegmentation, DefaultsAreValid) {
  EXPECT_TRUE(WorldDepthParams{}.validate().ok());
  EXPECT_TRUE(ScanParams{}.validate().ok());
  EXPECT_TRUE(WorldIndexParams{}.validate().ok());
}

TEST(WorldSegmentation, FrameAgainstRenderedWorld) {
  const Camera cam{40, 40, 23.5, 17.5, 48, 36};
  Mesh world;  // a back wall at z = 3 over the left two thirds, a floor at y = 0.8: the rest is "no world"
  world.quad({-3, -2, 3}, {3.5f, 0, 0}, {0, 3, 0}, 4);
  world.quad({-3, 0.8f, 0.2f}, {6, 0, 0}, {0, 0, 2.8f}, 4);
  Mesh scene = world;
  scene.box({-0.6f, 0.2f, 1.8f}, {0.0f, 0.8f, 2.2f}, 1);     // a box standing on the floor
  scene.box({-1.5f, -0.5f, 2.95f}, {-1.2f, -0.2f, 3.0f}, 1);  // a 5 cm thin plate on the wall
  scene.box({0.9f, -1.0f, 2.5f}, {1.4f, -0.5f, 2.7f}, 1);      // a lamp where the world has nothing
  const DepthImage world_depth = render(world, cam);
  DepthImage observed = render(scene, cam);
  observed.at(20, 20) = 0;  // a measurement dropout on the box
  WorldDepthParams p;
  p.opening_radius_px = 0;
  p.min_segment_px = 1;
  auto r = segment_against_world(observed, world_depth, cam, p);
  ASSERT_TRUE(r.ok()) << r.message();
  int n_new = 0, n_box = 0, n_sky = 0;
  for (int v = 0; v < cam.height; ++v)
    for (int u = 0; u < cam.width; ++u) {
      const float zo = observed.at(u, v), zw = world_depth.at(u, v);
      // Brute force: what the box and plate add in front of the world, plus what lies where no world is.
      const bool expect = zo > 0 && (zw == 0 || zw - zo > std::max(0.02f, 0.003f * zw * zw));
      EXPECT_EQ(r->is_new.at(u, v), expect) << "pixel " << u << "," << v;
      n_new += expect;
      n_box += expect && zw > 0;
      n_sky += expect && zw == 0;
    }
  EXPECT_EQ(r->is_new.at(20, 20), 0);  // not measured: never new
  EXPECT_GT(n_box, 30);  // the box is seen in front of the floor and the wall ...
  EXPECT_GT(n_sky, 30);  // ... and the lamp where the world has nothing
  // The plate lies 5 cm in front of the wall at 3 m: 0.003 * 9 = 2.7 cm threshold, so it is new.
  const int pu = static_cast<int>(std::round(-1.35 / 2.975 * cam.fx + cam.cx)),
            pv = static_cast<int>(std::round(-0.35 / 2.975 * cam.fy + cam.cy));
  EXPECT_EQ(r->is_new.at(pu, pv), 1);
  ASSERT_FALSE(r->segments.empty());
}

TEST(WorldSegmentation, PointTriangleDistanceMatchesDenseSampling) {
  Mesh m;
  m.v = {{0, 0, 0}, {1, 0.2f, 0}, {0.3f, 0.9f, 0.4f}};
  m.f = {0, 1, 2};
  auto idx = WorldIndex::build(m.v, m.f);
  ASSERT_TRUE(idx.ok()) << idx.message();
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1, 2);
  for (int k = 0; k < 200; ++k) {
    const Eigen::Vector3d p(u(rng), u(rng), u(rng) - 0.5);
    double sampled = 1e9;
    const int n = 200;
    for (int i = 0; i <= n; ++i)
      for (int j = 0; i + j <= n; ++j) {
        const Eigen::Vector3d q = (m.v[0].cast<double>() * (n - i - j) + m.v[1].cast<double>() * i +
                                   m.v[2].cast<double>() * j) / n;
        sampled = std::min(sampled, (q - p).norm());
      }
    const double exact = idx->distance_to_triangle(0, p);
    EXPECT_LE(exact, sampled + 1e-9);
    EXPECT_GE(exact, sampled - 0.006);  // sample spacing ~ 1/200 of the edges
  }
}

TEST(WorldSegmentation, ScanAgainstBruteForce) {
  Mesh room;
  room.box({0, 0, 0}, {6, 4, 3}, 6);          // walls, floor, ceiling
  room.box({1, 1, 0}, {1.8f, 1.6f, 0.9f}, 2);  // a cupboard
  room.box({4, 2.5f, 0}, {4.5f, 3.2f, 2}, 2);  // a pillar
  WorldIndexParams ip;
  ip.cell_size_m = 0.3;
  auto idx = WorldIndex::build(room.v, room.f, ip);
  ASSERT_TRUE(idx.ok()) << idx.message();
  const Eigen::Vector3d sensor(2, 2, 1.2);
  ScanParams sp;
  sp.distance_threshold_m = 0.05;
  sp.max_range_m = 3.5;  // the far end of the room (x > 5.5) is out of reach
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> ux(0, 6), uy(0, 4), uz(0, 3), noise(-0.08f, 0.08f);
  std::vector<Eigen::Vector3f> scan;
  for (int k = 0; k < 1500; ++k) {  // near-surface points (some beyond the threshold) and free-space points
    const Eigen::Vector3f base = room.v[rng() % room.v.size()];
    scan.push_back(base + Eigen::Vector3f(noise(rng), noise(rng), noise(rng)));
    if (k % 3 == 0) scan.emplace_back(ux(rng), uy(rng), uz(rng));
  }
  for (bool exact : {false, true}) {
    sp.exact_distance = exact;
    auto r = segment_scan(*idx, scan, sensor, sp);
    ASSERT_TRUE(r.ok()) << r.message();
    std::vector<uint8_t> reach(idx->triangle_count());
    size_t n_reach = 0;
    for (size_t t = 0; t < reach.size(); ++t) n_reach += reach[t] = idx->distance_to_triangle(t, sensor) <= sp.max_range_m;
    EXPECT_EQ(r->valid_triangles, n_reach);
    EXPECT_LT(n_reach, idx->triangle_count());
    size_t n_new = 0, n_out = 0;
    for (size_t i = 0; i < scan.size(); ++i) {
      const Eigen::Vector3d q = scan[i].cast<double>();
      if ((q - sensor).norm() > sp.max_range_m) {
        ++n_out;
        EXPECT_TRUE(std::isnan(r->distance[i]));
        EXPECT_EQ(r->is_new[i], 0);
        continue;
      }
      double best = 1e9;
      for (size_t t = 0; t < reach.size(); ++t)
        if (reach[t]) best = std::min(best, idx->distance_to_triangle(t, q));
      const bool expect_new = best > sp.distance_threshold_m;
      ASSERT_EQ(r->is_new[i], expect_new) << "point " << i << " brute-force distance " << best;
      n_new += expect_new;
      if (!expect_new) {
        if (exact) EXPECT_NEAR(r->distance[i], best, 1e-5);
        else EXPECT_LE(r->distance[i], sp.distance_threshold_m + 1e-6);
      }
    }
    EXPECT_EQ(r->new_points.size(), n_new);
    EXPECT_EQ(r->out_of_range, n_out);
    EXPECT_GT(n_new, 200u);
    EXPECT_GT(n_out, 50u);
  }
}

TEST(WorldSegmentation, BadInput) {
  Mesh m;
  m.box({0, 0, 0}, {1, 1, 1}, 1);
  auto idx = WorldIndex::build(m.v, m.f);
  ASSERT_TRUE(idx.ok());
  auto e1 = segment_scan(*idx, {}, Eigen::Vector3d::Zero());
  ASSERT_FALSE(e1.ok());
  EXPECT_NE(e1.message().find("no points"), std::string::npos) << e1.message();
  auto e2 = segment_scan(*idx, {{0, 0, std::numeric_limits<float>::quiet_NaN()}}, Eigen::Vector3d::Zero());
  ASSERT_FALSE(e2.ok());
  EXPECT_NE(e2.message().find("point 0 is not finite"), std::string::npos) << e2.message();
  ScanParams sp;
  sp.distance_threshold_m = -0.1;
  auto e3 = segment_scan(*idx, {{0, 0, 0}}, Eigen::Vector3d::Zero(), sp);
  ASSERT_FALSE(e3.ok());
  EXPECT_NE(e3.message().find("distance_threshold_m must be finite and > 0"), std::string::npos) << e3.message();
  std::vector<uint32_t> bad_f = {0, 1, 99};
  auto e4 = WorldIndex::build(m.v, bad_f);
  ASSERT_FALSE(e4.ok());
  EXPECT_NE(e4.message().find("references vertex 99"), std::string::npos) << e4.message();
  const Camera cam{40, 40, 23.5, 17.5, 48, 36};
  auto e5 = segment_against_world(DepthImage(48, 36), DepthImage(40, 36), cam);
  ASSERT_FALSE(e5.ok());
  EXPECT_NE(e5.message().find("world image is 40x36"), std::string::npos) << e5.message();
  WorldDepthParams wp;
  wp.abs_threshold_m = 0;
  EXPECT_NE(wp.validate().message().find("abs_threshold_m"), std::string::npos);
}
