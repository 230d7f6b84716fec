// CPU reference renderer against analytic geometry: projection to OpenCV pixels, the fill rule, depth of planes
// and boxes, occlusion, tiles vs full frames, point-set discs, shading, textures, LOD and bad input.
#include "render/cpu_renderer.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>

#include "core/bop.hpp"
#include "core/model.hpp"

namespace hvs {
namespace {

constexpr double kDepthTol = 1e-4;  // 0.1 mm

const Camera kCam{600, 600, 320.25, 240.75, 640, 480};

Eigen::Matrix3d rot(const Eigen::Vector3d& axis, double deg) {
  return Eigen::AngleAxisd(deg * M_PI / 180.0, axis.normalized()).toRotationMatrix();
}

Eigen::Vector2d project(const Camera& c, const Eigen::Vector3d& p) {
  return {c.fx * p.x() / p.z() + c.cx, c.fy * p.y() / p.z() + c.cy};
}

/// Ray through pixel (u, v) with z = 1, so that the hit parameter is the depth Z.
Eigen::Vector3d pixel_ray(const Camera& c, double u, double v) { return {(u - c.cx) / c.fx, (v - c.cy) / c.fy, 1.0}; }

Model finished(Model m) {
  const Status s = finalize_model(m, "test model " + std::to_string(m.id));
  EXPECT_TRUE(s.ok()) << s.message();
  return m;
}

/// Square [-h, h]^2 in the model's z = 0 plane (two triangles), facing -z.
Model square_model(int id, float h, Rgba8 color = {255, 255, 255, 255}) {
  Model m;
  m.id = id;
  m.positions = {{-h, -h, 0}, {h, -h, 0}, {h, h, 0}, {-h, h, 0}};
  m.normals.assign(4, Eigen::Vector3f(0, 0, -1));
  m.colors.assign(4, color);
  m.indices = {0, 1, 2, 0, 2, 3};
  return finished(std::move(m));
}

/// Axis-aligned box with half extents h, flat normals (4 vertices per face), outward CCW faces.
Model box_model(int id, const Eigen::Vector3f& h, Rgba8 color = {255, 255, 255, 255}) {
  Model m;
  m.id = id;
  for (int axis = 0; axis < 3; ++axis) {
    for (float s : {1.f, -1.f}) {
      Eigen::Vector3f n = Eigen::Vector3f::Zero(), a = n, b = n;
      n[axis] = s;
      a[(axis + 1) % 3] = 1;
      b[(axis + 2) % 3] = s;  // a x b = s e_axis: counter-clockwise seen from outside
      const uint32_t first = static_cast<uint32_t>(m.positions.size());
      for (auto [ca, cb] : {std::pair{-1.f, -1.f}, {1.f, -1.f}, {1.f, 1.f}, {-1.f, 1.f}}) {
        m.positions.push_back((n + ca * a + cb * b).cwiseProduct(h));
        m.normals.push_back(n);
      }
      for (uint32_t k : {0u, 1u, 2u, 0u, 2u, 3u}) m.indices.push_back(first + k);
    }
  }
  m.colors.assign(m.positions.size(), color);
  return finished(std::move(m));
}

Hypothesis hyp(int id, const Eigen::Matrix3d& R, const Eigen::Vector3d& t) { return {id, Pose{R, t}, 0.0}; }

bool covered(const FullFrameRender& f, int u, int v) { return f.color.at(u, v).a != 0; }

FullFrameRender render_full(const RenderModelLibrary& lib, const std::vector<Hypothesis>& hyps,
                            const RenderParams& params = {}, const Camera& cam = kCam) {
  CpuRenderer r(lib, params);
  auto out = r.render_full(cam, hyps);
  EXPECT_TRUE(out.ok()) << (out.ok() ? "" : out.message());
  return out.ok() ? std::move(out).value() : FullFrameRender{};
}

/// Signed distances [px] of p to the edges of a convex polygon, positive inside.
std::vector<double> edge_distances(const std::vector<Eigen::Vector2d>& poly, const Eigen::Vector2d& p) {
  double area = 0;
  for (size_t i = 0; i < poly.size(); ++i) {
    const Eigen::Vector2d& a = poly[i];
    const Eigen::Vector2d& b = poly[(i + 1) % poly.size()];
    area += a.x() * b.y() - a.y() * b.x();
  }
  std::vector<double> d;
  for (size_t i = 0; i < poly.size(); ++i) {
    const Eigen::Vector2d e = poly[(i + 1) % poly.size()] - poly[i], q = p - poly[i];
    d.push_back((area > 0 ? 1 : -1) * (e.x() * q.y() - e.y() * q.x()) / e.norm());
  }
  return d;
}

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

Model textured_box(int id) {
  Model m = box_model(id, {0.05f, 0.04f, 0.02f});
  for (const Eigen::Vector3f& p : m.positions) m.uvs.emplace_back(p.x() * 10 + p.z() * 7, p.y() * 12 - p.z() * 5);
  m.texture = Image<Rgba8>(8, 4);
  for (size_t i = 0; i < m.texture.data.size(); ++i)
    m.texture.data[i] = {static_cast<uint8_t>(37 * i), static_cast<uint8_t>(255 - 29 * i), static_cast<uint8_t>(91 * i),
                         255};
  return finished(std::move(m));
}

Model disc_grid(int id, int n, float spacing, float radius) {
  Model m;
  m.id = id;
  m.kind = ModelKind::PointSet;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      m.positions.emplace_back((i - (n - 1) / 2.f) * spacing, (j - (n - 1) / 2.f) * spacing, 0.f);
  m.normals.assign(m.positions.size(), Eigen::Vector3f(0, 0, -1));
  m.radii.assign(m.positions.size(), radius);
  m.colors.assign(m.positions.size(), Rgba8{90, 200, 120, 255});
  return finished(std::move(m));
}

// A tile is bit-identical to the same window of a full-frame render of that hypothesis alone, and nothing of the
// hypothesis falls outside its tile.
TEST(CpuRenderer, TileEqualsCropOfFullFrameRenderOfTheHypothesisAlone) {
  RenderModelLibrary lib;
  ASSERT_TRUE(lib.add(textured_box(1)).ok());
  ASSERT_TRUE(lib.add(disc_grid(2, 9, 0.01f, 0.007f)).ok());
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> ang(-180, 180), off(-0.15, 0.15), depth(0.3, 1.2);
  std::vector<Hypothesis> hyps;
  for (int i = 0; i < 12; ++i)
    hyps.push_back(
        hyp(1 + i % 2, rot({1, 2, 3}, ang(rng)) * rot({1, 0, 0}, ang(rng)), {off(rng), off(rng), depth(rng)}));
  hyps.push_back(hyp(1, rot({1, 0, 0}, 80), {0.0, 0.0, 0.03}));   // crosses the near plane: whole-frame tile
  hyps.push_back(hyp(1, Eigen::Matrix3d::Identity(), {5, 0, 1}));  // out of view
  CpuRenderer r(lib);
  auto tiles = r.render_tiles(kCam, hyps);
  ASSERT_TRUE(tiles.ok()) << tiles.message();
  ASSERT_EQ(tiles->size(), hyps.size());
  for (size_t i = 0; i < hyps.size(); ++i) {
    const TileRender& tile = (*tiles)[i];
    EXPECT_EQ(tile.hypothesis, static_cast<int>(i));
    const auto f = render_full(lib, {hyps[i]});
    if (i + 1 == hyps.size()) {
      EXPECT_TRUE(tile.roi.empty() && tile.depth.empty() && tile.color.empty());
      continue;
    }
    ASSERT_FALSE(tile.roi.empty()) << i;
    ASSERT_EQ(tile.depth.width, tile.roi.width);
    ASSERT_EQ(tile.color.height, tile.roi.height);
    int inside = 0;
    for (int v = 0; v < kCam.height; ++v) {
      for (int u = 0; u < kCam.width; ++u) {
        const int tu = u - tile.roi.u0, tv = v - tile.roi.v0;
        if (tu < 0 || tv < 0 || tu >= tile.roi.width || tv >= tile.roi.height) {
          ASSERT_FALSE(covered(f, u, v)) << "hypothesis " << i << " draws outside its tile at " << u << "," << v;
          continue;
        }
        inside += covered(f, u, v);
        ASSERT_EQ(tile.depth.at(tu, tv), f.depth.at(u, v)) << i << ": " << u << "," << v;
        ASSERT_EQ(tile.color.at(tu, tv), f.color.at(u, v)) << i << ": " << u << "," << v;
      }
    }
    EXPECT_GT(inside, 20) << i;
  }
}

TEST(CpuRenderer, PointSetDiscsCoverADensePlaneWithoutHolesAtTheRightDepth) {
  const float spacing = 0.002f;
  RenderModelLibrary lib;
  ASSERT_TRUE(lib.add(disc_grid(1, 41, spacing, 0.75f * spacing)).ok());  // r > spacing / sqrt(2): no gaps
  RenderParams params;
  params.use_lod = false;
  const Eigen::Vector3d t(0.004, -0.003, 0.5);
  const auto f = render_full(lib, {hyp(1, Eigen::Matrix3d::Identity(), t)}, params);
  int n = 0;
  for (int v = 0; v < kCam.height; ++v) {
    for (int u = 0; u < kCam.width; ++u) {
      const Eigen::Vector3d p = pixel_ray(kCam, u, v) * t.z() - t;  // on the plane, model frame
      if (std::abs(p.x()) > 0.038 || std::abs(p.y()) > 0.038) continue;
      ++n;
      ASSERT_TRUE(covered(f, u, v)) << "hole at " << u << "," << v;
      ASSERT_NEAR(f.depth.at(u, v), t.z(), kDepthTol);
      const double shade = 0.3 + 0.7 * pixel_ray(kCam, u, v).normalized().z();  // the discs face the camera
      const Rgba8 c = f.color.at(u, v);
      ASSERT_NEAR(c.r, 90 * shade, 0.5 + 1e-9);
      ASSERT_NEAR(c.g, 200 * shade, 0.5 + 1e-9);
      ASSERT_NEAR(c.b, 120 * shade, 0.5 + 1e-9);
    }
  }
  EXPECT_GT(n, 8000);  // 91 x 91 px
}

TEST(CpuRenderer, PointSetQuadsAreCutToDiscs) {
  RenderModelLibrary lib;
  ASSERT_TRUE(lib.add(disc_grid(1, 1, 0, 0.02f)).ok());
  const auto f = render_full(lib, {hyp(1, rot({1, 1, 0}, 30), {0, 0, 0.5})});
  const double r_px = kCam.fx * 0.02 / 0.5, ellipse = M_PI * r_px * r_px * std::cos(30 * M_PI / 180);
  int count = 0;
  for (const Rgba8& c : f.color.data) count += c.a != 0;
  EXPECT_NEAR(count, ellipse, 0.02 * ellipse);  // the quad would cover 4 / pi times as much
}

TEST(CpuRenderer, ShadingIsHeadlightLambertOfVertexColour) {
  const Camera cam{500, 500, 320, 240, 640, 480};
  RenderModelLibrary lib;
  ASSERT_TRUE(lib.add(square_model(1, 1.0f, {200, 100, 50, 255})).ok());
  for (double tilt : {0.0, 50.0}) {
    const Eigen::Matrix3d R = rot({0, 1, 0}, tilt);
    const auto f = render_full(lib, {hyp(1, R, {0, 0, 1})}, {}, cam);
    for (auto [u, v] : {std::pair{320, 240}, {200, 100}, {450, 380}}) {
      ASSERT_TRUE(covered(f, u, v));
      const Eigen::Vector3d w = -pixel_ray(cam, u, v).normalized();
      const double shade = 0.3 + 0.7 * std::abs(R.col(2).dot(w));
      const Rgba8 c = f.color.at(u, v);
      EXPECT_NEAR(c.r, 200 * shade, 0.5 + 1e-9) << u << "," << v;
      EXPECT_NEAR(c.g, 100 * shade, 0.5 + 1e-9);
      EXPECT_NEAR(c.b, 50 * shade, 0.5 + 1e-9);
      EXPECT_EQ(c.a, 255);
    }
  }
}

// A 4 x 2 texture on a fronto-parallel square whose uv run over [0, 2] x [0, 1]: texel centres map to pixel centres,
// row 0 is at the top (v down), and REPEAT wraps in u (the left border mixes the last and the first column).
TEST(CpuRenderer, TextureIsBilinearRepeatWithRowZeroAtTop) {
  const Camera cam{100, 100, 50, 50, 240, 120};
  Model m;
  m.id = 1;
  auto P = [](double u, double v) { return Eigen::Vector3f((u - 50) / 100, (v - 50) / 100, 0); };
  m.positions = {P(20, 20), P(180, 20), P(180, 60), P(20, 60)};  // 160 x 40 px: 20 px per texel
  m.uvs = {{0, 0}, {2, 0}, {2, 1}, {0, 1}};
  m.indices = {0, 1, 2, 0, 2, 3};
  m.texture = Image<Rgba8>(4, 2);
  const Rgba8 top[4] = {{255, 0, 0, 255}, {0, 255, 0, 255}, {0, 0, 255, 255}, {255, 255, 255, 255}};
  for (int i = 0; i < 4; ++i) m.texture.at(i, 0) = top[i], m.texture.at(i, 1) = {10, 20, 30, 255};
  RenderModelLibrary lib;
  ASSERT_TRUE(lib.add(finished(std::move(m))).ok());
  RenderParams params;
  params.ambient = 1.0f;  // colour = albedo
  const auto f = render_full(lib, {hyp(1, Eigen::Matrix3d::Identity(), {0, 0, 1})}, params, cam);
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(f.color.at(30 + 20 * i, 30), top[i]) << "texel " << i;
    EXPECT_EQ(f.color.at(110 + 20 * i, 30), top[i]) << "repeated texel " << i;
    EXPECT_EQ(f.color.at(30 + 20 * i, 50), (Rgba8{10, 20, 30, 255})) << "bottom row " << i;
  }
  const Rgba8 border = f.color.at(20, 30);  // u = 0: half the last column, half the first
  EXPECT_EQ(border, (Rgba8{255, 128, 128, 255}));
}

/// UV sphere of radius r with smooth shared vertices (about 2 * stacks * slices triangles).
Model sphere_model(int id, float r, int stacks, int slices) {
  Model m;
  m.id = id;
  for (int i = 0; i <= stacks; ++i) {
    const double th = M_PI * i / stacks;
    for (int j = 0; j < slices; ++j) {
      const double ph = 2 * M_PI * j / slices;
      const Eigen::Vector3f n(std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph), std::cos(th));
      m.positions.push_back(r * n);
      m.normals.push_back(n);
    }
  }
  for (int i = 0; i < stacks; ++i) {
    for (int j = 0; j < slices; ++j) {
      const uint32_t a = i * slices + j, b = i * slices + (j + 1) % slices, c = a + slices, d = b + slices;
      if (i > 0) m.indices.insert(m.indices.end(), {a, c, b});
      if (i + 1 < stacks) m.indices.insert(m.indices.end(), {b, c, d});
    }
  }
  return finished(std::move(m));
}

