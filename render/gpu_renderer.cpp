#include "render/gpu_renderer.hpp"

#include <algorithm>
#include <cstring>

#include "render/gpu_renderer_impl.hpp"

namespace hvs {

struct GpuRenderer::Impl {
  gpu::RendererState state;
  vk::BufferAlloc readback;  // host-visible

  Impl(const vk::Context& c, const RenderModelLibrary& l) : state(c, l) {}

  Status ensure_readback(VkDeviceSize bytes) {
    if (readback.buffer && readback.size >= bytes) return {};
    auto b = state.ctx.create_buffer(bytes + bytes / 2, VK_BUFFER_USAGE_TRANSFER_DST_BIT, true);
    if (!b) return b.error();
    readback = std::move(b).value();
    return {};
  }

  /// Renders one page and copies the rectangles of `planes` attachments of its first `tiles` tiles into the
  /// readback buffer: per tile, plane after plane, tightly packed 4 bytes per pixel.
  Status draw_and_read(const Camera& cam, const std::vector<Hypothesis>& hyps, std::vector<gpu::Placement>& page,
                       bool full, const std::vector<VkImage>& planes, std::vector<VkDeviceSize>& offsets,
                       GpuRenderStats& stats) {
    auto gms = state.prepare_page(cam, hyps, page, full);
    if (!gms) return gms.error();
    const int tiles = full ? 1 : static_cast<int>(page.size());
    const VkDeviceSize total = gpu::RendererState::tile_plane_offsets(page, tiles, planes.size(), offsets);
    if (Status s = ensure_readback(total); !s) return s;
    Status s = state.ctx.submit_and_wait([&](VkCommandBuffer cb) {
      state.record_raster(cb, page, *gms, tiles, stats);
      gpu::RendererState::record_tile_copies(cb, page, tiles, planes, readback.buffer, offsets);
      VkMemoryBarrier mb{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
      mb.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
      mb.dstAccessMask = VK_ACCESS_HOST_READ_BIT;
      vkCmdPipelineBarrier(cb, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_HOST_BIT, 0, 1, &mb, 0, nullptr, 0,
                           nullptr);
    });
    if (!s) return s;
    state.ctx.invalidate(readback);
    return {};
  }
};

GpuRenderer::GpuRenderer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
GpuRenderer::~GpuRenderer() {
  if (impl_) vkDeviceWaitIdle(impl_->state.ctx.device());
}

gpu::RendererState& GpuRenderer::state() { return impl_->state; }

size_t GpuRenderer::cached_models() const { return impl_->state.models.size(); }

Result<std::unique_ptr<GpuRenderer>> GpuRenderer::create(const vk::Context& context, const RenderModelLibrary& models,
                                                         const RenderParams& params,
                                                         const GpuRendererOptions& options) {
  if (Status s = params.validate(); !s) return s.error();
  if (options.atlas_size < 64 || options.atlas_size > 16384)
    return Error{"GpuRendererOptions: atlas_size must be in [64, 16384], got " + std::to_string(options.atlas_size)};
  auto impl = std::make_unique<Impl>(context, models);
  impl->state.params = params;
  impl->state.options = options;
  if (Status s = impl->state.init(); !s) return s.error();
  return std::unique_ptr<GpuRenderer>(new GpuRenderer(std::move(impl)));
}

Result<std::vector<TileRender>> GpuRenderer::render_tiles(const Camera& camera, const std::vector<Hypothesis>& hyps) {
  stats_ = {};
  gpu::RendererState& st = impl_->state;
  auto placed = st.plan(camera, hyps, false);
  if (!placed) return placed.error();
  if (Status s = st.ensure_atlas(std::max({st.options.atlas_size, camera.width, camera.height})); !s)
    return s.error();
  std::vector<TileRender> out(hyps.size());
  for (int i = 0; i < static_cast<int>(hyps.size()); ++i) out[i].hypothesis = i;
  std::vector<VkDeviceSize> offsets;
  const std::vector<VkImage> planes = {st.att_depth.image, st.att_color.image, st.att_hsv.image};
  for (auto& page : gpu::pack_pages(std::move(placed).value(), st.atlas_side)) {
    if (Status s = impl_->draw_and_read(camera, hyps, page, false, planes, offsets, stats_); !s) return s.error();
    const auto* base = static_cast<const uint8_t*>(impl_->readback.mapped);
    for (size_t k = 0; k < page.size(); ++k) {
      const gpu::Placement& t = page[k];
      TileRender& tr = out[t.hyp];
      tr.roi = t.roi;
      tr.level = t.level;
      tr.depth = DepthImage(t.roi.width, t.roi.height);
      tr.color = Image<Rgba8>(t.roi.width, t.roi.height);
      tr.hsv = Image<Rgba8>(t.roi.width, t.roi.height);
      const size_t n = static_cast<size_t>(t.roi.area());
      std::memcpy(tr.depth.data.data(), base + offsets[k], n * 4);
      std::memcpy(tr.color.data.data(), base + offsets[k] + n * 4, n * 4);
      std::memcpy(tr.hsv.data.data(), base + offsets[k] + n * 8, n * 4);
    }
  }
  return out;
}

Result<FullFrameRender> GpuRenderer::render_full(const Camera& camera, const std::vector<Hypothesis>& hyps) {
  stats_ = {};
  gpu::RendererState& st = impl_->state;
  auto placed = st.plan(camera, hyps, true);
  if (!placed) return placed.error();
  FullFrameRender out;
  out.depth = DepthImage(camera.width, camera.height);
  out.color = Image<Rgba8>(camera.width, camera.height);
  out.instance = Image<int32_t>(camera.width, camera.height);
  if (placed->empty()) return out;
  if (Status s = st.ensure_atlas(std::max({st.options.atlas_size, camera.width, camera.height})); !s)
    return s.error();
  std::vector<gpu::Placement> page = std::move(placed).value();  // x = y = 0 for all
  std::vector<VkDeviceSize> offsets;
  const std::vector<VkImage> planes = {st.att_depth.image, st.att_color.image, st.att_id.image};
  if (Status s = impl_->draw_and_read(camera, hyps, page, true, planes, offsets, stats_); !s) return s.error();
  const auto* base = static_cast<const uint8_t*>(impl_->readback.mapped);
  const size_t n = static_cast<size_t>(camera.width) * camera.height;
  std::memcpy(out.depth.data.data(), base, n * 4);
  std::memcpy(out.color.data.data(), base + n * 4, n * 4);
  std::memcpy(out.instance.data.data(), base + n * 8, n * 4);
  return out;
}

}  // namespace hvs
