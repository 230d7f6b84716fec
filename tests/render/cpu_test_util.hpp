#pragma once
// Shared by the CPU reference renderer tests: camera, analytic helpers and hand-built models.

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

#include "render/cpu_renderer.hpp"

namespace hvs::cpu_test {


inline constexpr double kDepthTol = 1e-4;  // 0.1 mm

inline const Camera kCam{600, 600, 320.25, 240.75, 640, 480};

inline Eigen::Matrix3d rot(const Eigen::Vector3d& axis, double deg) {
  return Eigen::AngleAxisd(deg * M_PI / 180.0, axis.normalized()).toRotationMatrix();
}

inline Eigen::Vector2d project(const Camera& c, const Eigen::Vector3d& p) {
  return {c.fx * p.x() / p.z() + c.cx, c.fy * p.y() / p.z() + c.cy};
}

/// Ray through pixel (u, v) with z = 1, so that the hit parameter is the depth Z.
inline Eigen::Vector3d pixel_ray(const Camera& c, double u, double v) { return {(u - c.cx) / c.fx, (v - c.cy) / c.fy, 1.0}; }

inline Model finished(Model m) {
  const Status s = finalize_model(m, "test model " + std::to_string(m.id));
  EXPECT_TRUE(s.ok()) << s.message();
  return m;
}

/// Square [-h, h]^2 in the model's z = 0 plane (two triangles), facing -z.
inline Model square_model(int id, float h, Rgba8 color = {255, 255, 255, 255}) {
  Model m;
  m.id = id;
  m.positions = {{-h, -h, 0}, {h, -h, 0}, {h, h, 0}, {-h, h, 0}};
  m.normals.assign(4, Eigen::Vector3f(0, 0, -1));
  m.colors.assign(4, color);
  m.indices = {0, 1, 2, 0, 2, 3};
  return finished(std::move(m));
}

/// Axis-aligned box with half extents h, flat normals (4 vertices per face), outward CCW faces.
inline Model box_model(int id, const Eigen::Vector3f& h, Rgba8 color = {255, 255, 255, 255}) {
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

inline Hypothesis hyp(int id, const Eigen::Matrix3d& R, const Eigen::Vector3d& t) { return {id, Pose{R, t}, 0.0}; }

inline bool covered(const FullFrameRender& f, int u, int v) { return f.color.at(u, v).a != 0; }

inline FullFrameRender render_full(const RenderModelLibrary& lib, const std::vector<Hypothesis>& hyps,
                            const RenderParams& params = {}, const Camera& cam = kCam) {
  CpuRenderer r(lib, params);
  auto out = r.render_full(cam, hyps);
  EXPECT_TRUE(out.ok()) << (out.ok() ? "" : out.message());
  return out.ok() ? std::move(out).value() : FullFrameRender{};
}

/// Signed distances [px] of p to the edges of a convex polygon, positive inside.
inline std::vector<double> edge_distances(const std::vector<Eigen::Vector2d>& poly, const Eigen::Vector2d& p) {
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

}  // namespace hvs::cpu_test
