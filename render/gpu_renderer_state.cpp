#include <malloc.h>

#include <algorithm>
#include <cstring>
#include <tuple>

#include "render/gpu_renderer_impl.hpp"

namespace hvs::gpu {
namespace {

constexpr uint32_t kMaxModels = 4096;  // texture descriptor sets in the pool

void fill_instance(InstanceData& d, const Camera& cam, const Pose& T, const Rect& roi, int ax, int ay,
                   const RenderParams& p, int id, bool textured) {
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r) {
      double v = 0;
      if (r < 3 && c < 3) v = T.R(r, c);
      else if (r < 3 && c == 3) v = T.t(r);
      else if (r == 3 && c == 3) v = 1;
      d.model_view[c * 4 + r] = static_cast<float>(v);
    }
  const float intr[4] = {static_cast<float>(cam.fx), static_cast<float>(cam.fy), static_cast<float>(cam.cx),
                         static_cast<float>(cam.cy)};
  const float rect[4] = {static_cast<float>(roi.u0), static_cast<float>(roi.v0), static_cast<float>(roi.width),
                         static_cast<float>(roi.height)};
  const float atlas[4] = {static_cast<float>(ax), static_cast<float>(ay), static_cast<float>(p.near_m),
                          static_cast<float>(p.far_m)};
  std::memcpy(d.intrinsics, intr, sizeof intr);
  std::memcpy(d.roi, rect, sizeof rect);
  std::memcpy(d.atlas, atlas, sizeof atlas);
  d.misc[0] = id;
  d.misc[1] = textured ? 1 : 0;
  d.misc[2] = d.misc[3] = 0;
}

}  // namespace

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

Status RendererState::init() {
  if (options.keep_heap_mapped) {
    mallopt(M_MMAP_THRESHOLD, 256 << 20);
    mallopt(M_TRIM_THRESHOLD, 1 << 30);
  }
  auto p = create_raster_pipeline(ctx);
  if (!p) return p.error();
  pipe = std::move(p).value();
  VkDescriptorPoolSize sizes[2] = {{VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 4},
                                   {VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER, kMaxModels}};
  VkDescriptorPoolCreateInfo dpi{VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO};
  dpi.flags = VK_DESCRIPTOR_POOL_CREATE_FREE_DESCRIPTOR_SET_BIT;
  dpi.maxSets = kMaxModels + 4;
  dpi.poolSizeCount = 2;
  dpi.pPoolSizes = sizes;
  VkDescriptorPool dp;
  if (VkResult r = vkCreateDescriptorPool(ctx.device(), &dpi, nullptr, &dp); r != VK_SUCCESS)
    return vk::vk_error("vkCreateDescriptorPool", r);
  pool = vk::DescriptorPool(ctx.device(), dp);
  VkDescriptorSetLayout l = pipe.instance_layout;
  VkDescriptorSetAllocateInfo dai{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO};
  dai.descriptorPool = dp;
  dai.descriptorSetCount = 1;
  dai.pSetLayouts = &l;
  if (VkResult r = vkAllocateDescriptorSets(ctx.device(), &dai, &instance_set); r != VK_SUCCESS)
    return vk::vk_error("vkAllocateDescriptorSets (instances)", r);
  if (Status s = ensure_instances(64); !s) return s;
  return ensure_atlas(options.atlas_size);
}

Status RendererState::ensure_atlas(int side) {
  if (side <= atlas_side) return {};
  const VkImageUsageFlags use = VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT | VK_IMAGE_USAGE_TRANSFER_SRC_BIT |
                                VK_IMAGE_USAGE_STORAGE_BIT | VK_IMAGE_USAGE_SAMPLED_BIT;
  const uint32_t s = static_cast<uint32_t>(side);
  auto d = ctx.create_image(s, s, kDepthLinearFormat, use);
  if (!d) return d.error();
  auto c = ctx.create_image(s, s, kColorFormat, use);
  if (!c) return c.error();
  auto i = ctx.create_image(s, s, kIdFormat, use);
  if (!i) return i.error();
  auto h = ctx.create_image(s, s, kHsvFormat, use);
  if (!h) return h.error();
  auto z = ctx.create_image(s, s, kZBufferFormat, VK_IMAGE_USAGE_DEPTH_STENCIL_ATTACHMENT_BIT);
  if (!z) return z.error();
  framebuffer.reset();
  score_framebuffer.reset();
  att_depth = std::move(d).value();
  att_color = std::move(c).value();
  att_id = std::move(i).value();
  att_hsv = std::move(h).value();
  att_z = std::move(z).value();
  const VkImageView views[kColorAttachments + 1] = {att_depth.view, att_color.view, att_id.view, att_hsv.view,
                                                    att_z.view};
  const VkImageView score_views[3] = {att_depth.view, att_hsv.view, att_z.view};
  for (const auto& [rp, v, n, fbo] : {std::tuple{pipe.full.render_pass.get(), views, 5u, &framebuffer},
                                      std::tuple{pipe.score.render_pass.get(), score_views, 3u, &score_framebuffer}}) {
    VkFramebufferCreateInfo fci{VK_STRUCTURE_TYPE_FRAMEBUFFER_CREATE_INFO};
    fci.renderPass = rp;
    fci.attachmentCount = n;
    fci.pAttachments = v;
    fci.width = fci.height = s;
    fci.layers = 1;
    VkFramebuffer fb;
    if (VkResult r = vkCreateFramebuffer(ctx.device(), &fci, nullptr, &fb); r != VK_SUCCESS)
      return vk::vk_error("vkCreateFramebuffer", r);
    *fbo = vk::Framebuffer(ctx.device(), fb);
  }
  atlas_side = side;
  ++atlas_generation;
  return {};
}

