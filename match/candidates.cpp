#include "match/candidates.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include "core/kdtree.hpp"
#include "core/parallel.hpp"

namespace hvs::match {
namespace {

Status check_segment(const std::vector<Eigen::Vector3f>& pts) {
  if (pts.size() < 10) return Error{"candidates: the segment has " + std::to_string(pts.size()) + " points (need >= 10)"};
  for (size_t i = 0; i < pts.size(); ++i)
    if (!pts[i].allFinite()) return Error{"candidates: segment point " + std::to_string(i) + " is not finite"};
  return Status::Ok();
}

std::vector<Eigen::Vector3f> subsample(const std::vector<Eigen::Vector3f>& pts, double voxel) {
  std::vector<Eigen::Vector3f> out;
  for (int i : voxel_subsample(pts, voxel)) out.push_back(pts[i]);
  return out;
}

// The 24 proper rotations of the cube: each axis permutation with signs, determinant +1.
std::vector<Eigen::Matrix3d> cube_rotations() {
  std::vector<Eigen::Matrix3d> out;
  int perm[3] = {0, 1, 2};
  do {
    for (int s = 0; s < 8; ++s) {
      Eigen::Matrix3d R = Eigen::Matrix3d::Zero();
      for (int r = 0; r < 3; ++r) R(r, perm[r]) = (s >> r) & 1 ? -1 : 1;
      if (R.determinant() > 0) out.push_back(R);
    }
  } while (std::next_permutation(perm, perm + 3));
  return out;
}

Candidate to_candidate(const CandidateModel& m, const IcpResult& r, int iterations, int start) {
  Candidate c;
  c.model_id = m.model_id;
  c.T_cam_model = r.T_target_source.inverse();
  c.fitness = r.fitness, c.inlier_rmse = r.inlier_rmse, c.iterations = iterations, c.converged = r.converged;
  c.start = start;
  return c;
}

bool better(const Candidate& a, const Candidate& b) {
  return a.fitness != b.fitness ? a.fitness > b.fitness : a.inlier_rmse < b.inlier_rmse;
}

// The points of `front` (camera frame, z > 0) not hidden behind a nearer one: a z-buffer over cells of
// `cells` x `spacing` at the points' median depth (in x/z, y/z), a point more than 2 x spacing behind its
// cell's nearest is hidden.
std::vector<char> unhidden(const std::vector<Eigen::Vector3d>& front, double cells, double spacing) {
  std::vector<char> keep(front.size(), 1);
  if (cells <= 0 || front.size() < 2) return keep;
  std::vector<double> zs;
  for (const auto& x : front) zs.push_back(x.z());
  std::nth_element(zs.begin(), zs.begin() + static_cast<std::ptrdiff_t>(zs.size() / 2), zs.end());
  const double cell = cells * spacing / std::max(zs[zs.size() / 2], 1e-3);  // in x/z, y/z
  double u0 = 1e300, v0 = 1e300, u1 = -1e300, v1 = -1e300;
  for (const auto& x : front) {
    u0 = std::min(u0, x.x() / x.z()), u1 = std::max(u1, x.x() / x.z());
    v0 = std::min(v0, x.y() / x.z()), v1 = std::max(v1, x.y() / x.z());
  }
  const int nu = static_cast<int>((u1 - u0) / cell) + 1, nv = static_cast<int>((v1 - v0) / cell) + 1;
  if (static_cast<double>(nu) * nv > 4e6) return keep;  // a model seen from far too close: skip the test
  auto at = [&](const Eigen::Vector3d& x) {
    const int u = std::min(nu - 1, static_cast<int>((x.x() / x.z() - u0) / cell));
    const int v = std::min(nv - 1, static_cast<int>((x.y() / x.z() - v0) / cell));
    return static_cast<size_t>(v) * static_cast<size_t>(nu) + static_cast<size_t>(u);
  };
  std::vector<double> nearest(static_cast<size_t>(nu) * static_cast<size_t>(nv), 1e300);
  for (const auto& x : front) nearest[at(x)] = std::min(nearest[at(x)], x.z());
  for (size_t k = 0; k < front.size(); ++k) keep[k] = front[k].z() <= nearest[at(front[k])] + 2 * spacing;
  return keep;
}

// Fraction of the model's camera-facing, unhidden sample points with a segment point within `max_d`.
double coverage(const CandidateModel& m, const KdTree& seg_tree, const Pose& T_cam_model, double max_d,
                double occlusion_cells) {
  const auto& mp = m.target.points();
  const auto& mn = m.target.normals();
  const Eigen::Vector3d eye = T_cam_model.inverse().t;  // the camera in the model frame
  std::vector<Eigen::Vector3d> front;
  for (size_t i = 0; i < mp.size(); ++i) {
    // First in the model frame: a normal that does not point towards the camera cannot pass the test below.
    if (mn[i].cast<double>().dot(mp[i].cast<double>() - eye) >= 1e-9) continue;
    const Eigen::Vector3d x = T_cam_model * mp[i].cast<double>();
    if ((T_cam_model.R * mn[i].cast<double>()).dot(x) >= 0) continue;  // faces away from the camera at 0
    if (x.z() > 0) front.push_back(x);
  }
  const std::vector<char> seen = unhidden(front, occlusion_cells, m.spacing_m);
  size_t facing = 0, covered = 0;
  // d2 <= max_d2 is d2 < the next float up: the bounded search never opens the far branches that the points
  // of an occluded part would send an unbounded one into.
  const float bound2 = std::nextafter(static_cast<float>(max_d * max_d), std::numeric_limits<float>::infinity());
  for (size_t k = 0; k < front.size(); ++k) {
    if (!seen[k]) continue;
    ++facing;
    size_t j;
    float d2;
    covered += seg_tree.nearest_within(front[k].cast<float>(), bound2, j, d2);
  }
  return facing ? static_cast<double>(covered) / static_cast<double>(facing) : 0.0;
}

IcpParams icp_params(const CandidateParams& p, bool fine) {
  IcpParams ip;
  ip.max_correspondence_m = fine ? p.fine_max_correspondence_m : p.coarse_max_correspondence_m;
  ip.max_iterations = fine ? p.fine_max_iterations : p.coarse_iterations;
  ip.reject_backfacing = p.reject_backfacing;
  if (fine) ip.rotation_epsilon_rad = p.fine_rotation_epsilon_rad, ip.translation_epsilon_m = p.fine_translation_epsilon_m;
  if (fine) ip.stall_iterations = p.fine_stall_iterations;
  return ip;
}

}  // namespace

Status CandidateModelParams::validate() const {
  if (Status s = detail::require_positive("candidate model: voxel_m", voxel_m); !s) return s;
  if (Status s = detail::require_positive("candidate model: symmetry_tolerance_voxels", symmetry_tolerance_voxels); !s)
    return s;
  if (!(lookup_cell_m >= 0) || !std::isfinite(lookup_cell_m))
    return Error{"candidate model: lookup_cell_m must be >= 0 (got " + std::to_string(lookup_cell_m) + ")"};
  if (lookup_cell_m > 0)
    if (Status s = detail::require_positive("candidate model: lookup_margin_m", lookup_margin_m); !s) return s;
  return resting.validate();
}

Result<CandidateModel> CandidateModel::create(const Model& model, const CandidateModelParams& p) {
  if (Status s = p.validate(); !s) return s.error();
  if (model.positions.size() < 4 || model.normals.size() != model.positions.size())
    return Error{"candidate model: model " + std::to_string(model.id) + " needs >= 4 vertices with one normal each"};
  CandidateModel m;
  m.model_id = model.id;
  m.diameter = model.diameter;
  m.spacing_m = p.voxel_m;
  // Vertices plus, on triangles longer than a voxel, a barycentric grid (normals interpolated): a CAD box of
  // 12 triangles becomes a dense surface sample too. Then one point per voxel.
  std::vector<Eigen::Vector3f> all = model.positions, all_n = model.normals;
  for (size_t t = 0; t + 2 < model.indices.size(); t += 3) {
    const uint32_t ia = model.indices[t], ib = model.indices[t + 1], ic = model.indices[t + 2];
    const Eigen::Vector3f a = model.positions[ia], b = model.positions[ib], c = model.positions[ic];
    const double longest = std::max({(b - a).norm(), (c - b).norm(), (a - c).norm()});
    const int n = static_cast<int>(std::ceil(longest / p.voxel_m));
    if (n <= 1) continue;
    for (int i = 0; i <= n; ++i)
      for (int j = 0; i + j <= n; ++j) {
        const float u = static_cast<float>(i) / n, v = static_cast<float>(j) / n;
        all.push_back(a + u * (b - a) + v * (c - a));
        all_n.push_back(((1 - u - v) * model.normals[ia] + u * model.normals[ib] + v * model.normals[ic]).normalized());
      }
  }
  std::vector<Eigen::Vector3f> pts, nrm;
  for (int i : voxel_subsample(all, p.voxel_m)) pts.push_back(all[i]), nrm.push_back(all_n[i]);
  auto target = IcpTarget::create(std::move(pts), std::move(nrm));
  if (!target) return Error{"candidate model: " + target.message()};
  m.target = std::move(target).value();
  if (p.lookup_cell_m > 0) {
    auto with = m.target.with_lookup(p.lookup_cell_m, p.lookup_margin_m);
    if (!with) return Error{"candidate model: " + with.message()};
    m.target = std::move(with).value();
  }
  // Shape symmetries: half turns about the model axes that leave the sample where it was.
  for (int axis = 0; axis < 3; ++axis) {
    const Eigen::Matrix3d S = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::Unit(axis)).toRotationMatrix();
    const auto& sp = m.target.points();
    std::vector<float> d;
    d.reserve(sp.size());
    for (const auto& q : sp) {
      size_t j;
      float d2;
      d.push_back(m.target.nearest((S * q.cast<double>()).cast<float>(), j, d2) ? std::sqrt(d2) : 1e9f);
    }
    const float tol = static_cast<float>(p.symmetry_tolerance_voxels * p.voxel_m);
    std::sort(d.begin(), d.end());
    if (!d.empty() && d[d.size() * 95 / 100] <= tol && d.back() <= 2 * tol) m.symmetries.push_back(S);
  }
  m.centre_of_mass = match::centre_of_mass(model);
  auto rest = resting_orientations(model, p.resting);
  if (!rest) return rest.error();
  m.resting = std::move(rest).value();
  return m;
}