TEST(CpuRenderer, LevelOfDetailGetsCoarserFurtherAway) {
  RenderModelLibrary lib;
  ASSERT_TRUE(lib.add(sphere_model(1, 0.05f, 100, 100)).ok());
  const RenderModel& rm = *lib.find(1);
  ASSERT_GE(rm.levels.size(), 3u);
  const std::vector<Hypothesis> hyps = {hyp(1, Eigen::Matrix3d::Identity(), {0, 0, 0.2}),
                                        hyp(1, Eigen::Matrix3d::Identity(), {0, 0, 1.5}),
                                        hyp(1, Eigen::Matrix3d::Identity(), {0, 0, 8.0})};
  CpuRenderer r(lib);
  auto tiles = r.render_tiles(kCam, hyps);
  ASSERT_TRUE(tiles.ok()) << tiles.message();
  for (size_t i = 0; i < hyps.size(); ++i) {
    const TileRender& t = (*tiles)[i];
    EXPECT_EQ(t.level, select_level(rm, kCam, hyps[i].T_cam_model, RenderParams{}.max_error_px));
    EXPECT_GT(std::count_if(t.color.data.begin(), t.color.data.end(), [](Rgba8 c) { return c.a != 0; }), 0);
    if (i > 0) {
      EXPECT_GT(t.level, (*tiles)[i - 1].level) << "hypothesis " << i;
    }
  }
  RenderParams full_detail;
  full_detail.use_lod = false;
  auto full = CpuRenderer(lib, full_detail).render_tiles(kCam, hyps);
  ASSERT_TRUE(full.ok());
  for (const TileRender& t : *full) EXPECT_EQ(t.level, 0);
}

