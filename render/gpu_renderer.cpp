#include "render/gpu_renderer.hpp"

#include <malloc.h>

#include <algorithm>
#include <cstring>
#include <numeric>

#include "render/gpu_raster_pipeline.hpp"

namespace hvs {
namespace {

constexpr uint32_t kMaxModels = 4096;  // texture descriptor sets in the pool

/// A tile placed in the atlas.
struct Placement {
  int hyp = -1;   // hypothesis index
  Rect roi;       // in the frame
  int x = 0, y = 0;  // in the atlas
  int level = 0;
  const RenderModel* model = nullptr;
};

/// Shelf packing: tiles sorted by height, left to right; a new page when the atlas is full.
std::vector<std::vector<Placement>> pack_pages(std::vector<Placement> tiles, int atlas) {
  std::stable_sort(tiles.begin(), tiles.end(),
                   [](const Placement& a, const Placement& b) { return a.roi.height > b.roi.height; });
  std::vector<std::vector<Placement>> pages(1);
  int x = 0, y = 0, shelf = 0;
  for (Placement& t : tiles) {
    if (x + t.roi.width > atlas) {  // next shelf
      y += shelf;
      x = 0;
      shelf = 0;
    }
    if (y + t.roi.height > atlas) {  // next page
      pages.emplace_back();
      x = y = shelf = 0;
    }
    t.x = x;
    t.y = y;
    x += t.roi.width;
    shelf = std::max(shelf, t.roi.height);
    pages.back().push_back(t);
  }
  if (pages.back().empty()) pages.pop_back();
  return pages;
}

void fill_instance(gpu::InstanceData& d, const Camera& cam, const Pose& T, const Rect& roi, int ax, int ay,
                   const RenderParams& p, int id, bool textured) {
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r) {
      double v = 0;
      if (r < 3 && c < 3) v = T.R(r, c);
      else if (r < 3 && c == 3) v = T.t(r);
      else if (r == 3 && c == 3) v = 1;
      d.model_view[c * 4 + r] = static_cast<float>(v);
    }
  d.intrinsics[0] = static_cast<float>(cam.fx);
  d.intrinsics[1] = static_cast<float>(cam.fy);
  d.intrinsics[2] = static_cast<float>(cam.cx);
  d.intrinsics[3] = static_cast<float>(cam.cy);
  d.roi[0] = static_cast<float>(roi.u0);
  d.roi[1] = static_cast<float>(roi.v0);
  d.roi[2] = static_cast<float>(roi.width);
  d.roi[3] = static_cast<float>(roi.height);
  d.atlas[0] = static_cast<float>(ax);
  d.atlas[1] = static_cast<float>(ay);
  d.atlas[2] = static_cast<float>(p.near_m);
  d.atlas[3] = static_cast<float>(p.far_m);
  d.misc[0] = id;
  d.misc[1] = textured ? 1 : 0;
  d.misc[2] = d.misc[3] = 0;
}

}  // namespace

struct GpuRenderer::Impl {
  const vk::Context& ctx;
  const RenderModelLibrary& library;
  RenderParams params;
  GpuRendererOptions options;
  gpu::RasterPipeline pipe;
  vk::DescriptorPool pool;
  VkDescriptorSet instance_set = VK_NULL_HANDLE;
  std::map<int, gpu::GpuModel> models;

  int atlas_side = 0;
  vk::ImageAlloc att_depth, att_color, att_id, att_z;
  vk::Framebuffer framebuffer;
  vk::BufferAlloc instances;  // host-visible
  vk::BufferAlloc readback;   // host-visible

  Impl(const vk::Context& c, const RenderModelLibrary& l) : ctx(c), library(l) {}

