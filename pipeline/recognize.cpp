#include "pipeline/recognize.hpp"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>

#include "core/bop.hpp"
#include "render/render_model.hpp"
#include "verify/sites.hpp"

namespace hvs::pipeline {

Eigen::Vector3d centroid_of(const std::vector<Eigen::Vector3f>& pts) {
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& p : pts) c += p.cast<double>();
  return pts.empty() ? c : Eigen::Vector3d(c / static_cast<double>(pts.size()));
}

namespace {

Rect rect_of(const std::vector<int>& pixels, int width) {
  if (pixels.empty()) return {};
  int u0 = width, v0 = 1 << 30, u1 = -1, v1 = -1;
  for (int p : pixels) {
    const int u = p % width, v = p / width;
    u0 = std::min(u0, u), u1 = std::max(u1, u), v0 = std::min(v0, v), v1 = std::max(v1, v);
  }
  return {u0, v0, u1 - u0 + 1, v1 - v0 + 1};
}

/// Points with their pixels -> one segment per Euclidean cluster (largest first).
Result<std::vector<match::Segment>> cluster_segments(const std::vector<Eigen::Vector3f>& points,
                                                     const std::vector<int>& pixels, int width,
                                                     const match::ClusterParams& params) {
  auto clusters = match::euclidean_clusters(points, params);
  if (!clusters) return clusters.error();
  std::vector<match::Segment> out;
  for (const std::vector<int>& c : *clusters) {
    std::vector<std::pair<int, int>> order;  // pixel, point index: segments keep pixels ascending
    for (int i : c) order.emplace_back(pixels[i], i);
    std::sort(order.begin(), order.end());
    match::Segment s;
    for (const auto& [px, i] : order) s.pixels.push_back(px), s.points.push_back(points[i]);
    s.rect = rect_of(s.pixels, width);
    out.push_back(std::move(s));
  }
  return out;
}

/// Regions of a mask split further where their 3D points are apart (objects touching in the image only).
Result<std::vector<match::Segment>> split_regions(const std::vector<match::Segment>& regions, const DepthImage& depth,
                                                  const match::ClusterParams& params) {
  std::vector<match::Segment> out;
  for (const match::Segment& r : regions) {
    std::vector<int> pixels;
    for (int p : r.pixels)
      if (depth.data[p] > 0) pixels.push_back(p);  // Segment::points are the measured pixels, in order
    auto parts = cluster_segments(r.points, pixels, depth.width, params);
    if (!parts) return parts.error();
    for (auto& s : *parts) out.push_back(std::move(s));
  }
  std::stable_sort(out.begin(), out.end(),
                   [](const match::Segment& a, const match::Segment& b) { return a.points.size() > b.points.size(); });
  return out;
}

/// The dominant plane of a depth image, normal towards the camera; nullopt when there is none.
std::optional<PlaneFit> support_plane(const DepthImage& depth, const Camera& camera, const RecognizeParams& p) {
  auto pts = match::frame_points(depth, camera, p.plane_stride_px);
  if (!pts || pts->points.size() < 3) return std::nullopt;
  auto fit = fit_plane_ransac(pts->points, p.plane);
  if (!fit) return std::nullopt;
  return std::move(fit).value();
}

}  // namespace

