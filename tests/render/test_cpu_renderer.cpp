// CPU reference renderer against analytic geometry: projection to OpenCV pixels, the fill rule, depth of planes
// and boxes, occlusion.
#include "tests/render/cpu_test_util.hpp"

#include <gtest/gtest.h>

namespace hvs {
namespace {

using namespace cpu_test;


// Vertices on pixel centres: the top-left rule owns the left and top edges, so a square spanning pixel centres
// [10, 40) covers exactly 30 x 30 pixels, and its two triangles split the diagonal without overlap or gap.
TEST(CpuRenderer, FillRuleIsTopLeftAndSharedEdgesAreOwnedOnce) {
  const Camera cam{64, 64, 16, 16, 64, 64};  // pixel (u, v) on the z = 1 plane at ((u - 16) / 64, (v - 16) / 64)
  auto P = [](int u, int v) { return Eigen::Vector3f((u - 16) / 64.f, (v - 16) / 64.f, 0.f); };
  auto tri_model = [&](int id, std::vector<Eigen::Vector3f> pos, std::vector<uint32_t> idx) {
    Model m;
    m.id = id;
    m.positions = std::move(pos);
    m.indices = std::move(idx);
    return finished(std::move(m));
  };
  RenderModelLibrary lib;
  ASSERT_TRUE(lib.add(tri_model(1, {P(10, 10), P(40, 10), P(40, 40), P(10, 40)}, {0, 1, 2, 0, 2, 3})).ok());
  ASSERT_TRUE(lib.add(tri_model(2, {P(10, 10), P(40, 10), P(40, 40)}, {0, 1, 2})).ok());  // upper right half
  ASSERT_TRUE(lib.add(tri_model(3, {P(10, 10), P(10, 40), P(40, 40)}, {0, 1, 2})).ok());  // lower left, other winding
  const Eigen::Vector3d t(0, 0, 1);
  const auto quad = render_full(lib, {hyp(1, Eigen::Matrix3d::Identity(), t)}, {}, cam);
  const auto upper = render_full(lib, {hyp(2, Eigen::Matrix3d::Identity(), t)}, {}, cam);
  const auto lower = render_full(lib, {hyp(3, Eigen::Matrix3d::Identity(), t)}, {}, cam);
  int count = 0;
  for (int v = 0; v < 64; ++v) {
    for (int u = 0; u < 64; ++u) {
      const bool inside = u >= 10 && u < 40 && v >= 10 && v < 40;
      count += covered(quad, u, v);
      EXPECT_EQ(covered(quad, u, v), inside) << u << "," << v;
      EXPECT_FALSE(covered(upper, u, v) && covered(lower, u, v)) << "pixel drawn twice " << u << "," << v;
      EXPECT_EQ(covered(upper, u, v) || covered(lower, u, v), inside) << u << "," << v;
    }
  }
  EXPECT_EQ(count, 900);
}

// Sub-pixel placement: sweep the square by 0.01 px steps; the first/last covered column and row must flip exactly
// where the OpenCV projection of the edge crosses a pixel centre (left/top edges own the centre, right/bottom not).
TEST(CpuRenderer, EdgesLandOnTheOpenCvProjectionWithSubpixelAccuracy) {
  const float h = 0.125f;
  RenderModelLibrary lib;
  ASSERT_TRUE(lib.add(square_model(1, h)).ok());
  const double Z = 1.0, base_x = 0.031, base_y = -0.017;
  int col_flips = 0, row_flips = 0, prev_first_col = -1, prev_first_row = -1;
  for (int k = 0; k <= 100; ++k) {
    const double shift = k * 0.01 * Z / kCam.fx;  // 0.01 px per step
    const Eigen::Vector3d t(base_x + shift, base_y + shift, Z);
    const auto f = render_full(lib, {hyp(1, Eigen::Matrix3d::Identity(), t)});
    const Eigen::Vector2d lo = project(kCam, t + Eigen::Vector3d(-h, -h, 0));
    const Eigen::Vector2d hi = project(kCam, t + Eigen::Vector3d(h, h, 0));
    const int row = 240, col = 320;
    int first_col = -1, last_col = -1, first_row = -1, last_row = -1;
    for (int u = 0; u < kCam.width; ++u)
      if (covered(f, u, row)) last_col = u, first_col = first_col < 0 ? u : first_col;
    for (int v = 0; v < kCam.height; ++v)
      if (covered(f, col, v)) last_row = v, first_row = first_row < 0 ? v : first_row;
    // Expected from the analytic edge positions, unless an edge lies within 0.05 px of a pixel centre.
    auto check = [&](double edge, int got, int expected, const char* what) {
      if (std::abs(edge - std::round(edge)) < 0.05) return;
      EXPECT_EQ(got, expected) << what << " edge at " << edge << " px, step " << k;
    };
    check(lo.x(), first_col, static_cast<int>(std::ceil(lo.x())), "left");
    check(hi.x(), last_col, static_cast<int>(std::ceil(hi.x())) - 1, "right");
    check(lo.y(), first_row, static_cast<int>(std::ceil(lo.y())), "top");
    check(hi.y(), last_row, static_cast<int>(std::ceil(hi.y())) - 1, "bottom");
    // Where the first column / row changes, the edge must be on a pixel centre (within 0.05 px).
    if (k > 0 && first_col != prev_first_col) {
      ++col_flips;
      EXPECT_LT(std::abs(lo.x() - std::round(lo.x())), 0.05) << "left edge flipped at " << lo.x() << " px";
    }
    if (k > 0 && first_row != prev_first_row) {
      ++row_flips;
      EXPECT_LT(std::abs(lo.y() - std::round(lo.y())), 0.05) << "top edge flipped at " << lo.y() << " px";
    }
    prev_first_col = first_col, prev_first_row = first_row;
  }
  // The left edge sweeps 263.85 -> 264.85 px and the top edge 155.55 -> 156.55 px: each crosses one centre.
  EXPECT_EQ(col_flips, 1);
  EXPECT_EQ(row_flips, 1);
}

// Tilted, rotated squares: every pixel farther than 0.05 px from the projected outline is classified exactly as
// the polygon of the four OpenCV-projected corners says.
TEST(CpuRenderer, CoverageMatchesProjectedPolygonUnderRandomPoses) {
  const float h = 0.06f;
  RenderModelLibrary lib;
  ASSERT_TRUE(lib.add(square_model(1, h)).ok());
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> ang(-55, 55), off(-0.05, 0.05), depth(0.4, 1.0);
  for (int trial = 0; trial < 8; ++trial) {
    const Eigen::Matrix3d R = rot({0, 0, 1}, 3 * ang(rng)) * rot({1, 0, 0}, ang(rng)) * rot({0, 1, 0}, ang(rng));
    const Eigen::Vector3d t(off(rng), off(rng), depth(rng));
    const auto f = render_full(lib, {hyp(1, R, t)});
    std::vector<Eigen::Vector2d> poly;
    for (const Eigen::Vector3d& c : {Eigen::Vector3d(-h, -h, 0), Eigen::Vector3d(h, -h, 0), Eigen::Vector3d(h, h, 0),
                                    Eigen::Vector3d(-h, h, 0)})
      poly.push_back(project(kCam, R * c + t));
    int checked = 0, inside_count = 0;
    for (int v = 0; v < kCam.height; ++v) {
      for (int u = 0; u < kCam.width; ++u) {
        const auto d = edge_distances(poly, {u, v});
        const double dmin = *std::min_element(d.begin(), d.end());
        if (std::abs(dmin) < 0.05) continue;
        ++checked;
        inside_count += dmin > 0;
        ASSERT_EQ(covered(f, u, v), dmin > 0) << "trial " << trial << " pixel " << u << "," << v << " d " << dmin;
      }
    }
    EXPECT_GT(inside_count, 500) << "trial " << trial;
    EXPECT_GT(checked, kCam.width * kCam.height * 9 / 10);
  }
}

TEST(CpuRenderer, DepthOfFrontoParallelAndTiltedPlanesIsRayPlaneDepth) {
  RenderModelLibrary lib;
  ASSERT_TRUE(lib.add(square_model(1, 0.1f)).ok());
  struct Case {
    Eigen::Matrix3d R;
    Eigen::Vector3d t;
  };
  const Case cases[] = {{Eigen::Matrix3d::Identity(), {0.01, -0.02, 0.8}},
                        {rot({1, 0, 0}, 40) * rot({0, 1, 0}, 25), {0.02, -0.01, 0.9}},
                        {rot({0, 1, 0}, -65) * rot({0, 0, 1}, 10), {-0.03, 0.02, 0.7}}};
  for (const Case& c : cases) {
    const auto f = render_full(lib, {hyp(1, c.R, c.t)});
    const Eigen::Vector3d n = c.R.col(2);  // plane normal in the camera frame; the plane passes through t
    std::vector<Eigen::Vector2d> poly;
    for (const Eigen::Vector3d& q : {Eigen::Vector3d(-0.1, -0.1, 0), Eigen::Vector3d(0.1, -0.1, 0),
                                    Eigen::Vector3d(0.1, 0.1, 0), Eigen::Vector3d(-0.1, 0.1, 0)})
      poly.push_back(project(kCam, c.R * q + c.t));
    int interior = 0;
    double worst = 0;
    for (int v = 0; v < kCam.height; ++v) {
      for (int u = 0; u < kCam.width; ++u) {
        const auto d = edge_distances(poly, {u, v});
        if (*std::min_element(d.begin(), d.end()) < 1.0) continue;
        ++interior;
        ASSERT_TRUE(covered(f, u, v));
        const double z = n.dot(c.t) / n.dot(pixel_ray(kCam, u, v));
        worst = std::max(worst, std::abs(f.depth.at(u, v) - z));
      }
    }
    EXPECT_GT(interior, 5000);
    EXPECT_LT(worst, kDepthTol);
  }
}

/// Slab test of the ray o + s d against the box |x_i| <= h_i: entry parameter and face (axis * 2 + side), or -1.
std::pair<double, int> ray_box(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Eigen::Vector3d& h) {
  double t0 = -1e30, t1 = 1e30;
  int face = -1;
  for (int i = 0; i < 3; ++i) {
    const double a = (-h[i] - o[i]) / d[i], b = (h[i] - o[i]) / d[i];
    const double lo = std::min(a, b), hi = std::max(a, b);
    if (lo > t0) t0 = lo, face = 2 * i + (a > b);
    t1 = std::min(t1, hi);
  }
  return t0 <= t1 && t0 > 0 ? std::pair{t0, face} : std::pair{0.0, -1};
}

TEST(CpuRenderer, BoxAtKnownPoseGivesAnalyticDepth) {
  const Eigen::Vector3d h(0.05, 0.04, 0.02);
  RenderModelLibrary lib;
  ASSERT_TRUE(lib.add(box_model(1, h.cast<float>())).ok());
  // Fronto-parallel: the front face (z = -h.z) sits at t.z - h.z everywhere inside its projection.
  {
    const Eigen::Vector3d t(0.01, 0.005, 0.6);
    const auto f = render_full(lib, {hyp(1, Eigen::Matrix3d::Identity(), t)});
    const Eigen::Vector2d lo = project(kCam, t + Eigen::Vector3d(-h.x(), -h.y(), -h.z()));
    const Eigen::Vector2d hi = project(kCam, t + Eigen::Vector3d(h.x(), h.y(), -h.z()));
    int n = 0;
    for (int v = static_cast<int>(std::ceil(lo.y())); v < hi.y(); ++v)
      for (int u = static_cast<int>(std::ceil(lo.x())); u < hi.x(); ++u, ++n)
        ASSERT_NEAR(f.depth.at(u, v), t.z() - h.z(), kDepthTol) << u << "," << v;
    EXPECT_GT(n, 5000);
  }
  // Rotated: every pixel whose neighbourhood sees one face has the ray-box depth; clear misses stay empty.
  const Eigen::Matrix3d R = rot({0, 1, 0}, 35) * rot({1, 0, 0}, -25);
  const Eigen::Vector3d t(-0.01, 0.02, 0.5);
  const auto f = render_full(lib, {hyp(1, R, t)});
  const Eigen::Vector3d o = R.transpose() * -t;
  int hits = 0, misses = 0;
  for (int v = 0; v < kCam.height; ++v) {
    for (int u = 0; u < kCam.width; ++u) {
      auto face_at = [&](double du, double dv) {
        return ray_box(o, R.transpose() * pixel_ray(kCam, u + du, v + dv), h);
      };
      const auto [z, face] = face_at(0, 0);
      bool same = true;
      for (auto [du, dv] : {std::pair{-1, 0}, {1, 0}, {0, -1}, {0, 1}}) same &= face_at(du, dv).second == face;
      if (!same) continue;
      if (face < 0) {
        ++misses;
        ASSERT_FALSE(covered(f, u, v)) << u << "," << v;
      } else {
        ++hits;
        ASSERT_TRUE(covered(f, u, v)) << u << "," << v;
        ASSERT_NEAR(f.depth.at(u, v), z, kDepthTol) << u << "," << v;
      }
    }
  }
  EXPECT_GT(hits, 10000);
  EXPECT_GT(misses, 100000);
}

TEST(CpuRenderer, FullFrameNearBoxHidesFarBoxWithCorrectInstanceIds) {
  RenderModelLibrary lib;
  ASSERT_TRUE(lib.add(box_model(1, {0.05f, 0.04f, 0.02f}, {200, 40, 40, 255})).ok());
  ASSERT_TRUE(lib.add(box_model(2, {0.05f, 0.04f, 0.02f}, {40, 40, 200, 255})).ok());
  const Hypothesis far = hyp(1, rot({0, 1, 0}, 10), {0.0, 0.0, 1.0});
  const Hypothesis near = hyp(2, rot({1, 0, 0}, -15), {0.06, 0.03, 0.6});
  const auto far_alone = render_full(lib, {far}), near_alone = render_full(lib, {near});
  for (const bool near_first : {false, true}) {
    const auto f = near_first ? render_full(lib, {near, far}) : render_full(lib, {far, near});
    const int32_t far_id = near_first ? 2 : 1, near_id = near_first ? 1 : 2;
    int overlap = 0, far_only = 0;
    for (int v = 0; v < kCam.height; ++v) {
      for (int u = 0; u < kCam.width; ++u) {
        const bool n = covered(near_alone, u, v), fa = covered(far_alone, u, v);
        overlap += n && fa;
        far_only += fa && !n;
        const FullFrameRender& expect = n ? near_alone : far_alone;
        ASSERT_EQ(f.instance.at(u, v), n ? near_id : fa ? far_id : 0) << u << "," << v;
        ASSERT_EQ(f.depth.at(u, v), expect.depth.at(u, v)) << u << "," << v;
        ASSERT_EQ(f.color.at(u, v), expect.color.at(u, v)) << u << "," << v;
      }
    }
    EXPECT_GT(overlap, 300);
    EXPECT_GT(far_only, 1000);
  }
  // Equal depth: the first hypothesis in request order wins (strict less z-test).
  const auto twice = render_full(lib, {far, hyp(2, far.T_cam_model.R, far.T_cam_model.t)});
  for (int v = 0; v < kCam.height; ++v)
    for (int u = 0; u < kCam.width; ++u) ASSERT_EQ(twice.instance.at(u, v), covered(far_alone, u, v) ? 1 : 0);
}


}  // namespace
}  // namespace hvs
