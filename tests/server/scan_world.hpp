#pragma once
// A synthetic known world for the laser-scan tests: a room (walls facing in) as a BOP PLY, new boxes inside
// it, and scans cast analytically from a sensor (ray against axis-aligned boxes).
#include <Eigen/Core>
#include <cmath>
#include <sstream>
#include <string>
#include <vector>

namespace hvs::test {

/// Axis-aligned box [lo, hi] [m].
struct Box {
  Eigen::Vector3d lo, hi;
};

/// Ray p + s d against a box: the entry (outside) or exit (inside) distance, +inf when missed.
inline double ray_box(const Eigen::Vector3d& p, const Eigen::Vector3d& d, const Box& b, bool inside) {
  double t0 = -1e30, t1 = 1e30;
  for (int a = 0; a < 3; ++a) {
    if (std::abs(d[a]) < 1e-12) {
      if (p[a] < b.lo[a] || p[a] > b.hi[a]) return INFINITY;
      continue;
    }
    double ta = (b.lo[a] - p[a]) / d[a], tb = (b.hi[a] - p[a]) / d[a];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta), t1 = std::min(t1, tb);
  }
  if (t0 > t1) return INFINITY;
  if (inside) return t1 > 0 ? t1 : INFINITY;
  return t0 > 0 ? t0 : INFINITY;
}

/// The room (10 x 8 x 3 m, walls facing in) as a BOP PLY in millimetres.
inline std::string room_ply(const Box& room) {
  std::vector<Eigen::Vector3d> v;
  for (int i = 0; i < 8; ++i)
    v.emplace_back(i & 1 ? room.hi.x() : room.lo.x(), i & 2 ? room.hi.y() : room.lo.y(), i & 4 ? room.hi.z() : room.lo.z());
  const int f[12][3] = {{0, 1, 3}, {0, 3, 2}, {4, 6, 7}, {4, 7, 5}, {0, 4, 5}, {0, 5, 1},
                        {2, 3, 7}, {2, 7, 6}, {0, 2, 6}, {0, 6, 4}, {1, 5, 7}, {1, 7, 3}};
  std::ostringstream o;
  o << "ply\nformat ascii 1.0\nelement vertex 8\nproperty float x\nproperty float y\nproperty float z\n"
       "element face 12\nproperty list uchar int vertex_indices\nend_header\n";
  for (const auto& p : v) o << p.x() * 1000 << " " << p.y() * 1000 << " " << p.z() * 1000 << "\n";
  for (const auto& t : f) o << "3 " << t[0] << " " << t[1] << " " << t[2] << "\n";
  return o.str();
}

/// One scan of `az` x `el` rays from `sensor` (elevation -0.6 .. 0.4 rad): the points, and per point 1 when
/// it lies on a box, 0 on the room.
inline std::vector<Eigen::Vector3f> cast_scan(const Eigen::Vector3d& sensor, const Box& room,
                                              const std::vector<Box>& boxes, int az, int el,
                                              std::vector<int>* on_box = nullptr) {
  std::vector<Eigen::Vector3f> pts;
  for (int i = 0; i < az; ++i)
    for (int j = 0; j < el; ++j) {
      const double a = 2 * M_PI * i / az, e = -0.6 + 1.0 * j / (el - 1);
      const Eigen::Vector3d d(std::cos(e) * std::cos(a), std::cos(e) * std::sin(a), std::sin(e));
      double best = ray_box(sensor, d, room, true);
      int label = 0;
      for (const Box& b : boxes)
        if (double t = ray_box(sensor, d, b, false); t < best) best = t, label = 1;
      pts.push_back((sensor + best * d).cast<float>());
      if (on_box) on_box->push_back(label);
    }
  return pts;
}

}  // namespace hvs::test