Status CandidateParams::validate() const {
  auto at_least = [](const char* what, int v, int lo) -> Status {
    if (v >= lo) return Status::Ok();
    return Error{std::string("candidates: ") + what + " must be >= " + std::to_string(lo) + " (got " + std::to_string(v) + ")"};
  };
  if (Status s = at_least("rotations_about_normal", rotations_about_normal, 1); !s) return s;
  if (Status s = at_least("coarse_iterations", coarse_iterations, 1); !s) return s;
  if (Status s = at_least("refine_best", refine_best, 1); !s) return s;
  if (Status s = at_least("top_k", top_k, 1); !s) return s;
  if (Status s = at_least("fine_max_iterations", fine_max_iterations, 1); !s) return s;
  if (Status s = at_least("fine_stall_iterations", fine_stall_iterations, 0); !s) return s;
  for (auto [what, v] : {std::pair{"candidates: coarse_max_correspondence_m", coarse_max_correspondence_m},
                         {"candidates: fine_max_correspondence_m", fine_max_correspondence_m},
                         {"candidates: segment_voxel_m", segment_voxel_m},
                         {"candidates: coarse_segment_voxel_m", coarse_segment_voxel_m},
                         {"candidates: fine_rotation_epsilon_rad", fine_rotation_epsilon_rad},
                         {"candidates: fine_translation_epsilon_m", fine_translation_epsilon_m},
                         {"candidates: duplicate_translation_m", duplicate_translation_m},
                         {"candidates: duplicate_rotation_rad", duplicate_rotation_rad}})
    if (Status s = detail::require_positive(what, v); !s) return s;
  if (!(coverage_occlusion_cells >= 0) || !std::isfinite(coverage_occlusion_cells))
    return Error{"candidates: coverage_occlusion_cells must be >= 0 (got " + std::to_string(coverage_occlusion_cells) +
                 ")"};
  return Status::Ok();
}