  Status ensure_atlas(int side) {
    if (side <= atlas_side) return {};
    const VkImageUsageFlags color_use = VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT | VK_IMAGE_USAGE_TRANSFER_SRC_BIT |
                                        VK_IMAGE_USAGE_STORAGE_BIT | VK_IMAGE_USAGE_SAMPLED_BIT;
    const uint32_t s = static_cast<uint32_t>(side);
    auto d = ctx.create_image(s, s, gpu::kDepthLinearFormat, color_use);
    if (!d) return d.error();
    auto c = ctx.create_image(s, s, gpu::kColorFormat, color_use);
    if (!c) return c.error();
    auto i = ctx.create_image(s, s, gpu::kIdFormat, color_use);
    if (!i) return i.error();
    auto z = ctx.create_image(s, s, gpu::kZBufferFormat, VK_IMAGE_USAGE_DEPTH_STENCIL_ATTACHMENT_BIT);
    if (!z) return z.error();
    framebuffer.reset();
    att_depth = std::move(d).value();
    att_color = std::move(c).value();
    att_id = std::move(i).value();
    att_z = std::move(z).value();
    VkImageView views[4] = {att_depth.view, att_color.view, att_id.view, att_z.view};
    VkFramebufferCreateInfo fci{VK_STRUCTURE_TYPE_FRAMEBUFFER_CREATE_INFO};
    fci.renderPass = pipe.render_pass;
    fci.attachmentCount = 4;
    fci.pAttachments = views;
    fci.width = fci.height = s;
    fci.layers = 1;
    VkFramebuffer fb;
    if (VkResult r = vkCreateFramebuffer(ctx.device(), &fci, nullptr, &fb); r != VK_SUCCESS)
      return vk::vk_error("vkCreateFramebuffer", r);
    framebuffer = vk::Framebuffer(ctx.device(), fb);
    atlas_side = side;
    return {};
  }

  Status ensure_instances(size_t count) {
    const VkDeviceSize need = std::max<size_t>(count, 64) * sizeof(gpu::InstanceData);
    if (instances.buffer && instances.size >= need) return {};
    auto b = ctx.create_buffer(need * 2, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT, true);
    if (!b) return b.error();
    instances = std::move(b).value();
    instances.size = need * 2;
    VkDescriptorBufferInfo bi{instances.buffer, 0, VK_WHOLE_SIZE};
    VkWriteDescriptorSet w{VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET};
    w.dstSet = instance_set;
    w.descriptorCount = 1;
    w.descriptorType = VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
    w.pBufferInfo = &bi;
    vkUpdateDescriptorSets(ctx.device(), 1, &w, 0, nullptr);
    return {};
  }

  Status ensure_readback(VkDeviceSize bytes) {
    if (readback.buffer && readback.size >= bytes) return {};
    auto b = ctx.create_buffer(bytes + bytes / 2, VK_BUFFER_USAGE_TRANSFER_DST_BIT, true);
    if (!b) return b.error();
    readback = std::move(b).value();
    return {};
  }

  Result<const gpu::GpuModel*> model_on_device(const RenderModel& m) {
    auto it = models.find(m.model_id);
    if (it != models.end()) return &it->second;
    if (models.size() >= kMaxModels)
      return Error{"GPU model cache is full (" + std::to_string(kMaxModels) + " models)"};
    auto g = gpu::upload_model(ctx, m, pool, pipe.texture_layout);
    if (!g) return Error{"uploading model " + std::to_string(m.model_id) + ": " + g.message()};
    return &models.emplace(m.model_id, std::move(g).value()).first->second;
  }

