#include "verify/verifier.hpp"

#include <algorithm>
#include <map>
#include <string>

#include "render/cpu_renderer.hpp"
#include "render/evidence.hpp"
#include "render/observed.hpp"
#include "verify/cascade.hpp"

namespace hvs {
namespace {

/// CpuRenderer tiles, scored one by one with the reference score_tile.
class CpuBackend final : public EvidenceBackend {
 public:
  CpuBackend(const RenderModelLibrary& models, const RenderParams& render, const EvidenceParams& evidence)
      : models_(models), render_(render), renderer_(models, render), evidence_(evidence) {}

  std::optional<Rect> tile_roi(const Camera& camera, const Hypothesis& h) const override {
    return hypothesis_roi(camera, models_, h, render_);
  }

  Result<std::vector<HypothesisEvidence>> score(const ObservedFrame& observed,
                                                const std::vector<Hypothesis>& hyps) override {
    if (Status s = evidence_.validate(); !s) return s.error();
    auto tiles = keep_ ? tiles_reusing(observed.camera, hyps) : renderer_.render_tiles(observed.camera, hyps);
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
                                    const ComposeParams& compose, const CellsKeep& keep) override {
    if (Status s = evidence_.validate(); !s) return s.error();
    auto tiles = keep_ ? tiles_reusing(observed.camera, hyps) : renderer_.render_tiles(observed.camera, hyps);
    if (!tiles) return tiles.error();
    SceneEvidence out;
    for (size_t i = 0; i < hyps.size(); ++i) {
      const RenderModel* m = models_.find(hyps[i].model_id);
      if (!m) return Error{"hypothesis " + std::to_string(i) + ": unknown model id " + std::to_string(hyps[i].model_id)};
      out.evidence.push_back(score_tile(observed, (*tiles)[i], hyps[i].T_cam_model, m->sites, m->photometric, evidence_));
    }
    std::vector<uint8_t> flags;
    if (keep) flags = keep(out.evidence);
    auto cells = build_cells(observed, *tiles, hyps, models_, evidence_, compose, keep ? &flags : nullptr);
    if (!cells) return cells.error();
    out.cells = std::move(cells).value();
    return out;
  }

  void keep_renders(bool on) override {
    keep_ = on;
    kept_.clear();
  }

 private:
  /// A tile depends on the camera, the model and its pose only: the key holds the camera's intrinsics and size
  /// (the cascade's grids have their own), then the hypothesis's pose_key.
  static std::string render_key(const Camera& c, const Hypothesis& h) {
    const double cam[6] = {c.fx, c.fy, c.cx, c.cy, static_cast<double>(c.width), static_cast<double>(c.height)};
    return std::string(reinterpret_cast<const char*>(cam), sizeof cam) + pose_key(h);
  }

  /// The kept tiles of hypotheses seen before on this camera, the others rendered (and kept).
  Result<std::vector<TileRender>> tiles_reusing(const Camera& camera, const std::vector<Hypothesis>& hyps) {
    std::vector<TileRender> tiles(hyps.size());
    std::vector<Hypothesis> missing;
    std::vector<size_t> where;
    for (size_t i = 0; i < hyps.size(); ++i) {
      const auto it = kept_.find(render_key(camera, hyps[i]));
      if (it == kept_.end()) {
        missing.push_back(hyps[i]), where.push_back(i);
        continue;
      }
      tiles[i] = it->second;
      tiles[i].hypothesis = static_cast<int>(i);
    }
    auto fresh = renderer_.render_tiles(camera, missing);
    if (!fresh) return renderer_.render_tiles(camera, hyps);  // the error, naming the request's hypothesis
    for (size_t k = 0; k < missing.size(); ++k) {
      TileRender& t = (*fresh)[k];
      t.hypothesis = static_cast<int>(where[k]);
      kept_[render_key(camera, missing[k])] = t;
      tiles[where[k]] = std::move(t);
    }
    return tiles;
  }

  const RenderModelLibrary& models_;
  RenderParams render_;
  CpuRenderer renderer_;
  EvidenceParams evidence_;
  bool keep_ = false;
  std::map<std::string, TileRender> kept_;
};

}  // namespace

std::unique_ptr<EvidenceBackend> make_cpu_backend(const RenderModelLibrary& models, const RenderParams& render,
                                                  const EvidenceParams& evidence) {
  return std::make_unique<CpuBackend>(models, render, evidence);
}

namespace detail {

VerifyParams judged_params(const VerifyParams& params) {
  // Pixel-count thresholds are in frame pixels: on a grid of stride s each sample stands for s^2 of them.
  VerifyParams judged = params;
  const uint32_t area = static_cast<uint32_t>(params.pixel_stride * params.pixel_stride);
  judged.min_visible_px = (params.min_visible_px + area - 1) / area;
  judged.min_hue_px = (params.min_hue_px + area - 1) / area;
  return judged;
}

std::vector<HypothesisResult> judge_all(std::vector<HypothesisEvidence>&& evidence, const std::vector<Hypothesis>& hyps,
                                        const VerifyParams& params) {
  const VerifyParams judged = judged_params(params);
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
  auto observed = prepare_observed(frame, params.pixel_stride, params.evidence.holes);
  if (!observed) return observed.error();
  CascadeOutcome cascade = run_cascade(backend, frame, hyps, params);
  auto evidence = detail::score_survivors(
      hyps, cascade, [&](const std::vector<Hypothesis>& h) { return backend.score(*observed, h); });
  if (!evidence) return evidence.error();
  if (evidence->size() != cascade.survivors.size())
    return Error{"evidence backend returned " + std::to_string(evidence->size()) + " results for " +
                 std::to_string(cascade.survivors.size()) + " hypotheses"};

  std::vector<HypothesisResult> results =
      detail::judge_all(detail::merge_evidence(std::move(evidence).value(), cascade), hyps, params);
  detail::apply_rejections(results, cascade);
  // Accepted first, then by descending score; ties keep request order.
  std::stable_sort(results.begin(), results.end(), [](const HypothesisResult& a, const HypothesisResult& b) {
    if (a.verdict.accepted != b.verdict.accepted) return a.verdict.accepted;
    return a.verdict.score > b.verdict.score;
  });
  return results;
}

}  // namespace hvs
