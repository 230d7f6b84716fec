#pragma once
// Single-owner RAII wrappers for Vulkan handles. Move-only; the owner destroys the handle.
#include <vulkan/vulkan.h>

#include <string>
#include <utility>

#include "core/result.hpp"

namespace hvs::vk {

/// Readable name of a VkResult ("VK_ERROR_OUT_OF_DEVICE_MEMORY").
const char* result_name(VkResult r);

/// Error "what failed: VK_ERROR_...".
/// A failed Vulkan call as an Error whose code says what a caller can do: DeviceLost (retry elsewhere), ResourceExhausted
/// (out of host or device memory), Internal otherwise.
inline Error vk_error(const std::string& what, VkResult r) {
  ErrorCode code = ErrorCode::Internal;
  if (r == VK_ERROR_DEVICE_LOST) code = ErrorCode::DeviceLost;
  else if (r == VK_ERROR_OUT_OF_HOST_MEMORY || r == VK_ERROR_OUT_OF_DEVICE_MEMORY || r == VK_ERROR_OUT_OF_POOL_MEMORY ||
           r == VK_ERROR_FRAGMENTED_POOL)
    code = ErrorCode::ResourceExhausted;
  return Error{what + " failed: " + result_name(r), code};
}

/// A handle owned together with the device that destroys it.
template <typename T, void (*Destroy)(VkDevice, T, const VkAllocationCallbacks*)>
class DeviceHandle {
 public:
  DeviceHandle() = default;
  DeviceHandle(VkDevice device, T handle) : device_(device), handle_(handle) {}
  DeviceHandle(DeviceHandle&& o) noexcept : device_(o.device_), handle_(std::exchange(o.handle_, VK_NULL_HANDLE)) {}
  DeviceHandle& operator=(DeviceHandle&& o) noexcept {
    if (this != &o) {
      reset();
      device_ = o.device_;
      handle_ = std::exchange(o.handle_, VK_NULL_HANDLE);
    }
    return *this;
  }
  DeviceHandle(const DeviceHandle&) = delete;
  DeviceHandle& operator=(const DeviceHandle&) = delete;
  ~DeviceHandle() { reset(); }

  void reset() {
    if (handle_ != VK_NULL_HANDLE) Destroy(device_, handle_, nullptr);
    handle_ = VK_NULL_HANDLE;
  }
  T get() const { return handle_; }
  operator T() const { return handle_; }  // NOLINT: pass straight into vk* calls
  explicit operator bool() const { return handle_ != VK_NULL_HANDLE; }

 private:
  VkDevice device_ = VK_NULL_HANDLE;
  T handle_ = VK_NULL_HANDLE;
};

using Buffer = DeviceHandle<VkBuffer, vkDestroyBuffer>;
using Image = DeviceHandle<VkImage, vkDestroyImage>;
using ImageView = DeviceHandle<VkImageView, vkDestroyImageView>;
using Sampler = DeviceHandle<VkSampler, vkDestroySampler>;
using Memory = DeviceHandle<VkDeviceMemory, vkFreeMemory>;
using ShaderModule = DeviceHandle<VkShaderModule, vkDestroyShaderModule>;
using Pipeline = DeviceHandle<VkPipeline, vkDestroyPipeline>;
using PipelineLayout = DeviceHandle<VkPipelineLayout, vkDestroyPipelineLayout>;
using DescriptorSetLayout = DeviceHandle<VkDescriptorSetLayout, vkDestroyDescriptorSetLayout>;
using DescriptorPool = DeviceHandle<VkDescriptorPool, vkDestroyDescriptorPool>;
using RenderPass = DeviceHandle<VkRenderPass, vkDestroyRenderPass>;
using Framebuffer = DeviceHandle<VkFramebuffer, vkDestroyFramebuffer>;
using CommandPool = DeviceHandle<VkCommandPool, vkDestroyCommandPool>;
using Fence = DeviceHandle<VkFence, vkDestroyFence>;

/// A buffer with its memory; `mapped` is non-null when the memory is host-visible (persistently mapped).
struct BufferAlloc {
  Memory memory;  // declared first: destroyed after the buffer
  Buffer buffer;
  VkDeviceSize size = 0;
  void* mapped = nullptr;
  bool host_coherent = false;
};

/// An image with its memory and a view.
struct ImageAlloc {
  Memory memory;
  Image image;
  ImageView view;
  VkFormat format = VK_FORMAT_UNDEFINED;
  uint32_t width = 0, height = 0;
};

}  // namespace hvs::vk
