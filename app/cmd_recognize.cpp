// `hvs recognize`: object recognition without input hypotheses. For every image of a BOP dataset: segments (change
// detection against a "before" frame, else a known world rendered at the camera pose, else what stands on the
// dominant support plane), candidates for every (segment, model) by multi-start ICP (point-pair features where
// ICP does not converge), and the scene search of verify_scene over all of them. Writes the members of the best
// scene as a BOP results CSV, a report.json with every stage, and optionally overlay pictures.
#include <Eigen/Geometry>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <mutex>
#include <memory>
#include <optional>
#include <set>
#include <sstream>
#include <thread>
#include <functional>
#include <numeric>

#include "app/commands.hpp"
#include "app/dataset_models.hpp"
#include "app/engine.hpp"
#include "app/scene_export.hpp"
#include "core/glb_writer.hpp"
#include "app/overlays.hpp"
#include "app/progress.hpp"
#include "app/verify_report.hpp"
#include "match/candidates.hpp"
#include "match/change_detection.hpp"
#include "match/cluster.hpp"
#include "match/plane.hpp"
#include "match/polish.hpp"
#include "match/ppf.hpp"
#include "match/world_segmentation.hpp"
#include "verify/sites.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace hvs::app {
namespace {

constexpr int kWorldModelId = 1 << 30;  // the known world in the render library; never a BOP obj_id

/// Every number of the pipeline (the report lists them).
struct RecognizeParams {
  match::ChangeParams change;
  match::WorldDepthParams world;
  match::PlaneParams plane = [] {
    match::PlaneParams p;
    p.distance_threshold_m = 0.01;
    return p;
  }();
  int plane_stride_px = 2;            ///< the plane is fitted on every n-th pixel in u and v
  match::AboveParams above{0.008, 0.35};  ///< plane path: points 8 mm to 35 cm above the plane
  match::ClusterParams cluster = [] {
    match::ClusterParams c;
    c.tolerance_m = 0.01;
    c.min_points = 150;
    return c;
  }();
  size_t min_segment_points = 150;    ///< smaller segments get no candidates
  double max_extent_slack_m = 0.01;   ///< a segment reaching farther than diameter + this from its centroid is
                                      ///< not one instance of the model
  double min_extent_fraction = 0.15;  ///< ... nor one that reaches less than this x diameter
  match::CandidateModelParams candidate_model;  ///< the generators' model sample (4 mm)
  double polish_voxel_m = 0.0025;               ///< the polish's denser one: 4 mm leaves a millimetre of bias
  double polish_segment_voxel_m = 0.0025;       ///< the segment sample the polish pairs with [m]
  int polish_extra = 2;                         ///< candidates polished per pair: top_k + this
  int threads = 0;                              ///< (segment, model) pairs in parallel; 0: one per core
  int explain_rounds = 2;                       ///< times the unexplained rest of segments is tried again
  double explain_distance_m = 0.01;             ///< a point within this of an accepted object is explained [m]
  double twins_above_score = 0.8;              ///< candidates with fitness x coverage above this get their
                                                ///< symmetric twins (match::symmetric_twins)
  double ppf_below_score = 0.7;                 ///< point-pair features run on a segment where no model's best
                                                ///< ICP candidate has fitness x model coverage above this
  match::CandidateParams candidates = [] {
    match::CandidateParams c;
    c.refine_best = 6;  // a box seen from above fits equally well turned by 180 degrees: keep both and more
    c.top_k = 4;
    return c;
  }();
  match::PpfParams ppf;
  match::PolishParams polish;
};

struct CandidateRecord {
  int id = 0;       ///< index in the image's candidates = `line` of its verification entry
  int segment = 0;
  match::Candidate c;
  bool accepted = false;
  double score = 0;  ///< results.csv score (share of its measured pixels it alone explains), members only
};

struct SkippedPair {
  int segment = 0, obj_id = 0;
  std::string reason;
};

struct RecognizedImage {
  int scene_id = 0, im_id = 0;
  bool done = false;
  std::string error;
  std::string method = "none";  ///< change_detection | world | plane
  std::string source;           ///< the before frame or the world file used
  std::optional<match::Plane> plane;
  std::string plane_source;     ///< before | observed
  size_t plane_inliers = 0;
  std::vector<match::Segment> segments;
  std::vector<Eigen::Vector3d> centroids;
  std::vector<int> parents;  ///< per segment: the segment it was left over from when explaining away, else -1
  std::vector<bool> explained;  ///< per segment: its unexplained rest has been made into new segments
  std::vector<CandidateRecord> candidates;
  std::vector<SkippedPair> skipped;
  std::vector<std::string> warnings;  ///< per (segment, model) generator failures
  ImageRecord verification;           ///< the verify_scene results, `line` = candidate id
  double load_s = 0, segment_s = 0, candidates_s = 0, verify_s = 0, overlay_s = 0, time_s = -1;
  std::vector<std::string> outputs;
};

/// "1,3,4" -> {1, 3, 4}.
Result<std::set<int>> parse_ids(const std::string& s) {
  std::set<int> ids;
  std::stringstream in(s);
  std::string item;
  while (std::getline(in, item, ',')) {
    char* end = nullptr;
    const long v = std::strtol(item.c_str(), &end, 10);
    if (item.empty() || *end != '\0' || v < 0 || v > 999999)
      return Error{"--models: expected obj_ids separated by commas (got '" + s + "')"};
    ids.insert(static_cast<int>(v));
  }
  if (ids.empty()) return Error{"--models: no obj_id given"};
  return ids;
}

Eigen::Vector3d centroid_of(const std::vector<Eigen::Vector3f>& pts) {
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& p : pts) c += p.cast<double>();
  return pts.empty() ? c : Eigen::Vector3d(c / static_cast<double>(pts.size()));
}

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