Status RendererState::ensure_instances(size_t count) {
  const VkDeviceSize need = std::max<size_t>(count, 64) * sizeof(InstanceData);
  if (instances.buffer && instances.size >= need) return {};
  auto b = ctx.create_buffer(need * 2, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT, true);
  if (!b) return b.error();
  instances = std::move(b).value();
  VkDescriptorBufferInfo bi{instances.buffer, 0, VK_WHOLE_SIZE};
  VkWriteDescriptorSet w{VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET};
  w.dstSet = instance_set;
  w.descriptorCount = 1;
  w.descriptorType = VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
  w.pBufferInfo = &bi;
  vkUpdateDescriptorSets(ctx.device(), 1, &w, 0, nullptr);
  return {};
}

Result<const GpuModel*> RendererState::model_on_device(const RenderModel& m) {
  auto it = models.find(m.model_id);
  if (it != models.end()) return &it->second;
  if (models.size() >= kMaxModels) return Error{"GPU model cache is full (" + std::to_string(kMaxModels) + " models)"};
  auto g = upload_model(ctx, m, pool, pipe.texture_layout);
  if (!g) return Error{"uploading model " + std::to_string(m.model_id) + ": " + g.message(), g.error().code};
  return &models.emplace(m.model_id, std::move(g).value()).first->second;
}