Status segment_image(RecognizedImage& im, const RecognizeInput& in, Renderer& renderer, const RecognizeParams& p) {
  const Frame& frame = *in.frame;
  const Camera& cam = frame.camera;
  if (in.before) {
    const DepthImage& before = *in.before;
    im.method = "change_detection", im.source = in.before_name;
    if (before.width != cam.width || before.height != cam.height)
      return Error{in.before_name + ": the before frame is " + std::to_string(before.width) + "x" +
                       std::to_string(before.height) + " but the frame is " + std::to_string(cam.width) + "x" +
                       std::to_string(cam.height),
                   ErrorCode::InvalidArgument};
    auto changes = match::detect_changes(before, frame.depth, cam, p.change);
    if (!changes) return Error{in.before_name + ": change detection: " + changes.message(), ErrorCode::InvalidArgument};
    auto split = split_regions(changes->segments, frame.depth, p.cluster);
    if (!split) return split.error();
    im.segments = std::move(split).value();
    if (auto fit = support_plane(before, cam, p)) {  // the empty scene shows the support best
      im.plane = fit->plane, im.plane_source = "before", im.plane_inliers = fit->inliers.size();
    }
    return {};
  }
  if (in.world_model_id >= 0) {
    im.method = "world", im.source = in.world_name;
    const Pose T = in.T_cam_world ? *in.T_cam_world : Pose{};
    auto rendered = renderer.render_full(cam, {Hypothesis{in.world_model_id, T, 1.0}});
    if (!rendered) return Error{in.world_name + ": rendering the world: " + rendered.message(), rendered.error().code};
    auto seg = match::segment_against_world(frame.depth, rendered->depth, cam, p.world);
    if (!seg) return Error{in.world_name + ": world segmentation: " + seg.message(), ErrorCode::InvalidArgument};
    auto split = split_regions(seg->segments, frame.depth, p.cluster);
    if (!split) return split.error();
    im.segments = std::move(split).value();
    if (auto fit = support_plane(frame.depth, cam, p))
      im.plane = fit->plane, im.plane_source = "observed", im.plane_inliers = fit->inliers.size();
    return {};
  }
  im.method = "plane";
  auto fit = support_plane(frame.depth, cam, p);
  if (!fit)
    return Error{"no support plane in the depth image (RANSAC found no plane with " +
                     std::to_string(p.plane.min_inliers) + " inliers)",
                 ErrorCode::InvalidArgument};
  im.plane = fit->plane, im.plane_source = "observed", im.plane_inliers = fit->inliers.size();
  auto above = match::segment_above_plane(frame.depth, cam, fit->plane, p.above);
  if (!above) return above.error();
  auto segs = cluster_segments(above->points, above->pixels, cam.width, p.cluster);
  if (!segs) return segs.error();
  im.segments = std::move(segs).value();
  return {};
}

/// Explaining away: the points of each segment that no accepted object explains (none of the object's model
/// sample points within explain_distance_m), clustered again; clusters of at least min_segment_points become new
/// segments (appended, with their centroids), each remembering the segment it came from.
Status add_unexplained_segments(RecognizedImage& im, const std::vector<HypothesisResult>& results,
                                const std::map<int, MatchModel>& models, int width, const RecognizeParams& p) {
  std::vector<std::vector<const HypothesisResult*>> accepted(im.segments.size());
  for (const HypothesisResult& r : results)
    if (r.verdict.accepted) accepted[im.candidates[r.index].segment].push_back(&r);
  const float max_d2 = static_cast<float>(p.explain_distance_m * p.explain_distance_m);
  const size_t n_segments = im.segments.size();
  im.explained.resize(n_segments, false);
  for (size_t s = 0; s < n_segments; ++s) {
    if (accepted[s].empty() || im.explained[s]) continue;
    im.explained[s] = true;  // once: its rest, if any, is in the new segments
    const match::Segment& seg = im.segments[s];
    std::vector<Eigen::Vector3f> rest;
    std::vector<int> rest_pixels;
    for (size_t i = 0; i < seg.points.size(); ++i) {
      bool explained = false;
      for (const HypothesisResult* r : accepted[s]) {
        const match::CandidateModel& m = models.at(r->hypothesis.model_id).dense;
        const Eigen::Vector3f q = (r->hypothesis.T_cam_model.inverse() * seg.points[i].cast<double>()).cast<float>();
        size_t j;
        float d2;
        if (m.target.nearest(q, j, d2) && d2 <= max_d2) {
          explained = true;
          break;
        }
      }
      if (!explained) rest.push_back(seg.points[i]), rest_pixels.push_back(seg.pixels[i]);
    }
    if (rest.size() < p.min_segment_points) continue;
    auto parts = cluster_segments(rest, rest_pixels, width, p.cluster);
    if (!parts) return parts.error();
    for (match::Segment& part : *parts) {
      if (part.points.size() < p.min_segment_points) continue;
      im.centroids.push_back(centroid_of(part.points));
      im.parents.resize(im.segments.size(), -1);
      im.parents.push_back(static_cast<int>(s));
      im.segments.push_back(std::move(part));
    }
  }
  im.parents.resize(im.segments.size(), -1);
  im.explained.resize(im.segments.size(), false);
  return {};
}

