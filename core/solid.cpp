#include "core/solid.hpp"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>

#include "core/kdtree.hpp"
#include "core/parallel.hpp"

namespace hvs {

struct SolidModel::Grid {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();  ///< centre of cell (0, 0, 0)
  double cell = 0;
  int nx = 0, ny = 0, nz = 0;
  std::vector<float> value;  ///< x fastest
  std::vector<Cell> interior;
  std::vector<Eigen::Vector3f> surface;
  double thickness = 0;  ///< 2 x the deepest interior cell
  float at(int x, int y, int z) const { return value[(static_cast<size_t>(z) * ny + y) * nx + x]; }
};

Status SolidParams::validate() const {
  auto positive = [](const char* name, double v) -> Status {
    if (std::isfinite(v) && v > 0) return {};
    return Error{std::string("solid: ") + name + " must be finite and > 0", ErrorCode::InvalidArgument};
  };
  for (Status s : {positive("cell_m", cell_m), positive("sample_m", sample_m), positive("clamp_m", clamp_m)})
    if (!s) return s;
  if (max_cells_per_axis < 4) return Error{"solid: max_cells_per_axis must be >= 4", ErrorCode::InvalidArgument};
  if (max_samples < 16) return Error{"solid: max_samples must be >= 16", ErrorCode::InvalidArgument};
  return {};
}

Result<std::shared_ptr<SolidModel>> SolidModel::create(const Model& m, const SolidParams& params) {
  if (Status s = params.validate(); !s) return s.error();
  if (m.positions.empty()) return Error{"solid: the model has no points", ErrorCode::InvalidArgument};
  auto solid = std::shared_ptr<SolidModel>(new SolidModel);
  solid->params_ = params;
  double h = params.sample_m;
  if (m.kind == ModelKind::Mesh && !m.indices.empty()) {
    double area = 0;
    for (size_t t = 0; t + 2 < m.indices.size(); t += 3)
      area += 0.5 * (m.positions[m.indices[t + 1]] - m.positions[m.indices[t]])
                        .cast<double>()
                        .cross((m.positions[m.indices[t + 2]] - m.positions[m.indices[t]]).cast<double>())
                        .norm();
    h = std::max(h, std::sqrt(area / static_cast<double>(std::max<size_t>(params.max_samples, 1))));
    // Each triangle split into k^2 similar sub-triangles (k from its longest edge), one sample at each centre:
    // an area-uniform sampling at about sample_m spacing, deterministic.
    for (size_t t = 0; t + 2 < m.indices.size(); t += 3) {
      const Eigen::Vector3d a = m.positions[m.indices[t]].cast<double>(), b = m.positions[m.indices[t + 1]].cast<double>(),
                            c = m.positions[m.indices[t + 2]].cast<double>();
      const Eigen::Vector3d n = (b - a).cross(c - a);
      if (!(n.norm() > 1e-15)) continue;
      const double edge = std::max({(b - a).norm(), (c - b).norm(), (a - c).norm()});
      const int k = std::clamp(static_cast<int>(std::ceil(edge / h)), 1, 512);
      const Eigen::Vector3f nf = n.normalized().cast<float>();
      const Eigen::Vector3d u = (b - a) / k, v = (c - a) / k;
      for (int i = 0; i < k; ++i)
        for (int j = 0; j < k - i; ++j) {
          // Upward sub-triangle (i, j), and the downward one beside it when there is one.
          solid->samples_.push_back((a + (i + 1.0 / 3) * u + (j + 1.0 / 3) * v).cast<float>());
          solid->normals_.push_back(nf);
          if (i + j < k - 1) {
            solid->samples_.push_back((a + (i + 2.0 / 3) * u + (j + 2.0 / 3) * v).cast<float>());
            solid->normals_.push_back(nf);
          }
        }
    }
    solid->vertices_ = m.positions;
    solid->triangles_ = m.indices;
  } else {
    solid->samples_ = m.positions;
    solid->normals_ = m.normals;
    solid->normals_.resize(m.positions.size(), Eigen::Vector3f::UnitZ());
  }
  if (solid->samples_.empty()) return Error{"solid: the model's surface has no area", ErrorCode::InvalidArgument};
  solid->obb_ = m.obb;
  solid->lo_ = Eigen::Vector3d::Constant(1e30);
  solid->hi_ = Eigen::Vector3d::Constant(-1e30);
  for (const auto& p : m.positions) {
    solid->lo_ = solid->lo_.cwiseMin(p.cast<double>());
    solid->hi_ = solid->hi_.cwiseMax(p.cast<double>());
  }
  return solid;
}

std::vector<uint8_t> SolidModel::inside_votes(const Grid& g) const {
  // For each axis a: every triangle is projected onto the plane of the other two axes; each grid row along a
  // whose (b, c) cell centre falls inside the projection gets the crossing's coordinate along a. Cells with an
  // odd number of crossings before them are inside. The rows are nudged off the lattice by a fraction of a cell
  // so that no row runs exactly through an edge or a vertex of the mesh.
  std::vector<uint8_t> votes(static_cast<size_t>(g.nx) * g.ny * g.nz, 0);
  const int n[3] = {g.nx, g.ny, g.nz};
  for (int a = 0; a < 3; ++a) {
    const int b = (a + 1) % 3, c = (a + 2) % 3;
    std::vector<std::vector<float>> rows(static_cast<size_t>(n[b]) * n[c]);
    const double nudge_b = 0.1234567, nudge_c = 0.3456789;  // in cells
    for (size_t t = 0; t + 2 < triangles_.size(); t += 3) {
      const Eigen::Vector3d p0 = vertices_[triangles_[t]].cast<double>(), p1 = vertices_[triangles_[t + 1]].cast<double>(),
                            p2 = vertices_[triangles_[t + 2]].cast<double>();
      auto cellc = [&](const Eigen::Vector3d& p, int axis) { return (p[axis] - g.origin[axis]) / g.cell; };
      const double b0 = cellc(p0, b), b1 = cellc(p1, b), b2 = cellc(p2, b);
      const double c0 = cellc(p0, c), c1 = cellc(p1, c), c2 = cellc(p2, c);
      const double det = (b1 - b0) * (c2 - c0) - (b2 - b0) * (c1 - c0);
      if (std::abs(det) < 1e-12) continue;  // seen edge-on along a
      const int lo_b = std::max(0, static_cast<int>(std::ceil(std::min({b0, b1, b2}) - nudge_b)));
      const int hi_b = std::min(n[b] - 1, static_cast<int>(std::floor(std::max({b0, b1, b2}) - nudge_b)));
      const int lo_c = std::max(0, static_cast<int>(std::ceil(std::min({c0, c1, c2}) - nudge_c)));
      const int hi_c = std::min(n[c] - 1, static_cast<int>(std::floor(std::max({c0, c1, c2}) - nudge_c)));
      for (int jc = lo_c; jc <= hi_c; ++jc)
        for (int jb = lo_b; jb <= hi_b; ++jb) {
          const double qb = jb + nudge_b, qc = jc + nudge_c;
          const double w1 = ((qb - b0) * (c2 - c0) - (b2 - b0) * (qc - c0)) / det;
          const double w2 = ((b1 - b0) * (qc - c0) - (qb - b0) * (c1 - c0)) / det;
          if (w1 < 0 || w2 < 0 || w1 + w2 > 1) continue;
          const double pa = (1 - w1 - w2) * p0[a] + w1 * p1[a] + w2 * p2[a];
          rows[static_cast<size_t>(jc) * n[b] + jb].push_back(static_cast<float>((pa - g.origin[a]) / g.cell));
        }
    }
    for (int jc = 0; jc < n[c]; ++jc)
      for (int jb = 0; jb < n[b]; ++jb) {
        std::vector<float>& xs = rows[static_cast<size_t>(jc) * n[b] + jb];
        if (xs.empty()) continue;
        std::sort(xs.begin(), xs.end());
        size_t k = 0;
        for (int ia = 0; ia < n[a]; ++ia) {
          while (k < xs.size() && xs[k] < ia) ++k;
          if (k % 2 == 0) continue;  // an even number of crossings before this cell: outside
          int idx[3];
          idx[a] = ia, idx[b] = jb, idx[c] = jc;
          ++votes[(static_cast<size_t>(idx[2]) * g.ny + idx[1]) * g.nx + idx[0]];
        }
      }
  }
  return votes;
}

void SolidModel::prepare() const {
  std::call_once(once_, [this] {
    auto g = std::make_unique<Grid>();
    const Eigen::Vector3d size = hi_ - lo_;
    g->cell = std::max(params_.cell_m, size.maxCoeff() / (params_.max_cells_per_axis - 4));
    const Eigen::Vector3d margin = Eigen::Vector3d::Constant(2 * g->cell);
    g->origin = lo_ - margin;
    const Eigen::Vector3d span = size + 2 * margin;
    g->nx = static_cast<int>(std::ceil(span.x() / g->cell)) + 1;
    g->ny = static_cast<int>(std::ceil(span.y() / g->cell)) + 1;
    g->nz = static_cast<int>(std::ceil(span.z() / g->cell)) + 1;
    g->value.assign(static_cast<size_t>(g->nx) * g->ny * g->nz, static_cast<float>(params_.clamp_m));
    const KdTree tree(samples_);
    const float clamp = static_cast<float>(params_.clamp_m);
    const std::vector<uint8_t> inside = triangles_.empty() ? std::vector<uint8_t>() : inside_votes(*g);
    // A point set (often one view of an object) is closed by its oriented box: inside is behind its points and in
    // the box.
    auto within_box = [&](const Eigen::Vector3f& c) {
      const Eigen::Vector3d local = obb_.axes.transpose() * (c.cast<double>() - obb_.center);
      return (local.cwiseAbs().array() <= obb_.half_extents.array() + 1e-9).all();
    };
    parallel_for(static_cast<size_t>(g->nz), [&](size_t z) {
      for (int y = 0; y < g->ny; ++y)
        for (int x = 0; x < g->nx; ++x) {
          const size_t i = (z * g->ny + y) * g->nx + x;
          const Eigen::Vector3f c = (g->origin + g->cell * Eigen::Vector3d(x, y, static_cast<double>(z))).cast<float>();
          size_t k = 0;
          float d2 = 0;
          if (!tree.nearest(c, k, d2)) continue;
          const float d = std::min(std::sqrt(d2), clamp);
          const bool in = inside.empty() ? within_box(c) && normals_[k].dot(c - samples_[k]) < 0 : inside[i] >= 2;
          g->value[i] = in ? -d : d;
        }
    });
    for (int z = 0; z < g->nz; ++z)
      for (int y = 0; y < g->ny; ++y)
        for (int x = 0; x < g->nx; ++x)
          if (const float v = g->at(x, y, z); v < 0) {
            g->interior.push_back({(g->origin + g->cell * Eigen::Vector3d(x, y, z)).cast<float>(), -v});
            g->thickness = std::max(g->thickness, -2.0 * v);
          }
    // One surface sample per cell, the first in sample order (deterministic).
    std::vector<uint8_t> taken(g->value.size(), 0);
    for (const auto& p : samples_) {
      const Eigen::Vector3d q = (p.cast<double>() - g->origin) / g->cell;
      const int x = std::clamp(static_cast<int>(std::lround(q.x())), 0, g->nx - 1);
      const int y = std::clamp(static_cast<int>(std::lround(q.y())), 0, g->ny - 1);
      const int z = std::clamp(static_cast<int>(std::lround(q.z())), 0, g->nz - 1);
      uint8_t& t = taken[(static_cast<size_t>(z) * g->ny + y) * g->nx + x];
      if (!t) t = 1, g->surface.push_back(p);
    }
    grid_ = std::move(g);
    prepared_.store(true, std::memory_order_release);
  });
}

double SolidModel::distance(const Eigen::Vector3d& p) const {
  prepare();
  const Grid& g = *grid_;
  const Eigen::Vector3d q = (p - g.origin) / g.cell;
  if (!(q.x() >= 0 && q.y() >= 0 && q.z() >= 0 && q.x() < g.nx - 1 && q.y() < g.ny - 1 && q.z() < g.nz - 1))
    return params_.clamp_m;
  const int x = static_cast<int>(q.x()), y = static_cast<int>(q.y()), z = static_cast<int>(q.z());
  const double fx = q.x() - x, fy = q.y() - y, fz = q.z() - z;
  auto lerp = [](double a, double b, double t) { return a + (b - a) * t; };
  const double c00 = lerp(g.at(x, y, z), g.at(x + 1, y, z), fx), c10 = lerp(g.at(x, y + 1, z), g.at(x + 1, y + 1, z), fx);
  const double c01 = lerp(g.at(x, y, z + 1), g.at(x + 1, y, z + 1), fx),
               c11 = lerp(g.at(x, y + 1, z + 1), g.at(x + 1, y + 1, z + 1), fx);
  return lerp(lerp(c00, c10, fy), lerp(c01, c11, fy), fz);
}

const std::vector<SolidModel::Cell>& SolidModel::interior() const {
  prepare();
  return grid_->interior;
}

const std::vector<Eigen::Vector3f>& SolidModel::surface() const {
  prepare();
  return grid_->surface;
}

double SolidModel::thickness() const {
  prepare();
  return grid_->thickness;
}

double SolidModel::cell_m() const {
  prepare();
  return grid_->cell;
}

}  // namespace hvs
