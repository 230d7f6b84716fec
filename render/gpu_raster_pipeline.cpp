#include "render/gpu_raster_pipeline.hpp"

#include <array>
#include <vector>
#include <cstdint>
#include <cstring>

#include "shaders/raster.frag.spv.h"
#include "shaders/raster_score.frag.spv.h"
#include "shaders/raster.vert.spv.h"

namespace hvs::gpu {

Result<vk::ShaderModule> make_shader(VkDevice dev, const uint32_t* code, size_t bytes) {
  VkShaderModuleCreateInfo ci{VK_STRUCTURE_TYPE_SHADER_MODULE_CREATE_INFO};
  ci.codeSize = bytes;
  ci.pCode = code;
  VkShaderModule m;
  if (VkResult r = vkCreateShaderModule(dev, &ci, nullptr, &m); r != VK_SUCCESS)
    return vk::vk_error("vkCreateShaderModule", r);
  return vk::ShaderModule(dev, m);
}

namespace {

/// Colour attachments `colors`, then the z-buffer.
Result<vk::RenderPass> make_render_pass(VkDevice dev, const std::vector<VkFormat>& colors_formats) {
  const uint32_t nc = static_cast<uint32_t>(colors_formats.size());
  const uint32_t N = nc + 1;
  std::vector<VkAttachmentDescription> att(N);
  std::vector<VkFormat> formats = colors_formats;
  formats.push_back(kZBufferFormat);
  for (uint32_t i = 0; i < N; ++i) {
    const bool color = i < nc;
    att[i].format = formats[i];
    att[i].samples = VK_SAMPLE_COUNT_1_BIT;
    // Tiles are cleared one by one with vkCmdClearAttachments; the rest of the atlas is never read.
    att[i].loadOp = VK_ATTACHMENT_LOAD_OP_DONT_CARE;
    att[i].storeOp = color ? VK_ATTACHMENT_STORE_OP_STORE : VK_ATTACHMENT_STORE_OP_DONT_CARE;
    att[i].stencilLoadOp = VK_ATTACHMENT_LOAD_OP_DONT_CARE;
    att[i].stencilStoreOp = VK_ATTACHMENT_STORE_OP_DONT_CARE;
    att[i].initialLayout = VK_IMAGE_LAYOUT_UNDEFINED;
    // GENERAL: read back by transfers and read in place by the scoring compute shaders.
    att[i].finalLayout = color ? VK_IMAGE_LAYOUT_GENERAL : VK_IMAGE_LAYOUT_DEPTH_STENCIL_ATTACHMENT_OPTIMAL;
  }
  std::vector<VkAttachmentReference> colors(nc);
  for (uint32_t i = 0; i < nc; ++i) colors[i] = {i, VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL};
  VkAttachmentReference depth{nc, VK_IMAGE_LAYOUT_DEPTH_STENCIL_ATTACHMENT_OPTIMAL};
  VkSubpassDescription sub{};
  sub.pipelineBindPoint = VK_PIPELINE_BIND_POINT_GRAPHICS;
  sub.colorAttachmentCount = nc;
  sub.pColorAttachments = colors.data();
  sub.pDepthStencilAttachment = &depth;
  // Make the attachment writes visible to the transfer that reads the tiles back (and to later compute).
  VkSubpassDependency dep{};
  dep.srcSubpass = 0;
  dep.dstSubpass = VK_SUBPASS_EXTERNAL;
  dep.srcStageMask = VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT;
  dep.dstStageMask = VK_PIPELINE_STAGE_TRANSFER_BIT | VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT;
  dep.srcAccessMask = VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT;
  dep.dstAccessMask = VK_ACCESS_TRANSFER_READ_BIT | VK_ACCESS_SHADER_READ_BIT;
  VkSubpassDependency dep_in{};
  dep_in.srcSubpass = VK_SUBPASS_EXTERNAL;
  dep_in.dstSubpass = 0;
  dep_in.srcStageMask = VK_PIPELINE_STAGE_TRANSFER_BIT | VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT;
  dep_in.dstStageMask = VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT | VK_PIPELINE_STAGE_EARLY_FRAGMENT_TESTS_BIT;
  dep_in.srcAccessMask = VK_ACCESS_TRANSFER_READ_BIT | VK_ACCESS_SHADER_READ_BIT;
  dep_in.dstAccessMask = VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT | VK_ACCESS_DEPTH_STENCIL_ATTACHMENT_WRITE_BIT;
  VkSubpassDependency deps[2] = {dep_in, dep};
  VkRenderPassCreateInfo ci{VK_STRUCTURE_TYPE_RENDER_PASS_CREATE_INFO};
  ci.attachmentCount = N;
  ci.pAttachments = att.data();
  ci.subpassCount = 1;
  ci.pSubpasses = &sub;
  ci.dependencyCount = 2;
  ci.pDependencies = deps;
  VkRenderPass rp;
  if (VkResult r = vkCreateRenderPass(dev, &ci, nullptr, &rp); r != VK_SUCCESS)
    return vk::vk_error("vkCreateRenderPass", r);
  return vk::RenderPass(dev, rp);
}

Result<vk::DescriptorSetLayout> make_set_layout(VkDevice dev, VkDescriptorType type, VkShaderStageFlags stages) {
  VkDescriptorSetLayoutBinding b{};
  b.binding = 0;
  b.descriptorType = type;
  b.descriptorCount = 1;
  b.stageFlags = stages;
  VkDescriptorSetLayoutCreateInfo ci{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_LAYOUT_CREATE_INFO};
  ci.bindingCount = 1;
  ci.pBindings = &b;
  VkDescriptorSetLayout l;
  if (VkResult r = vkCreateDescriptorSetLayout(dev, &ci, nullptr, &l); r != VK_SUCCESS)
    return vk::vk_error("vkCreateDescriptorSetLayout", r);
  return vk::DescriptorSetLayout(dev, l);
}

/// One render pass + pipeline over `colors` attachments with the given fragment shader.
Result<RasterVariant> make_variant(VkDevice dev, VkPipelineLayout layout, const std::vector<VkFormat>& colors,
                                   const uint32_t* frag, size_t frag_bytes) {
  RasterVariant out;
  out.color_attachments = static_cast<uint32_t>(colors.size());
  auto rp = make_render_pass(dev, colors);
  if (!rp) return rp.error();
  out.render_pass = std::move(rp).value();
  auto vs = make_shader(dev, hvs_raster_vert, sizeof(hvs_raster_vert));
  if (!vs) return vs.error();
  auto fs = make_shader(dev, frag, frag_bytes);
  if (!fs) return fs.error();
  VkPipelineShaderStageCreateInfo stages[2]{};
  stages[0] = {VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO, nullptr, 0, VK_SHADER_STAGE_VERTEX_BIT, *vs, "main",
               nullptr};
  stages[1] = {VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO, nullptr, 0, VK_SHADER_STAGE_FRAGMENT_BIT, *fs, "main",
               nullptr};

  VkVertexInputBindingDescription binding{0, sizeof(RenderVertex), VK_VERTEX_INPUT_RATE_VERTEX};
  VkVertexInputAttributeDescription attrs[5] = {
      {0, 0, VK_FORMAT_R32G32B32_SFLOAT, offsetof(RenderVertex, pos)},
      {1, 0, VK_FORMAT_R32G32B32_SFLOAT, offsetof(RenderVertex, normal)},
      {2, 0, VK_FORMAT_R32G32_SFLOAT, offsetof(RenderVertex, uv)},
      {3, 0, VK_FORMAT_R32G32_SFLOAT, offsetof(RenderVertex, disc)},
      {4, 0, VK_FORMAT_R8G8B8A8_UNORM, offsetof(RenderVertex, color)},
  };
  VkPipelineVertexInputStateCreateInfo vi{VK_STRUCTURE_TYPE_PIPELINE_VERTEX_INPUT_STATE_CREATE_INFO};
  vi.vertexBindingDescriptionCount = 1;
  vi.pVertexBindingDescriptions = &binding;
  vi.vertexAttributeDescriptionCount = 5;
  vi.pVertexAttributeDescriptions = attrs;
  VkPipelineInputAssemblyStateCreateInfo ia{VK_STRUCTURE_TYPE_PIPELINE_INPUT_ASSEMBLY_STATE_CREATE_INFO};
  ia.topology = VK_PRIMITIVE_TOPOLOGY_TRIANGLE_LIST;
  VkPipelineViewportStateCreateInfo vp{VK_STRUCTURE_TYPE_PIPELINE_VIEWPORT_STATE_CREATE_INFO};
  vp.viewportCount = 1;
  vp.scissorCount = 1;
  VkPipelineRasterizationStateCreateInfo rs{VK_STRUCTURE_TYPE_PIPELINE_RASTERIZATION_STATE_CREATE_INFO};
  rs.polygonMode = VK_POLYGON_MODE_FILL;
  rs.cullMode = VK_CULL_MODE_NONE;
  rs.frontFace = VK_FRONT_FACE_COUNTER_CLOCKWISE;
  rs.lineWidth = 1.0f;
  VkPipelineMultisampleStateCreateInfo ms{VK_STRUCTURE_TYPE_PIPELINE_MULTISAMPLE_STATE_CREATE_INFO};
  ms.rasterizationSamples = VK_SAMPLE_COUNT_1_BIT;
  VkPipelineDepthStencilStateCreateInfo ds{VK_STRUCTURE_TYPE_PIPELINE_DEPTH_STENCIL_STATE_CREATE_INFO};
  ds.depthTestEnable = VK_TRUE;
  ds.depthWriteEnable = VK_TRUE;
  ds.depthCompareOp = VK_COMPARE_OP_LESS;
  std::vector<VkPipelineColorBlendAttachmentState> blend(colors.size());
  for (auto& b : blend) b.colorWriteMask = 0xF;
  VkPipelineColorBlendStateCreateInfo cb{VK_STRUCTURE_TYPE_PIPELINE_COLOR_BLEND_STATE_CREATE_INFO};
  cb.attachmentCount = static_cast<uint32_t>(blend.size());
  cb.pAttachments = blend.data();
  VkDynamicState dyn[2] = {VK_DYNAMIC_STATE_VIEWPORT, VK_DYNAMIC_STATE_SCISSOR};
  VkPipelineDynamicStateCreateInfo dy{VK_STRUCTURE_TYPE_PIPELINE_DYNAMIC_STATE_CREATE_INFO};
  dy.dynamicStateCount = 2;
  dy.pDynamicStates = dyn;

  VkGraphicsPipelineCreateInfo pci{VK_STRUCTURE_TYPE_GRAPHICS_PIPELINE_CREATE_INFO};
  pci.stageCount = 2;
  pci.pStages = stages;
  pci.pVertexInputState = &vi;
  pci.pInputAssemblyState = &ia;
  pci.pViewportState = &vp;
  pci.pRasterizationState = &rs;
  pci.pMultisampleState = &ms;
  pci.pDepthStencilState = &ds;
  pci.pColorBlendState = &cb;
  pci.pDynamicState = &dy;
  pci.layout = layout;
  pci.renderPass = out.render_pass;
  VkPipeline pipe;
  if (VkResult r = vkCreateGraphicsPipelines(dev, VK_NULL_HANDLE, 1, &pci, nullptr, &pipe); r != VK_SUCCESS)
    return vk::vk_error("vkCreateGraphicsPipelines", r);
  out.pipeline = vk::Pipeline(dev, pipe);
  return out;
}


}  // namespace

Result<RasterPipeline> create_raster_pipeline(const vk::Context& ctx) {
  VkDevice dev = ctx.device();
  RasterPipeline out;
  auto l0 = make_set_layout(dev, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, VK_SHADER_STAGE_VERTEX_BIT);
  if (!l0) return l0.error();
  out.instance_layout = std::move(l0).value();
  auto l1 = make_set_layout(dev, VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER, VK_SHADER_STAGE_FRAGMENT_BIT);
  if (!l1) return l1.error();
  out.texture_layout = std::move(l1).value();

  VkDescriptorSetLayout sets[2] = {out.instance_layout, out.texture_layout};
  VkPushConstantRange push{VK_SHADER_STAGE_VERTEX_BIT | VK_SHADER_STAGE_FRAGMENT_BIT, 0, sizeof(PushConstants)};
  VkPipelineLayoutCreateInfo lci{VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO};
  lci.setLayoutCount = 2;
  lci.pSetLayouts = sets;
  lci.pushConstantRangeCount = 1;
  lci.pPushConstantRanges = &push;
  VkPipelineLayout layout;
  if (VkResult r = vkCreatePipelineLayout(dev, &lci, nullptr, &layout); r != VK_SUCCESS)
    return vk::vk_error("vkCreatePipelineLayout", r);
  out.layout = vk::PipelineLayout(dev, layout);

  auto full = make_variant(dev, layout, {kDepthLinearFormat, kColorFormat, kIdFormat, kHsvFormat}, hvs_raster_frag,
                           sizeof(hvs_raster_frag));
  if (!full) return full.error();
  out.full = std::move(full).value();
  auto score = make_variant(dev, layout, {kDepthLinearFormat, kHsvFormat}, hvs_raster_score_frag,
                            sizeof(hvs_raster_score_frag));
  if (!score) return score.error();
  out.score = std::move(score).value();
  return out;
}

namespace {

void image_barrier(VkCommandBuffer cb, VkImage img, VkImageLayout from, VkImageLayout to, VkAccessFlags src_access,
                   VkAccessFlags dst_access, VkPipelineStageFlags src_stage, VkPipelineStageFlags dst_stage) {
  VkImageMemoryBarrier b{VK_STRUCTURE_TYPE_IMAGE_MEMORY_BARRIER};
  b.oldLayout = from;
  b.newLayout = to;
  b.srcAccessMask = src_access;
  b.dstAccessMask = dst_access;
  b.srcQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
  b.dstQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
  b.image = img;
  b.subresourceRange = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 1, 0, 1};
  vkCmdPipelineBarrier(cb, src_stage, dst_stage, 0, 0, nullptr, 0, nullptr, 1, &b);
}

}  // namespace