struct WorldInput {
  std::string path;
  bool loaded = false;
};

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

/// A model prepared for the generators; its PPF table is built on first use (under `ppf_mutex`).
struct MatchModel {
  const Model* model = nullptr;
  match::CandidateModel icp;
  match::CandidateModel dense;  ///< the same model sampled more densely, for the polish
  std::optional<match::PpfModel> ppf;
  std::string ppf_error;  ///< why there is no PPF table
  bool ppf_tried = false;
};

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

/// The rest of one (segment, model) pair after its multi-start ICP: point-pair features when `with_ppf` (no
/// model's ICP fitted the segment well), then the best few polished (match/polish.hpp) on the segment's polish
/// sample, and the symmetric twins of those that fit.
void finish_pair(std::vector<match::Candidate>& found, const match::Segment& segment, const match::IcpTarget& polish_points,
                 bool with_ppf, MatchModel& m, const RecognizeParams& p, std::mutex& ppf_mutex, const std::string& what,
                 std::vector<std::string>& warnings) {
  if (with_ppf) {
    std::string why;
    if (const match::PpfModel* table = ppf_table(m, p.ppf, ppf_mutex, why)) {
      auto more = match::ppf_candidates(segment.points, *table, m.icp, p.candidates);
      if (more) found.insert(found.end(), more->begin(), more->end());
      else warnings.push_back(what + ": PPF: " + more.message());
    } else {
      warnings.push_back(what + ": no PPF table: " + why);
    }
  }
  // Only the best few are worth polishing; poses that end up within the generators' duplicate distance of a
  // better one count once.
  best_unique(found, p.candidates, static_cast<size_t>(p.candidates.top_k + p.polish_extra));
  match::PolishParams pp = p.polish;
  pp.score_distance_m = p.candidates.fine_max_correspondence_m;
  for (match::Candidate& k : found) k = match::polish_candidate(polish_points, m.dense, k, pp);
  best_unique(found, p.candidates, static_cast<size_t>(p.candidates.top_k));
  // A box fits as well turned half round: for candidates that fit, their twins under the model's shape
  // symmetries join them, and colour and correlation sites choose in the verification.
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

/// Step 2: candidates for every (segment, model) that fits, on `threads` threads (0: one per core); the pairs'
/// candidates are appended in (segment, model) order whatever the threads do.
void generate_candidates(RecognizedImage& im, std::map<int, MatchModel>& models, const RecognizeParams& p,
                         size_t first_segment = 0) {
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
    if (t) t = t->with_lookup(0.002, std::max(p.polish.max_pair_m, p.candidates.fine_max_correspondence_m));
    if (t) polish_points[s] = std::move(t).value();
  };
  std::mutex ppf_mutex;
  std::atomic<size_t> next{0};
  auto work = [&] {
    for (size_t k = next++; k < polish_points.size(); k = next++) polish_sample(k);
  };
  auto what = [&](const Pair& pr) {
    return "segment " + std::to_string(pr.segment) + ", obj_id " + std::to_string(pr.model->icp.model_id);
  };
  auto icp_work = [&] {
    for (size_t k = next++; k < pairs.size(); k = next++) {
      Pair& pr = pairs[k];
      auto icp = match::icp_candidates(im.segments[pr.segment].points, pr.model->icp, im.plane, p.candidates);
      if (icp) pr.found = std::move(icp).value();
      else pr.warnings.push_back(what(pr) + ": ICP: " + icp.message());
    }
  };
  // Point-pair features for the segments that no model's ICP starts fitted well.
  std::vector<double> segment_best(im.segments.size(), 0.0);
  auto finish_work = [&] {
    for (size_t k = next++; k < pairs.size(); k = next++) {
      Pair& pr = pairs[k];
      if (!polish_points[pr.segment]) {
        pr.warnings.push_back(what(pr) + ": the segment has too few points for its polish sample");
        pr.found.clear();
        continue;
      }
      finish_pair(pr.found, im.segments[pr.segment], *polish_points[pr.segment],
                  segment_best[pr.segment] < p.ppf_below_score, *pr.model, p, ppf_mutex, what(pr), pr.warnings);
    }
  };
  const unsigned cores = std::max(1u, std::thread::hardware_concurrency());
  const size_t n_threads = std::max<size_t>(1, p.threads > 0 ? static_cast<size_t>(p.threads) : cores);
  auto run = [&](const std::function<void()>& f) {
    next = 0;
    std::vector<std::thread> threads;
    for (size_t t = 1; t < n_threads; ++t) threads.emplace_back(f);
    f();
    for (std::thread& t : threads) t.join();
  };
  run(work);
  run(icp_work);
  for (const Pair& pr : pairs) segment_best[pr.segment] = std::max(segment_best[pr.segment], best_fit(pr.found));
  run(finish_work);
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

const char* generator_name(match::Generator g) {
  return g == match::Generator::PointPairFeatures ? "ppf" : "icp";
}

json rect_json(const match::PixelRect& r) {
  return {{"u0", r.u0}, {"v0", r.v0}, {"width", r.width}, {"height", r.height}};
}

json num(double x) { return std::isfinite(x) ? json(x) : json(nullptr); }

json image_report(const RecognizedImage& im) {
  json j = {{"scene_id", im.scene_id}, {"im_id", im.im_id}, {"status", im.done ? "recognized" : "failed"}};
  if (!im.error.empty()) j["error"] = im.error;
  json seg = {{"method", im.method}};
  if (!im.source.empty()) seg["source"] = im.source;
  if (im.plane)
    seg["support_plane"] = {{"normal", {im.plane->normal.x(), im.plane->normal.y(), im.plane->normal.z()}},
                            {"d_m", im.plane->d},
                            {"fitted_on", im.plane_source},
                            {"inliers", im.plane_inliers}};
  else
    seg["support_plane"] = nullptr;
  j["segmentation"] = seg;
  json segments = json::array();
  for (size_t s = 0; s < im.segments.size(); ++s) {
    const match::Segment& g = im.segments[s];
    const Eigen::Vector3d& c = im.centroids[s];
    segments.push_back({{"id", s},
                        {"pixels", g.pixels.size()},
                        {"points", g.points.size()},
                        {"rect", rect_json(g.rect)},
                        {"centroid_mm", {1e3 * c.x(), 1e3 * c.y(), 1e3 * c.z()}},
                        {"left_over_from", s < im.parents.size() && im.parents[s] >= 0 ? json(im.parents[s]) : json(nullptr)}});
  }
  j["segments"] = segments;
  json cands = json::array();
  for (const CandidateRecord& r : im.candidates) {
    json c = {{"id", r.id},
              {"segment", r.segment},
              {"obj_id", r.c.model_id},
              {"generator", generator_name(r.c.generator)},
              {"fitness", num(r.c.fitness)},
              {"rmse_mm", num(1e3 * r.c.inlier_rmse)},
              {"model_coverage", num(r.c.model_coverage)},
              {"iterations", r.c.iterations},
              {"converged", r.c.converged},
              {"accepted", r.accepted}};
    c.update(pose_json(r.c.T_cam_model));
    cands.push_back(c);
  }
  j["candidates"] = cands;
  json skipped = json::array();
  for (const SkippedPair& k : im.skipped)
    skipped.push_back({{"segment", k.segment}, {"obj_id", k.obj_id}, {"reason", k.reason}});
  j["skipped_pairs"] = skipped;
  j["warnings"] = im.warnings;
  json objects = json::array();
  for (const CandidateRecord& r : im.candidates)
    if (r.accepted) {
      json o = {{"candidate", r.id}, {"segment", r.segment}, {"obj_id", r.c.model_id}, {"score", num(r.score)}};
      o.update(pose_json(r.c.T_cam_model));
      objects.push_back(o);
    }
  j["objects"] = objects;
  if (im.verification.scene)
    j["scene"] = {{"score", num(im.verification.scene->score)}, {"members", im.verification.scene->members}};
  if (im.done) j["verification"] = image_json(im.verification);
  j["time_s"] = num(im.time_s);
  j["timing"] = {{"load_s", num(im.load_s)},     {"segment_s", num(im.segment_s)},
                 {"candidates_s", num(im.candidates_s)}, {"verify_s", num(im.verify_s)},
                 {"overlay_s", num(im.overlay_s)}};
  if (!im.outputs.empty()) j["outputs"] = im.outputs;
  return j;
}

json params_report(const RecognizeParams& p) {
  const auto& c = p.candidates;
  return {{"change_detection",
           {{"abs_threshold_m", p.change.abs_threshold_m},
            {"rel_threshold_per_m", p.change.rel_threshold_per_m},
            {"min_changed_neighbours", p.change.min_changed_neighbours},
            {"window_px", p.change.window_px},
            {"opening_radius_px", p.change.opening_radius_px},
            {"min_segment_px", p.change.min_segment_px}}},
          {"world",
           {{"abs_threshold_m", p.world.abs_threshold_m},
            {"rel_threshold_per_m", p.world.rel_threshold_per_m},
            {"opening_radius_px", p.world.opening_radius_px},
            {"min_segment_px", p.world.min_segment_px}}},
          {"plane",
           {{"distance_threshold_m", p.plane.distance_threshold_m},
            {"max_iterations", p.plane.max_iterations},
            {"min_inliers", p.plane.min_inliers},
            {"stride_px", p.plane_stride_px},
            {"min_height_m", p.above.min_height_m},
            {"max_height_m", p.above.max_height_m}}},
          {"cluster", {{"tolerance_m", p.cluster.tolerance_m}, {"min_points", p.cluster.min_points}}},
          {"min_segment_points", p.min_segment_points},
          {"max_extent_slack_m", p.max_extent_slack_m},
          {"min_extent_fraction", p.min_extent_fraction},
          {"polish",
           {{"model_voxel_m", p.polish_voxel_m},
            {"segment_voxel_m", p.polish_segment_voxel_m},
            {"candidates_polished_per_pair", c.top_k + p.polish_extra},
            {"max_pair_m", p.polish.max_pair_m},
            {"max_iterations", p.polish.max_iterations},
            {"min_view_cos", p.polish.min_view_cos},
            {"max_move_m", p.polish.max_move_m}}},
          {"candidates",
           {{"model_voxel_m", p.candidate_model.voxel_m},
            {"rotations_about_normal", c.rotations_about_normal},
            {"coarse_iterations", c.coarse_iterations},
            {"refine_best", c.refine_best},
            {"top_k", c.top_k},
            {"coarse_max_correspondence_m", c.coarse_max_correspondence_m},
            {"fine_max_correspondence_m", c.fine_max_correspondence_m},
            {"fine_max_iterations", c.fine_max_iterations},
            {"segment_voxel_m", c.segment_voxel_m},
            {"coarse_segment_voxel_m", c.coarse_segment_voxel_m},
            {"fine_rotation_epsilon_rad", c.fine_rotation_epsilon_rad},
            {"fine_translation_epsilon_m", c.fine_translation_epsilon_m}}},
          {"ppf_below_score", p.ppf_below_score},
          {"explain_rounds", p.explain_rounds},
          {"explain_distance_m", p.explain_distance_m},
          {"twins_above_score", p.twins_above_score},
          {"threads", p.threads}};
}

/// The overlay: segments tinted, accepted objects outlined with their score and sites.
Result<std::string> write_recognize_overlay(Renderer& renderer, const std::string& dir, const RecognizedImage& im,
                                            const Frame& frame, const std::vector<Hypothesis>& hyps,
                                            const std::vector<HypothesisResult>& results, double min_site_ncc) {
  std::vector<Hypothesis> accepted;
  std::vector<const HypothesisResult*> shown;
  for (const HypothesisResult& r : results)
    if (r.verdict.accepted) accepted.push_back(hyps[r.index]), shown.push_back(&r);
  std::vector<TileRender> tiles;
  if (!accepted.empty()) {
    auto t = renderer.render_tiles(frame.camera, accepted);
    if (!t) return t.error();
    tiles = std::move(t).value();
  }
  std::vector<OverlayItem> items;
  for (size_t i = 0; i < shown.size(); ++i)
    items.push_back({&tiles[i], shown[i]->hypothesis.model_id, im.candidates[shown[i]->index].score, true, "",
                     shown[i]->evidence.sites});
  std::vector<std::vector<int>> segs;
  for (const match::Segment& s : im.segments) segs.push_back(s.pixels);
  const std::string path = (fs::path(dir) / (image_stem(im.scene_id, im.im_id) + "_overlay.png")).string();
  if (Status s = write_overlay(path, frame, items, min_site_ncc, segs); !s) return s.error();
  return path;
}

void print_image(const RecognizedImage& im, const std::vector<HypothesisResult>& results) {
  int n = 0;
  for (const CandidateRecord& r : im.candidates) n += r.accepted;
  std::printf("scene %d image %d: %s, %zu segment(s), %zu candidate(s), %d object(s) recognized, %.2f s "
              "(segmentation %.2f, candidates %.2f, verification %.2f)\n",
              im.scene_id, im.im_id, im.method.c_str(), im.segments.size(), im.candidates.size(), n, im.time_s,
              im.segment_s, im.candidates_s, im.verify_s);
  std::printf("  %7s %7s %6s %5s  %-9s %7s %7s  %s\n", "segment", "pixels", "obj_id", "score", "generator", "fitness",
              "rmse_mm", "t_mm");
  for (const HypothesisResult& r : results) {
    if (!r.verdict.accepted) continue;
    const CandidateRecord& c = im.candidates[r.index];
    const Eigen::Vector3d t = 1e3 * c.c.T_cam_model.t;
    std::printf("  %7d %7zu %6d %5.2f  %-9s %7.3f %7.2f  %.1f %.1f %.1f\n", c.segment,
                im.segments[c.segment].pixels.size(), c.c.model_id, c.score, generator_name(c.c.generator),
                c.c.fitness, 1e3 * c.c.inlier_rmse, t.x(), t.y(), t.z());
  }
  std::fflush(stdout);
}

}  // namespace

