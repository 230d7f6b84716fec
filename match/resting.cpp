#include "match/resting.hpp"

#include <pcl/point_types.h>
#include <pcl/surface/convex_hull.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "match/segment.hpp"

namespace hvs::match {
namespace {

using V2 = Eigen::Vector2d;

double cross2(const V2& o, const V2& a, const V2& b) {
  return (a.x() - o.x()) * (b.y() - o.y()) - (a.y() - o.y()) * (b.x() - o.x());
}

// Andrew's monotone chain: the 2D convex hull, counter-clockwise.
std::vector<V2> hull2d(std::vector<V2> p) {
  std::sort(p.begin(), p.end(), [](const V2& a, const V2& b) { return a.x() < b.x() || (a.x() == b.x() && a.y() < b.y()); });
  if (p.size() < 3) return p;
  std::vector<V2> h(2 * p.size());
  size_t k = 0;
  for (size_t i = 0; i < p.size(); ++i) {
    while (k >= 2 && cross2(h[k - 2], h[k - 1], p[i]) <= 0) --k;
    h[k++] = p[i];
  }
  for (size_t i = p.size() - 1, t = k + 1; i > 0; --i) {
    while (k >= t && cross2(h[k - 2], h[k - 1], p[i - 1]) <= 0) --k;
    h[k++] = p[i - 1];
  }
  h.resize(k - 1);
  return h;
}

// Signed distance of q inside the CCW polygon (> 0 inside): the smallest distance to an edge line.
double inside_margin(const std::vector<V2>& poly, const V2& q) {
  if (poly.size() < 3) return -1;
  double m = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < poly.size(); ++i) {
    const V2 a = poly[i], b = poly[(i + 1) % poly.size()];
    const double len = (b - a).norm();
    if (len <= 0) continue;
    m = std::min(m, cross2(a, b, q) / len);
  }
  return m;
}

}  // namespace

Status RestingParams::validate() const {
  if (Status s = detail::require_positive("resting: merge_angle_rad", merge_angle_rad); !s) return s;
  if (!(min_margin_fraction >= 0) || !std::isfinite(min_margin_fraction))
    return Error{"resting: min_margin_fraction must be finite and >= 0"};
  if (max_orientations < 1) return Error{"resting: max_orientations must be >= 1"};
  return Status::Ok();
}

Eigen::Vector3d centre_of_mass(const Model& m) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : m.positions) mean += p.cast<double>();
  if (!m.positions.empty()) mean /= static_cast<double>(m.positions.size());
  if (m.indices.empty()) return mean;
  double vol = 0, area = 0;
  Eigen::Vector3d cv = Eigen::Vector3d::Zero(), ca = Eigen::Vector3d::Zero();
  for (size_t t = 0; t + 2 < m.indices.size(); t += 3) {
    // Tetrahedra from `mean` keep the sums well conditioned.
    const Eigen::Vector3d a = m.positions[m.indices[t]].cast<double>() - mean,
                          b = m.positions[m.indices[t + 1]].cast<double>() - mean,
                          c = m.positions[m.indices[t + 2]].cast<double>() - mean;
    const double v = a.dot(b.cross(c)) / 6;
    vol += v, cv += v * (a + b + c) / 4;
    const double ar = 0.5 * (b - a).cross(c - a).norm();
    area += ar, ca += ar * (a + b + c) / 3;
  }
  const double scale = m.diameter > 0 ? m.diameter : 1;
  if (std::abs(vol) > 1e-6 * scale * scale * scale) return mean + cv / vol;
  return area > 0 ? Eigen::Vector3d(mean + ca / area) : mean;
}

