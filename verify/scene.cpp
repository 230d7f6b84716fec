#include "verify/scene.hpp"

#include <algorithm>
#include <cstdio>
#include <cmath>
#include <numeric>
#include <random>

#include <Eigen/Eigenvalues>

#include "verify/collision.hpp"
#include "verify/scene_eval.hpp"

namespace hvs {

const char* collision_test_name(CollisionTest t) { return t == CollisionTest::Solid ? "solid" : "shrunk_box"; }

std::string collision_phrase(const std::vector<Collision>& collisions, int a, int b, const std::string& b_name) {
  for (const Collision& c : collisions)
    if ((c.a == a && c.b == b) || (c.a == b && c.b == a)) {
      if (!std::isfinite(c.depth_m)) break;
      char mm[32];
      std::snprintf(mm, sizeof mm, "%.1f mm", 1e3 * c.depth_m);
      return "it interpenetrates " + b_name + " by " + mm;
    }
  return "its box intersects that of " + b_name;
}

Status SceneParams::validate() const {
  auto bad = [](const std::string& what) { return Status(Error{"SceneParams: " + what}); };
  if (Status s = compose.validate(); !s) return s;
  for (auto [name, v] : {std::pair{"conflict_weight", conflict_weight}, {"clutter_weight", clutter_weight},
                         {"duplicity_weight", duplicity_weight}, {"floating_weight", floating_weight}})
    if (!(v >= 0) || !std::isfinite(v)) return bad(std::string(name) + " must be finite and >= 0");
  if (!(box_shrink > 0 && box_shrink <= 1)) return bad("box_shrink must be in (0, 1] (got " + std::to_string(box_shrink) + ")");
  if (!(box_margin_m >= 0) || !std::isfinite(box_margin_m)) return bad("box_margin_m must be finite and >= 0");
  if (!(max_interpenetration_m >= 0) || !std::isfinite(max_interpenetration_m))
    return bad("max_interpenetration_m must be finite and >= 0");
  if (!(thin_part_fraction > 0 && thin_part_fraction <= 1))
    return bad("thin_part_fraction must be in (0, 1] (got " + std::to_string(thin_part_fraction) + ")");
  if (!(max_penetration_m >= 0) || !std::isfinite(max_penetration_m))
    return bad("max_penetration_m must be finite and >= 0");
  if (!(max_float_m >= 0) || !std::isfinite(max_float_m)) return bad("max_float_m must be finite and >= 0");
  if (support && (!support->normal.allFinite() || std::abs(support->normal.norm() - 1.0) > 1e-6 ||
                  !std::isfinite(support->d)))
    return bad("support plane must have a finite unit normal and a finite offset");
  return {};
}

namespace {

/// Lowest signed distance of the model's vertices to the plane at a pose (at most ~4000 vertices sampled).
double lowest_point(const RenderModel& m, const Pose& T, const Plane& plane) {
  const auto& v = m.levels.front().vertices;
  const size_t step = std::max<size_t>(1, v.size() / 4000);
  double lo = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < v.size(); i += step) {
    const Eigen::Vector3d p = T * Eigen::Vector3d(v[i].pos[0], v[i].pos[1], v[i].pos[2]);
    lo = std::min(lo, plane.signed_distance(p));
  }
  return lo;
}

}  // namespace