std::vector<Pose> start_poses(const std::vector<Eigen::Vector3f>& seg, const CandidateModel& m,
                              const std::optional<Plane>& support, int n_rot) {
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& q : seg) c += q.cast<double>();
  c /= static_cast<double>(std::max<size_t>(seg.size(), 1));
  const Eigen::Vector3d view = c.normalized();  // camera -> segment
  const auto& mp = m.target.points();
  const auto& mn = m.target.normals();
  // Translation putting the centroid of the model points that face the camera over the segment centroid.
  auto place = [&](const Eigen::Matrix3d& R) {
    Eigen::Vector3d vis = Eigen::Vector3d::Zero();
    int n = 0;
    const Eigen::Vector3d view_model = R.transpose() * view;  // (R n) . view = n . (R^T view)
    for (size_t i = 0; i < mp.size(); ++i)
      if (mn[i].cast<double>().dot(view_model) < 0) vis += mp[i].cast<double>(), ++n;
    const Eigen::Vector3d anchor = n ? Eigen::Vector3d(vis / n) : m.centre_of_mass;
    return Eigen::Vector3d(c - R * anchor);
  };
  std::vector<Pose> out;
  if (!support) {
    for (const auto& R : cube_rotations()) out.push_back({R, place(R)});
    return out;
  }
  const Eigen::Vector3d up = support->normal;
  for (const auto& rest : m.resting) {
    // The face's outward normal points down into the plane: down -> -up.
    const Eigen::Matrix3d R0 = Eigen::Quaterniond::FromTwoVectors(rest.down, -up).toRotationMatrix();
    for (int k = 0; k < n_rot; ++k) {
      const Eigen::Matrix3d R = Eigen::AngleAxisd(2 * M_PI * k / n_rot, up).toRotationMatrix() * R0;
      Eigen::Vector3d t = place(R);
      // Model point x sits at height up . (R x + t) + d; the face (x . down = offset) must be at height 0.
      t += up * (rest.support_offset_m - support->d - up.dot(t));
      out.push_back({R, t});
    }
  }
  return out;
}

