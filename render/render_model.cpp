#include "render/render_model.hpp"

#include <meshoptimizer.h>

#include <algorithm>
#include <cmath>
#include <string>

namespace hvs {
namespace {

RenderVertex make_vertex(const Model& m, size_t i) {
  RenderVertex v{};
  const Eigen::Vector3f& p = m.positions[i];
  const Eigen::Vector3f n = i < m.normals.size() ? m.normals[i] : Eigen::Vector3f::UnitZ();
  for (int k = 0; k < 3; ++k) {
    v.pos[k] = p[k];
    v.normal[k] = n[k];
  }
  if (i < m.uvs.size()) {
    v.uv[0] = m.uvs[i].x();
    v.uv[1] = m.uvs[i].y();
  }
  Rgba8 c = i < m.colors.size() ? m.colors[i] : Rgba8{255, 255, 255, 255};
  const Rgba8 b = m.base_color;
  v.color[0] = static_cast<uint8_t>((c.r * b.r + 127) / 255);
  v.color[1] = static_cast<uint8_t>((c.g * b.g + 127) / 255);
  v.color[2] = static_cast<uint8_t>((c.b * b.b + 127) / 255);
  v.color[3] = 255;
  return v;
}

// Mesh levels: meshoptimizer's simplifier, each level's vertices compacted to the ones it uses.
void build_mesh_levels(const Model& m, const LodParams& p, RenderModel& out) {
  std::vector<RenderVertex> base(m.positions.size());
  for (size_t i = 0; i < base.size(); ++i) base[i] = make_vertex(m, i);
  out.levels.push_back({base, m.indices, 0.0});

  const float scale = meshopt_simplifyScale(m.positions.data()->data(), m.positions.size(), sizeof(Eigen::Vector3f));
  size_t target = m.indices.size();
  for (int level = 1; level < p.max_levels; ++level) {
    target = static_cast<size_t>(static_cast<double>(target) * p.reduction) / 3 * 3;
    if (target / 3 < p.min_triangles) break;
    std::vector<uint32_t> idx(m.indices.size());
    float rel_error = 0;
    const size_t n = meshopt_simplify(idx.data(), m.indices.data(), m.indices.size(), m.positions.data()->data(),
                                      m.positions.size(), sizeof(Eigen::Vector3f), target, 1.0f, 0, &rel_error);
    if (n == 0 || n >= out.levels.back().indices.size()) break;  // no further progress
    idx.resize(n);
    std::vector<RenderVertex> verts(base.size());
    const size_t nv = meshopt_optimizeVertexFetch(verts.data(), idx.data(), idx.size(), base.data(), base.size(),
                                                  sizeof(RenderVertex));
    verts.resize(nv);
    out.levels.push_back({std::move(verts), std::move(idx), static_cast<double>(rel_error) * scale});
  }
}

// Point sets: one quad per point in the tangent plane, disc coordinates at the corners (cut to a circle
// in the fragment stage). Coarser levels keep every k-th point with the radius grown by sqrt(k).
void build_disc_levels(const Model& m, const LodParams& p, RenderModel& out) {
  const size_t n = m.positions.size();
  size_t stride = 1;
  for (int level = 0; level < p.max_levels; ++level) {
    const size_t kept = (n + stride - 1) / stride;
    if (level > 0 && kept < p.min_triangles / 2) break;
    RenderLevel L;
    L.vertices.reserve(kept * 4);
    L.indices.reserve(kept * 6);
    const float grow = std::sqrt(static_cast<float>(stride));
    double max_r = 0;
    for (size_t i = 0; i < n; i += stride) {
      const RenderVertex c = make_vertex(m, i);
      const Eigen::Vector3f nrm = i < m.normals.size() ? m.normals[i] : Eigen::Vector3f::UnitZ();
      const Eigen::Vector3f helper = std::abs(nrm.x()) < 0.9f ? Eigen::Vector3f::UnitX() : Eigen::Vector3f::UnitY();
      const Eigen::Vector3f t1 = nrm.cross(helper).normalized();
      const Eigen::Vector3f t2 = nrm.cross(t1);
      const float r = (i < m.radii.size() ? m.radii[i] : 0.001f) * grow;
      max_r = std::max(max_r, static_cast<double>(r));
      const uint32_t first = static_cast<uint32_t>(L.vertices.size());
      static constexpr float kCorner[4][2] = {{-1, -1}, {1, -1}, {1, 1}, {-1, 1}};
      for (const auto& k : kCorner) {
        RenderVertex v = c;
        const Eigen::Vector3f q = m.positions[i] + r * (k[0] * t1 + k[1] * t2);
        for (int a = 0; a < 3; ++a) v.pos[a] = q[a];
        v.disc[0] = k[0];
        v.disc[1] = k[1];
        L.vertices.push_back(v);
      }
      for (uint32_t k : {0u, 1u, 2u, 0u, 2u, 3u}) L.indices.push_back(first + k);
    }
    L.error_m = level == 0 ? 0.0 : max_r;
    out.levels.push_back(std::move(L));
    stride = static_cast<size_t>(std::lround(static_cast<double>(stride) / p.reduction));
  }
}

}  // namespace

Result<RenderModel> build_render_model(const Model& model, const LodParams& params) {
  if (model.positions.empty()) return Error{"model " + std::to_string(model.id) + " has no vertices"};
  if (params.max_levels < 1 || !(params.reduction > 0 && params.reduction < 1))
    return Error{"LodParams: max_levels >= 1 and 0 < reduction < 1 are required"};
  RenderModel out;
  out.model_id = model.id;
  out.is_point_set = model.kind == ModelKind::PointSet;
  out.photometric = model.has_photometric();
  out.textured = !model.texture.empty() && model.uvs.size() == model.positions.size();
  out.texture = out.textured ? model.texture : Image<Rgba8>(1, 1, Rgba8{255, 255, 255, 255});
  out.obb = model.obb;
  // The model as a solid, for interpenetration (core/solid.hpp): the surface is sampled now, the grid is built
  // by the first collision test that needs it. A model without area (a degenerate mesh) has none.
  if (auto solid = SolidModel::create(model)) out.solid = std::move(*solid);
  out.sites = model.sites;
  out.diameter = model.diameter;
  for (const auto& p : model.positions)
    out.bounding_radius = std::max(out.bounding_radius, (p.cast<double>() - model.obb.center).norm());
  if (out.is_point_set) {
    build_disc_levels(model, params, out);
    // The disc quads reach past the points (more so on coarse levels): grow the box and the sphere to hold
    // every drawn vertex, so that hypothesis_roi never cuts a disc.
    for (const RenderLevel& L : out.levels) {
      for (const RenderVertex& v : L.vertices) {
        const Eigen::Vector3d d = Eigen::Vector3d(v.pos[0], v.pos[1], v.pos[2]) - out.obb.center;
        out.obb.half_extents = out.obb.half_extents.cwiseMax((out.obb.axes.transpose() * d).cwiseAbs());
        out.bounding_radius = std::max(out.bounding_radius, d.norm());
      }
    }
  } else {
    if (model.indices.empty()) return Error{"model " + std::to_string(model.id) + " is a mesh without triangles"};
    build_mesh_levels(model, params, out);
  }
  return out;
}

int select_level(const RenderModel& model, const Camera& camera, const Pose& T_cam_model, double max_error_px) {
  const double z_center = (T_cam_model * model.obb.center).z();
  const double z_near = std::max(1e-3, z_center - model.bounding_radius);
  const double f = std::max(camera.fx, camera.fy);
  int chosen = 0;
  for (int i = 1; i < static_cast<int>(model.levels.size()); ++i)
    if (model.levels[i].error_m * f / z_near <= max_error_px) chosen = i;
  return chosen;
}

Status RenderModelLibrary::add(const Model& model, const LodParams& params) {
  auto rm = build_render_model(model, params);
  if (!rm) return rm.error();
  models_[model.id] = std::make_unique<RenderModel>(std::move(rm).value());
  return {};
}

void RenderModelLibrary::prepare_solids() const {
  for (const auto& [id, m] : models_)
    if (m->solid) m->solid->prepare();  // each grid is built in parallel itself
}

const RenderModel* RenderModelLibrary::find(int model_id) const {
  auto it = models_.find(model_id);
  return it == models_.end() ? nullptr : it->second.get();
}

}  // namespace hvs
