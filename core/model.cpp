#include "core/model.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <string>
#include <unordered_map>

#include "core/normals.hpp"
#include "core/point_ops.hpp"

namespace hvs {
namespace {

Error fail(const std::string& what, const std::string& problem) { return Error{what + ": " + problem}; }

template <typename V>
std::string size_problem(const char* name, const std::vector<V>& v, size_t n) {
  std::ostringstream os;
  os << "model has " << v.size() << " " << name << " for " << n << " vertices (need 0 or " << n << ")";
  return os.str();
}

/// Area-weighted vertex normals: each face adds its unnormalised cross product (2 x area x unit normal).
std::vector<Eigen::Vector3f> area_weighted_normals(const Model& m) {
  std::vector<Eigen::Vector3d> acc(m.positions.size(), Eigen::Vector3d::Zero());
  for (size_t f = 0; f + 2 < m.indices.size(); f += 3) {
    const uint32_t a = m.indices[f], b = m.indices[f + 1], c = m.indices[f + 2];
    const Eigen::Vector3d pa = m.positions[a].cast<double>();
    const Eigen::Vector3d n = (m.positions[b].cast<double>() - pa).cross(m.positions[c].cast<double>() - pa);
    acc[a] += n;
    acc[b] += n;
    acc[c] += n;
  }
  std::vector<Eigen::Vector3f> out(acc.size(), Eigen::Vector3f::Zero());
  for (size_t i = 0; i < acc.size(); ++i) {
    const double len = acc[i].norm();
    if (len > 0 && std::isfinite(len)) out[i] = (acc[i] / len).cast<float>();
  }
  return out;
}

/// Box of the points along the given orthonormal axes (columns).
OrientedBox box_along(const std::vector<Eigen::Vector3f>& points, const Eigen::Matrix3d& axes) {
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::max());
  Eigen::Vector3d hi = -lo;
  for (const auto& p : points) {
    const Eigen::Vector3d q = axes.transpose() * p.cast<double>();
    lo = lo.cwiseMin(q);
    hi = hi.cwiseMax(q);
  }
  OrientedBox box;
  box.axes = axes;
  box.center = axes * (0.5 * (lo + hi));
  box.half_extents = 0.5 * (hi - lo);
  return box;
}

double box_volume(const OrientedBox& b) {
  // A tiny floor keeps flat and degenerate boxes comparable.
  const Eigen::Vector3d e = b.half_extents.array() + 1e-12;
  return e.prod();
}

/// Vertex ids after welding equal positions (bitwise equal floats: seams duplicate vertices exactly).
std::vector<uint32_t> weld_by_position(const std::vector<Eigen::Vector3f>& positions) {
  std::unordered_map<std::string, uint32_t> first;
  first.reserve(positions.size());
  std::vector<uint32_t> id(positions.size());
  for (size_t i = 0; i < positions.size(); ++i) {
    const std::string key(reinterpret_cast<const char*>(positions[i].data()), 3 * sizeof(float));
    id[i] = first.emplace(key, static_cast<uint32_t>(i)).first->second;
  }
  return id;
}

}  // namespace

std::vector<Eigen::Vector3d> OrientedBox::corners() const {
  std::vector<Eigen::Vector3d> out;
  out.reserve(8);
  for (int i = 0; i < 8; ++i) {
    const Eigen::Vector3d s((i & 1) ? 1.0 : -1.0, (i & 2) ? 1.0 : -1.0, (i & 4) ? 1.0 : -1.0);
    out.push_back(center + axes * s.cwiseProduct(half_extents));
  }
  return out;
}

double point_set_diameter(const std::vector<Eigen::Vector3f>& points) {
  if (points.size() < 2) return 0;
  // Extreme points along 512 directions spread over a hemisphere (a direction and its opposite share the
  // same pair of extremes); the exact diameter of those candidates is the answer.
  constexpr int kDirections = 512;
  const double golden = M_PI * (3.0 - std::sqrt(5.0));
  std::vector<Eigen::Vector3d> dirs(kDirections);
  for (int i = 0; i < kDirections; ++i) {
    const double z = 1.0 - (i + 0.5) / kDirections;  // (0, 1)
    const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
    dirs[i] = Eigen::Vector3d(r * std::cos(golden * i), r * std::sin(golden * i), z);
  }
  std::vector<double> lo(kDirections, std::numeric_limits<double>::max()), hi(kDirections, -lo[0]);
  std::vector<size_t> arg_lo(kDirections, 0), arg_hi(kDirections, 0);
  for (size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3d p = points[i].cast<double>();
    for (int d = 0; d < kDirections; ++d) {
      const double s = dirs[d].dot(p);
      if (s < lo[d]) {
        lo[d] = s;
        arg_lo[d] = i;
      }
      if (s > hi[d]) {
        hi[d] = s;
        arg_hi[d] = i;
      }
    }
  }
  std::vector<size_t> cand(arg_lo);
  cand.insert(cand.end(), arg_hi.begin(), arg_hi.end());
  std::sort(cand.begin(), cand.end());
  cand.erase(std::unique(cand.begin(), cand.end()), cand.end());
  double best = 0;
  for (size_t a = 0; a < cand.size(); ++a)
    for (size_t b = a + 1; b < cand.size(); ++b)
      best = std::max(best, (points[cand[a]].cast<double>() - points[cand[b]].cast<double>()).squaredNorm());
  return std::sqrt(best);
}

