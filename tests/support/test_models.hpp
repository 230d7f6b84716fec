#pragma once
// Small hand-built models for tests (boxes and quads), finalized like loaded ones.
#include <cmath>
#include <stdexcept>

#include "core/model.hpp"

namespace hvs::test {

/// Axis-aligned box centred at the origin with half sizes (hx, hy, hz) [m], flat normals, one colour.
inline Model make_box(int id, double hx, double hy, double hz, Rgba8 color = {200, 120, 40, 255}) {
  Model m;
  m.id = id;
  m.name = "box" + std::to_string(id);
  const float s[3] = {static_cast<float>(hx), static_cast<float>(hy), static_cast<float>(hz)};
  // For each axis a and sign, the face with outward normal sign*e_a; corners CCW seen from outside.
  for (int a = 0; a < 3; ++a)
    for (int sign : {-1, 1}) {
      const int b = (a + 1) % 3, c = (a + 2) % 3;
      Eigen::Vector3f n = Eigen::Vector3f::Zero();
      n[a] = static_cast<float>(sign);
      const uint32_t first = static_cast<uint32_t>(m.positions.size());
      const float uv[4][2] = {{-1, -1}, {1, -1}, {1, 1}, {-1, 1}};
      for (const auto& k : uv) {
        Eigen::Vector3f p;
        p[a] = sign * s[a];
        p[b] = k[0] * s[b] * sign;
        p[c] = k[1] * s[c];
        m.positions.push_back(p);
        m.normals.push_back(n);
        m.colors.push_back(color);
      }
      for (uint32_t k : {0u, 1u, 2u, 0u, 2u, 3u}) m.indices.push_back(first + k);
    }
  if (Status st = finalize_model(m, m.name); !st) throw std::runtime_error(st.message());
  return m;
}

/// A square quad in the model's z = 0 plane, side 2*h [m], normal +z towards... -z (facing a camera at -z).
inline Model make_quad(int id, double h, Rgba8 color = {128, 128, 128, 255}) {
  Model m;
  m.id = id;
  m.name = "quad" + std::to_string(id);
  const float f = static_cast<float>(h);
  m.positions = {{-f, -f, 0}, {f, -f, 0}, {f, f, 0}, {-f, f, 0}};
  m.normals.assign(4, Eigen::Vector3f(0, 0, -1));
  m.colors.assign(4, color);
  m.indices = {0, 1, 2, 0, 2, 3};
  if (Status st = finalize_model(m, m.name); !st) throw std::runtime_error(st.message());
  return m;
}

}  // namespace hvs::test
