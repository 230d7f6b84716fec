#include "pipeline/recognize.hpp"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <mutex>
#include <numeric>

#include "core/bop.hpp"
#include "core/parallel.hpp"

namespace hvs::pipeline {

Eigen::Vector3d centroid_of(const std::vector<Eigen::Vector3f>& pts) {
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& p : pts) c += p.cast<double>();
  return pts.empty() ? c : Eigen::Vector3d(c / static_cast<double>(pts.size()));
}

namespace {


double extent_of(const std::vector<Eigen::Vector3f>& pts, const Eigen::Vector3d& c) {
  double e = 0;
  for (const auto& p : pts) e = std::max(e, (p.cast<double>() - c).norm());
  return e;
}

match::PixelRect rect_of(const std::vector<int>& pixels, int width) {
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
std::optional<match::PlaneFit> support_plane(const DepthImage& depth, const Camera& camera, const RecognizeParams& p) {
  auto pts = match::frame_points(depth, camera, p.plane_stride_px);
  if (!pts || pts->points.size() < 3) return std::nullopt;
  auto fit = match::fit_plane_ransac(pts->points, p.plane);
  if (!fit) return std::nullopt;
  return std::move(fit).value();
}

}  // namespace

/// Step 1: the segments of one image, by the first method whose input is there. Errors name the file.
Status segment_image(RecognizedImage& im, const Frame& frame, const std::optional<Pose>& T_cam_world,
                     const std::string& before_path, double depth_scale, const WorldInput& world, Renderer& renderer,
                     const RecognizeParams& p) {
  const Camera& cam = frame.camera;
  if (!before_path.empty()) {
    im.method = "change_detection", im.source = before_path;
    auto before = read_depth_png(before_path, depth_scale);
    if (!before) return Error{before_path + ": " + before.message()};
    if (before->width != cam.width || before->height != cam.height)
      return Error{before_path + ": the before frame is " + std::to_string(before->width) + "x" +
                   std::to_string(before->height) + " but the frame is " + std::to_string(cam.width) + "x" +
                   std::to_string(cam.height)};
    auto changes = match::detect_changes(*before, frame.depth, cam, p.change);
    if (!changes) return Error{before_path + ": change detection: " + changes.message()};
    auto split = split_regions(changes->segments, frame.depth, p.cluster);
    if (!split) return split.error();
    im.segments = std::move(split).value();
    if (auto fit = support_plane(*before, cam, p)) {  // the empty scene shows the support best
      im.plane = fit->plane, im.plane_source = "before", im.plane_inliers = fit->inliers.size();
    }
    return {};
  }
  if (world.loaded) {
    im.method = "world", im.source = world.path;
    const Pose T = T_cam_world ? *T_cam_world : Pose{};
    auto rendered = renderer.render_full(cam, {Hypothesis{kWorldModelId, T, 1.0}});
    if (!rendered) return Error{world.path + ": rendering the world: " + rendered.message()};
    auto seg = match::segment_against_world(frame.depth, rendered->depth, cam, p.world);
    if (!seg) return Error{world.path + ": world segmentation: " + seg.message()};
    auto split = split_regions(seg->segments, frame.depth, p.cluster);
    if (!split) return split.error();
    im.segments = std::move(split).value();
    if (auto fit = support_plane(frame.depth, cam, p))
      im.plane = fit->plane, im.plane_source = "observed", im.plane_inliers = fit->inliers.size();
    return {};
  }
  im.method = "plane";
  auto fit = support_plane(frame.depth, cam, p);
  if (!fit) return Error{"no support plane in the depth image (RANSAC found no plane with " +
                         std::to_string(p.plane.min_inliers) + " inliers)"};
  im.plane = fit->plane, im.plane_source = "observed", im.plane_inliers = fit->inliers.size();
  auto above = match::segment_above_plane(frame.depth, cam, fit->plane, p.above);
  if (!above) return above.error();
  auto segs = cluster_segments(above->points, above->pixels, cam.width, p.cluster);
  if (!segs) return segs.error();
  im.segments = std::move(segs).value();
  return {};
}

namespace {


/// Fitness saturates near 1 once polished: fitness x model coverage first, then RMSE.
bool better(const match::Candidate& a, const match::Candidate& b) {
  const double sa = a.fitness * a.model_coverage, sb = b.fitness * b.model_coverage;
  return std::abs(sa - sb) > 1e-3 ? sa > sb : a.inlier_rmse < b.inlier_rmse;
}

/// Two candidates within the generators' duplicate distance (translation and rotation) count as one pose.
bool same_pose(const match::Candidate& a, const match::Candidate& b, const match::CandidateParams& p) {
  return (a.T_cam_model.t - b.T_cam_model.t).norm() < p.duplicate_translation_m &&
         Eigen::AngleAxisd(a.T_cam_model.R.transpose() * b.T_cam_model.R).angle() < p.duplicate_rotation_rad;
}

/// Best first (`better`), poses within the generators' duplicate distance of a better one dropped, at most `keep`.
void best_unique(std::vector<match::Candidate>& found, const match::CandidateParams& p, size_t keep) {
  std::stable_sort(found.begin(), found.end(), better);
  std::vector<match::Candidate> unique;
  for (const match::Candidate& k : found) {
    if (unique.size() >= keep) break;
    const bool dup =
        std::any_of(unique.begin(), unique.end(), [&](const match::Candidate& u) { return same_pose(u, k, p); });
    if (!dup) unique.push_back(k);
  }
  found = std::move(unique);
}

/// The PPF table of a model, built by the first pair that needs it.
const match::PpfModel* ppf_table(MatchModel& m, const match::PpfParams& params, std::mutex& mutex, std::string& why) {
  std::lock_guard<std::mutex> lock(mutex);
  if (!m.ppf_tried) {
    m.ppf_tried = true;
    auto ppf = match::PpfModel::create(*m.model, params);
    if (ppf) m.ppf = std::move(ppf).value();
    else m.ppf_error = ppf.message();
  }
  why = m.ppf_error;
  return m.ppf ? &*m.ppf : nullptr;
}

/// fitness x model coverage of the best candidate (0 for none).
double best_fit(const std::vector<match::Candidate>& found) {
  return std::accumulate(found.begin(), found.end(), 0.0,
                         [](double b, const match::Candidate& k) { return std::max(b, k.fitness * k.model_coverage); });
}

/// The best few of `found` polished (match/polish.hpp) on the segment's polish sample; poses that end up
/// within the generators' duplicate distance of a better one count once, top_k are kept.
void polish_best(std::vector<match::Candidate>& found, const match::IcpTarget& polish_points, const MatchModel& m,
                 const RecognizeParams& p) {
  best_unique(found, p.candidates, static_cast<size_t>(p.candidates.top_k + p.polish_extra));
  match::PolishParams pp = p.polish;
  pp.score_distance_m = p.candidates.fine_max_correspondence_m;
  for (match::Candidate& k : found) k = match::polish_candidate(polish_points, m.dense, k, pp);
  best_unique(found, p.candidates, static_cast<size_t>(p.candidates.top_k));
}

/// Point-pair feature candidates of the pair, polished, join `found` (polished ICP candidates); top_k kept.
void add_ppf_candidates(std::vector<match::Candidate>& found, const match::Segment& segment,
                        const match::IcpTarget& polish_points, MatchModel& m, const RecognizeParams& p,
                        std::mutex& ppf_mutex, const std::string& what, std::vector<std::string>& warnings) {
  std::string why;
  const match::PpfModel* table = ppf_table(m, p.ppf, ppf_mutex, why);
  if (!table) return warnings.push_back(what + ": no PPF table: " + why);
  auto more = match::ppf_candidates(segment.points, *table, m.icp, p.candidates);
  if (!more) return warnings.push_back(what + ": PPF: " + more.message());
  polish_best(*more, polish_points, m, p);
  found.insert(found.end(), more->begin(), more->end());
  best_unique(found, p.candidates, static_cast<size_t>(p.candidates.top_k));
}

/// A box fits as well turned half round: for candidates that fit, their twins under the model's shape
/// symmetries join them, and colour and correlation sites choose in the verification.
void add_twins(std::vector<match::Candidate>& found, const MatchModel& m, const RecognizeParams& p) {
  const size_t n = found.size();
  for (size_t i = 0; i < n; ++i) {
    if (found[i].fitness * found[i].model_coverage < p.twins_above_score) continue;
    for (const match::Candidate& twin : match::symmetric_twins(found[i], m.icp)) {
      const bool dup = std::any_of(found.begin(), found.end(),
                                   [&](const match::Candidate& u) { return same_pose(u, twin, p.candidates); });
      if (!dup) found.push_back(twin);
    }
  }
}

}  // namespace

void build_ppf_tables(std::map<int, MatchModel>& models, const RecognizeParams& p) {
  std::vector<MatchModel*> todo;
  for (auto& [id, m] : models)
    if (!m.ppf_tried) todo.push_back(&m);
  parallel_for(
      todo.size(),
      [&](size_t k) {
        MatchModel& m = *todo[k];
        auto ppf = match::PpfModel::create(*m.model, p.ppf);
        if (ppf) m.ppf = std::move(ppf).value();
        else m.ppf_error = ppf.message();
        m.ppf_tried = true;
      },
      static_cast<size_t>(std::max(0, p.threads)));
}

/// Step 2: candidates for every (segment, model) that fits, on `threads` threads (0: one per core); the pairs'
/// candidates are appended in (segment, model) order whatever the threads do.
void generate_candidates(RecognizedImage& im, std::map<int, MatchModel>& models, const RecognizeParams& p,
                         size_t first_segment) {
  struct Pair {
    int segment = 0;
    MatchModel* model = nullptr;
    std::vector<match::Candidate> found;
    std::vector<std::string> warnings;
  };
  std::vector<Pair> pairs;
  for (size_t s = first_segment; s < im.segments.size(); ++s) {
    const auto& pts = im.segments[s].points;
    const double extent = extent_of(pts, im.centroids[s]);
    const int seg = static_cast<int>(s);
    for (auto& [id, m] : models) {
      const double d = m.icp.diameter;
      if (pts.size() < p.min_segment_points) {
        im.skipped.push_back({seg, id, "too few points (" + std::to_string(pts.size()) + ")"});
        continue;
      }
      if (extent > d + p.max_extent_slack_m || extent < p.min_extent_fraction * d) {
        char buf[128];
        std::snprintf(buf, sizeof buf, "segment extent %.1f mm does not fit the model diameter %.1f mm", 1e3 * extent,
                      1e3 * d);
        im.skipped.push_back({seg, id, buf});
        continue;
      }
      pairs.push_back({seg, &m, {}, {}});
    }
  }
  // Each segment's polish sample with its lookup table, built once for all its pairs (in parallel, below).
  std::vector<std::optional<match::IcpTarget>> polish_points(im.segments.size());
  auto polish_sample = [&](size_t s) {
    if (s < first_segment) return;
    std::vector<Eigen::Vector3f> pts;
    for (int i : match::voxel_subsample(im.segments[s].points, p.polish_segment_voxel_m))
      pts.push_back(im.segments[s].points[i]);
    std::vector<Eigen::Vector3f> normals(pts.size(), Eigen::Vector3f::UnitZ());  // the polish uses none
    auto t = match::IcpTarget::create(std::move(pts), std::move(normals));
    if (t)
      t = t->with_lookup(0.002, std::max(p.polish.max_pair_m, p.candidates.fine_max_correspondence_m),
                         match::IcpTarget::Fill::OnDemand);  // the polishes visit a small part of it
    if (t) polish_points[s] = std::move(t).value();
  };
  std::mutex ppf_mutex;
  auto what = [&](const Pair& pr) {
    return "segment " + std::to_string(pr.segment) + ", obj_id " + std::to_string(pr.model->icp.model_id);
  };
  const size_t threads = static_cast<size_t>(std::max(0, p.threads));
  parallel_for(polish_points.size(), polish_sample, threads);
  // Each pair's multi-start ICP, then its candidates polished -- largest segments first, as the pairs' costs grow
  // with their segments and the longest should not come last. Then, on the segments that no model fits well
  // even so (best fitness x coverage below ppf_below_score), point-pair features add theirs; then the twins.
  std::vector<size_t> schedule(pairs.size());
  std::iota(schedule.begin(), schedule.end(), size_t{0});
  std::stable_sort(schedule.begin(), schedule.end(), [&](size_t x, size_t y) {
    return im.segments[pairs[x].segment].points.size() > im.segments[pairs[y].segment].points.size();
  });
  parallel_for(
      pairs.size(),
      [&](size_t k) {
        Pair& pr = pairs[schedule[k]];
        auto icp = match::icp_candidates(im.segments[pr.segment].points, pr.model->icp, im.plane, p.candidates);
        if (icp) pr.found = std::move(icp).value();
        else pr.warnings.push_back(what(pr) + ": ICP: " + icp.message());
        if (!polish_points[pr.segment]) {
          pr.warnings.push_back(what(pr) + ": the segment has too few points for its polish sample");
          pr.found.clear();
          return;
        }
        polish_best(pr.found, *polish_points[pr.segment], *pr.model, p);
      },
      threads);
  std::vector<double> segment_best(im.segments.size(), 0.0);
  for (const Pair& pr : pairs) segment_best[pr.segment] = std::max(segment_best[pr.segment], best_fit(pr.found));
  parallel_for(
      pairs.size(),
      [&](size_t k) {
        Pair& pr = pairs[k];
        if (!polish_points[pr.segment]) return;
        if (segment_best[pr.segment] < p.ppf_below_score)
          add_ppf_candidates(pr.found, im.segments[pr.segment], *polish_points[pr.segment], *pr.model, p, ppf_mutex,
                             what(pr), pr.warnings);
        add_twins(pr.found, *pr.model, p);
      },
      threads);
  for (Pair& pr : pairs) {
    for (std::string& w : pr.warnings) im.warnings.push_back(std::move(w));
    for (match::Candidate& k : pr.found) {
      CandidateRecord r;
      r.id = static_cast<int>(im.candidates.size());
      r.segment = pr.segment;
      r.c = k;
      im.candidates.push_back(r);
    }
  }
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

}  // namespace hvs::pipeline