Result<std::unique_ptr<RecognitionModels>> prepare_recognition_models(std::map<int, Model> models,
                                                                      const RecognizeParams& p) {
  auto out = std::make_unique<RecognitionModels>();
  out->models = std::move(models);
  std::vector<Model> verified;  // as the verifier sees them (automatic correlation sites)
  for (const auto& [id, m] : out->models) verified.push_back(m);
  if (auto n = prepare_models_for_verification(verified); !n) return n.error();
  for (const Model& m : verified)
    if (Status s = out->library.add(m); !s) {
      out->problems[m.id] = s.message();
      out->models.erase(m.id);
    }
  out->library.prepare_solids();  // model preparation, not the first frame's verification
  std::vector<const Model*> list;
  for (const auto& [id, m] : out->models) list.push_back(&m);
  out->match = prepare_match_models(list, p, &out->problems);
  return out;
}

namespace {

/// The scene search's record of one round, hypotheses named by their candidate id.
SceneRecord scene_record(const SceneVerification& sv, size_t n) {
  SceneRecord scene;
  scene.score = sv.search.score;
  scene.terms = sv.search.terms;
  for (size_t i = 0; i < n; ++i)
    if (sv.search.in[i]) scene.members.push_back(static_cast<int>(i));
  scene.groups = sv.problem.groups;
  scene.collisions = sv.problem.collisions;
  scene.group_stats = sv.search.groups;
  scene.evaluations = sv.search.evaluations;
  scene.search_s = sv.search.seconds;
  scene.support = sv.problem.support;
  return scene;
}

}  // namespace

Status recognize_image(RecognizedImage& im, const RecognizeInput& in, Engine& engine,
                       const RenderModelLibrary& library, std::map<int, MatchModel>& models,
                       const RecognizeSettings& settings) {
  const auto t_image = Clock::now();
  const RecognizeParams& params = settings.recognize;
  if (!in.frame) return Error{"recognize_image: no frame", ErrorCode::Internal};
  if (Status s = settings.validate(); !s) return s;
  for (int id : in.model_ids)
    if (!models.count(id)) return Error{"unknown model obj_id " + std::to_string(id), ErrorCode::NotFound};
  const Frame& frame = *in.frame;

  // 1. Segments.
  const auto t_seg = Clock::now();
  if (Status s = segment_image(im, in, *engine.renderer, params); !s) {
    im.segments.clear();
    return s;
  }
  for (const match::Segment& s : im.segments) im.centroids.push_back(centroid_of(s.points));
  im.segment_s = seconds_since(t_seg);

  // 2. Candidates.
  const auto t_cand = Clock::now();
  generate_candidates(im, models, params, 0, in.model_ids);
  im.candidates_s = seconds_since(t_cand);

  // 3. The scene search over all of them; then what the accepted objects leave of their segments (touching
  // objects that clustered into one segment) becomes new segments with their own candidates, and the search
  // runs again over everything, up to explain_rounds times.
  const auto t_verify = Clock::now();
  std::vector<Hypothesis>& hyps = im.hypotheses;
  std::vector<HypothesisResult>& results = im.results;
  ImageRecord& rec = im.verification;
  rec.scene_id = im.scene_id, rec.im_id = im.im_id;
  rec.scene = SceneRecord{};
  double more_candidates_s = 0;  // candidates of the later rounds: counted in candidates_s, not verify_s
  struct KeepRenders {           // the rounds verify the earlier candidates again, on the same frame
    EvidenceBackend& b;
    explicit KeepRenders(EvidenceBackend& backend) : b(backend) { b.keep_renders(true); }
    ~KeepRenders() { b.keep_renders(false); }
  } keep(*engine.backend);
  RejectionMemo rejected;  // the rounds' full-resolution rejections are not measured again
  for (int round = 0;; ++round) {
    hyps.clear();
    for (const CandidateRecord& r : im.candidates) hyps.push_back({r.c.model_id, r.c.T_cam_model, r.c.fitness});
    SceneParams sp = settings.scene;
    if (im.plane) {
      sp.support = Plane{im.plane->normal, im.plane->d};
      sp.clutter_weight = params.clutter_weight;
    }
    im.clutter_weight = sp.clutter_weight;
    if (hyps.empty()) break;
    auto sv = verify_scene(*engine.backend, library, frame, hyps, settings.verify, sp, settings.search, &rejected);
    if (!sv) return Error{"verification: " + sv.message(), sv.error().code};
    rec.scene = scene_record(*sv, hyps.size());
    results = std::move(sv->results);
    if (round >= params.explain_rounds) break;
    const size_t first_new = im.segments.size();
    if (Status st = add_unexplained_segments(im, results, models, frame.camera.width, params); !st) {
      im.warnings.push_back("explaining away: " + st.message());
      break;
    }
    if (im.segments.size() == first_new) break;
    const auto t_more = Clock::now();
    generate_candidates(im, models, params, first_new, in.model_ids);
    more_candidates_s += seconds_since(t_more);
    im.candidates_s += seconds_since(t_more);
  }
  im.verify_s = rec.verify_s = seconds_since(t_verify) - more_candidates_s;
  im.time_s = rec.time_s = im.load_s + seconds_since(t_image);
  rec.load_s = im.load_s;
  rec.verified = true;
  im.done = true;
  rec.hypotheses.resize(hyps.size());
  for (size_t i = 0; i < hyps.size(); ++i) {
    rec.hypotheses[i].line = static_cast<int>(i);
    rec.hypotheses[i].hypothesis = hyps[i];
    if (const RenderModel* m = library.find(hyps[i].model_id))
      for (const CorrelationSite& site : m->sites) rec.hypotheses[i].site_names.push_back(site.name);
    rec.hypotheses[i].scene_search = true;
  }
  for (const HypothesisResult& r : results) {
    HypothesisRecord& h = rec.hypotheses[r.index];
    h.result = r;
    h.collides_with_lines = r.collides_with;
    if (!r.verdict.accepted) continue;
    CandidateRecord& c = im.candidates[r.index];
    c.accepted = true;
    const double stride = settings.verify.pixel_stride;
    const double measured = static_cast<double>(r.evidence.measured_px()) * stride * stride;
    c.score = measured > 0 ? std::clamp(r.marginal / measured, 0.0, 1.0) : 0.0;
    BopResultRow row;
    row.scene_id = im.scene_id, row.im_id = im.im_id, row.time = im.time_s;
    row.hypothesis = r.hypothesis;
    row.hypothesis.prior_score = c.score;
    im.rows.push_back(row);
  }
  return {};
}

