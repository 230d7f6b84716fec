#pragma once
// Headless Vulkan: instance, physical device choice, one graphics+compute queue, and small helpers for
// buffers, images and one-shot submissions. No surface, no swapchain.
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "render/vk_handles.hpp"

namespace hvs::vk {

struct ValidationLog;

struct ContextOptions {
  std::string device_name;  ///< substring of the device name to use; empty = $HVS_VK_DEVICE, else best device
  bool validation = false;  ///< enable VK_LAYER_KHRONOS_validation when installed (also when $HVS_VK_VALIDATION=1)
};

/// One physical device as seen at start-up.
struct DeviceInfo {
  std::string name;
  VkPhysicalDeviceType type = VK_PHYSICAL_DEVICE_TYPE_OTHER;
  uint32_t api_version = 0;
};

class Context {
 public:
  /// Creates the instance and device. Preference without a name: discrete GPU, integrated GPU, virtual GPU,
  /// CPU (lavapipe). Errors name the device asked for and the devices found.
  static Result<std::unique_ptr<Context>> create(const ContextOptions& options = {});
  ~Context();
  Context(const Context&) = delete;
  Context& operator=(const Context&) = delete;

  VkInstance instance() const { return instance_; }
  VkPhysicalDevice physical_device() const { return physical_; }
  VkDevice device() const { return device_; }
  VkQueue queue() const { return queue_; }
  uint32_t queue_family() const { return queue_family_; }
  const VkPhysicalDeviceProperties& properties() const { return props_; }
  const DeviceInfo& info() const { return info_; }
  const std::vector<DeviceInfo>& devices_found() const { return found_; }
  bool validation_enabled() const { return validation_on_; }

  /// Validation-layer warnings and errors since start (empty when validation is off or clean).
  std::vector<std::string> validation_messages() const;
  void clear_validation_messages();

  /// Buffer with memory; `host_visible` asks for mappable memory (mapped persistently), otherwise device-local.
  Result<BufferAlloc> create_buffer(VkDeviceSize size, VkBufferUsageFlags usage, bool host_visible) const;
  /// 2D image with memory and a colour (or depth) view.
  Result<ImageAlloc> create_image(uint32_t w, uint32_t h, VkFormat format, VkImageUsageFlags usage) const;
  /// Records with `record` into a fresh command buffer, submits it and waits.
  Status submit_and_wait(const std::function<void(VkCommandBuffer)>& record) const;
  /// Uploads bytes into a device buffer (directly when mappable, else through a staging buffer).
  Status upload(const BufferAlloc& dst, const void* data, VkDeviceSize size) const;
  /// Invalidates a mapped non-coherent buffer before the host reads it.
  void invalidate(const BufferAlloc& buf) const;
  /// Flushes host writes to a mapped non-coherent buffer before the device reads it.
  void flush(const BufferAlloc& buf) const;

 private:
  Context() = default;
  Result<uint32_t> memory_type(uint32_t bits, VkMemoryPropertyFlags want, VkMemoryPropertyFlags prefer) const;

  VkInstance instance_ = VK_NULL_HANDLE;
  VkDebugUtilsMessengerEXT messenger_ = VK_NULL_HANDLE;
  VkPhysicalDevice physical_ = VK_NULL_HANDLE;
  VkDevice device_ = VK_NULL_HANDLE;
  VkQueue queue_ = VK_NULL_HANDLE;
  uint32_t queue_family_ = 0;
  VkPhysicalDeviceProperties props_{};
  VkPhysicalDeviceMemoryProperties mem_props_{};
  DeviceInfo info_;
  std::vector<DeviceInfo> found_;
  bool validation_on_ = false;
  CommandPool pool_;
  mutable std::mutex submit_mutex_;

  std::unique_ptr<ValidationLog> messages_;
};

}  // namespace hvs::vk
