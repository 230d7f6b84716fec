#include "render/cpu_raster.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <utility>

#include "render/hsv.hpp"

namespace hvs::raster {
namespace {

// Interpolated attributes: p_cam (3), n_cam (3), uv (2), disc (2), colour (3, in 0..255).
constexpr int kAttrs = 13;
constexpr int kP = 0, kN = 3, kUv = 6, kDisc = 8, kColor = 10;

/// A vertex in the camera frame with its attributes, before projection.
struct CamVertex {
  std::array<double, kAttrs> a;
  double z() const { return a[kP + 2]; }
};

/// A projected vertex: snapped pixel position, 1/Z and the attributes divided by Z.
struct ScreenVertex {
  double x = 0, y = 0, inv_z = 0;
  std::array<double, kAttrs> a_over_z;
};

double snap(double x) { return std::round(x * kSubpixelSteps) / kSubpixelSteps; }

CamVertex cam_vertex(const DrawItem& item, uint32_t i) {
  const RenderVertex& rv = item.level->vertices[i];
  const Eigen::Vector3d& p = item.p_cam[i];
  const Eigen::Vector3d n = item.R * Eigen::Vector3d(rv.normal[0], rv.normal[1], rv.normal[2]);
  return {{p.x(), p.y(), p.z(), n.x(), n.y(), n.z(), rv.uv[0], rv.uv[1], rv.disc[0], rv.disc[1],
           static_cast<double>(rv.color[0]), static_cast<double>(rv.color[1]), static_cast<double>(rv.color[2])}};
}

ScreenVertex project(const CamVertex& v, const Camera& cam) {
  ScreenVertex s;
  const double z = v.z();
  s.x = snap(cam.fx * v.a[kP] / z + cam.cx);
  s.y = snap(cam.fy * v.a[kP + 1] / z + cam.cy);
  s.inv_z = 1.0 / z;
  for (int k = 0; k < kAttrs; ++k) s.a_over_z[k] = v.a[k] * s.inv_z;
  return s;
}

/// Sutherland-Hodgman against Z >= near; returns the vertex count (0, 3 or 4). A new vertex is interpolated from
/// the inside end of its edge towards the outside end, so both triangles of a shared edge get the same point.
int clip_near(const std::array<CamVertex, 3>& in, double near, std::array<CamVertex, 4>& out) {
  int n = 0;
  for (int i = 0; i < 3; ++i) {
    const CamVertex& a = in[i];
    const CamVertex& b = in[(i + 1) % 3];
    const bool a_in = a.z() >= near, b_in = b.z() >= near;
    if (a_in) out[n++] = a;
    if (a_in != b_in) {
      const CamVertex& s = a_in ? a : b;
      const CamVertex& e = a_in ? b : a;
      const double t = (near - s.z()) / (e.z() - s.z());
      CamVertex c;
      for (int k = 0; k < kAttrs; ++k) c.a[k] = s.a[k] + t * (e.a[k] - s.a[k]);
      c.a[kP + 2] = near;
      out[n++] = c;
    }
  }
  return n;
}

/// Edge function E_ab(p) = cross(b - a, p - a), positive inside a triangle of positive area. Evaluated from the
/// lexicographically smaller end, so that E_ba = -E_ab exactly; `owns_zero` is the top-left rule (y down).
struct Edge {
  double ox, oy, dx, dy, sign;
  bool owns_zero;

