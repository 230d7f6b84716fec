#include "verify/gpu_backend.hpp"

namespace hvs {
namespace {

class GpuBackend final : public EvidenceBackend {
 public:
  GpuBackend(std::unique_ptr<GpuScorer> scorer, const RenderModelLibrary& models, const RenderParams& render)
      : scorer_(std::move(scorer)), models_(models), render_(render) {}
  std::optional<Rect> tile_roi(const Camera& camera, const Hypothesis& h) const override {
    const RenderModel* m = models_.find(h.model_id);
    return m ? hypothesis_roi(camera, *m, h.T_cam_model, render_) : std::nullopt;
  }
  Result<std::vector<HypothesisEvidence>> score(const ObservedFrame& observed,
                                                const std::vector<Hypothesis>& hyps) override {
    return scorer_->score(observed, hyps);
  }
  Result<SceneEvidence> score_scene(const ObservedFrame& observed, const std::vector<Hypothesis>& hyps,
                                    const ComposeParams& compose) override {
    return scorer_->score_scene(observed, hyps, compose);
  }

 private:
  std::unique_ptr<GpuScorer> scorer_;
  const RenderModelLibrary& models_;
  RenderParams render_;
};

}  // namespace

Result<std::unique_ptr<EvidenceBackend>> make_gpu_backend(const vk::Context& context, const RenderModelLibrary& models,
                                                          const RenderParams& render, const EvidenceParams& evidence,
                                                          const GpuRendererOptions& options) {
  auto scorer = GpuScorer::create(context, models, render, evidence, options);
  if (!scorer) return scorer.error();
  return std::unique_ptr<EvidenceBackend>(std::make_unique<GpuBackend>(std::move(scorer).value(), models, render));
}

}  // namespace hvs
