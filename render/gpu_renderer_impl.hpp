#pragma once
// Internal to the Vulkan renderer and scorer: the state behind GpuRenderer, shared by gpu_renderer.cpp
// (images back to the host) and gpu_scorer.cpp (evidence computed in place on the atlas).
#include <functional>
#include <map>
#include <vector>

#include "render/gpu_raster_pipeline.hpp"
#include "render/gpu_renderer.hpp"

namespace hvs::gpu {

/// A hypothesis's tile placed in the atlas.
struct Placement {
  int hyp = -1;      ///< hypothesis index
  Rect roi;          ///< in the frame
  int x = 0, y = 0;  ///< in the atlas
  int level = 0;
  const RenderModel* model = nullptr;
};

/// Shelf packing: tiles sorted by height, left to right; a new page when the atlas is full.
std::vector<std::vector<Placement>> pack_pages(std::vector<Placement> tiles, int atlas);

struct RendererState {
  const vk::Context& ctx;
  const RenderModelLibrary& library;
  RenderParams params;
  GpuRendererOptions options;
  RasterPipeline pipe;
  vk::DescriptorPool pool;
  VkDescriptorSet instance_set = VK_NULL_HANDLE;
  std::map<int, GpuModel> models;

  int atlas_side = 0;
  vk::ImageAlloc att_depth, att_color, att_id, att_hsv, att_z;
  vk::Framebuffer framebuffer;        ///< all attachments (RasterPipeline::full)
  vk::Framebuffer score_framebuffer;  ///< depth + hsv + z-buffer (RasterPipeline::score)
  vk::BufferAlloc instances;  ///< host-visible
  int atlas_generation = 0;   ///< bumped when the atlas images are recreated

  RendererState(const vk::Context& c, const RenderModelLibrary& l) : ctx(c), library(l) {}

  Status init();
  Status ensure_atlas(int side);
  Status ensure_instances(size_t count);
  Result<const GpuModel*> model_on_device(const RenderModel& m);
  /// Checks the request and resolves models, levels and tiles (hypotheses out of view are left out).
  Result<std::vector<Placement>> plan(const Camera& cam, const std::vector<Hypothesis>& hyps, bool full);
  /// Sorts the page by (model, level), writes the instance data and uploads the models it needs.
  Result<std::vector<const GpuModel*>> prepare_page(const Camera& cam, const std::vector<Hypothesis>& hyps,
                                                    std::vector<Placement>& page, bool full);
  /// Records the render pass of a prepared page: clears the first `tiles` tile rectangles, one instanced
  /// draw per (model, level). Leaves the colour attachments in GENERAL layout. `score_only` draws only
  /// depth and hsv (RasterPipeline::score).
  void record_raster(VkCommandBuffer cb, const std::vector<Placement>& page, const std::vector<const GpuModel*>& gms,
                     int tiles, GpuRenderStats& stats, bool score_only = false);
  /// Where the first `tiles` tile rectangles of `planes` 4-byte planes go when they are packed tile after tile,
  /// plane after plane (tile k's plane p at offsets[k] + p * 4 * area); returns the bytes of all.
  static VkDeviceSize tile_plane_offsets(const std::vector<Placement>& page, int tiles, size_t planes,
                                         std::vector<VkDeviceSize>& offsets);
  /// Records the copy of the first `tiles` tile rectangles of the colour attachments `planes` into `buffer` at those
  /// offsets: GENERAL (as record_raster leaves them; compute passes of the same submission may read them first)
  /// -> TRANSFER_SRC, then the copies (record_raster's render pass starts from UNDEFINED: the next page needs no
  /// transition back). The caller makes the buffer visible to the host.
  static void record_tile_copies(VkCommandBuffer cb, const std::vector<Placement>& page, int tiles,
                                 const std::vector<VkImage>& planes, VkBuffer buffer,
                                 const std::vector<VkDeviceSize>& offsets);
};

}  // namespace hvs::gpu
