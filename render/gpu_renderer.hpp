#pragma once
// The Vulkan batch renderer: every hypothesis of a request is drawn alone into its own region-of-interest
// tile of an atlas, hypotheses of one model (and level of detail) as one instanced draw, all tiles of an
// atlas page in one submission, and only the tile rectangles read back. Full-frame mode draws a set of
// hypotheses together with mutual occlusion and an instance-id image.
#include <map>
#include <memory>
#include <vector>

#include "render/renderer.hpp"
#include "render/vk_context.hpp"

namespace hvs {
namespace gpu {
struct RendererState;
}

struct GpuRendererOptions {
  int atlas_size = 2048;  ///< side of the square tile atlas [px]; grown to the frame size when smaller
  /// Keep freed heap memory mapped (glibc mallopt). lavapipe allocates its vertex buffers per draw; with
  /// glibc's defaults they are unmapped and page-faulted in again on every batch, which cost 3.5x in
  /// bench_render. Process-wide; harmless on a GPU driver.
  bool keep_heap_mapped = true;
  /// Where GpuScorer::score_scene composes the scene cells (render/scene_cells.hpp) from the tiles it rendered.
  /// Device: shaders/compose.comp on the atlas. Host: the tiles' depth and hsv planes are copied back with the
  /// evidence and build_cells (the CPU reference) composes them -- the same cells from the same tiles. Auto: Host
  /// on a software Vulkan device (VK_PHYSICAL_DEVICE_TYPE_CPU, lavapipe), whose shader runs on the host's cores
  /// anyway, as SIMD lanes that wait for each other at every divergent loop over a pixel's tiles (YCB-V frame 2:
  /// 0.33 s of its 0.84 s of verification, bench/README.md); Device on a GPU.
  enum class ComposeOn { Auto, Device, Host };
  ComposeOn compose_on = ComposeOn::Auto;
};

/// Timing and batching figures of the last call.
struct GpuRenderStats {
  int pages = 0;         ///< atlas pages (submissions)
  int draws = 0;         ///< instanced draw calls
  long tile_pixels = 0;  ///< pixels rendered and read back
  int compose_reruns = 0;  ///< scene compositions run again because their record buffer was too small
  bool composed_on_host = false;  ///< the last scene's cells were composed on the host (GpuRendererOptions)
};

class GpuRenderer final : public Renderer {
 public:
  /// The context and the library must outlive the renderer. Models are uploaded on first use and cached.
  static Result<std::unique_ptr<GpuRenderer>> create(const vk::Context& context, const RenderModelLibrary& models,
                                                     const RenderParams& params = {},
                                                     const GpuRendererOptions& options = {});
  ~GpuRenderer() override;

  Result<std::vector<TileRender>> render_tiles(const Camera& camera, const std::vector<Hypothesis>& hyps) override;
  Result<FullFrameRender> render_full(const Camera& camera, const std::vector<Hypothesis>& hyps) override;

  const GpuRenderStats& last_stats() const { return stats_; }
  /// Number of models currently resident on the device.
  size_t cached_models() const;

 private:
  friend class GpuScorer;  // scores tiles in place on the same atlas (render/gpu_scorer.hpp)
  gpu::RendererState& state();
  struct Impl;
  explicit GpuRenderer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
  GpuRenderStats stats_;
};

}  // namespace hvs