std::vector<Candidate> symmetric_twins(const Candidate& c, const CandidateModel& m) {
  std::vector<Candidate> out;
  for (const Eigen::Matrix3d& S : m.symmetries) {
    Candidate twin = c;
    twin.T_cam_model = Pose{c.T_cam_model.R * S, c.T_cam_model.t};  // the origin is on every axis
    out.push_back(twin);
  }
  return out;
}

struct RefineSegment::Impl {
  std::vector<Eigen::Vector3f> sample;
  KdTree tree;
  explicit Impl(std::vector<Eigen::Vector3f> s) : sample(std::move(s)), tree(sample) {}
};

Result<RefineSegment> RefineSegment::create(const std::vector<Eigen::Vector3f>& segment_points,
                                            const CandidateParams& p) {
  if (Status s = p.validate(); !s) return s.error();
  if (Status s = check_segment(segment_points); !s) return s.error();
  RefineSegment out;
  out.impl_ = std::make_shared<const Impl>(subsample(segment_points, p.segment_voxel_m));
  return out;
}
const std::vector<Eigen::Vector3f>& RefineSegment::sample() const { return impl_->sample; }
const KdTree& RefineSegment::tree() const { return impl_->tree; }

Result<Candidate> refine_candidate(const RefineSegment& segment, const CandidateModel& m, const Pose& T_cam_model,
                                   const CandidateParams& p) {
  if (Status s = p.validate(); !s) return s.error();
  auto r = icp_point_to_plane(segment.sample(), m.target, T_cam_model.inverse(), icp_params(p, true),
                              Eigen::Vector3d::Zero());
  if (!r) return r.error();
  Candidate c = to_candidate(m, *r, r->iterations, -1);
  c.model_coverage =
      coverage(m, segment.tree(), c.T_cam_model, p.fine_max_correspondence_m, p.coverage_occlusion_cells);
  return c;
}