int run_recognize(const RecognizeCommandArgs& args) {
  const auto t_start = Clock::now();
  const RecognizeParams params;
  std::vector<RecognizedImage> images;
  json errors = json::array();
  int failures = 0;
  double models_s = 0;
  std::string device = args.backend == "cpu" ? "cpu" : "";
  VerifyParams vparams;
  SceneParams scene_params;
  SearchParams search_params;
  auto problem = [&](ReportError e) {
    std::fprintf(stderr, "hvs recognize: %s\n", e.message.c_str());
    errors.push_back(error_json(e));
    ++failures;
  };
  auto finish = [&](int done) {
    if (!args.report.empty()) {
      json ims = json::array();
      int n_done = 0;
      size_t segs = 0, cands = 0, objects = 0;
      for (const RecognizedImage& im : images) {
        ims.push_back(image_report(im));
        n_done += im.done;
        segs += im.segments.size(), cands += im.candidates.size();
        for (const CandidateRecord& r : im.candidates) objects += r.accepted;
      }
      const json doc = {{"hvs_report_version", 1},
                        {"command", "recognize"},
                        {"dataset", args.dataset},
                        {"world", args.world.empty() ? json(nullptr) : json(args.world)},
                        {"before", args.before.empty() ? json(nullptr) : json(args.before)},
                        {"results_csv", args.out},
                        {"backend", args.backend},
                        {"device", device},
                        {"recognize_params", params_report(params)},
                        {"params", verify_params_json(vparams)},
                        {"search", search_name(search_params.method)},
                        {"scene_params", scene_params_json(scene_params, search_params)},
                        {"summary",
                         {{"images", images.size()},
                          {"images_recognized", n_done},
                          {"images_failed", static_cast<int>(images.size()) - n_done},
                          {"segments", segs},
                          {"candidates", cands},
                          {"objects", objects},
                          {"errors", errors.size()},
                          {"models_s", num(models_s)},
                          {"wall_s", num(seconds_since(t_start))}}},
                        {"images", ims},
                        {"errors", errors}};
      if (Status s = write_json(args.report, doc); !s) {
        std::fprintf(stderr, "hvs recognize: %s\n", s.message().c_str());
        ++failures;
      }
    }
    return failures == 0 && done > 0 ? 0 : (done > 0 ? 1 : 2);
  };

  auto dataset = open_bop_dataset(args.dataset);
  if (!dataset) return problem({args.dataset, 0, -1, -1, dataset.message()}), finish(0);
  for (const std::string& dir : {fs::path(args.out).parent_path().string(), args.overlays, args.export_glb,
                                 args.report.empty() ? std::string() : fs::path(args.report).parent_path().string()}) {
    std::error_code ec;
    if (!dir.empty()) fs::create_directories(dir, ec);
    if (ec) return problem({dir, 0, -1, -1, "cannot create " + dir + ": " + ec.message()}), finish(0);
  }

  // The images: every scene folder with a scene_camera.json, every im_id in it.
  std::map<std::pair<int, int>, BopCameraEntry> cameras;
  {
    std::vector<int> scenes = dataset->scene_ids();
    if (args.scene >= 0) {
      if (std::find(scenes.begin(), scenes.end(), args.scene) == scenes.end())
        return problem({dataset->scene_dir(args.scene), 0, args.scene, -1,
                        dataset->scene_dir(args.scene) + ": no such scene folder"}),
               finish(0);
      scenes = {args.scene};
    }
    for (int scene : scenes) {
      const std::string path = dataset->scene_dir(scene) + "/scene_camera.json";
      if (!fs::exists(path)) {
        if (args.scene >= 0) problem({path, 0, scene, -1, path + ": missing"});
        continue;
      }
      auto cams = read_scene_camera(path);
      if (!cams) {
        problem({path, 0, scene, -1, cams.message()});
        continue;
      }
      for (auto& [im, cam] : *cams)
        if (args.im_id < 0 || im == args.im_id) cameras.emplace(std::pair{scene, im}, cam);
    }
  }
  if (cameras.empty()) {
    std::string what = args.dataset + ": no images";
    if (args.scene >= 0) what += " in scene " + std::to_string(args.scene);
    if (args.im_id >= 0) what += " with im_id " + std::to_string(args.im_id);
    problem({args.dataset, 0, args.scene, args.im_id, what});
    (void)write_bop_results(args.out, {});
    return finish(0);
  }
  if (!args.before.empty() && cameras.size() != 1) {
    problem({args.before, 0, -1, -1,
             "--before " + args.before + " is the before frame of one image, but " + std::to_string(cameras.size()) +
                 " images are selected: choose one with --scene and --im-id"});
    (void)write_bop_results(args.out, {});
    return finish(0);
  }

  // Models: all of models/, or the --models ids (unknown ones reported, the others used).
  const auto t_models = Clock::now();
  std::set<int> ids = dataset_model_ids(*dataset);
  if (!args.models.empty()) {
    auto wanted = parse_ids(args.models);
    if (!wanted) return problem({"", 0, -1, -1, wanted.message()}), finish(0);
    std::set<int> keep;
    for (int id : *wanted) {
      if (ids.count(id)) keep.insert(id);
      else {
        char stem[32];
        std::snprintf(stem, sizeof stem, "obj_%06d", id);
        const std::string f = (fs::path(dataset->root) / "models" / stem).string() + ".{ply,glb,gltf}";
        problem({f, 0, -1, -1, "--models: unknown obj_id " + std::to_string(id) + ": no model file " + f});
      }
    }
    ids = keep;
  }
  LoadedModels loaded = load_dataset_models(*dataset, ids);
  for (const auto& [id, why] : loaded.failed) problem({dataset->model_path(id), 0, -1, -1, why});
  std::vector<Model> models;  // as the verifier sees them (automatic correlation sites)
  for (auto& [id, m] : loaded.models) models.push_back(m);
  if (auto n = prepare_models_for_verification(models); !n) return problem({"", 0, -1, -1, n.message()}), finish(0);
  RenderModelLibrary library;
  std::map<int, MatchModel> match_models;
  std::map<int, std::vector<std::string>> site_names;
  for (const Model& m : models) {
    if (Status s = library.add(m); !s) {
      problem({dataset->model_path(m.id), 0, -1, -1, s.message()});
      continue;
    }
    match::CandidateModelParams dense_params = params.candidate_model;
    dense_params.voxel_m = params.polish_voxel_m;
    dense_params.lookup_cell_m = 0.002;
    dense_params.lookup_margin_m = std::max(params.polish.max_pair_m, params.candidates.fine_max_correspondence_m);
    auto cm = match::CandidateModel::create(loaded.models.at(m.id), params.candidate_model);
    auto dense = cm ? match::CandidateModel::create(loaded.models.at(m.id), dense_params) : cm;
    if (!cm || !dense) {
      problem({dataset->model_path(m.id), 0, -1, -1,
               "obj_id " + std::to_string(m.id) + ": " + (cm ? dense.message() : cm.message())});
      continue;
    }
    match_models.emplace(m.id, MatchModel{&loaded.models.at(m.id), std::move(cm).value(), std::move(dense).value(),
                                          std::nullopt, "", false});
    for (const CorrelationSite& s : m.sites) site_names[m.id].push_back(s.name);
  }
  if (match_models.empty()) {
    problem({dataset->root + "/models", 0, -1, -1, dataset->root + "/models: no usable model"});
    (void)write_bop_results(args.out, {});
    return finish(0);
  }

  // The known world, rendered at each camera pose: glTF in the world frame of scene_camera.json's
  // cam_R_w2c / cam_t_w2c when an image has them, else in the camera frame.
  WorldInput world{args.world, false};
  if (!args.world.empty()) {
    ModelLoadOptions o;
    o.id = kWorldModelId;
    auto w = load_model(args.world, o);
    Status added = w ? library.add(*w) : Status(w.error());
    if (!added) problem({args.world, 0, -1, -1, args.world + ": the world cannot be used (" + added.message() +
                                                    "); segmenting by the support plane instead"});
    else world.loaded = true;
  }
  models_s = seconds_since(t_models);

  search_params.method = SearchMethod::Exhaustive;
  auto engine = make_engine(args.backend, args.device, library, vparams);
  if (!engine) return problem({"", 0, -1, -1, engine.message()}), finish(0);
  device = engine->device;
  if (engine->context) std::fprintf(stderr, "hvs recognize: Vulkan device %s\n", engine->device.c_str());

  std::vector<BopResultRow> rows;
  int done = 0;
  Progress progress("recognize", static_cast<long>(cameras.size()), args.progress);
  for (const auto& [key, cam] : cameras) {
    const auto t_image = Clock::now();
    images.emplace_back();
    RecognizedImage& im = images.back();
    im.scene_id = key.first, im.im_id = key.second;
    auto fail = [&](const std::string& file, const std::string& why) {
      im.error = why;
      problem({file, 0, im.scene_id, im.im_id,
               "scene " + std::to_string(im.scene_id) + " image " + std::to_string(im.im_id) + ": " + why});
      progress.tick();
    };
    auto frame = load_bop_frame(*dataset, im.scene_id, im.im_id);
    im.load_s = seconds_since(t_image);
    if (!frame) {
      fail(dataset->scene_dir(im.scene_id), frame.message());
      continue;
    }

    // 1. Segments.
    const auto t_seg = Clock::now();
    char name[32];
    std::snprintf(name, sizeof name, "%06d.png", im.im_id);
    std::string before = args.before;
    if (before.empty()) {
      const fs::path p = fs::path(dataset->scene_dir(im.scene_id)) / "depth_before" / name;
      if (fs::exists(p)) before = p.string();
    } else if (!fs::exists(before)) {
      im.method = "change_detection", im.source = before;
      fail(before, before + ": the before frame does not exist");
      continue;
    }
    if (Status s = segment_image(im, *frame, cam.T_cam_world, before, cam.depth_scale, world, *engine->renderer, params);
        !s) {
      im.segments.clear();
      fail(before.empty() ? (world.loaded ? args.world : dataset->scene_dir(im.scene_id)) : before, s.message());
      continue;
    }
    for (const match::Segment& s : im.segments) im.centroids.push_back(centroid_of(s.points));
    im.segment_s = seconds_since(t_seg);

    // 2. Candidates.
    const auto t_cand = Clock::now();
    generate_candidates(im, match_models, params);
    im.candidates_s = seconds_since(t_cand);

    // 3. The scene search over all of them; then what the accepted objects leave of their segments (touching
    // objects that clustered into one segment) becomes new segments with their own candidates, and the search
    // runs again over everything, up to explain_rounds times.
    const auto t_verify = Clock::now();
    std::vector<Hypothesis> hyps;
    std::vector<HypothesisResult> results;
    ImageRecord& rec = im.verification;
    rec.scene_id = im.scene_id, rec.im_id = im.im_id;
    rec.scene = SceneRecord{};
    bool failed = false;
    double more_candidates_s = 0;  // candidates of the later rounds: counted in candidates_s, not verify_s
    for (int round = 0;; ++round) {
      hyps.clear();
      for (const CandidateRecord& r : im.candidates) hyps.push_back({r.c.model_id, r.c.T_cam_model, r.c.fitness});
      SceneParams sp = scene_params;
      if (im.plane) sp.support = SupportPlane{im.plane->normal, im.plane->d};
      if (hyps.empty()) break;
      auto sv = verify_scene(*engine->backend, library, *frame, hyps, vparams, sp, search_params);
      if (!sv) {
        fail(dataset->scene_dir(im.scene_id), "verification: " + sv.message());
        failed = true;
        break;
      }
      SceneRecord scene;
      scene.score = sv->search.score;
      scene.terms = sv->search.terms;
      for (size_t i = 0; i < hyps.size(); ++i)
        if (sv->search.in[i]) scene.members.push_back(static_cast<int>(i));
      scene.groups = sv->problem.groups;
      for (const Collision& c : sv->problem.collisions) scene.collisions.emplace_back(c.a, c.b);
      scene.group_stats = sv->search.groups;
      scene.evaluations = sv->search.evaluations;
      scene.search_s = sv->search.seconds;
      scene.support = sv->problem.support;
      rec.scene = std::move(scene);
      results = std::move(sv->results);
      if (round >= params.explain_rounds) break;
      const size_t first_new = im.segments.size();
      if (Status st = add_unexplained_segments(im, results, match_models, frame->camera.width, params); !st) {
        im.warnings.push_back("explaining away: " + st.message());
        break;
      }
      if (im.segments.size() == first_new) break;
      const auto t_more = Clock::now();
      generate_candidates(im, match_models, params, first_new);
      more_candidates_s += seconds_since(t_more);
      im.candidates_s += seconds_since(t_more);
    }
    if (failed) continue;
    im.verify_s = rec.verify_s = seconds_since(t_verify) - more_candidates_s;
    im.time_s = rec.time_s = seconds_since(t_image);
    rec.load_s = im.load_s;
    rec.verified = true;
    im.done = true;
    ++done;
    rec.hypotheses.resize(hyps.size());
    for (size_t i = 0; i < hyps.size(); ++i) {
      rec.hypotheses[i].line = static_cast<int>(i);
      rec.hypotheses[i].hypothesis = hyps[i];
      rec.hypotheses[i].site_names = site_names[hyps[i].model_id];
      rec.hypotheses[i].scene_search = true;
    }
    for (const HypothesisResult& r : results) {
      HypothesisRecord& h = rec.hypotheses[r.index];
      h.result = r;
      h.collides_with_lines = r.collides_with;
      if (!r.verdict.accepted) continue;
      CandidateRecord& c = im.candidates[r.index];
      c.accepted = true;
      const double measured = static_cast<double>(r.evidence.measured_px()) * vparams.pixel_stride * vparams.pixel_stride;
      c.score = measured > 0 ? std::clamp(r.marginal / measured, 0.0, 1.0) : 0.0;
      BopResultRow row;
      row.scene_id = im.scene_id, row.im_id = im.im_id, row.time = im.time_s;
      row.hypothesis = r.hypothesis;
      row.hypothesis.prior_score = c.score;
      rows.push_back(row);
    }
    if (!args.export_glb.empty()) {  // the recognised scene as glTF binary (app/scene_export.hpp)
      std::vector<ExportObject> objects;
      for (const HypothesisResult& r : results) {
        auto m = match_models.find(r.hypothesis.model_id);
        if (!r.verdict.accepted || m == match_models.end()) continue;
        const CandidateRecord& c = im.candidates[r.index];
        objects.push_back({m->second.model, r.hypothesis.T_cam_model,
                           "obj_" + std::to_string(r.hypothesis.model_id) + "_candidate_" + std::to_string(r.index),
                           {{"candidate", r.index}, {"obj_id", r.hypothesis.model_id}, {"verdict", "accepted"},
                            {"score", c.score}, {"marginal", r.marginal}, {"segment", c.segment}}});
      }
      nlohmann::json sx = {{"scene_id", im.scene_id}, {"im_id", im.im_id}, {"accepted", objects.size()},
                           {"segments", im.segments.size()}, {"candidates", im.candidates.size()}};
      if (rec.scene) sx["scene_score"] = rec.scene->score;
      const std::string path =
          (fs::path(args.export_glb) / (image_stem(im.scene_id, im.im_id) + "_scene.glb")).string();
      auto bytes = encode_scene_glb(*frame, objects, sx);
      Status w = bytes ? write_file_bytes(path, *bytes) : Status(bytes.error());
      if (w) im.outputs.push_back(path), rec.outputs.push_back(path);
      else problem({path, 0, im.scene_id, im.im_id, "export: " + w.message()});
    }
    if (!args.overlays.empty()) {
      const auto t_overlay = Clock::now();
      auto file = write_recognize_overlay(*engine->renderer, args.overlays, im, *frame, hyps, results,
                                          vparams.min_site_ncc);
      if (file) im.outputs.push_back(*file), rec.outputs.push_back(*file);
      else problem({args.overlays, 0, im.scene_id, im.im_id, "overlay: " + file.message()});
      im.overlay_s = rec.overlay_s = seconds_since(t_overlay);
    }
    progress.tick();
    print_image(im, results);
  }
  progress.finish();
  if (engine->context)
    for (const std::string& m : engine->context->validation_messages())
      problem({"vulkan", 0, -1, -1, "Vulkan validation: " + m});

  if (Status s = write_bop_results(args.out, rows); !s) problem({args.out, 0, -1, -1, s.message()});
  const int code = finish(done);
  std::fprintf(stderr, "hvs recognize: %d of %zu image(s) recognized, %zu object(s), %d problem(s); %s%s%s\n", done,
               images.size(), rows.size(), failures, args.out.c_str(),
               args.report.empty() ? "" : (", " + args.report).c_str(),
               args.overlays.empty() ? "" : (", " + args.overlays + "/").c_str());
  return code;
}

}  // namespace hvs::app