Status RecognizeParams::validate() const {
  auto sub = [](const char* name, Status s) -> Status {
    if (s) return s;
    return Error{std::string(name) + ": " + s.message(), ErrorCode::InvalidArgument};
  };
  auto positive = [](const char* name, double v) -> Status {
    if (std::isfinite(v) && v > 0) return {};
    return Error{std::string(name) + ": must be finite and > 0, got " + std::to_string(v), ErrorCode::InvalidArgument};
  };
  auto fraction = [](const char* name, double v) -> Status {
    if (v >= 0 && v <= 1) return {};
    return Error{std::string(name) + ": must be in [0, 1], got " + std::to_string(v), ErrorCode::InvalidArgument};
  };
  auto at_least = [](const char* name, double v, double lo) -> Status {
    if (v >= lo) return {};
    return Error{std::string(name) + ": must be >= " + std::to_string(static_cast<long long>(lo)) + ", got " +
                     std::to_string(v),
                 ErrorCode::InvalidArgument};
  };
  for (Status s : {sub("change", change.validate()), sub("world", world.validate()), sub("plane", plane.validate()),
                   at_least("plane_stride_px", plane_stride_px, 1), sub("above", above.validate()),
                   sub("cluster", cluster.validate()), positive("max_extent_slack_m", max_extent_slack_m + 1e-300),
                   fraction("min_extent_fraction", min_extent_fraction), sub("candidate_model", candidate_model.validate()),
                   positive("polish_voxel_m", polish_voxel_m), positive("polish_segment_voxel_m", polish_segment_voxel_m),
                   at_least("polish_extra", polish_extra, 0), at_least("threads", threads, 0),
                   at_least("explain_rounds", explain_rounds, 0), positive("explain_distance_m", explain_distance_m),
                   fraction("twins_above_score", twins_above_score), fraction("ppf_below_score", ppf_below_score),
                   at_least("clutter_weight", clutter_weight, 0), sub("candidates", candidates.validate()),
                   sub("ppf", ppf.validate()), sub("polish", polish.validate())})
    if (!s) return s;
  if (!std::isfinite(clutter_weight))
    return Error{"clutter_weight: must be finite, got " + std::to_string(clutter_weight), ErrorCode::InvalidArgument};
  return {};
}

Status RecognizeSettings::validate() const {
  auto sub = [](const char* name, Status s) -> Status {
    if (s) return s;
    return Error{std::string(name) + ": " + s.message(), ErrorCode::InvalidArgument};
  };
  for (Status s : {sub("recognize", recognize.validate()), sub("verify", verify.validate()),
                   sub("scene", scene.validate()), sub("search", search.validate())})
    if (!s) return s;
  return {};
}

}  // namespace hvs::pipeline