Result<std::vector<RestingOrientation>> resting_orientations(const Model& model, const RestingParams& p) {
  if (Status s = p.validate(); !s) return s.error();
  if (model.positions.size() < 4) return Error{"resting: the model needs at least 4 vertices"};
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  for (const auto& q : model.positions) cloud->push_back({q.x(), q.y(), q.z()});
  pcl::ConvexHull<pcl::PointXYZ> ch;
  ch.setInputCloud(cloud);
  ch.setDimension(3);
  pcl::PointCloud<pcl::PointXYZ> hull;
  std::vector<pcl::Vertices> polys;
  ch.reconstruct(hull, polys);
  if (hull.size() < 4 || polys.empty()) return Error{"resting: could not build the convex hull (coplanar model?)"};

  std::vector<Eigen::Vector3d> hv;
  Eigen::Vector3d hc = Eigen::Vector3d::Zero();
  for (const auto& q : hull) hv.emplace_back(q.x, q.y, q.z), hc += hv.back();
  hc /= static_cast<double>(hv.size());
  struct Tri {
    Eigen::Vector3d n;
    double area;
    uint32_t v[3];
  };
  std::vector<Tri> tris;
  for (const auto& poly : polys) {
    if (poly.vertices.size() < 3) continue;
    for (size_t k = 1; k + 1 < poly.vertices.size(); ++k) {  // fan (qhull gives triangles; be safe)
      Tri t{Eigen::Vector3d::Zero(), 0,
            {static_cast<uint32_t>(poly.vertices[0]), static_cast<uint32_t>(poly.vertices[k]),
             static_cast<uint32_t>(poly.vertices[k + 1])}};
      const Eigen::Vector3d a = hv[t.v[0]], b = hv[t.v[1]], c = hv[t.v[2]];
      Eigen::Vector3d n = (b - a).cross(c - a);
      t.area = 0.5 * n.norm();
      if (t.area <= 0) continue;
      n.normalize();
      if (n.dot((a + b + c) / 3 - hc) < 0) n = -n;  // outward
      t.n = n;
      tris.push_back(t);
    }
  }
  std::sort(tris.begin(), tris.end(), [](const Tri& a, const Tri& b) { return a.area > b.area; });

  const Eigen::Vector3d com = centre_of_mass(model);
  const double cos_merge = std::cos(p.merge_angle_rad);
  std::vector<uint8_t> used(tris.size(), 0);
  std::vector<RestingOrientation> out;
  for (size_t s = 0; s < tris.size(); ++s) {
    if (used[s]) continue;
    // Grow a face: every unused facet whose normal is within the merge angle of the seed's.
    Eigen::Vector3d nsum = Eigen::Vector3d::Zero();
    double area = 0;
    std::vector<uint32_t> verts;
    for (size_t k = s; k < tris.size(); ++k) {
      if (used[k] || tris[k].n.dot(tris[s].n) < cos_merge) continue;
      used[k] = 1;
      nsum += tris[k].area * tris[k].n, area += tris[k].area;
      verts.insert(verts.end(), tris[k].v, tris[k].v + 3);
    }
    const Eigen::Vector3d n = nsum.normalized();
    double offset = -std::numeric_limits<double>::infinity();
    for (const auto& q : model.positions) offset = std::max(offset, n.dot(q.cast<double>()));
    // Polygon of the face in its plane, and the centre of mass projected along n.
    const Eigen::Vector3d e1 = n.unitOrthogonal(), e2 = n.cross(e1);
    std::vector<V2> pts;
    for (uint32_t v : verts) pts.emplace_back(e1.dot(hv[v]), e2.dot(hv[v]));
    const double margin = inside_margin(hull2d(pts), V2(e1.dot(com), e2.dot(com)));
    if (margin < p.min_margin_fraction * model.diameter) continue;
    out.push_back({n, offset, margin, area});
  }
  std::stable_sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.face_area_m2 > b.face_area_m2; });
  if (out.size() > p.max_orientations) out.resize(p.max_orientations);
  if (out.empty()) {
    for (int a = 0; a < 3; ++a)
      for (double sgn : {-1.0, 1.0}) {
        const Eigen::Vector3d n = sgn * model.obb.axes.col(a);
        double offset = -std::numeric_limits<double>::infinity();
        for (const auto& q : model.positions) offset = std::max(offset, n.dot(q.cast<double>()));
        out.push_back({n, offset, 0, 0});
      }
  }
  return out;
}

}  // namespace hvs::match
