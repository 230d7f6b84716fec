#pragma once
// Plain C++ reference renderer: the test oracle of the Vulkan renderer and the benchmark baseline.
// It draws the same RenderModel levels with the rules written down in render/cpu_raster.hpp.
#include <vector>

#include "render/renderer.hpp"

namespace hvs {

class CpuRenderer final : public Renderer {
 public:
  /// Borrows `models`, which must outlive the renderer.
  explicit CpuRenderer(const RenderModelLibrary& models, const RenderParams& params = {});

  /// Each hypothesis alone into its hypothesis_roi tile; one thread per core, one hypothesis per task.
  Result<std::vector<TileRender>> render_tiles(const Camera& camera, const std::vector<Hypothesis>& hyps) override;
  /// All hypotheses over the whole frame in request order (z-test strict less); rows split across threads.
  Result<FullFrameRender> render_full(const Camera& camera, const std::vector<Hypothesis>& hyps) override;

  const RenderParams& params() const { return params_; }

 private:
  const RenderModelLibrary& models_;
  RenderParams params_;
};

}  // namespace hvs