TEST(CpuRenderer, TrianglesCrossingTheNearPlaneAreClipped) {
  RenderModelLibrary lib;
  ASSERT_TRUE(lib.add(square_model(1, 0.4f)).ok());
  RenderParams params;
  params.near_m = 0.45;
  const Eigen::Matrix3d R = rot({1, 0, 0}, 60);  // runs from Z = 0.15 (upper rows) to Z = 0.85 (lower rows)
  const Eigen::Vector3d t(0, 0, 0.5);
  const auto f = render_full(lib, {hyp(1, R, t)}, params);
  const Eigen::Vector3d n = R.col(2);
  int near_side = 0, far_side = 0;
  for (int v = 0; v < kCam.height; ++v) {
    for (int u = 0; u < kCam.width; ++u) {
      const double z = n.dot(t) / n.dot(pixel_ray(kCam, u, v));
      const Eigen::Vector3d p = R.transpose() * (pixel_ray(kCam, u, v) * z - t);
      if (std::abs(p.x()) > 0.39 || std::abs(p.y()) > 0.39 || z <= 0) continue;  // not on the square
      if (z > params.near_m * 1.01) {
        ++far_side;
        ASSERT_TRUE(covered(f, u, v)) << u << "," << v;
        ASSERT_NEAR(f.depth.at(u, v), z, kDepthTol);
      } else if (z < params.near_m * 0.99) {
        ++near_side;
        ASSERT_FALSE(covered(f, u, v)) << "in front of the near plane at " << u << "," << v;
      }
    }
  }
  EXPECT_GT(near_side, 1000);
  EXPECT_GT(far_side, 10000);
}

