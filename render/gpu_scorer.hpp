#pragma once
// Evidence on the GPU: each atlas page of hypothesis tiles is rendered and then scored in place by two
// compute shaders (shaders/evidence.comp: per-pixel depth/hue counters, shaders/sites.comp: correlation
// sites), all in one submission; only the per-hypothesis counters come back. Same definitions as the CPU
// reference in render/evidence.hpp.
#include <memory>
#include <vector>

#include "render/evidence.hpp"
#include "render/gpu_renderer.hpp"
#include "render/scene_cells.hpp"

namespace hvs {

class GpuScorer {
 public:
  /// The context and the library must outlive the scorer.
  static Result<std::unique_ptr<GpuScorer>> create(const vk::Context& context, const RenderModelLibrary& models,
                                                   const RenderParams& render = {}, const EvidenceParams& evidence = {},
                                                   const GpuRendererOptions& options = {});
  ~GpuScorer();

  /// Evidence of every hypothesis against `observed`, in request order (zeros for hypotheses out of view).
  Result<std::vector<HypothesisEvidence>> score(const ObservedFrame& observed, const std::vector<Hypothesis>& hyps);

  /// Evidence and the scene cells (render/scene_cells.hpp) in one pass: the composition runs on each atlas page
  /// right after its evidence; hypotheses whose tiles overlap are kept on one page. `keep`: which hypotheses'
  /// entries the cells keep, from the evidence (render/scene_cells.hpp CellsKeep; empty: all).
  Result<SceneEvidence> score_scene(const ObservedFrame& observed, const std::vector<Hypothesis>& hyps,
                                    const ComposeParams& compose, const CellsKeep& keep = {});

  /// Completes the pipelines' compilation now, at start-up, rather than in the first request: llvmpipe (lavapipe)
  /// compiles a pipeline's shader variants at its first draw and dispatch. One small request of each kind
  /// (score_scene and score: one hypothesis of the library's first model on a 64 x 64 frame); nothing without a
  /// model. The atlas's memory is left to fault in where requests reach (clearing all of it here cost start-up
  /// more than it saved the first frames, bench/README.md). The scorer's results do not depend on it.
  Status warm_up();

  /// Rendering on the same device and atlas (e.g. for overlays).
  GpuRenderer& renderer() { return *renderer_; }
  const GpuRenderStats& last_stats() const { return stats_; }

 private:
  struct Impl;
  GpuScorer() = default;
  Result<std::vector<HypothesisEvidence>> run(const ObservedFrame& observed, const std::vector<Hypothesis>& hyps,
                                              const ComposeParams* compose, SceneCells* cells,
                                              const CellsKeep& keep);
  std::unique_ptr<GpuRenderer> renderer_;
  std::unique_ptr<Impl> impl_;
  GpuRenderStats stats_;
};

}  // namespace hvs
