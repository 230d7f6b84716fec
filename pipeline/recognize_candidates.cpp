// recognize's step 2 (pipeline/recognize.hpp): candidates for every (segment, model) pair that fits -- multi-start
// ICP, the polish, point-pair features on the segments no model fits well, the shape symmetries' twins -- and the
// matching models they need.
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <mutex>
#include <numeric>

#include "core/parallel.hpp"
#include "pipeline/recognize.hpp"

namespace hvs::pipeline {

namespace {

double extent_of(const std::vector<Eigen::Vector3f>& pts, const Eigen::Vector3d& c) {
  double e = 0;
  for (const auto& p : pts) e = std::max(e, (p.cast<double>() - c).norm());
  return e;
}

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

/// The best few of `found` polished (match/polish.hpp) on the segment's polish sample, on up to `threads`
/// threads; poses that end up within the generators' duplicate distance of a better one count once, top_k are kept.
void polish_best(std::vector<match::Candidate>& found, const match::IcpTarget& polish_points, const MatchModel& m,
                 const RecognizeParams& p, size_t threads) {
  best_unique(found, p.candidates, static_cast<size_t>(p.candidates.top_k + p.polish_extra));
  match::PolishParams pp = p.polish;
  pp.score_distance_m = p.candidates.fine_max_correspondence_m;
  parallel_for(
      found.size(), [&](size_t k) { found[k] = match::polish_candidate(polish_points, m.dense, found[k], pp); },
      threads);
  best_unique(found, p.candidates, static_cast<size_t>(p.candidates.top_k));
}

/// Point-pair feature candidates of the pair, polished, join `found` (polished ICP candidates); top_k kept.
void add_ppf_candidates(std::vector<match::Candidate>& found, const match::Segment& segment,
                        const match::IcpTarget& polish_points, MatchModel& m, const RecognizeParams& p,
                        std::mutex& ppf_mutex, const std::string& what, std::vector<std::string>& warnings,
                        size_t threads) {
  std::string why;
  const match::PpfModel* table = ppf_table(m, p.ppf, ppf_mutex, why);
  if (!table) return warnings.push_back(what + ": no PPF table: " + why);
  auto more = match::ppf_candidates(segment.points, *table, m.icp, p.candidates, threads);
  if (!more) return warnings.push_back(what + ": PPF: " + more.message());
  polish_best(*more, polish_points, m, p, threads);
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
                         size_t first_segment, const std::set<int>& only) {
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
      if (!only.empty() && !only.count(id)) continue;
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
  // Fewer pairs than threads (an explaining-away round with one new segment): each pair's own loops share them.
  auto threads_per_pair = [&](size_t n_pairs) {
    return std::max<size_t>(1, worker_count(threads) / std::max<size_t>(1, n_pairs));
  };
  // Each pair's multi-start ICP, then its candidates polished -- largest segments first, as the pairs' costs grow
  // with their segments and the longest should not come last. Then, on the segments that no model fits well
  // even so (best fitness x coverage below ppf_below_score), point-pair features add theirs; then the twins.
  std::vector<size_t> schedule(pairs.size());
  std::iota(schedule.begin(), schedule.end(), size_t{0});
  std::stable_sort(schedule.begin(), schedule.end(), [&](size_t x, size_t y) {
    return im.segments[pairs[x].segment].points.size() > im.segments[pairs[y].segment].points.size();
  });
  const size_t inner = threads_per_pair(pairs.size());
  parallel_for(
      pairs.size(),
      [&](size_t k) {
        Pair& pr = pairs[schedule[k]];
        auto icp =
            match::icp_candidates(im.segments[pr.segment].points, pr.model->icp, im.plane, p.candidates, inner);
        if (icp) pr.found = std::move(icp).value();
        else pr.warnings.push_back(what(pr) + ": ICP: " + icp.message());
        if (!polish_points[pr.segment]) {
          pr.warnings.push_back(what(pr) + ": the segment has too few points for its polish sample");
          pr.found.clear();
          return;
        }
        polish_best(pr.found, *polish_points[pr.segment], *pr.model, p, inner);
      },
      threads);
  std::vector<double> segment_best(im.segments.size(), 0.0);
  for (const Pair& pr : pairs) segment_best[pr.segment] = std::max(segment_best[pr.segment], best_fit(pr.found));
  size_t ppf_pairs = 0;
  for (const Pair& pr : pairs) ppf_pairs += polish_points[pr.segment] && segment_best[pr.segment] < p.ppf_below_score;
  const size_t ppf_inner = threads_per_pair(ppf_pairs);
  parallel_for(
      pairs.size(),
      [&](size_t k) {
        Pair& pr = pairs[k];
        if (!polish_points[pr.segment]) return;
        if (segment_best[pr.segment] < p.ppf_below_score)
          add_ppf_candidates(pr.found, im.segments[pr.segment], *polish_points[pr.segment], *pr.model, p, ppf_mutex,
                             what(pr), pr.warnings, ppf_inner);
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

std::map<int, MatchModel> prepare_match_models(const std::vector<const Model*>& list, const RecognizeParams& p,
                                               std::map<int, std::string>* problems) {
  std::map<int, MatchModel> out;
  std::vector<std::optional<MatchModel>> made(list.size());
  std::vector<std::string> why(list.size());
  match::CandidateModelParams dense_params = p.candidate_model;
  dense_params.voxel_m = p.polish_voxel_m;
  dense_params.lookup_cell_m = 0.002;
  dense_params.lookup_margin_m = std::max(p.polish.max_pair_m, p.candidates.fine_max_correspondence_m);
  for (size_t k = 0; k < list.size(); ++k) {
    auto cm = match::CandidateModel::create(*list[k], p.candidate_model);
    auto dense = cm ? match::CandidateModel::create(*list[k], dense_params) : cm;
    if (!cm || !dense) {
      why[k] = "obj_id " + std::to_string(list[k]->id) + ": " + (cm ? dense.message() : cm.message());
      continue;
    }
    made[k] = MatchModel{list[k], std::move(cm).value(), std::move(dense).value(), std::nullopt, "", false};
  }
  for (size_t k = 0; k < list.size(); ++k) {
    if (made[k]) out.emplace(list[k]->id, std::move(*made[k]));
    else if (problems) (*problems)[list[k]->id] = why[k];
  }
  build_ppf_tables(out, p);  // a model without one is reported by the pairs that would use it
  return out;
}

}  // namespace hvs::pipeline