TEST(CpuRenderer, BadInputIsAnErrorNamingTheHypothesis) {
  RenderModelLibrary lib;
  ASSERT_TRUE(lib.add(square_model(1, 0.1f)).ok());
  CpuRenderer r(lib);
  const Hypothesis good = hyp(1, Eigen::Matrix3d::Identity(), {0, 0, 1});
  Hypothesis nan = good;
  nan.T_cam_model.t.y() = std::nan("");
  Hypothesis skew = good;
  skew.T_cam_model.R(0, 1) = 0.5;
  struct Case {
    std::vector<Hypothesis> hyps;
    std::vector<std::string> words;
  };
  const Case cases[] = {{{good, hyp(17, Eigen::Matrix3d::Identity(), {0, 0, 1})}, {"hypothesis 1", "17"}},
                        {{good, good, nan}, {"hypothesis 2", "non-finite"}},
                        {{skew}, {"hypothesis 0", "orthonormal"}}};
  for (const Case& c : cases) {
    auto tiles = r.render_tiles(kCam, c.hyps);
    auto full = r.render_full(kCam, c.hyps);
    ASSERT_FALSE(tiles.ok());
    ASSERT_FALSE(full.ok());
    for (const std::string& w : c.words) {
      EXPECT_NE(tiles.message().find(w), std::string::npos) << tiles.message();
      EXPECT_NE(full.message().find(w), std::string::npos) << full.message();
    }
  }
  Camera bad_cam = kCam;
  bad_cam.fx = 0;
  EXPECT_FALSE(r.render_tiles(bad_cam, {good}).ok());
  EXPECT_FALSE(r.render_full(bad_cam, {good}).ok());
  RenderParams bad_params;
  bad_params.near_m = 0;
  EXPECT_FALSE(CpuRenderer(lib, bad_params).render_full(kCam, {good}).ok());
  EXPECT_TRUE(RenderParams{}.validate().ok());
  auto empty = r.render_tiles(kCam, {});
  ASSERT_TRUE(empty.ok());
  EXPECT_TRUE(empty->empty());
}

