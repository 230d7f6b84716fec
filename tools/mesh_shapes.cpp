#include "tools/mesh_shapes.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

namespace hvs::tools {
namespace {

double cross2(const Eigen::Vector2d& a, const Eigen::Vector2d& b) { return a.x() * b.y() - a.y() * b.x(); }

double signed_area(const std::vector<Eigen::Vector2d>& poly) {
  double a = 0;
  for (size_t i = 0; i < poly.size(); ++i) a += cross2(poly[i], poly[(i + 1) % poly.size()]);
  return a / 2;
}

bool in_triangle(const Eigen::Vector2d& p, const Eigen::Vector2d& a, const Eigen::Vector2d& b,
                 const Eigen::Vector2d& c) {
  return cross2(b - a, p - a) >= 0 && cross2(c - b, p - b) >= 0 && cross2(a - c, p - c) >= 0;
}

}  // namespace

uint32_t Mesh::add_vertex(const Eigen::Vector3d& p, const Eigen::Vector3d& n, const Eigen::Vector2d& uv) {
  positions.push_back(p.cast<float>());
  normals.push_back(n.normalized().cast<float>());
  uvs.push_back(uv.cast<float>());
  return static_cast<uint32_t>(positions.size() - 1);
}

void Mesh::add_triangle(uint32_t a, uint32_t b, uint32_t c, const Eigen::Vector3d& outward) {
  const Eigen::Vector3d pa = positions[a].cast<double>(), pb = positions[b].cast<double>(),
                        pc = positions[c].cast<double>();
  if ((pb - pa).cross(pc - pa).dot(outward) >= 0)
    indices.insert(indices.end(), {a, b, c});
  else
    indices.insert(indices.end(), {a, c, b});
}

void Mesh::append(const Mesh& o) {
  const uint32_t base = static_cast<uint32_t>(positions.size());
  positions.insert(positions.end(), o.positions.begin(), o.positions.end());
  normals.insert(normals.end(), o.normals.begin(), o.normals.end());
  uvs.insert(uvs.end(), o.uvs.begin(), o.uvs.end());
  for (uint32_t i : o.indices) indices.push_back(base + i);
}

void Mesh::translate(const Eigen::Vector3d& d) {
  for (Eigen::Vector3f& p : positions) p = (p.cast<double>() + d).cast<float>();
}

std::vector<std::array<int, 3>> triangulate_polygon(const std::vector<Eigen::Vector2d>& poly_in) {
  std::vector<Eigen::Vector2d> poly = poly_in;
  std::vector<int> idx(poly.size());
  for (size_t i = 0; i < idx.size(); ++i) idx[i] = static_cast<int>(i);
  if (signed_area(poly) < 0) std::reverse(idx.begin(), idx.end());  // work counter-clockwise
  std::vector<std::array<int, 3>> tris;
  while (idx.size() > 3) {
    bool clipped = false;
    for (size_t k = 0; k < idx.size() && !clipped; ++k) {
      const int ia = idx[(k + idx.size() - 1) % idx.size()], ib = idx[k], ic = idx[(k + 1) % idx.size()];
      const Eigen::Vector2d &a = poly[ia], &b = poly[ib], &c = poly[ic];
      if (cross2(b - a, c - b) <= 1e-12) continue;  // reflex or flat corner: not an ear
      bool empty = true;
      for (int j : idx)
        if (j != ia && j != ib && j != ic && in_triangle(poly[j], a, b, c)) empty = false;
      if (!empty) continue;
      tris.push_back({ia, ib, ic});
      idx.erase(idx.begin() + static_cast<long>(k));
      clipped = true;
    }
    if (!clipped) break;  // not a simple polygon
  }
  if (idx.size() == 3) tris.push_back({idx[0], idx[1], idx[2]});
  return tris;
}

Mesh extrude_xz(const std::vector<Eigen::Vector2d>& profile, double y0, double y1, const std::vector<bool>& smooth) {
  Mesh m;
  const size_t n = profile.size();
  const double orient = signed_area(profile) > 0 ? 1.0 : -1.0;  // counter-clockwise in (x, z): outward = (dz, -dx)
  auto edge_normal = [&](size_t i) {
    const Eigen::Vector2d d = profile[(i + 1) % n] - profile[i];
    return Eigen::Vector3d(orient * d.y(), 0, -orient * d.x()).normalized();
  };
  auto P = [&](size_t i, double y) { return Eigen::Vector3d(profile[i % n].x(), y, profile[i % n].y()); };
  for (size_t i = 0; i < n; ++i) {
    const size_t j = (i + 1) % n;
    const Eigen::Vector3d ne = edge_normal(i);
    const Eigen::Vector3d ni = i < smooth.size() && smooth[i] ? (edge_normal((i + n - 1) % n) + ne).normalized() : ne;
    const Eigen::Vector3d nj = j < smooth.size() && smooth[j] ? (ne + edge_normal(j)).normalized() : ne;
    const uint32_t a0 = m.add_vertex(P(i, y0), ni), b0 = m.add_vertex(P(j, y0), nj);
    const uint32_t b1 = m.add_vertex(P(j, y1), nj), a1 = m.add_vertex(P(i, y1), ni);
    m.add_triangle(a0, b1, b0, ne);
    m.add_triangle(a0, a1, b1, ne);
  }
  const auto tris = triangulate_polygon(profile);
  for (const double y : {y0, y1}) {
    const Eigen::Vector3d out(0, y == y1 ? 1 : -1, 0);
    const uint32_t first = static_cast<uint32_t>(m.positions.size());
    for (size_t i = 0; i < n; ++i) m.add_vertex(P(i, y), out);
    for (const auto& t : tris) m.add_triangle(first + t[0], first + t[1], first + t[2], out);
  }
  return m;
}

std::vector<Mesh> revolve_y(const std::vector<Eigen::Vector2d>& profile, int segments,
                            const std::vector<int>& band_of_edge) {
  int bands = 0;
  for (int b : band_of_edge) bands = std::max(bands, b + 1);
  std::vector<Mesh> out(static_cast<size_t>(std::max(bands, 1)));
  const size_t n = profile.size();
  const double orient = signed_area(profile) > 0 ? 1.0 : -1.0;  // counter-clockwise in (r, y): outward = (dy, -dr)
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector2d a = profile[i], b = profile[(i + 1) % n], d = b - a;
    const Eigen::Vector2d n2 = Eigen::Vector2d(orient * d.y(), -orient * d.x()).normalized();  // (r, y)
    Mesh& m = out[i < band_of_edge.size() ? static_cast<size_t>(band_of_edge[i]) : 0];
    auto at = [](const Eigen::Vector2d& ry, double phi) {
      return Eigen::Vector3d(ry.x() * std::cos(phi), ry.y(), ry.x() * std::sin(phi));
    };
    for (int s = 0; s < segments; ++s) {
      // The last segment ends exactly at angle 0, so the seam vertices are bit-identical.
      const double p0 = 2 * M_PI * s / segments, p1 = 2 * M_PI * ((s + 1) % segments) / segments;
      const Eigen::Vector3d n0 = at(n2, p0), n1 = at(n2, p1);
      const uint32_t a0 = m.add_vertex(at(a, p0), n0), b0 = m.add_vertex(at(b, p0), n0);
      const uint32_t b1 = m.add_vertex(at(b, p1), n1), a1 = m.add_vertex(at(a, p1), n1);
      const Eigen::Vector3d mid = at(n2, 2 * M_PI * (s + 0.5) / segments);
      m.add_triangle(a0, b0, b1, mid);
      m.add_triangle(a0, b1, a1, mid);
    }
  }
  return out;
}

std::array<Mesh, 6> box_faces(const Eigen::Vector3d& h) {
  std::array<Mesh, 6> faces;
  for (int k = 0; k < 3; ++k) {
    for (int side = 0; side < 2; ++side) {
      const double s = side == 0 ? 1 : -1;
      Eigen::Vector3d n = Eigen::Vector3d::Zero(), a = n, b = n;
      n[k] = s;
      a[(k + 1) % 3] = 1;
      b[(k + 2) % 3] = s;  // a x b = s e_k
      Mesh& m = faces[static_cast<size_t>(2 * k + side)];
      for (auto [ca, cb] : {std::pair{-1.0, -1.0}, {1.0, -1.0}, {1.0, 1.0}, {-1.0, 1.0}})
        m.add_vertex((n + ca * a + cb * b).cwiseProduct(h), n, {(ca + 1) / 2, (1 - cb) / 2});
      m.add_triangle(0, 1, 2, n);
      m.add_triangle(0, 2, 3, n);
    }
  }
  return faces;
}

}  // namespace hvs::tools
