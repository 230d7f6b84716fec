#include "verify/gpu_backend.hpp"

namespace hvs {
namespace {

class GpuBackend final : public EvidenceBackend {
 public:
  GpuBackend(std::unique_ptr<GpuScorer> scorer, const RenderModelLibrary& models, const RenderParams& render,
             const EvidenceParams& evidence, bool software_device)
      : scorer_(std::move(scorer)), models_(models), render_(render), evidence_(evidence),
        software_device_(software_device) {}
  std::optional<Rect> tile_roi(const Camera& camera, const Hypothesis& h) const override {
    return hypothesis_roi(camera, models_, h, render_);
  }
  Result<std::vector<HypothesisEvidence>> score(const ObservedFrame& observed,
                                                const std::vector<Hypothesis>& hyps) override {
    return scorer_->score(observed, hyps);
  }
  Result<SceneEvidence> score_scene(const ObservedFrame& observed, const std::vector<Hypothesis>& hyps,
                                    const ComposeParams& compose, const CellsKeep& keep) override {
    return scorer_->score_scene(observed, hyps, compose, keep);
  }
  // The GPU renders cheaply; the CPU reference that scores coarse levels keeps its renders.
  void keep_renders(bool on) override {
    keep_ = on;
    if (cpu_) cpu_->keep_renders(on);
  }
  Status warm_up() override {
    (void)coarse_backend(CoarseBackend::Auto);
    return scorer_->warm_up();
  }
  EvidenceBackend& coarse_backend(CoarseBackend choice) override {
    if (choice == CoarseBackend::Device || (choice == CoarseBackend::Auto && !software_device_)) return *this;
    if (!cpu_) {  // made on first use: a renderer over the same library, nothing is copied
      cpu_ = make_cpu_backend(models_, render_, evidence_);
      cpu_->keep_renders(keep_);
    }
    return *cpu_;
  }

 private:
  std::unique_ptr<GpuScorer> scorer_;
  const RenderModelLibrary& models_;
  RenderParams render_;
  EvidenceParams evidence_;
  bool software_device_ = false;
  bool keep_ = false;
  std::unique_ptr<EvidenceBackend> cpu_;  ///< the CPU reference for coarse levels (CoarseBackend)
};

}  // namespace

Result<std::unique_ptr<EvidenceBackend>> make_gpu_backend(const vk::Context& context, const RenderModelLibrary& models,
                                                          const RenderParams& render, const EvidenceParams& evidence,
                                                          const GpuRendererOptions& options) {
  auto scorer = GpuScorer::create(context, models, render, evidence, options);
  if (!scorer) return scorer.error();
  const bool software = context.info().type == VK_PHYSICAL_DEVICE_TYPE_CPU;
  return std::unique_ptr<EvidenceBackend>(
      std::make_unique<GpuBackend>(std::move(scorer).value(), models, render, evidence, software));
}

}  // namespace hvs