Result<SceneProblem> make_scene_problem(SceneCells cells, const std::vector<Hypothesis>& hyps,
                                        const RenderModelLibrary& models,
                                        const std::vector<uint8_t>& individually_accepted,
                                        const std::vector<uint32_t>& rendered_px, const SceneParams& params,
                                        const std::optional<Plane>& support) {
  if (Status s = params.validate(); !s) return s.error();
  const size_t n = hyps.size();
  if (cells.hypotheses != static_cast<int>(n) || individually_accepted.size() != n || rendered_px.size() != n)
    return Error{"make_scene_problem: cells, verdicts and pixel counts must cover the " + std::to_string(n) +
                 " hypotheses"};
  SceneProblem pb;
  pb.params = params;
  pb.hypotheses = static_cast<int>(n);
  pb.pixel_area = static_cast<double>(cells.stride) * cells.stride;
  pb.cells = std::move(cells);
  pb.support = support;
  pb.candidate.assign(n, 0);
  pb.excluded_reason.assign(n, "");
  pb.floating.assign(n, 0);
  pb.floating_cost.assign(n, 0.0);
  pb.supporters.assign(n, {});
  pb.collides.assign(n, {});
  pb.touching.assign(n, {});
  std::vector<const RenderModel*> m(n);
  for (size_t i = 0; i < n; ++i) {
    m[i] = models.find(hyps[i].model_id);
    if (!m[i]) return Error{"hypothesis " + std::to_string(i) + ": unknown model id " + std::to_string(hyps[i].model_id)};
    if (params.candidates_must_pass && !individually_accepted[i]) {
      pb.excluded_reason[i] = "rejected on its own";
      continue;
    }
    if (support) {
      const double lo = lowest_point(*m[i], hyps[i].T_cam_model, *support);
      if (lo < -params.max_penetration_m) {
        pb.excluded_reason[i] = "below the support plane by " + std::to_string(-lo) + " m";
        continue;
      }
      if (lo > params.max_float_m) {
        pb.floating[i] = 1;
        pb.floating_cost[i] = rendered_px[i] * pb.pixel_area;
      }
    }
    pb.candidate[i] = 1;
  }
  std::vector<WorldBox> shrunk(n), full(n), grown(n);
  for (size_t i = 0; i < n; ++i) {
    full[i] = place_box(m[i]->obb, hyps[i].T_cam_model, 1.0);
    shrunk[i] = full[i];
    shrunk[i].half =
        (full[i].half.array() * params.box_shrink).min(full[i].half.array() - params.box_margin_m).max(0.0).matrix();
    grown[i] = full[i];
    grown[i].half.array() += params.max_float_m;
  }
  for (size_t i = 0; i < n; ++i) {
    if (!pb.candidate[i]) continue;
    for (size_t j = i + 1; j < n; ++j) {
      if (!pb.candidate[j]) continue;
      Collision c{static_cast<int>(i), static_cast<int>(j)};
      const bool solids = params.collision_test == CollisionTest::Solid && m[i]->solid && m[j]->solid;
      if (solids) {  // the full boxes as the broad phase, then the models themselves
        if ((full[i].center - full[j].center).norm() > full[i].half.norm() + full[j].half.norm()) continue;
        if (!boxes_intersect(full[i], full[j])) continue;
        const double tolerance =
            std::min(params.max_interpenetration_m,
                     params.thin_part_fraction * std::min(m[i]->solid->thickness(), m[j]->solid->thickness()));
        c.depth_m = interpenetration(*m[i]->solid, hyps[i].T_cam_model, *m[j]->solid, hyps[j].T_cam_model, tolerance);
        if (!(c.depth_m > tolerance)) {
          if (hyps[i].model_id != hyps[j].model_id) {  // SceneProblem::touching: two objects, not one twice
            pb.touching[i].push_back(static_cast<int>(j));
            pb.touching[j].push_back(static_cast<int>(i));
          }
          continue;
        }
      } else {
        // Quick reject on bounding spheres before the 15-axis test.
        if ((shrunk[i].center - shrunk[j].center).norm() > shrunk[i].half.norm() + shrunk[j].half.norm()) continue;
        if (!boxes_intersect(shrunk[i], shrunk[j])) continue;
      }
      pb.collisions.push_back(c);
      pb.collides[i].push_back(static_cast<int>(j));
      pb.collides[j].push_back(static_cast<int>(i));
    }
  }
  if (support)
    for (size_t i = 0; i < n; ++i) {
      if (!pb.floating[i]) continue;
      for (size_t j = 0; j < n; ++j)
        if (j != i && pb.candidate[j] && boxes_intersect(grown[i], full[j])) pb.supporters[i].push_back(static_cast<int>(j));
    }

  pb.cells = keep_entries(pb.cells, pb.candidate);  // non-candidates never change a cell's value

  // Groups: union of candidates that share a cell, collide or may support one another.
  std::vector<int> parent(n);
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](int i) {
    while (parent[i] != i) i = parent[i] = parent[parent[i]];
    return i;
  };
  auto unite = [&](int a, int b) { parent[find(a)] = find(b); };
  for (const Cell& c : pb.cells.cells) {
    int first = -1;
    for (uint32_t k = 0; k < c.count; ++k) {
      const int h = pb.cells.entries[c.first + k].hyp;
      if (!pb.candidate[h]) continue;
      if (first < 0) first = h;
      else unite(first, h);
    }
  }
  for (const Collision& c : pb.collisions) unite(c.a, c.b);
  for (size_t i = 0; i < n; ++i)
    for (int j : pb.supporters[i]) unite(static_cast<int>(i), j);
  std::vector<int> group_of(n, -1);
  for (size_t i = 0; i < n; ++i) {
    if (!pb.candidate[i]) continue;
    const int r = find(static_cast<int>(i));
    if (group_of[r] < 0) {
      group_of[r] = static_cast<int>(pb.groups.size());
      pb.groups.emplace_back();
    }
    pb.groups[group_of[r]].push_back(static_cast<int>(i));
  }
  return pb;
}

namespace {

/// The subset-level parts shared by both evaluations: consistency, the floating term, grid -> frame pixels.
void finish_terms(const SceneProblem& pb, const std::vector<uint8_t>& in, SceneTerms& t) {
  for (const Collision& c : pb.collisions)
    if (in[c.a] && in[c.b]) t.consistent = false;
  for (int h = 0; h < pb.hypotheses; ++h) {
    if (!in[h]) continue;
    if (!pb.candidate[h]) t.consistent = false;
    t.floating += detail::floating_term(pb, h, in);
  }
  t.explained *= pb.pixel_area;
  t.conflict *= pb.pixel_area;
  t.clutter *= pb.pixel_area;
  t.duplicity *= pb.pixel_area;
}

}  // namespace