OrientedBox fit_oriented_box(const std::vector<Eigen::Vector3f>& points) {
  if (points.empty()) return {};
  const OrientedBox aabb = box_along(points, Eigen::Matrix3d::Identity());
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : points) mean += p.cast<double>();
  mean /= static_cast<double>(points.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : points) {
    const Eigen::Vector3d d = p.cast<double>() - mean;
    cov += d * d.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
  if (eig.info() != Eigen::Success || !eig.eigenvectors().allFinite()) return aabb;
  Eigen::Matrix3d axes = eig.eigenvectors();
  // Largest variance first, and a right-handed frame (a rotation).
  axes.col(0).swap(axes.col(2));
  if (axes.determinant() < 0) axes.col(2) = -axes.col(2);
  const OrientedBox pca = box_along(points, axes);
  return box_volume(pca) < box_volume(aabb) ? pca : aabb;
}

std::vector<std::string> orient_mesh_outward(Model& m, const MeshOrientParams& p) {
  std::vector<std::string> notes;
  if (m.kind != ModelKind::Mesh || m.indices.size() < 12) return notes;
  const std::vector<uint32_t> id = weld_by_position(m.positions);
  Eigen::Vector3d o = Eigen::Vector3d::Zero();  // the apex of the cones that close the holes
  for (const auto& x : m.positions) o += x.cast<double>();
  o /= static_cast<double>(m.positions.size());
  // Directed edges of the welded mesh: consistently wound iff none appears twice; its reverse missing: a border.
  std::unordered_map<uint64_t, int> directed;
  directed.reserve(m.indices.size());
  auto key = [](uint32_t a, uint32_t b) { return (static_cast<uint64_t>(a) << 32) | b; };
  double volume6 = 0;  // six times the signed volume about o
  for (size_t f = 0; f + 2 < m.indices.size(); f += 3) {
    const uint32_t v[3] = {id[m.indices[f]], id[m.indices[f + 1]], id[m.indices[f + 2]]};
    if (v[0] == v[1] || v[1] == v[2] || v[0] == v[2]) continue;  // degenerate after welding: no edge, no volume
    for (int k = 0; k < 3; ++k)
      if (++directed[key(v[k], v[(k + 1) % 3])] > 1) return notes;  // an edge wound twice the same way
    const Eigen::Vector3d a = m.positions[v[0]].cast<double>() - o, b = m.positions[v[1]].cast<double>() - o,
                          c = m.positions[v[2]].cast<double>() - o;
    volume6 += a.dot(b.cross(c));
  }
  size_t border = 0;
  for (const auto& entry : directed) border += !directed.count((entry.first << 32) | (entry.first >> 32));
  if (static_cast<double>(border) > p.max_border_fraction * static_cast<double>(directed.size())) return notes;
  const double box = 8 * m.obb.half_extents.prod();
  if (!(std::abs(volume6) / 6 >= p.min_volume_fraction * box)) return notes;  // no solid to speak of
  if (volume6 < 0) {
    for (size_t f = 0; f + 2 < m.indices.size(); f += 3) std::swap(m.indices[f + 1], m.indices[f + 2]);
    for (auto& n : m.normals) n = -n;
    std::ostringstream os;
    os.precision(3);
    os << "the mesh was inside out (signed volume " << volume6 / 6 * 1e6 << " cm^3";
    if (border) os << " with its " << border << " border edges closed";
    os << "); its triangles and normals were turned outward";
    notes.push_back(os.str());
  }
  if (m.normals.size() != m.positions.size()) return notes;
  const std::vector<Eigen::Vector3f> faces = area_weighted_normals(m);
  size_t flipped = 0;
  for (size_t i = 0; i < m.normals.size(); ++i)
    if (m.normals[i].dot(faces[i]) < 0) m.normals[i] = -m.normals[i], ++flipped;
  if (flipped)
    notes.push_back(std::to_string(flipped) + " of " + std::to_string(m.normals.size()) +
                    " vertex normals pointed against their triangles and were turned round");
  return notes;
}