  /// Draws one page of placements and reads back their rectangles of the chosen attachments.
  /// Layout of `readback` per tile: depth (float), colour (rgba8), then id (int) when `with_id`.
  Status draw_page(const Camera& cam, const std::vector<Hypothesis>& hyps, std::vector<Placement>& page, bool full,
                   bool with_id, std::vector<VkDeviceSize>& offsets, GpuRenderStats& stats) {
    // Group by (model, level) so each group is one instanced draw.
    std::stable_sort(page.begin(), page.end(), [](const Placement& a, const Placement& b) {
      return std::pair(a.model->model_id, a.level) < std::pair(b.model->model_id, b.level);
    });
    if (Status s = ensure_instances(page.size()); !s) return s;
    auto* inst = static_cast<gpu::InstanceData*>(instances.mapped);
    for (size_t k = 0; k < page.size(); ++k) {
      const Placement& t = page[k];
      fill_instance(inst[k], cam, hyps[t.hyp].T_cam_model, t.roi, t.x, t.y, params, full ? t.hyp + 1 : 0,
                    t.model->textured);
    }
    ctx.flush(instances);
    std::vector<const gpu::GpuModel*> gms(page.size());
    for (size_t k = 0; k < page.size(); ++k) {
      auto g = model_on_device(*page[k].model);
      if (!g) return g.error();
      gms[k] = *g;
    }

    // Readback offsets (a full frame is one tile shared by all placements).
    offsets.assign(page.size(), 0);
    VkDeviceSize total = 0;
    const int tiles = full ? 1 : static_cast<int>(page.size());
    const int planes = with_id ? 3 : 2;
    for (int k = 0; k < tiles; ++k) {
      offsets[k] = total;
      total += static_cast<VkDeviceSize>(page[k].roi.area()) * 4 * planes;
    }
    if (Status s = ensure_readback(total); !s) return s;

    return ctx.submit_and_wait([&](VkCommandBuffer cb) {
      VkRenderPassBeginInfo rbi{VK_STRUCTURE_TYPE_RENDER_PASS_BEGIN_INFO};
      rbi.renderPass = pipe.render_pass;
      rbi.framebuffer = framebuffer;
      rbi.renderArea = {{0, 0}, {static_cast<uint32_t>(atlas_side), static_cast<uint32_t>(atlas_side)}};
      vkCmdBeginRenderPass(cb, &rbi, VK_SUBPASS_CONTENTS_INLINE);
      std::vector<VkClearRect> rects;
      for (int k = 0; k < tiles; ++k)
        rects.push_back({{{page[k].x, page[k].y},
                          {static_cast<uint32_t>(page[k].roi.width), static_cast<uint32_t>(page[k].roi.height)}},
                         0,
                         1});
      VkClearAttachment clears[4]{};
      for (uint32_t a = 0; a < 3; ++a) {
        clears[a].aspectMask = VK_IMAGE_ASPECT_COLOR_BIT;
        clears[a].colorAttachment = a;
      }
      clears[3].aspectMask = VK_IMAGE_ASPECT_DEPTH_BIT;
      clears[3].clearValue.depthStencil = {1.0f, 0};
      vkCmdClearAttachments(cb, 4, clears, static_cast<uint32_t>(rects.size()), rects.data());

      VkViewport vp{0, 0, static_cast<float>(atlas_side), static_cast<float>(atlas_side), 0, 1};
      VkRect2D sc{{0, 0}, {static_cast<uint32_t>(atlas_side), static_cast<uint32_t>(atlas_side)}};
      vkCmdSetViewport(cb, 0, 1, &vp);
      vkCmdSetScissor(cb, 0, 1, &sc);
      vkCmdBindPipeline(cb, VK_PIPELINE_BIND_POINT_GRAPHICS, pipe.pipeline);
      gpu::PushConstants pc{{static_cast<float>(atlas_side), static_cast<float>(atlas_side)}, params.ambient, 0};
      vkCmdPushConstants(cb, pipe.layout, VK_SHADER_STAGE_VERTEX_BIT | VK_SHADER_STAGE_FRAGMENT_BIT, 0, sizeof(pc), &pc);
      vkCmdBindDescriptorSets(cb, VK_PIPELINE_BIND_POINT_GRAPHICS, pipe.layout, 0, 1, &instance_set, 0, nullptr);
      for (size_t k = 0; k < page.size();) {
        size_t e = k;
        while (e < page.size() && page[e].model == page[k].model && page[e].level == page[k].level) ++e;
        const gpu::GpuLevel& L = gms[k]->levels[page[k].level];
        VkDeviceSize zero = 0;
        VkBuffer vb = L.vertices.buffer;
        vkCmdBindVertexBuffers(cb, 0, 1, &vb, &zero);
        vkCmdBindIndexBuffer(cb, L.indices.buffer, 0, VK_INDEX_TYPE_UINT32);
        VkDescriptorSet ts = gms[k]->texture_set;
        vkCmdBindDescriptorSets(cb, VK_PIPELINE_BIND_POINT_GRAPHICS, pipe.layout, 1, 1, &ts, 0, nullptr);
        vkCmdDrawIndexed(cb, L.index_count, static_cast<uint32_t>(e - k), 0, 0, static_cast<uint32_t>(k));
        ++stats.draws;
        k = e;
      }
      vkCmdEndRenderPass(cb);

      // Copy each tile's rectangle of each plane into the readback buffer.
      const VkImage planes_img[3] = {att_depth.image, att_color.image, att_id.image};
      for (int p = 0; p < planes; ++p) {
        std::vector<VkBufferImageCopy> regions;
        for (int k = 0; k < tiles; ++k) {
          VkBufferImageCopy r{};
          r.bufferOffset = offsets[k] + static_cast<VkDeviceSize>(page[k].roi.area()) * 4 * p;
          r.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
          r.imageOffset = {page[k].x, page[k].y, 0};
          r.imageExtent = {static_cast<uint32_t>(page[k].roi.width), static_cast<uint32_t>(page[k].roi.height), 1};
          regions.push_back(r);
        }
        vkCmdCopyImageToBuffer(cb, planes_img[p], VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, readback.buffer,
                               static_cast<uint32_t>(regions.size()), regions.data());
      }
      VkMemoryBarrier mb{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
      mb.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
      mb.dstAccessMask = VK_ACCESS_HOST_READ_BIT;
      vkCmdPipelineBarrier(cb, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_HOST_BIT, 0, 1, &mb, 0, nullptr, 0,
                           nullptr);
      ++stats.pages;
      for (int k = 0; k < tiles; ++k) stats.tile_pixels += page[k].roi.area();
    });
  }

  /// Checks the request and resolves models, levels and tiles.
  Result<std::vector<Placement>> plan(const Camera& cam, const std::vector<Hypothesis>& hyps, bool full) {
    if (Status s = cam.validate(); !s) return s.error();
    std::vector<Placement> out;
    for (int i = 0; i < static_cast<int>(hyps.size()); ++i) {
      const Hypothesis& h = hyps[i];
      if (Status s = h.T_cam_model.validate(params.rotation_tolerance); !s)
        return Error{"hypothesis " + std::to_string(i) + " (model " + std::to_string(h.model_id) + "): " + s.message()};
      const RenderModel* m = library.find(h.model_id);
      if (!m) return Error{"hypothesis " + std::to_string(i) + ": unknown model id " + std::to_string(h.model_id)};
      Placement p;
      p.hyp = i;
      p.model = m;
      p.level = params.use_lod ? select_level(*m, cam, h.T_cam_model, params.max_error_px) : 0;
      if (full) {
        p.roi = {0, 0, cam.width, cam.height};
      } else {
        auto roi = hypothesis_roi(cam, *m, h.T_cam_model, params);
        if (!roi) continue;
        p.roi = *roi;
      }
      out.push_back(p);
    }
    return out;
  }
};

GpuRenderer::GpuRenderer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
GpuRenderer::~GpuRenderer() {
  if (impl_) vkDeviceWaitIdle(impl_->ctx.device());
}

size_t GpuRenderer::cached_models() const { return impl_->models.size(); }

Result<std::unique_ptr<GpuRenderer>> GpuRenderer::create(const vk::Context& context, const RenderModelLibrary& models,
                                                         const RenderParams& params,
                                                         const GpuRendererOptions& options) {
  if (Status s = params.validate(); !s) return s.error();
  if (options.atlas_size < 64 || options.atlas_size > 16384)
    return Error{"GpuRendererOptions: atlas_size must be in [64, 16384], got " + std::to_string(options.atlas_size)};
  if (options.keep_heap_mapped) {
    mallopt(M_MMAP_THRESHOLD, 256 << 20);
    mallopt(M_TRIM_THRESHOLD, 1 << 30);
  }
  auto impl = std::make_unique<Impl>(context, models);
  impl->params = params;
  impl->options = options;
  auto pipe = gpu::create_raster_pipeline(context);
  if (!pipe) return pipe.error();
  impl->pipe = std::move(pipe).value();

  VkDescriptorPoolSize sizes[2] = {{VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 4},
                                   {VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER, kMaxModels}};
  VkDescriptorPoolCreateInfo dpi{VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO};
  dpi.flags = VK_DESCRIPTOR_POOL_CREATE_FREE_DESCRIPTOR_SET_BIT;
  dpi.maxSets = kMaxModels + 4;
  dpi.poolSizeCount = 2;
  dpi.pPoolSizes = sizes;
  VkDescriptorPool pool;
  if (VkResult r = vkCreateDescriptorPool(context.device(), &dpi, nullptr, &pool); r != VK_SUCCESS)
    return vk::vk_error("vkCreateDescriptorPool", r);
  impl->pool = vk::DescriptorPool(context.device(), pool);
  VkDescriptorSetLayout l = impl->pipe.instance_layout;
  VkDescriptorSetAllocateInfo dai{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO};
  dai.descriptorPool = pool;
  dai.descriptorSetCount = 1;
  dai.pSetLayouts = &l;
  if (VkResult r = vkAllocateDescriptorSets(context.device(), &dai, &impl->instance_set); r != VK_SUCCESS)
    return vk::vk_error("vkAllocateDescriptorSets (instances)", r);
  if (Status s = impl->ensure_instances(64); !s) return s.error();
  if (Status s = impl->ensure_atlas(options.atlas_size); !s) return s.error();
  return std::unique_ptr<GpuRenderer>(new GpuRenderer(std::move(impl)));
}

Result<std::vector<TileRender>> GpuRenderer::render_tiles(const Camera& camera, const std::vector<Hypothesis>& hyps) {
  stats_ = {};
  auto placed = impl_->plan(camera, hyps, false);
  if (!placed) return placed.error();
  if (Status s = impl_->ensure_atlas(std::max({impl_->options.atlas_size, camera.width, camera.height})); !s)
    return s.error();
  std::vector<TileRender> out(hyps.size());
  for (int i = 0; i < static_cast<int>(hyps.size()); ++i) out[i].hypothesis = i;
  std::vector<VkDeviceSize> offsets;
  for (auto& page : pack_pages(std::move(placed).value(), impl_->atlas_side)) {
    if (Status s = impl_->draw_page(camera, hyps, page, false, false, offsets, stats_); !s) return s.error();
    impl_->ctx.invalidate(impl_->readback);
    const auto* base = static_cast<const uint8_t*>(impl_->readback.mapped);
    for (size_t k = 0; k < page.size(); ++k) {
      const Placement& t = page[k];
      TileRender& tr = out[t.hyp];
      tr.roi = t.roi;
      tr.level = t.level;
      tr.depth = DepthImage(t.roi.width, t.roi.height);
      tr.color = Image<Rgba8>(t.roi.width, t.roi.height);
      const size_t n = static_cast<size_t>(t.roi.area());
      std::memcpy(tr.depth.data.data(), base + offsets[k], n * 4);
      std::memcpy(tr.color.data.data(), base + offsets[k] + n * 4, n * 4);
    }
  }
  return out;
}

Result<FullFrameRender> GpuRenderer::render_full(const Camera& camera, const std::vector<Hypothesis>& hyps) {
  stats_ = {};
  auto placed = impl_->plan(camera, hyps, true);
  if (!placed) return placed.error();
  FullFrameRender out;
  out.depth = DepthImage(camera.width, camera.height);
  out.color = Image<Rgba8>(camera.width, camera.height);
  out.instance = Image<int32_t>(camera.width, camera.height);
  if (placed->empty()) return out;
  if (Status s = impl_->ensure_atlas(std::max({impl_->options.atlas_size, camera.width, camera.height})); !s)
    return s.error();
  std::vector<Placement> page = std::move(placed).value();  // x = y = 0 for all
  std::vector<VkDeviceSize> offsets;
  if (Status s = impl_->draw_page(camera, hyps, page, true, true, offsets, stats_); !s) return s.error();
  impl_->ctx.invalidate(impl_->readback);
  const auto* base = static_cast<const uint8_t*>(impl_->readback.mapped);
  const size_t n = static_cast<size_t>(camera.width) * camera.height;
  std::memcpy(out.depth.data.data(), base, n * 4);
  std::memcpy(out.color.data.data(), base + n * 4, n * 4);
  std::memcpy(out.instance.data.data(), base + n * 8, n * 4);
  return out;
}

}  // namespace hvs