SceneTerms evaluate_scene(const SceneProblem& pb, const std::vector<uint8_t>& in) {
  SceneTerms t;
  for (const Cell& c : pb.cells.cells) detail::add_cell_terms(pb, c, in, t);
  finish_terms(pb, in, t);
  return t;
}

SceneTerms compose_reference(const ObservedFrame& obs, const std::vector<TileRender>& tiles,
                             const std::vector<Hypothesis>& hyps, const RenderModelLibrary& models,
                             const EvidenceParams& evidence, const SceneProblem& pb, const std::vector<uint8_t>& in) {
  SceneTerms t;
  const uint32_t min_sat8 = min_saturation8(evidence.min_saturation);
  std::vector<int> members;
  std::vector<NearBox> boxes(hyps.size());
  for (size_t h = 0; h < hyps.size(); ++h) {
    if (!in[h]) continue;
    members.push_back(static_cast<int>(h));
    boxes[h] = make_near_box(*models.find(hyps[h].model_id), hyps[h].T_cam_model, pb.params.compose.clutter_margin_m);
  }
  for (int v = 0; v < obs.depth.height; ++v)
    for (int u = 0; u < obs.depth.width; ++u) {
      const float d_obs = obs.depth.at(u, v);
      float p[3];
      observed_point(obs.camera, u, v, d_obs, p);
      bool have = false, near = false;
      CellBuilder::PixelEntry best{}, e{};
      std::vector<int> inliers;  // members that are depth inliers here
      for (int h : members) {
        if (!pixel_entry(obs, tiles[h], boxes[h], h, pb.cells.photometric[h], min_sat8, evidence, pb.params.compose, u,
                         v, d_obs, p, e))
          continue;
        if (e.state == PixelState::Near) {
          near = true;
          continue;
        }
        if (e.state == PixelState::Inlier) inliers.push_back(h);
        if (!have || e.depth < best.depth || (e.depth == best.depth && e.hyp < best.hyp)) best = e, have = true;
      }
      if (!have) {
        t.clutter += near;
        continue;
      }
      for (int h : inliers) t.duplicity += h != best.hyp && !detail::touch(pb, best.hyp, h);
      if (best.state == PixelState::Conflict) t.conflict += 1;
      if (best.state == PixelState::Inlier)
        t.explained += pb.cells.photometric[best.hyp] ? best.hue / 128.0 + best.gray / 255.0 : 1.0;
    }
  finish_terms(pb, in, t);
  return t;
}

std::optional<Plane> estimate_support_plane(const ObservedFrame& obs, double tolerance_m, double min_fraction,
                                            int iterations, uint64_t seed) {
  std::vector<Eigen::Vector3f> pts;  // about 20,000 measured pixels on a regular grid
  const int step = std::max(1, static_cast<int>(std::sqrt(obs.depth.width * obs.depth.height / 20000.0)));
  for (int v = 0; v < obs.depth.height; v += step)
    for (int u = 0; u < obs.depth.width; u += step) {
      const float z = obs.depth.at(u, v);
      if (!(z > 0) || !std::isfinite(z)) continue;
      float p[3];
      observed_point(obs.camera, u, v, z, p);
      pts.emplace_back(p[0], p[1], p[2]);
    }
  if (pts.size() < 30) return std::nullopt;
  PlaneParams pp;  // the one plane fit (core/plane.hpp), oriented towards the camera at the origin
  pp.distance_threshold_m = tolerance_m;
  pp.max_iterations = iterations;
  pp.min_inliers = std::max<size_t>(3, static_cast<size_t>(std::ceil(min_fraction * static_cast<double>(pts.size()))));
  pp.seed = static_cast<uint32_t>(seed);
  auto fit = fit_plane_ransac(pts, pp);
  if (!fit) return std::nullopt;
  return fit->plane;
}

Status parse_support(const std::string& s, SceneParams& p) {
  if (s == "none" || s.empty()) return {};
  if (s == "estimate") {
    p.estimate_support = true;
    return {};
  }
  double v[4];
  char tail = 0;
  if (std::sscanf(s.c_str(), "%lf,%lf,%lf,%lf%c", &v[0], &v[1], &v[2], &v[3], &tail) != 4)
    return Error{"expected none, estimate or nx,ny,nz,d (got '" + s + "')"};
  Eigen::Vector3d n(v[0], v[1], v[2]);
  if (!n.allFinite() || n.norm() < 1e-9 || !std::isfinite(v[3]))
    return Error{"the plane normal must be finite and non-zero (got '" + s + "')"};
  const double len = n.norm();
  p.support = Plane{n / len, v[3] / len};
  return {};
}

}  // namespace hvs