Result<std::vector<Placement>> RendererState::plan(const Camera& cam, const std::vector<Hypothesis>& hyps, bool full) {
  if (Status s = cam.validate(); !s) return s.error();
  std::vector<Placement> out;
  out.reserve(hyps.size());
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

Result<std::vector<const GpuModel*>> RendererState::prepare_page(const Camera& cam, const std::vector<Hypothesis>& hyps,
                                                                 std::vector<Placement>& page, bool full) {
  // Group by (model, level) so each group is one instanced draw.
  std::stable_sort(page.begin(), page.end(), [](const Placement& a, const Placement& b) {
    return std::pair(a.model->model_id, a.level) < std::pair(b.model->model_id, b.level);
  });
  if (Status s = ensure_instances(page.size()); !s) return s.error();
  auto* inst = static_cast<InstanceData*>(instances.mapped);
  for (size_t k = 0; k < page.size(); ++k) {
    const Placement& t = page[k];
    fill_instance(inst[k], cam, hyps[t.hyp].T_cam_model, t.roi, t.x, t.y, params, full ? t.hyp + 1 : 0,
                  t.model->textured);
  }
  ctx.flush(instances);
  std::vector<const GpuModel*> gms(page.size());
  for (size_t k = 0; k < page.size(); ++k) {
    auto g = model_on_device(*page[k].model);
    if (!g) return g.error();
    gms[k] = *g;
  }
  return gms;
}

void RendererState::record_raster(VkCommandBuffer cb, const std::vector<Placement>& page,
                                  const std::vector<const GpuModel*>& gms, int tiles, GpuRenderStats& stats,
                                  bool score_only) {
  const RasterVariant& variant = score_only ? pipe.score : pipe.full;
  const uint32_t nc = variant.color_attachments;
  VkRenderPassBeginInfo rbi{VK_STRUCTURE_TYPE_RENDER_PASS_BEGIN_INFO};
  rbi.renderPass = variant.render_pass;
  rbi.framebuffer = score_only ? score_framebuffer : framebuffer;
  const uint32_t side = static_cast<uint32_t>(atlas_side);
  rbi.renderArea = {{0, 0}, {side, side}};
  vkCmdBeginRenderPass(cb, &rbi, VK_SUBPASS_CONTENTS_INLINE);
  std::vector<VkClearRect> rects;
  rects.reserve(tiles);
  for (int k = 0; k < tiles; ++k)
    rects.push_back({{{page[k].x, page[k].y},
                      {static_cast<uint32_t>(page[k].roi.width), static_cast<uint32_t>(page[k].roi.height)}},
                     0,
                     1});
  VkClearAttachment clears[kColorAttachments + 1]{};
  for (uint32_t a = 0; a < nc; ++a) {
    clears[a].aspectMask = VK_IMAGE_ASPECT_COLOR_BIT;
    clears[a].colorAttachment = a;
  }
  clears[nc].aspectMask = VK_IMAGE_ASPECT_DEPTH_BIT;
  clears[nc].clearValue.depthStencil = {1.0f, 0};
  vkCmdClearAttachments(cb, nc + 1, clears, static_cast<uint32_t>(rects.size()), rects.data());

  VkViewport vp{0, 0, static_cast<float>(side), static_cast<float>(side), 0, 1};
  VkRect2D sc{{0, 0}, {side, side}};
  vkCmdSetViewport(cb, 0, 1, &vp);
  vkCmdSetScissor(cb, 0, 1, &sc);
  vkCmdBindPipeline(cb, VK_PIPELINE_BIND_POINT_GRAPHICS, variant.pipeline);
  PushConstants pc{{static_cast<float>(side), static_cast<float>(side)}, params.ambient, 0};
  vkCmdPushConstants(cb, pipe.layout, VK_SHADER_STAGE_VERTEX_BIT | VK_SHADER_STAGE_FRAGMENT_BIT, 0, sizeof(pc), &pc);
  vkCmdBindDescriptorSets(cb, VK_PIPELINE_BIND_POINT_GRAPHICS, pipe.layout, 0, 1, &instance_set, 0, nullptr);
  for (size_t k = 0; k < page.size();) {
    size_t e = k;
    while (e < page.size() && page[e].model == page[k].model && page[e].level == page[k].level) ++e;
    const GpuLevel& L = gms[k]->levels[page[k].level];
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
  ++stats.pages;
  for (int k = 0; k < tiles; ++k) stats.tile_pixels += page[k].roi.area();
}

VkDeviceSize RendererState::tile_plane_offsets(const std::vector<Placement>& page, int tiles, size_t planes,
                                              std::vector<VkDeviceSize>& offsets) {
  offsets.assign(page.size(), 0);
  VkDeviceSize total = 0;
  for (int k = 0; k < tiles; ++k) {
    offsets[k] = total;
    total += static_cast<VkDeviceSize>(page[k].roi.area()) * 4 * planes;
  }
  return total;
}

void RendererState::record_tile_copies(VkCommandBuffer cb, const std::vector<Placement>& page, int tiles,
                                       const std::vector<VkImage>& planes, VkBuffer buffer,
                                       const std::vector<VkDeviceSize>& offsets) {
  if (tiles <= 0) return;
  std::vector<VkImageMemoryBarrier> to_src;
  for (VkImage img : planes) {
    VkImageMemoryBarrier b{VK_STRUCTURE_TYPE_IMAGE_MEMORY_BARRIER};
    b.srcAccessMask = VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT;
    b.dstAccessMask = VK_ACCESS_TRANSFER_READ_BIT;
    b.oldLayout = VK_IMAGE_LAYOUT_GENERAL;
    b.newLayout = VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL;
    b.srcQueueFamilyIndex = b.dstQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
    b.image = img;
    b.subresourceRange = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 1, 0, 1};
    to_src.push_back(b);
  }
  vkCmdPipelineBarrier(cb, VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT | VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT,
                       VK_PIPELINE_STAGE_TRANSFER_BIT, 0, 0, nullptr, 0, nullptr, static_cast<uint32_t>(to_src.size()),
                       to_src.data());
  std::vector<VkBufferImageCopy> regions(static_cast<size_t>(tiles));
  for (size_t p = 0; p < planes.size(); ++p) {
    for (int k = 0; k < tiles; ++k) {
      VkBufferImageCopy& r = regions[k];
      r = {};
      r.bufferOffset = offsets[k] + static_cast<VkDeviceSize>(page[k].roi.area()) * 4 * p;
      r.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
      r.imageOffset = {page[k].x, page[k].y, 0};
      r.imageExtent = {static_cast<uint32_t>(page[k].roi.width), static_cast<uint32_t>(page[k].roi.height), 1};
    }
    vkCmdCopyImageToBuffer(cb, planes[p], VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, buffer,
                           static_cast<uint32_t>(regions.size()), regions.data());
  }
}

}  // namespace hvs::gpu
