#include "render/gpu_compute.hpp"

#include <vector>

#include "render/gpu_raster_pipeline.hpp"

namespace hvs::gpu {

Result<ComputeBindings> make_compute_bindings(VkDevice dev, uint32_t images, uint32_t buffers, uint32_t push_bytes,
                                              const std::string& what) {
  ComputeBindings out;
  std::vector<VkDescriptorSetLayoutBinding> b(images + buffers);
  for (uint32_t i = 0; i < b.size(); ++i) {
    b[i].binding = i;
    b[i].descriptorType = i < images ? VK_DESCRIPTOR_TYPE_STORAGE_IMAGE : VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
    b[i].descriptorCount = 1;
    b[i].stageFlags = VK_SHADER_STAGE_COMPUTE_BIT;
  }
  VkDescriptorSetLayoutCreateInfo lci{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_LAYOUT_CREATE_INFO};
  lci.bindingCount = static_cast<uint32_t>(b.size());
  lci.pBindings = b.data();
  VkDescriptorSetLayout sl;
  if (VkResult r = vkCreateDescriptorSetLayout(dev, &lci, nullptr, &sl); r != VK_SUCCESS)
    return vk::vk_error("vkCreateDescriptorSetLayout (" + what + ")", r);
  out.set_layout = vk::DescriptorSetLayout(dev, sl);
  VkPushConstantRange range{VK_SHADER_STAGE_COMPUTE_BIT, 0, push_bytes};
  VkPipelineLayoutCreateInfo pci{VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO};
  pci.setLayoutCount = 1;
  pci.pSetLayouts = &sl;
  pci.pushConstantRangeCount = 1;
  pci.pPushConstantRanges = &range;
  VkPipelineLayout pl;
  if (VkResult r = vkCreatePipelineLayout(dev, &pci, nullptr, &pl); r != VK_SUCCESS)
    return vk::vk_error("vkCreatePipelineLayout (" + what + ")", r);
  out.layout = vk::PipelineLayout(dev, pl);
  std::vector<VkDescriptorPoolSize> sizes;
  if (images) sizes.push_back({VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, images});
  if (buffers) sizes.push_back({VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, buffers});
  VkDescriptorPoolCreateInfo dpi{VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO};
  dpi.maxSets = 1;
  dpi.poolSizeCount = static_cast<uint32_t>(sizes.size());
  dpi.pPoolSizes = sizes.data();
  VkDescriptorPool dp;
  if (VkResult r = vkCreateDescriptorPool(dev, &dpi, nullptr, &dp); r != VK_SUCCESS)
    return vk::vk_error("vkCreateDescriptorPool (" + what + ")", r);
  out.pool = vk::DescriptorPool(dev, dp);
  VkDescriptorSetAllocateInfo dai{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO};
  dai.descriptorPool = dp;
  dai.descriptorSetCount = 1;
  dai.pSetLayouts = &sl;
  if (VkResult r = vkAllocateDescriptorSets(dev, &dai, &out.set); r != VK_SUCCESS)
    return vk::vk_error("vkAllocateDescriptorSets (" + what + ")", r);
  return out;
}

void write_compute_set(VkDevice dev, VkDescriptorSet set, const std::vector<VkImageView>& images,
                       const std::vector<VkBuffer>& buffers) {
  std::vector<VkDescriptorImageInfo> ii;
  for (VkImageView v : images) ii.push_back({VK_NULL_HANDLE, v, VK_IMAGE_LAYOUT_GENERAL});
  std::vector<VkDescriptorBufferInfo> bi;
  for (VkBuffer b : buffers) bi.push_back({b, 0, VK_WHOLE_SIZE});
  std::vector<VkWriteDescriptorSet> w(images.size() + buffers.size());
  for (uint32_t i = 0; i < w.size(); ++i) {
    w[i].sType = VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET;
    w[i].dstSet = set;
    w[i].dstBinding = i;
    w[i].descriptorCount = 1;
    if (i < images.size()) {
      w[i].descriptorType = VK_DESCRIPTOR_TYPE_STORAGE_IMAGE;
      w[i].pImageInfo = &ii[i];
    } else {
      w[i].descriptorType = VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
      w[i].pBufferInfo = &bi[i - images.size()];
    }
  }
  vkUpdateDescriptorSets(dev, static_cast<uint32_t>(w.size()), w.data(), 0, nullptr);
}

Result<vk::Pipeline> make_compute_pipeline(VkDevice dev, VkPipelineLayout layout, const uint32_t* code, size_t bytes,
                                           const std::string& what) {
  auto module = make_shader(dev, code, bytes);
  if (!module) return module.error();
  VkComputePipelineCreateInfo ci{VK_STRUCTURE_TYPE_COMPUTE_PIPELINE_CREATE_INFO};
  ci.stage = {VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO, nullptr, 0, VK_SHADER_STAGE_COMPUTE_BIT,
              module->get(), "main", nullptr};
  ci.layout = layout;
  VkPipeline p;
  if (VkResult r = vkCreateComputePipelines(dev, VK_NULL_HANDLE, 1, &ci, nullptr, &p); r != VK_SUCCESS)
    return vk::vk_error("vkCreateComputePipelines (" + what + ")", r);
  return vk::Pipeline(dev, p);
}

}  // namespace hvs::gpu
