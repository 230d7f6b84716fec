#pragma once
// The coarse-to-fine cascade of the verifier (VerifyParams::cascade). Real workloads are mostly wrong hypotheses
// (a pose estimator's top-k, ICP restarts, a search's population), and a wrong one is told apart from far fewer
// pixels than it takes to accept a right one.
//
// Levels. At level k = 0, 1, ... hypothesis h is scored on the grid of stride
//     s_k(h) = ceil(sqrt(A(h) / (first_samples 4^k))), at most kMaxPixelStride,
// with A(h) its tile's ROI area in frame pixels (render/renderer.hpp hypothesis_roi): at most about first_samples 4^k
// tile samples whatever its distance. The observed depth and colour are sampled to the same grid
// (render/observed.hpp), and the renderer picks the level of detail from the grid's pixel size. A level whose stride
// is not coarser than the hypothesis's previous level is skipped; the levels end where s_k(h) <= pixel_stride. Then
// the survivors are scored at pixel_stride with their correlation sites, exactly as without the cascade. A small,
// far tile has no coarse level at all.
//
// Margin. A coarse level tests only the depth fractions of verdict.hpp: never counts, sites or the hue. A fraction
// f = a / n over the n grid samples of its denominator estimates the full-resolution fraction p. Taking the samples
// as draws, its standard error is sqrt(p (1 - p) / n). A level rejects on a threshold t only when f is beyond t by
//     m(t, n) = z sqrt(v(t) / n),   v(t) = max of p (1 - p) over the side of t that the full level accepts
// (t (1 - t) for max_conflict_fraction <= 0.5 and for min_inlier_fraction >= 0.5; else 1/4). A hypothesis that the
// full level accepts has p on the accepting side, so rejecting it takes an error beyond z of its own standard
// errors: probability < 3.2e-5 for z = 4 under the binomial model. The tests:
//     conflicts  conflict / measured  > max_conflict_fraction + m      (measured >= min_samples)
//     inliers    inlier / visible     < min_inlier_fraction - m        (visible  >= min_samples)
// Grid samples are not independent draws (systematic sampling: regions are compact, so its error is usually
// smaller than the binomial one). tests/verify/test_cascade.cpp checks the bound on the real LM-O and YCB-V frames:
// over hypotheses within 8 and 30 degrees / 6 and 15 mm of their ground truths, no coarse depth fraction is farther
// than m(t, n) from the full one towards rejection where the full level accepts on it (the worst is 2.6 of the z = 4
// allowed), and no hypothesis that the full level accepts is rejected coarsely; without the margin some are.
// The hue is not tested coarsely: a coarse level renders a coarser level of detail, whose vertex colours are
// averages, and on the YCB-V potted meat can that lowers the hue consistency by 0.05-0.1 at stride 3, a
// systematic error of up to 7 standard errors that no sampling margin covers.
//
// Backend. The coarse levels are scored by EvidenceBackend::coarse_backend(CascadeParams::coarse_backend): on a
// hardware GPU the backend itself; on a software Vulkan device (lavapipe) by default the CPU reference, whose fixed
// cost per tile is lower where tiles are small (bench/README.md). Vulkan's raster differs from the CPU reference's
// on silhouette pixels; the test checks the bound between a Vulkan full level and both kinds of coarse level too.
#include <optional>
#include <vector>

#include "verify/verifier.hpp"

namespace hvs {

/// m(t, n) of the header. `upper`: t is an upper bound on the fraction (conflicts), else a lower bound.
double cascade_margin(double threshold, bool upper, uint32_t n, double z);

/// s_k for a tile of `roi_area` frame pixels: 0 when it is not coarser than `pixel_stride`.
int cascade_stride(long roi_area, int level, int pixel_stride, const CascadeParams& cascade);

/// The coarse tests of the header on evidence scored on the grid of `stride`: the rejection (its detail names the
/// level's grid and the margin), or nullopt when the hypothesis goes on to the next level.
std::optional<Verdict> coarse_rejection(const HypothesisEvidence& coarse, int stride, const VerifyParams& params);

struct CascadeOutcome {
  std::vector<int> survivors;                ///< request indices left for full resolution, ascending
  std::vector<int> stride;                   ///< per request index: grid of its coarse rejection; 0: survived
  std::vector<HypothesisEvidence> evidence;  ///< per request index: the coarse evidence of rejected ones
  std::vector<Verdict> verdict;              ///< per request index: the coarse rejection
  std::vector<size_t> scored;                ///< per level: hypotheses scored there
  std::vector<size_t> rejected;              ///< per level: hypotheses rejected there
};

/// The coarse levels for `hyps` on `frame`. With the cascade off, or when a coarse level fails (the full level then
/// reports the error with the right hypothesis index), every hypothesis survives. `grids`: the frame's sampled
/// grids from earlier calls on it (render/observed.hpp; null: prepared here for this call).
CascadeOutcome run_cascade(EvidenceBackend& backend, const Frame& frame, const std::vector<Hypothesis>& hyps,
                           const VerifyParams& params, ObservedGrids* grids = nullptr);

namespace detail {
/// The survivors' hypotheses, in their order.
std::vector<Hypothesis> survivors_of(const std::vector<Hypothesis>& hyps, const CascadeOutcome& c);
/// `score` (a backend's score or score_scene) on the survivors. When that fails on a subset, the error comes from
/// scoring every hypothesis again, so that it names the request's hypothesis index.
template <class Score>
auto score_survivors(const std::vector<Hypothesis>& hyps, const CascadeOutcome& c, Score&& score) {
  const std::vector<Hypothesis> todo = survivors_of(hyps, c);
  auto scored = score(todo);
  if (!scored && todo.size() != hyps.size())
    if (auto whole = score(hyps); !whole) return whole;
  return scored;
}
/// Evidence per request index: the survivors' (full resolution, in survivor order) and the coarse rejections'.
std::vector<HypothesisEvidence> merge_evidence(std::vector<HypothesisEvidence>&& survivors, CascadeOutcome& c);
/// The coarse rejections' verdicts over those judge_all gave (results still in request order).
void apply_rejections(std::vector<HypothesisResult>& results, const CascadeOutcome& c);
}  // namespace detail

}  // namespace hvs
