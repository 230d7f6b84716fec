#include "verify/verifier.hpp"

#include <algorithm>
#include <string>

#include "render/cpu_renderer.hpp"
#include "render/evidence.hpp"
#include "render/observed.hpp"

namespace hvs {
namespace {

/// CpuRenderer tiles, scored one by one with the reference score_tile.
class CpuBackend final : public EvidenceBackend {
 public:
  CpuBackend(const RenderModelLibrary& models, const RenderParams& render, const EvidenceParams& evidence)
      : models_(models), renderer_(models, render), evidence_(evidence) {}

  Result<std::vector<HypothesisEvidence>> score(const ObservedFrame& observed,
                                                const std::vector<Hypothesis>& hyps) override {
    if (Status s = evidence_.validate(); !s) return s.error();
    auto tiles = renderer_.render_tiles(observed.camera, hyps);
    if (!tiles) return tiles.error();
    std::vector<HypothesisEvidence> out;
    out.reserve(hyps.size());
    for (size_t i = 0; i < hyps.size(); ++i) {
      const RenderModel* m = models_.find(hyps[i].model_id);
      if (!m) return Error{"hypothesis " + std::to_string(i) + ": unknown model id " + std::to_string(hyps[i].model_id)};
      out.push_back(score_tile(observed, (*tiles)[i], hyps[i].T_cam_model, m->sites, m->photometric, evidence_));
    }
    return out;
  }

  Result<SceneEvidence> score_scene(const ObservedFrame& observed, const std::vector<Hypothesis>& hyps,
                                    const ComposeParams& compose) override {
    if (Status s = evidence_.validate(); !s) return s.error();
    auto tiles = renderer_.render_tiles(observed.camera, hyps);
    if (!tiles) return tiles.error();
    SceneEvidence out;
    for (size_t i = 0; i < hyps.size(); ++i) {
      const RenderModel* m = models_.find(hyps[i].model_id);
      if (!m) return Error{"hypothesis " + std::to_string(i) + ": unknown model id " + std::to_string(hyps[i].model_id)};
      out.evidence.push_back(score_tile(observed, (*tiles)[i], hyps[i].T_cam_model, m->sites, m->photometric, evidence_));
    }
    auto cells = build_cells(observed, *tiles, hyps, models_, evidence_, compose);
    if (!cells) return cells.error();
    out.cells = std::move(cells).value();
    return out;
  }

 private:
  const RenderModelLibrary& models_;
  CpuRenderer renderer_;
  EvidenceParams evidence_;
};

}  // namespace

std::unique_ptr<EvidenceBackend> make_cpu_backend(const RenderModelLibrary& models, const RenderParams& render,
                                                  const EvidenceParams& evidence) {
  return std::make_unique<CpuBackend>(models, render, evidence);
}

namespace detail {

std::vector<HypothesisResult> judge_all(std::vector<HypothesisEvidence>&& evidence, const std::vector<Hypothesis>& hyps,
                                        const VerifyParams& params) {
  // Pixel-count thresholds are in frame pixels: on a grid of stride s each sample stands for s^2 of them.
  VerifyParams judged = params;
  const uint32_t area = static_cast<uint32_t>(params.pixel_stride * params.pixel_stride);
  judged.min_visible_px = (params.min_visible_px + area - 1) / area;
  judged.min_hue_px = (params.min_hue_px + area - 1) / area;
  std::vector<HypothesisResult> results(hyps.size());
  for (size_t i = 0; i < hyps.size(); ++i) {
    HypothesisResult& r = results[i];
    r.index = static_cast<int>(i);
    r.hypothesis = hyps[i];
    r.evidence = std::move(evidence[i]);
    r.verdict = judge(r.evidence, judged);
    r.passed_alone = r.verdict.accepted;
    for (SiteEvidence& se : r.evidence.sites) {  // report sites in frame pixels
      se.u *= params.pixel_stride;
      se.v *= params.pixel_stride;
    }
  }
  return results;
}

}  // namespace detail

Result<std::vector<HypothesisResult>> verify_hypotheses(EvidenceBackend& backend, const Frame& frame,
                                                        const std::vector<Hypothesis>& hyps,
                                                        const VerifyParams& params) {
  if (Status s = params.validate(); !s) return s.error();
  // The frame's colour is converted once for all hypotheses (on the sampled grid when pixel_stride > 1).
  auto observed = prepare_observed(frame, params.pixel_stride);
  if (!observed) return observed.error();
  auto evidence = backend.score(*observed, hyps);
  if (!evidence) return evidence.error();
  if (evidence->size() != hyps.size())
    return Error{"evidence backend returned " + std::to_string(evidence->size()) + " results for " +
                 std::to_string(hyps.size()) + " hypotheses"};

  std::vector<HypothesisResult> results = detail::judge_all(std::move(evidence).value(), hyps, params);
  // Accepted first, then by descending score; ties keep request order.
  std::stable_sort(results.begin(), results.end(), [](const HypothesisResult& a, const HypothesisResult& b) {
    if (a.verdict.accepted != b.verdict.accepted) return a.verdict.accepted;
    return a.verdict.score > b.verdict.score;
  });
  return results;
}

}  // namespace hvs
