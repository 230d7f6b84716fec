#pragma once
// Internal to the Vulkan renderer: the raster pipeline, its render pass and the device copy of a model.
#include <vector>

#include "render/render_model.hpp"
#include "render/vk_context.hpp"

namespace hvs::gpu {

/// Attachment formats of the atlas, in render-pass order.
inline constexpr VkFormat kDepthLinearFormat = VK_FORMAT_R32_SFLOAT;  // linear Z [m]
inline constexpr VkFormat kColorFormat = VK_FORMAT_R8G8B8A8_UNORM;    // shaded sRGB albedo
inline constexpr VkFormat kIdFormat = VK_FORMAT_R32_SINT;             // instance id
inline constexpr VkFormat kHsvFormat = VK_FORMAT_R8G8B8A8_UNORM;      // hue, saturation, intensity, covered
inline constexpr int kColorAttachments = 4;                           // depth, colour, id, hsv; then the z-buffer
inline constexpr VkFormat kZBufferFormat = VK_FORMAT_D32_SFLOAT;

/// Per-hypothesis data of a batch, laid out as `Instance` in shaders/common.glsl (std430).
struct InstanceData {
  float model_view[16];  // column-major
  float intrinsics[4];   // fx, fy, cx, cy
  float roi[4];          // u0, v0, w, h
  float atlas[4];        // x, y, near, far
  int32_t misc[4];       // id, flags
};
static_assert(sizeof(InstanceData) == 128);

struct PushConstants {
  float atlas_size[2];
  float ambient;
  float pad;
};

/// A render pass and its pipeline over a set of the atlas attachments.
struct RasterVariant {
  vk::RenderPass render_pass;
  vk::Pipeline pipeline;
  uint32_t color_attachments = 0;
};

struct RasterPipeline {
  vk::DescriptorSetLayout instance_layout;  // set 0: instance buffer
  vk::DescriptorSetLayout texture_layout;   // set 1: albedo texture
  vk::PipelineLayout layout;
  RasterVariant full;   ///< depth, colour, id, hsv: for images back on the host
  RasterVariant score;  ///< depth, hsv: all the evidence shaders read (half the fragment output)
};

Result<RasterPipeline> create_raster_pipeline(const vk::Context& ctx);

/// A shader module from embedded SPIR-V (build/shaders/include/*.spv.h).
Result<vk::ShaderModule> make_shader(VkDevice dev, const uint32_t* code, size_t bytes);

/// One level of detail on the device.
struct GpuLevel {
  vk::BufferAlloc vertices;
  vk::BufferAlloc indices;
  uint32_t index_count = 0;
};

/// A model on the device: its levels, texture and the descriptor set that binds the texture.
struct GpuModel {
  std::vector<GpuLevel> levels;
  vk::ImageAlloc texture;
  vk::Sampler sampler;
  VkDescriptorSet texture_set = VK_NULL_HANDLE;  // owned by the renderer's pool
};

Result<GpuModel> upload_model(const vk::Context& ctx, const RenderModel& model, VkDescriptorPool pool,
                              VkDescriptorSetLayout texture_layout);

}  // namespace hvs::gpu
