#pragma once
// Internal to render/: the scaffolding of a compute pass, shared by the scorer (gpu_scorer.cpp) and the scene
// composition (gpu_compose.cpp): one descriptor set of storage images then storage buffers, a push-constant
// range, and pipelines from embedded SPIR-V.
#include <string>
#include <vector>

#include "render/vk_context.hpp"

namespace hvs::gpu {

struct ComputeBindings {
  vk::DescriptorSetLayout set_layout;
  vk::PipelineLayout layout;
  vk::DescriptorPool pool;
  VkDescriptorSet set = VK_NULL_HANDLE;  ///< allocated from `pool`, freed with it
};

/// Bindings 0 .. images-1 storage images, then `buffers` storage buffers, all for the compute stage; one set
/// allocated; `push_bytes` of push constants. `what` names the pass in the errors.
Result<ComputeBindings> make_compute_bindings(VkDevice dev, uint32_t images, uint32_t buffers, uint32_t push_bytes,
                                              const std::string& what);

/// Points the set's bindings at `images` (storage images, VK_IMAGE_LAYOUT_GENERAL) and then `buffers` (whole).
void write_compute_set(VkDevice dev, VkDescriptorSet set, const std::vector<VkImageView>& images,
                       const std::vector<VkBuffer>& buffers);

/// A compute pipeline ("main" of the embedded SPIR-V `code`, `bytes` long) with `layout`.
Result<vk::Pipeline> make_compute_pipeline(VkDevice dev, VkPipelineLayout layout, const uint32_t* code, size_t bytes,
                                           const std::string& what);

}  // namespace hvs::gpu