Result<GpuModel> upload_model(const vk::Context& ctx, const RenderModel& model, VkDescriptorPool pool,
                              VkDescriptorSetLayout texture_layout) {
  GpuModel out;
  const VkBufferUsageFlags vb = VK_BUFFER_USAGE_VERTEX_BUFFER_BIT | VK_BUFFER_USAGE_STORAGE_BUFFER_BIT;
  const VkBufferUsageFlags ib = VK_BUFFER_USAGE_INDEX_BUFFER_BIT | VK_BUFFER_USAGE_STORAGE_BUFFER_BIT;
  for (const RenderLevel& L : model.levels) {
    GpuLevel g;
    const VkDeviceSize vbytes = L.vertices.size() * sizeof(RenderVertex);
    const VkDeviceSize ibytes = L.indices.size() * sizeof(uint32_t);
    auto v = ctx.create_buffer(vbytes, vb, false);
    if (!v) return v.error();
    g.vertices = std::move(v).value();
    auto i = ctx.create_buffer(ibytes, ib, false);
    if (!i) return i.error();
    g.indices = std::move(i).value();
    if (Status s = ctx.upload(g.vertices, L.vertices.data(), vbytes); !s) return s.error();
    if (Status s = ctx.upload(g.indices, L.indices.data(), ibytes); !s) return s.error();
    g.index_count = static_cast<uint32_t>(L.indices.size());
    out.levels.push_back(std::move(g));
  }

  // Texture: staging buffer -> image, transitioned for sampling.
  const Image<Rgba8>& tex = model.texture;
  auto img = ctx.create_image(tex.width, tex.height, kColorFormat,
                              VK_IMAGE_USAGE_SAMPLED_BIT | VK_IMAGE_USAGE_TRANSFER_DST_BIT);
  if (!img) return img.error();
  out.texture = std::move(img).value();
  const VkDeviceSize tbytes = tex.data.size() * sizeof(Rgba8);
  auto staging = ctx.create_buffer(tbytes, VK_BUFFER_USAGE_TRANSFER_SRC_BIT, true);
  if (!staging) return staging.error();
  if (Status s = ctx.upload(*staging, tex.data.data(), tbytes); !s) return s.error();
  Status s = ctx.submit_and_wait([&](VkCommandBuffer cb) {
    image_barrier(cb, out.texture.image, VK_IMAGE_LAYOUT_UNDEFINED, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, 0,
                  VK_ACCESS_TRANSFER_WRITE_BIT, VK_PIPELINE_STAGE_TOP_OF_PIPE_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT);
    VkBufferImageCopy region{};
    region.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
    region.imageExtent = {static_cast<uint32_t>(tex.width), static_cast<uint32_t>(tex.height), 1};
    vkCmdCopyBufferToImage(cb, staging->buffer, out.texture.image, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, 1, &region);
    image_barrier(cb, out.texture.image, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL,
                  VK_ACCESS_TRANSFER_WRITE_BIT, VK_ACCESS_SHADER_READ_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT,
                  VK_PIPELINE_STAGE_FRAGMENT_SHADER_BIT);
  });
  if (!s) return s.error();

  VkSamplerCreateInfo sci{VK_STRUCTURE_TYPE_SAMPLER_CREATE_INFO};
  sci.magFilter = VK_FILTER_LINEAR;
  sci.minFilter = VK_FILTER_LINEAR;
  sci.mipmapMode = VK_SAMPLER_MIPMAP_MODE_NEAREST;
  sci.addressModeU = sci.addressModeV = sci.addressModeW = VK_SAMPLER_ADDRESS_MODE_REPEAT;
  sci.maxLod = 0.0f;
  VkSampler sampler;
  if (VkResult r = vkCreateSampler(ctx.device(), &sci, nullptr, &sampler); r != VK_SUCCESS)
    return vk::vk_error("vkCreateSampler", r);
  out.sampler = vk::Sampler(ctx.device(), sampler);

  VkDescriptorSetAllocateInfo dai{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO};
  dai.descriptorPool = pool;
  dai.descriptorSetCount = 1;
  dai.pSetLayouts = &texture_layout;
  if (VkResult r = vkAllocateDescriptorSets(ctx.device(), &dai, &out.texture_set); r != VK_SUCCESS)
    return vk::vk_error("vkAllocateDescriptorSets (texture)", r);
  VkDescriptorImageInfo ii{out.sampler, out.texture.view, VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL};
  VkWriteDescriptorSet w{VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET};
  w.dstSet = out.texture_set;
  w.descriptorCount = 1;
  w.descriptorType = VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER;
  w.pImageInfo = &ii;
  vkUpdateDescriptorSets(ctx.device(), 1, &w, 0, nullptr);
  return out;
}

}  // namespace hvs::gpu