// Real data: the LM-O can (obj 5) rendered at its ground-truth pose matches the Kinect depth of image 3.
TEST(CpuRenderer, LmoCanAtGroundTruthMatchesObservedDepth) {
  const std::string root = std::string(HVS_SHARED_DATA) + "/bop_lmo_sample";
  if (!std::filesystem::exists(root + "/models/obj_000005.ply")) GTEST_SKIP() << "no LM-O sample in " << root;
  auto ds = open_bop_dataset(root);
  ASSERT_TRUE(ds.ok()) << ds.message();
  auto frame = load_bop_frame(*ds, 2, 3);
  ASSERT_TRUE(frame.ok()) << frame.message();
  auto model = load_bop_model(*ds, 5);
  ASSERT_TRUE(model.ok()) << model.message();
  // The GT pose of obj 5 in image 3, read here directly: read_scene_gt() refuses the whole file because other
  // instances of this image deviate up to 2e-3 from orthonormal.
  std::ifstream gt_file(ds->scene_dir(2) + "/scene_gt.json");
  const nlohmann::json gt = nlohmann::json::parse(gt_file);
  Pose T_cam_model;
  bool found = false;
  for (const auto& e : gt.at("3")) {
    if (e.at("obj_id") != 5) continue;
    const auto R = e.at("cam_R_m2c").get<std::vector<double>>(), t = e.at("cam_t_m2c").get<std::vector<double>>();
    const double t_m[3] = {t[0] / 1000, t[1] / 1000, t[2] / 1000};
    T_cam_model = Pose::from_row_major(R.data(), t_m);
    found = true;
  }
  ASSERT_TRUE(found);

  RenderModelLibrary lib;
  ASSERT_TRUE(lib.add(*model).ok());
  CpuRenderer r(lib);
  auto tiles = r.render_tiles(frame->camera, {Hypothesis{5, T_cam_model, 1.0}});
  ASSERT_TRUE(tiles.ok()) << tiles.message();
  const TileRender& tile = tiles->front();
  std::vector<double> diff;
  for (int v = 0; v < tile.roi.height; ++v) {
    for (int u = 0; u < tile.roi.width; ++u) {
      const float z = tile.depth.at(u, v), obs = frame->depth.at(u + tile.roi.u0, v + tile.roi.v0);
      if (z > 0 && obs > 0) diff.push_back(std::abs(z - obs));
    }
  }
  ASSERT_GT(diff.size(), 1000u);
  std::nth_element(diff.begin(), diff.begin() + diff.size() / 2, diff.end());
  const double median = diff[diff.size() / 2];
  std::printf("LM-O can at GT: median |rendered - observed| = %.2f mm over %zu px\n", median * 1000, diff.size());
  EXPECT_LT(median, 0.010);
}

}  // namespace
}  // namespace hvs
