#include "match/world_index.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "match/segment.hpp"

namespace hvs::match {
namespace {

using V3 = Eigen::Vector3d;

// Closest point on triangle abc to p, by the Voronoi regions of its vertices, edges and face
// (Ericson, Real-Time Collision Detection, section 5.1.5).
V3 closest_on_triangle(const V3& p, const V3& a, const V3& b, const V3& c) {
  const V3 ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const V3 bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + ab * (d1 / (d1 - d3));
  const V3 cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + ac * (d2 / (d2 - d6));
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
  const double sum = va + vb + vc;
  if (!(sum > 0)) {  // degenerate (zero-area) triangle: nearest of the three edges
    auto on_seg = [&](const V3& s, const V3& e) {
      const V3 d = e - s;
      const double l2 = d.squaredNorm();
      const double t = l2 > 0 ? std::clamp((p - s).dot(d) / l2, 0.0, 1.0) : 0.0;
      return V3(s + t * d);
    };
    V3 best = on_seg(a, b);
    for (const V3& q : {on_seg(b, c), on_seg(c, a)})
      if ((q - p).squaredNorm() < (best - p).squaredNorm()) best = q;
    return best;
  }
  return a + ab * (vb / sum) + ac * (vc / sum);
}

}  // namespace

Status WorldIndexParams::validate() const {
  if (Status s = detail::require_positive("world index: cell_size_m", cell_size_m); !s) return s;
  if (max_cells < 1) return Error{"world index: max_cells must be >= 1"};
  return Status::Ok();
}

Result<WorldIndex> WorldIndex::build(const std::vector<Eigen::Vector3f>& positions,
                                     const std::vector<uint32_t>& indices, const WorldIndexParams& params) {
  if (Status s = params.validate(); !s) return s.error();
  if (indices.size() < 3 || indices.size() % 3 != 0) {
    std::ostringstream os;
    os << "world index: need triangles (3 indices each), got " << indices.size() << " indices";
    return Error{os.str()};
  }
  for (size_t i = 0; i < positions.size(); ++i)
    if (!positions[i].allFinite()) return Error{"world index: vertex " + std::to_string(i) + " is not finite"};
  WorldIndex w;
  const size_t nt = indices.size() / 3;
  w.a_.resize(nt), w.b_.resize(nt), w.c_.resize(nt);
  Eigen::Vector3d lo = V3::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  for (size_t t = 0; t < nt; ++t) {
    for (int k = 0; k < 3; ++k)
      if (indices[3 * t + k] >= positions.size()) {
        std::ostringstream os;
        os << "world index: triangle " << t << " references vertex " << indices[3 * t + k] << " but only "
           << positions.size() << " vertices exist";
        return Error{os.str()};
      }
    w.a_[t] = positions[indices[3 * t]], w.b_[t] = positions[indices[3 * t + 1]], w.c_[t] = positions[indices[3 * t + 2]];
    for (const auto& v : {w.a_[t], w.b_[t], w.c_[t]}) {
      lo = lo.cwiseMin(v.cast<double>());
      hi = hi.cwiseMax(v.cast<double>());
    }
  }
  w.cell_ = params.cell_size_m;
  w.origin_ = lo - V3::Constant(0.5 * w.cell_);
  const V3 ext = (hi - w.origin_) / w.cell_;
  const double cells = std::ceil(ext.x() + 1) * std::ceil(ext.y() + 1) * std::ceil(ext.z() + 1);
  if (!(cells <= static_cast<double>(params.max_cells))) {
    std::ostringstream os;
    os << "world index: a grid of " << params.cell_size_m << " m cells would need " << cells
       << " cells (max_cells = " << params.max_cells << "); use larger cells";
    return Error{os.str()};
  }
  w.dims_ = Eigen::Vector3i(static_cast<int>(std::ceil(ext.x() + 1)), static_cast<int>(std::ceil(ext.y() + 1)),
                            static_cast<int>(std::ceil(ext.z() + 1)));
  const size_t ncell = static_cast<size_t>(w.dims_.prod());

  // Two passes (count, fill) over the cells each triangle's box covers and whose box its plane cuts.
  std::vector<uint32_t> count(ncell + 1, 0);
  auto for_cells = [&](size_t t, auto&& fn) {
    const V3 a = w.a_[t].cast<double>(), b = w.b_[t].cast<double>(), c = w.c_[t].cast<double>();
    const V3 n = (b - a).cross(c - a);
    const Eigen::Vector3i c0 = w.cell_of(a.cwiseMin(b).cwiseMin(c)), c1 = w.cell_of(a.cwiseMax(b).cwiseMax(c));
    const double h = 0.5 * w.cell_;
    const double reach = h * n.cwiseAbs().sum();
    for (int z = c0.z(); z <= c1.z(); ++z)
      for (int y = c0.y(); y <= c1.y(); ++y)
        for (int x = c0.x(); x <= c1.x(); ++x) {
          const V3 centre = w.origin_ + (Eigen::Vector3d(x, y, z) + V3::Constant(0.5)) * w.cell_;
          if (std::abs(n.dot(centre - a)) > reach * (1 + 1e-9) + 1e-12) continue;  // plane misses the box
          fn(static_cast<size_t>((static_cast<size_t>(z) * w.dims_.y() + y) * w.dims_.x() + x));
        }
  };
  for (size_t t = 0; t < nt; ++t) for_cells(t, [&](size_t ci) { ++count[ci + 1]; });
  for (size_t i = 0; i < ncell; ++i) count[i + 1] += count[i];
  w.cell_start_ = count;
  w.tri_.resize(count[ncell]);
  std::vector<uint32_t> fill(count.begin(), count.end() - 1);
  for (size_t t = 0; t < nt; ++t) for_cells(t, [&](size_t ci) { w.tri_[fill[ci]++] = static_cast<uint32_t>(t); });
  return w;
}

Eigen::Vector3i WorldIndex::cell_of(const Eigen::Vector3d& p) const {
  Eigen::Vector3i c;
  for (int k = 0; k < 3; ++k)
    c[k] = std::clamp(static_cast<int>(std::floor((p[k] - origin_[k]) / cell_)), 0, dims_[k] - 1);
  return c;
}

double WorldIndex::distance_to_triangle(size_t t, const Eigen::Vector3d& p) const {
  return (closest_on_triangle(p, a_[t].cast<double>(), b_[t].cast<double>(), c_[t].cast<double>()) - p).norm();
}

void WorldIndex::triangles_in_ball(const Eigen::Vector3d& centre, double radius, std::vector<uint8_t>& valid) const {
  valid.assign(a_.size(), 0);
  for (size_t t = 0; t < a_.size(); ++t) {
    const Eigen::Vector3f lo = a_[t].cwiseMin(b_[t]).cwiseMin(c_[t]), hi = a_[t].cwiseMax(b_[t]).cwiseMax(c_[t]);
    const V3 q = centre.cwiseMax(lo.cast<double>()).cwiseMin(hi.cast<double>());  // box check first
    if ((q - centre).squaredNorm() > radius * radius) continue;
    valid[t] = distance_to_triangle(t, centre) <= radius;
  }
}

double WorldIndex::distance_within(const Eigen::Vector3d& p, double radius, const std::vector<uint8_t>& valid,
                                   bool first_hit, std::vector<uint32_t>& stamp, uint32_t& stamp_id) const {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  const V3 lo_grid = origin_, hi_grid = origin_ + dims_.cast<double>() * cell_;
  if ((p.array() + radius < lo_grid.array()).any() || (p.array() - radius > hi_grid.array()).any()) return kInf;
  if (stamp.size() != a_.size()) stamp.assign(a_.size(), 0), stamp_id = 0;
  if (++stamp_id == 0) std::fill(stamp.begin(), stamp.end(), 0), stamp_id = 1;
  double best2 = radius * radius;
  bool found = false;
  auto visit = [&](size_t ci) {
    for (uint32_t k = cell_start_[ci]; k < cell_start_[ci + 1]; ++k) {
      const uint32_t t = tri_[k];
      if (stamp[t] == stamp_id) continue;
      stamp[t] = stamp_id;
      if (!valid.empty() && !valid[t]) continue;
      const double d2 =
          (closest_on_triangle(p, a_[t].cast<double>(), b_[t].cast<double>(), c_[t].cast<double>()) - p).squaredNorm();
      if (d2 <= best2) {
        best2 = d2, found = true;
        if (first_hit) return true;
      }
    }
    return false;
  };
  auto index = [&](int x, int y, int z) { return (static_cast<size_t>(z) * dims_.y() + y) * dims_.x() + x; };
  const Eigen::Vector3i own = cell_of(p);
  if (visit(index(own.x(), own.y(), own.z()))) return std::sqrt(best2);
  const Eigen::Vector3i c0 = cell_of(p - V3::Constant(radius)), c1 = cell_of(p + V3::Constant(radius));
  for (int z = c0.z(); z <= c1.z(); ++z)
    for (int y = c0.y(); y <= c1.y(); ++y)
      for (int x = c0.x(); x <= c1.x(); ++x) {
        if (x == own.x() && y == own.y() && z == own.z()) continue;
        const V3 blo = origin_ + Eigen::Vector3d(x, y, z) * cell_;
        const V3 q = p.cwiseMax(blo).cwiseMin(blo + V3::Constant(cell_));
        if ((q - p).squaredNorm() > best2) continue;  // the cell lies beyond the best so far
        if (visit(index(x, y, z))) return std::sqrt(best2);
      }
  return found ? std::sqrt(best2) : kInf;
}

}  // namespace hvs::match
