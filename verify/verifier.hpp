#pragma once
// Verification of object hypotheses against one frame: render every hypothesis into its tile, measure the
// evidence (GPU compute or CPU reference), judge each one.
#include <algorithm>
#include <memory>
#include <string>
#include <unordered_map>
#include <vector>

#include "core/frame.hpp"
#include "core/hypothesis.hpp"
#include "render/renderer.hpp"
#include "render/scene_cells.hpp"
#include "verify/search.hpp"
#include "verify/verdict.hpp"

namespace hvs {

struct HypothesisResult {
  int index = 0;              ///< position in the request
  Hypothesis hypothesis;
  HypothesisEvidence evidence;
  Verdict verdict;            ///< with a scene search: accepted = member of the best scene
  // Scene search only (verify_scene):
  bool passed_alone = false;  ///< the verdict on its own evidence accepted it
  double marginal = 0;        ///< Score(X*) - Score(X* without it) for members, Score(X* + it) - Score(X*) else
  std::vector<int> collides_with;  ///< hypotheses (request indices) whose shrunk boxes intersect its own
  int group = -1;             ///< independent group of the search; -1: not a candidate
  int coarse_stride = 0;      ///< > 0: rejected by the cascade (verify/cascade.hpp); `evidence` is on this grid
};

/// Where the evidence is computed.
class EvidenceBackend {
 public:
  virtual ~EvidenceBackend() = default;
  /// Evidence for each hypothesis, in request order. Errors name the hypothesis.
  virtual Result<std::vector<HypothesisEvidence>> score(const ObservedFrame& observed,
                                                        const std::vector<Hypothesis>& hyps) = 0;
  /// Evidence plus the scene cells for composition (render/scene_cells.hpp), with only the entries of the
  /// hypotheses that `keep` flags from their evidence (CellsKeep; empty: all).
  virtual Result<SceneEvidence> score_scene(const ObservedFrame& observed, const std::vector<Hypothesis>& hyps,
                                            const ComposeParams& compose, const CellsKeep& keep) = 0;
  Result<SceneEvidence> score_scene(const ObservedFrame& observed, const std::vector<Hypothesis>& hyps,
                                    const ComposeParams& compose) {
    return score_scene(observed, hyps, compose, {});
  }
  /// On: score and score_scene keep their renders and reuse them for hypotheses they meet again on the same camera
  /// (the explaining-away rounds of recognize verify every earlier candidate again, on the cascade's grids too);
  /// off drops them. Only for calls on one model library and one frame that do not change meanwhile. Backends that
  /// render cheaply ignore it.
  virtual void keep_renders(bool on) { (void)on; }
  /// Takes the backend's first-use costs now (at start-up, not in the first request): GpuScorer::warm_up, and
  /// the CPU reference for coarse levels made. Results do not depend on it; the CPU reference has nothing to do.
  virtual Status warm_up() { return Status::Ok(); }
  /// The frame-pixel ROI that a hypothesis's tile would have (render/renderer.hpp hypothesis_roi); nullopt when it
  /// is out of view or names an unknown model. The cascade sizes its levels from it (verify/cascade.hpp).
  virtual std::optional<Rect> tile_roi(const Camera& camera, const Hypothesis& h) const = 0;
  /// The backend that scores the cascade's coarse levels (verify/cascade.hpp): this one, or a CPU reference on the
  /// same models and parameters that this backend owns (CoarseBackend). The CPU reference returns itself.
  virtual EvidenceBackend& coarse_backend(CoarseBackend choice) {
    (void)choice;
    return *this;
  }
};

/// CPU reference backend: CpuRenderer tiles + score_tile.
std::unique_ptr<EvidenceBackend> make_cpu_backend(const RenderModelLibrary& models, const RenderParams& render,
                                                  const EvidenceParams& evidence);

/// Verifies `hyps` against `frame`: evidence from `backend`, verdicts from `params`; results sorted by
/// descending score (accepted first).
Result<std::vector<HypothesisResult>> verify_hypotheses(EvidenceBackend& backend, const Frame& frame,
                                                        const std::vector<Hypothesis>& hyps,
                                                        const VerifyParams& params);

/// The verified scene of one frame.
struct SceneVerification {
  std::vector<HypothesisResult> results;  ///< members of X* by descending marginal, then the others as in
                                          ///< verify_hypotheses
  SceneProblem problem;                   ///< cells, candidates, collisions, groups, support plane
  SearchResult search;                    ///< X*, Score(X*), per-group statistics
};

/// Hypotheses that a full-resolution verdict rejected on their own evidence, with that evidence, kept across
/// verify_scene calls on one frame (recognize's explaining-away rounds verify every earlier candidate again). A
/// hypothesis found here is not measured again: its kept evidence is judged again -- the same verdict, since
/// nothing it depends on has changed -- and, not passing alone, it is no candidate of the search, whose cells it
/// therefore does not change (as with the cascade's rejections). Only for calls on one frame, one model library,
/// one backend and the same VerifyParams; a hypothesis is its model and the bits of its pose. The memo also keeps the
/// frame's sampled grids (full resolution and the cascade's strides), prepared by the first call.
class RejectionMemo {
 public:
  /// The kept evidence of `h` (counted as reused), or null.
  const HypothesisEvidence* reuse(const Hypothesis& h);
  void add(const Hypothesis& h, HypothesisEvidence evidence) { kept_[pose_key(h)] = std::move(evidence); }
  size_t size() const { return kept_.size(); }
  size_t reused() const { return reused_; }  ///< hypotheses the calls so far took from here instead of measuring
  ObservedGrids& grids() { return grids_; }

 private:
  std::unordered_map<std::string, HypothesisEvidence> kept_;
  size_t reused_ = 0;
  ObservedGrids grids_;
};

/// Verifies `hyps` as a scene: per-hypothesis verdicts, then the search for the best consistent subset
/// (verify/scene.hpp, verify/search.hpp). Hypotheses that pass alone but are left out of X* are rejected with
/// BelowSupport, Collision or NotInBestScene. With a memo, hypotheses rejected alone at full resolution in an
/// earlier call are not measured again, and this call's such rejections are added to it.
Result<SceneVerification> verify_scene(EvidenceBackend& backend, const RenderModelLibrary& models, const Frame& frame,
                                       const std::vector<Hypothesis>& hyps, const VerifyParams& params,
                                       const SceneParams& scene, const SearchParams& search,
                                       RejectionMemo* memo = nullptr);

/// The score written for an accepted hypothesis to a BOP results CSV: the verdict's score; with a scene search
/// the share of its measured pixels that it alone explains in the best scene (marginal / measured, in [0, 1]).
inline double bop_result_score(const HypothesisResult& r, bool scene_search, int pixel_stride) {
  if (!scene_search) return r.verdict.score;
  const double measured = static_cast<double>(r.evidence.measured_px()) * pixel_stride * pixel_stride;
  return measured > 0 ? std::clamp(r.marginal / measured, 0.0, 1.0) : 0.0;
}

namespace detail {
/// `params` as judge() applies them to evidence on the grid of params.pixel_stride: the pixel-count thresholds,
/// given in frame pixels, in grid samples (each stands for stride^2 frame pixels).
VerifyParams judged_params(const VerifyParams& params);
/// Verdicts on each hypothesis's own evidence, in request order (sites reported in frame pixels).
std::vector<HypothesisResult> judge_all(std::vector<HypothesisEvidence>&& evidence, const std::vector<Hypothesis>& hyps,
                                        const VerifyParams& params);
}  // namespace detail

}  // namespace hvs
