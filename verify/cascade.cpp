#include "verify/cascade.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>

#include "render/observed.hpp"

namespace hvs {

double cascade_margin(double threshold, bool upper, uint32_t n, double z) {
  if (n == 0) return 1e30;
  const double t = std::clamp(threshold, 0.0, 1.0);
  // The accepting side is [0, t] for an upper bound, [t, 1] for a lower one; p (1 - p) peaks at 1/2.
  const bool half_accepted = upper ? t >= 0.5 : t <= 0.5;
  const double v = half_accepted ? 0.25 : t * (1 - t);
  return z * std::sqrt(v / n);
}

int cascade_stride(long roi_area, int level, int pixel_stride, const CascadeParams& cascade) {
  if (roi_area <= 0 || level < 0 || level > 12) return 0;
  const double budget = static_cast<double>(cascade.first_samples) * std::pow(4.0, level);
  const int s = std::min(kMaxPixelStride, static_cast<int>(std::ceil(std::sqrt(roi_area / budget) - 1e-9)));
  return s > pixel_stride ? s : 0;
}

std::optional<Verdict> coarse_rejection(const HypothesisEvidence& e, int stride, const VerifyParams& p) {
  const CascadeParams& c = p.cascade;
  char buf[200];
  auto reject = [&](RejectReason r, double f, double t, double m, const char* what, uint32_t n) {
    Verdict v;
    v.accepted = false;
    v.reason = r;
    std::snprintf(buf, sizeof buf, "coarse (stride %d, %u samples): %s %.3f %s %.3f by more than the margin %.3f",
                  stride, n, what, f, r == RejectReason::TooManyConflicts ? ">" : "<", t, m);
    v.detail = buf;
    const uint32_t measured = e.measured_px(), visible = e.visible_px();
    if (visible) v.inlier_fraction = static_cast<double>(e.inlier_px) / visible;
    if (measured) {
      v.conflict_fraction = static_cast<double>(e.conflict_px) / measured;
      v.score = std::clamp(e.score_sum / measured, 0.0, 1.0);  // as judge() gives it, on the coarse grid
    }
    if (e.photometric && e.hue_px) {
      v.hue_consistency = e.hue_sum / e.hue_px;
      v.hue_agreement = static_cast<double>(e.hue_agree_px) / e.hue_px;
    }
    return v;
  };
  const uint32_t measured = e.measured_px();
  if (measured >= c.min_samples) {
    const double f = static_cast<double>(e.conflict_px) / measured;
    const double m = cascade_margin(p.max_conflict_fraction, true, measured, c.z);
    if (f > p.max_conflict_fraction + m)
      return reject(RejectReason::TooManyConflicts, f, p.max_conflict_fraction, m, "conflicts", measured);
  }
  const uint32_t visible = e.visible_px();
  if (visible >= c.min_samples) {
    const double f = static_cast<double>(e.inlier_px) / visible;
    const double m = cascade_margin(p.min_inlier_fraction, false, visible, c.z);
    if (f < p.min_inlier_fraction - m)
      return reject(RejectReason::TooFewInliers, f, p.min_inlier_fraction, m, "inliers", visible);
  }
  return std::nullopt;
}

CascadeOutcome run_cascade(EvidenceBackend& backend, const Frame& frame, const std::vector<Hypothesis>& hyps,
                           const VerifyParams& params, ObservedGrids* shared_grids) {
  const size_t n = hyps.size();
  CascadeOutcome out;
  out.stride.assign(n, 0);
  out.evidence.resize(n);
  out.verdict.resize(n);
  auto all_survive = [&]() -> CascadeOutcome {
    out.survivors.clear();
    for (size_t i = 0; i < n; ++i) out.survivors.push_back(static_cast<int>(i));
    std::fill(out.stride.begin(), out.stride.end(), 0);
    return std::move(out);
  };
  if (!params.cascade.enabled || n == 0) return all_survive();

  const Camera& camera = frame.camera;
  std::vector<long> area(n, 0);
  for (size_t i = 0; i < n; ++i)
    if (auto roi = backend.tile_roi(camera, hyps[i])) area[i] = roi->area();
  EvidenceBackend& coarse = backend.coarse_backend(params.cascade.coarse_backend);
  std::vector<int> alive, last(n, 1 << 20);  // last: stride of the previous level scored
  for (size_t i = 0; i < n; ++i) alive.push_back(static_cast<int>(i));
  ObservedGrids own_grids;
  ObservedGrids& grids = shared_grids ? *shared_grids : own_grids;
  for (int level = 0; !alive.empty(); ++level) {
    std::map<int, std::vector<int>> by_stride;
    std::vector<int> next;
    for (int i : alive) {
      const int s = cascade_stride(area[i], level, params.pixel_stride, params.cascade);
      if (s == 0) {
        out.survivors.push_back(i);
        continue;
      }
      next.push_back(i);
      if (s < last[i]) by_stride[s].push_back(i);
    }
    out.scored.push_back(0);
    out.rejected.push_back(0);
    for (auto& [s, members] : by_stride) {
      auto grid = grids.get(frame, s, params.evidence.holes);
      if (!grid) return all_survive();
      std::vector<Hypothesis> batch;
      batch.reserve(members.size());
      for (int i : members) batch.push_back(hyps[i]);
      auto scored = coarse.score(**grid, batch);
      if (!scored || scored->size() != batch.size()) return all_survive();
      out.scored.back() += members.size();
      for (size_t k = 0; k < members.size(); ++k) {
        const int i = members[k];
        last[i] = s;
        if (auto v = coarse_rejection((*scored)[k], s, params)) {
          out.stride[i] = s;
          out.evidence[i] = std::move((*scored)[k]);
          out.evidence[i].sites.clear();
          out.verdict[i] = std::move(*v);
          ++out.rejected.back();
        }
      }
    }
    alive.clear();
    for (int i : next)
      if (out.stride[i] == 0) alive.push_back(i);
  }
  std::sort(out.survivors.begin(), out.survivors.end());
  return out;
}

namespace detail {

std::vector<Hypothesis> survivors_of(const std::vector<Hypothesis>& hyps, const CascadeOutcome& c) {
  std::vector<Hypothesis> out;
  out.reserve(c.survivors.size());
  for (int i : c.survivors) out.push_back(hyps[i]);
  return out;
}

std::vector<HypothesisEvidence> merge_evidence(std::vector<HypothesisEvidence>&& survivors, CascadeOutcome& c) {
  std::vector<HypothesisEvidence> out = std::move(c.evidence);
  for (size_t k = 0; k < c.survivors.size() && k < survivors.size(); ++k)
    out[c.survivors[k]] = std::move(survivors[k]);
  return out;
}

void apply_rejections(std::vector<HypothesisResult>& results, const CascadeOutcome& c) {
  for (size_t i = 0; i < results.size() && i < c.stride.size(); ++i) {
    if (c.stride[i] == 0) continue;
    results[i].verdict = c.verdict[i];
    results[i].passed_alone = false;
    results[i].coarse_stride = c.stride[i];
  }
}

}  // namespace detail
}  // namespace hvs