Status finalize_model(Model& m, const std::string& what) {
  const size_t n = m.positions.size();
  if (n == 0) return fail(what, "model has no vertices");
  if (n > std::numeric_limits<uint32_t>::max()) return fail(what, "model has more than 2^32 vertices");
  if (!m.normals.empty() && m.normals.size() != n) return fail(what, size_problem("normals", m.normals, n));
  if (!m.colors.empty() && m.colors.size() != n) return fail(what, size_problem("colours", m.colors, n));
  if (!m.uvs.empty() && m.uvs.size() != n) return fail(what, size_problem("texture coordinates", m.uvs, n));
  if (!m.radii.empty() && m.radii.size() != n) return fail(what, size_problem("radii", m.radii, n));
  if (!m.texture.empty() || m.texture.width != 0 || m.texture.height != 0) {
    if (m.texture.width <= 0 || m.texture.height <= 0 ||
        m.texture.data.size() != static_cast<size_t>(m.texture.width) * m.texture.height)
      return fail(what, "texture size does not match its pixel data");
    if (m.uvs.empty()) return fail(what, "model has a texture but no texture coordinates");
  } else if (!m.uvs.empty()) {
    return fail(what, "model has texture coordinates but no texture");
  }

  for (size_t i = 0; i < n; ++i) {
    if (!m.positions[i].allFinite()) {
      std::ostringstream os;
      os << "vertex " << i << " has a non-finite position (" << m.positions[i].transpose() << ")";
      return fail(what, os.str());
    }
  }
  for (size_t i = 0; i < m.uvs.size(); ++i)
    if (!m.uvs[i].allFinite())
      return fail(what, "vertex " + std::to_string(i) + " has a non-finite texture coordinate");
  for (size_t i = 0; i < m.radii.size(); ++i)
    if (!std::isfinite(m.radii[i]) || m.radii[i] <= 0)
      return fail(what, "point " + std::to_string(i) + " has a radius that is not finite and > 0");

  if (m.kind == ModelKind::Mesh) {
    if (m.indices.empty()) return fail(what, "mesh has no triangles");
    if (m.indices.size() % 3 != 0)
      return fail(what, "mesh has " + std::to_string(m.indices.size()) + " indices, not a multiple of 3");
    for (size_t i = 0; i < m.indices.size(); ++i) {
      if (m.indices[i] >= n) {
        std::ostringstream os;
        os << "triangle " << i / 3 << " references vertex " << m.indices[i] << " but only " << n << " vertices exist";
        return fail(what, os.str());
      }
    }
  } else if (!m.indices.empty()) {
    return fail(what, "point set has triangle indices");
  }

  // Normals: normalise the given ones; fill missing or degenerate ones from the geometry.
  bool need = m.normals.empty();
  if (!need) {
    for (auto& nrm : m.normals) {
      const float len = nrm.allFinite() ? nrm.norm() : 0.f;
      if (len > 1e-12f && std::isfinite(len)) {
        nrm /= len;
      } else {
        nrm.setZero();
        need = true;
      }
    }
  }
  if (need) {
    std::vector<Eigen::Vector3f> est =
        m.kind == ModelKind::Mesh ? area_weighted_normals(m) : estimate_normals(m.positions);
    if (m.normals.empty()) m.normals.assign(n, Eigen::Vector3f::Zero());
    for (size_t i = 0; i < n; ++i) {
      if (m.normals[i].squaredNorm() == 0) m.normals[i] = est[i].squaredNorm() > 0 ? est[i] : Eigen::Vector3f::UnitZ();
    }
  }

  for (size_t i = 0; i < m.sites.size(); ++i) {
    CorrelationSite& s = m.sites[i];
    const float len = s.normal.allFinite() ? s.normal.norm() : 0.f;
    if (!s.position.allFinite() || !(len > 1e-12f))
      return fail(what, "correlation site " + std::to_string(i) + " has a non-finite position or a zero normal");
    s.normal /= len;
  }

  m.obb = fit_oriented_box(m.positions);
  m.diameter = point_set_diameter(m.positions);
  for (std::string& note : orient_mesh_outward(m)) m.notes.push_back(std::move(note));  // uses the box
  if (m.kind == ModelKind::PointSet && m.radii.empty()) m.radii.assign(n, detail::estimate_point_radius(m.positions));
  return Status::Ok();
}

}  // namespace hvs