  Edge(const ScreenVertex& a, const ScreenVertex& b) {
    const double ex = b.x - a.x, ey = b.y - a.y;
    owns_zero = ey < 0 || (ey == 0 && ex > 0);  // left edge (going up) or top edge (horizontal, interior below)
    const bool a_first = a.x < b.x || (a.x == b.x && a.y < b.y);
    const ScreenVertex& o = a_first ? a : b;
    const ScreenVertex& e = a_first ? b : a;
    ox = o.x, oy = o.y, dx = e.x - o.x, dy = e.y - o.y, sign = a_first ? 1.0 : -1.0;
  }
  double eval(double px, double py) const { return sign * (dx * (py - oy) - dy * (px - ox)); }
  bool covers(double e) const { return e > 0 || (e == 0 && owns_zero); }
};

/// Bilinear lookup with REPEAT wrapping, texel centres at (i + 0.5) / W, row 0 at v = 0; rgb in [0, 1].
std::array<double, 3> sample_texture(const Image<Rgba8>& tex, double u, double v) {
  if (!std::isfinite(u) || !std::isfinite(v)) return {0, 0, 0};
  const double tx = (u - std::floor(u)) * tex.width - 0.5;
  const double ty = (v - std::floor(v)) * tex.height - 0.5;
  const double fx0 = std::floor(tx), fy0 = std::floor(ty);
  const double wx = tx - fx0, wy = ty - fy0;
  auto wrap = [](int i, int n) { return ((i % n) + n) % n; };
  const int x0 = wrap(static_cast<int>(fx0), tex.width), x1 = wrap(static_cast<int>(fx0) + 1, tex.width);
  const int y0 = wrap(static_cast<int>(fy0), tex.height), y1 = wrap(static_cast<int>(fy0) + 1, tex.height);
  const Rgba8 c00 = tex.at(x0, y0), c10 = tex.at(x1, y0), c01 = tex.at(x0, y1), c11 = tex.at(x1, y1);
  auto mix = [&](uint8_t a, uint8_t b, uint8_t c, uint8_t d) {
    return ((1 - wx) * (1 - wy) * a + wx * (1 - wy) * b + (1 - wx) * wy * c + wx * wy * d) / 255.0;
  };
  return {mix(c00.r, c10.r, c01.r, c11.r), mix(c00.g, c10.g, c01.g, c11.g), mix(c00.b, c10.b, c01.b, c11.b)};
}

uint8_t to_unorm8(double x) { return static_cast<uint8_t>(std::lround(std::clamp(x, 0.0, 1.0) * 255.0)); }

/// Everything a triangle needs besides its vertices.
struct Context {
  const RasterParams& params;
  const RenderModel& model;
  Target& target;
  int32_t instance_id;
  int u_lo, u_hi, v_lo, v_hi;  // frame pixels this call may write, inclusive
};

/// Per-fragment work after coverage: perspective-correct attributes, disc cut, z-test, shading.
void shade_fragment(const Context& ctx, int u, int v, const std::array<const ScreenVertex*, 3>& tri,
                    const std::array<double, 3>& l) {
  const double inv_z = l[0] * tri[0]->inv_z + l[1] * tri[1]->inv_z + l[2] * tri[2]->inv_z;
  const double z = 1.0 / inv_z;
  if (!(z <= ctx.params.far_m)) return;
  auto attr = [&](int k) {
    return (l[0] * tri[0]->a_over_z[k] + l[1] * tri[1]->a_over_z[k] + l[2] * tri[2]->a_over_z[k]) * z;
  };
  const double d0 = attr(kDisc), d1 = attr(kDisc + 1);
  if (d0 * d0 + d1 * d1 > 1.0) return;  // point-set quads are cut to discs

  Target& t = ctx.target;
  const int iu = u - t.u0, iv = v - t.v0;
  float& depth = t.depth->at(iu, iv);
  const float zf = static_cast<float>(z);
  if (depth != 0 && !(zf < depth)) return;  // strict less: the first drawn wins ties

  std::array<double, 3> albedo = {attr(kColor) / 255.0, attr(kColor + 1) / 255.0, attr(kColor + 2) / 255.0};
  if (ctx.model.textured) {
    const auto tex = sample_texture(ctx.model.texture, attr(kUv), attr(kUv + 1));
    for (int c = 0; c < 3; ++c) albedo[c] *= tex[c];
  }
  Eigen::Vector3d n(attr(kN), attr(kN + 1), attr(kN + 2));
  Eigen::Vector3d w(attr(kP), attr(kP + 1), attr(kP + 2));
  const double nn = n.norm(), wn = w.norm();
  const double cosine = nn > 0 && wn > 0 ? std::abs(n.dot(w)) / (nn * wn) : 0.0;
  const double shade = ctx.params.ambient + (1.0 - ctx.params.ambient) * cosine;

  const double r = std::clamp(albedo[0] * shade, 0.0, 1.0), g = std::clamp(albedo[1] * shade, 0.0, 1.0),
               b = std::clamp(albedo[2] * shade, 0.0, 1.0);
  depth = zf;
  t.color->at(iu, iv) = {to_unorm8(r), to_unorm8(g), to_unorm8(b), 255};
  if (t.instance) t.instance->at(iu, iv) = ctx.instance_id;
  if (t.hsv) t.hsv->at(iu, iv) = hsv8(static_cast<float>(r), static_cast<float>(g), static_cast<float>(b));
}

void raster_triangle(const Context& ctx, const ScreenVertex& a, const ScreenVertex& b0, const ScreenVertex& c0) {
  // Orient to positive area (no culling): swap b and c of a triangle that is clockwise in y-down pixels.
  double area = (b0.x - a.x) * (c0.y - a.y) - (b0.y - a.y) * (c0.x - a.x);
  if (area == 0 || !std::isfinite(area)) return;
  const bool flip = area < 0;
  const ScreenVertex& b = flip ? c0 : b0;
  const ScreenVertex& c = flip ? b0 : c0;
  area = std::abs(area);

  const double xmin = std::min({a.x, b.x, c.x}), xmax = std::max({a.x, b.x, c.x});
  const double ymin = std::min({a.y, b.y, c.y}), ymax = std::max({a.y, b.y, c.y});
  // Pixel range of the bounding box, clamped in double first (vertices may project far off screen).
  auto first = [](double x, int lo, int hi) {
    return static_cast<int>(std::clamp(std::ceil(x), lo + 0.0, hi + 1.0));
  };
  auto last = [](double x, int lo, int hi) {
    return static_cast<int>(std::clamp(std::floor(x), lo - 1.0, hi + 0.0));
  };
  const int u0 = first(xmin, ctx.u_lo, ctx.u_hi), u1 = last(xmax, ctx.u_lo, ctx.u_hi);
  const int v0 = first(ymin, ctx.v_lo, ctx.v_hi), v1 = last(ymax, ctx.v_lo, ctx.v_hi);
  if (u0 > u1 || v0 > v1) return;

  const Edge e_bc(b, c), e_ca(c, a), e_ab(a, b);  // weights of a, b and c
  const std::array<const ScreenVertex*, 3> tri = {&a, &b, &c};
  for (int v = v0; v <= v1; ++v) {
    for (int u = u0; u <= u1; ++u) {
      const double wa = e_bc.eval(u, v);
      if (!e_bc.covers(wa)) continue;
      const double wb = e_ca.eval(u, v);
      if (!e_ca.covers(wb)) continue;
      const double wc = e_ab.eval(u, v);
      if (!e_ab.covers(wc)) continue;
      shade_fragment(ctx, u, v, tri, {wa / area, wb / area, wc / area});
    }
  }
}

}  // namespace

DrawItem make_draw_item(const RenderModel& model, int level, const Pose& T_cam_model, int32_t instance_id) {
  DrawItem item;
  item.model = &model;
  item.level = &model.levels.at(static_cast<size_t>(level));
  item.R = T_cam_model.R;
  item.instance_id = instance_id;
  item.p_cam.reserve(item.level->vertices.size());
  for (const RenderVertex& v : item.level->vertices)
    item.p_cam.push_back(T_cam_model.R * Eigen::Vector3d(v.pos[0], v.pos[1], v.pos[2]) + T_cam_model.t);
  return item;
}

void draw(const DrawItem& item, const Camera& camera, const RasterParams& params, Target& target) {
  const int w = target.depth->width, h = target.depth->height;
  const int row_end = std::min(target.row_end, h);
  if (w <= 0 || target.row_begin >= row_end) return;
  const Context ctx{params,         *item.model,         target,         item.instance_id, target.u0,
                    target.u0 + w - 1, target.v0 + target.row_begin, target.v0 + row_end - 1};

  const std::vector<uint32_t>& idx = item.level->indices;
  for (size_t f = 0; f + 2 < idx.size(); f += 3) {
    const std::array<CamVertex, 3> tri = {cam_vertex(item, idx[f]), cam_vertex(item, idx[f + 1]),
                                          cam_vertex(item, idx[f + 2])};
    if (tri[0].z() > params.far_m && tri[1].z() > params.far_m && tri[2].z() > params.far_m) continue;
    std::array<CamVertex, 4> poly;
    const int n = clip_near(tri, params.near_m, poly);
    if (n < 3) continue;
    std::array<ScreenVertex, 4> s;
    for (int i = 0; i < n; ++i) s[i] = project(poly[i], camera);
    raster_triangle(ctx, s[0], s[1], s[2]);
    if (n == 4) raster_triangle(ctx, s[0], s[2], s[3]);
  }
}

}  // namespace hvs::raster