Result<Candidate> refine_candidate(const std::vector<Eigen::Vector3f>& segment_points, const CandidateModel& m,
                                   const Pose& T_cam_model, const CandidateParams& p) {
  auto segment = RefineSegment::create(segment_points, p);
  if (!segment) return segment.error();
  return refine_candidate(*segment, m, T_cam_model, p);
}

Result<std::vector<Candidate>> icp_candidates(const std::vector<Eigen::Vector3f>& segment_points,
                                              const CandidateModel& m, const std::optional<Plane>& support,
                                              const CandidateParams& p, size_t threads) {
  if (Status s = p.validate(); !s) return s.error();
  if (Status s = check_segment(segment_points); !s) return s.error();
  const auto seg = subsample(segment_points, p.segment_voxel_m);
  const Eigen::Vector3d eye = Eigen::Vector3d::Zero();  // the camera, in the segment's frame

  // 1. Every start: a few coarse iterations, on a coarser sample (unless that leaves too few points).
  const std::vector<Pose> starts = start_poses(seg, m, support, p.rotations_about_normal);
  std::vector<Eigen::Vector3f> sparse = subsample(segment_points, std::max(p.coarse_segment_voxel_m, p.segment_voxel_m));
  if (sparse.size() < 50) sparse = seg;
  std::vector<Candidate> coarse(starts.size());
  Status ran = parallel_for_status(
      starts.size(),
      [&](size_t s) -> Status {
        auto r = icp_point_to_plane(sparse, m.target, starts[s].inverse(), icp_params(p, false), eye);
        if (!r) return r.error();
        coarse[s] = to_candidate(m, *r, r->iterations, static_cast<int>(s));
        return {};
      },
      threads);
  if (!ran) return ran.error();
  std::vector<size_t> order(coarse.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return better(coarse[a], coarse[b]); });

  // 2. The best K continue to convergence with the fine pairing distance.
  std::vector<Candidate> out(std::min(order.size(), static_cast<size_t>(p.refine_best)));
  ran = parallel_for_status(
      out.size(),
      [&](size_t k) -> Status {
        const Candidate& c = coarse[order[k]];
        auto r = icp_point_to_plane(seg, m.target, c.T_cam_model.inverse(), icp_params(p, true), eye);
        if (!r) return r.error();
        out[k] = to_candidate(m, *r, c.iterations + r->iterations, c.start);
        return {};
      },
      threads);
  if (!ran) return ran.error();
  // 3. Best first, duplicates (same pose from different starts) once.
  std::stable_sort(out.begin(), out.end(), better);
  std::vector<Candidate> unique;
  for (const auto& c : out) {
    bool dup = false;
    for (const auto& u : unique)
      dup = dup || ((c.T_cam_model.t - u.T_cam_model.t).norm() < p.duplicate_translation_m &&
                    Eigen::AngleAxisd(c.T_cam_model.R.transpose() * u.T_cam_model.R).angle() < p.duplicate_rotation_rad);
    if (!dup) unique.push_back(c);
  }
  if (unique.size() > static_cast<size_t>(p.top_k)) unique.resize(p.top_k);
  const KdTree seg_tree(seg);
  for (auto& c : unique)
    c.model_coverage = coverage(m, seg_tree, c.T_cam_model, p.fine_max_correspondence_m, p.coverage_occlusion_cells);
  return unique;
}

}  // namespace hvs::match
