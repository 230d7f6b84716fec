#include "render/vk_context.hpp"

#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <cstring>

namespace hvs::vk {

const char* result_name(VkResult r) {
  switch (r) {
#define HVS_VK_CASE(x) \
  case x:              \
    return #x;
    HVS_VK_CASE(VK_SUCCESS)
    HVS_VK_CASE(VK_NOT_READY)
    HVS_VK_CASE(VK_TIMEOUT)
    HVS_VK_CASE(VK_INCOMPLETE)
    HVS_VK_CASE(VK_ERROR_OUT_OF_HOST_MEMORY)
    HVS_VK_CASE(VK_ERROR_OUT_OF_DEVICE_MEMORY)
    HVS_VK_CASE(VK_ERROR_INITIALIZATION_FAILED)
    HVS_VK_CASE(VK_ERROR_DEVICE_LOST)
    HVS_VK_CASE(VK_ERROR_MEMORY_MAP_FAILED)
    HVS_VK_CASE(VK_ERROR_LAYER_NOT_PRESENT)
    HVS_VK_CASE(VK_ERROR_EXTENSION_NOT_PRESENT)
    HVS_VK_CASE(VK_ERROR_FEATURE_NOT_PRESENT)
    HVS_VK_CASE(VK_ERROR_INCOMPATIBLE_DRIVER)
    HVS_VK_CASE(VK_ERROR_TOO_MANY_OBJECTS)
    HVS_VK_CASE(VK_ERROR_FORMAT_NOT_SUPPORTED)
    HVS_VK_CASE(VK_ERROR_FRAGMENTED_POOL)
    HVS_VK_CASE(VK_ERROR_OUT_OF_POOL_MEMORY)
#undef HVS_VK_CASE
    default:
      return "VK_ERROR_(unknown)";
  }
}

/// Validation-layer messages collected by the debug messenger.
struct ValidationLog {
  std::mutex mutex;
  std::vector<std::string> list;
};

namespace {

VKAPI_ATTR VkBool32 VKAPI_CALL on_debug_message(VkDebugUtilsMessageSeverityFlagBitsEXT severity,
                                                VkDebugUtilsMessageTypeFlagsEXT,
                                                const VkDebugUtilsMessengerCallbackDataEXT* data, void* user) {
  if (severity < VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT) return VK_FALSE;
  auto* log = static_cast<ValidationLog*>(user);
  std::lock_guard lock(log->mutex);
  log->list.push_back(data && data->pMessage ? data->pMessage : "(no message)");
  return VK_FALSE;
}

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

const char* type_name(VkPhysicalDeviceType t) {
  switch (t) {
    case VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU: return "discrete GPU";
    case VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU: return "integrated GPU";
    case VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU: return "virtual GPU";
    case VK_PHYSICAL_DEVICE_TYPE_CPU: return "CPU";
    default: return "other";
  }
}

int type_rank(VkPhysicalDeviceType t) {
  switch (t) {
    case VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU: return 0;
    case VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU: return 1;
    case VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU: return 2;
    case VK_PHYSICAL_DEVICE_TYPE_CPU: return 3;
    default: return 4;
  }
}

bool has_layer(const char* name) {
  uint32_t n = 0;
  vkEnumerateInstanceLayerProperties(&n, nullptr);
  std::vector<VkLayerProperties> layers(n);
  vkEnumerateInstanceLayerProperties(&n, layers.data());
  return std::any_of(layers.begin(), layers.end(), [&](const auto& l) { return std::strcmp(l.layerName, name) == 0; });
}

bool env_flag(const char* name) {
  const char* v = std::getenv(name);
  return v && *v && std::strcmp(v, "0") != 0;
}

}  // namespace

Result<std::unique_ptr<Context>> Context::create(const ContextOptions& options) {
  std::unique_ptr<Context> ctx(new Context());
  ctx->messages_ = std::make_unique<ValidationLog>();

  const bool want_validation = options.validation || env_flag("HVS_VK_VALIDATION");
  const char* kValidation = "VK_LAYER_KHRONOS_validation";
  ctx->validation_on_ = want_validation && has_layer(kValidation);

  VkApplicationInfo app{VK_STRUCTURE_TYPE_APPLICATION_INFO};
  app.pApplicationName = "hvs";
  app.apiVersion = VK_API_VERSION_1_1;
  std::vector<const char*> layers, exts;
  if (ctx->validation_on_) {
    layers.push_back(kValidation);
    exts.push_back(VK_EXT_DEBUG_UTILS_EXTENSION_NAME);
  }
  VkDebugUtilsMessengerCreateInfoEXT dbg{VK_STRUCTURE_TYPE_DEBUG_UTILS_MESSENGER_CREATE_INFO_EXT};
  dbg.messageSeverity = VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT | VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT;
  dbg.messageType = VK_DEBUG_UTILS_MESSAGE_TYPE_GENERAL_BIT_EXT | VK_DEBUG_UTILS_MESSAGE_TYPE_VALIDATION_BIT_EXT |
                    VK_DEBUG_UTILS_MESSAGE_TYPE_PERFORMANCE_BIT_EXT;
  dbg.pfnUserCallback = on_debug_message;
  dbg.pUserData = ctx->messages_.get();

  VkInstanceCreateInfo ici{VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO};
  ici.pApplicationInfo = &app;
  ici.enabledLayerCount = static_cast<uint32_t>(layers.size());
  ici.ppEnabledLayerNames = layers.data();
  ici.enabledExtensionCount = static_cast<uint32_t>(exts.size());
  ici.ppEnabledExtensionNames = exts.data();
  if (ctx->validation_on_) ici.pNext = &dbg;
  if (VkResult r = vkCreateInstance(&ici, nullptr, &ctx->instance_); r != VK_SUCCESS)
    return Error{std::string("Vulkan: vkCreateInstance failed: ") + result_name(r) +
                 " (is a Vulkan driver installed? lavapipe comes with mesa-vulkan-drivers)"};
  if (ctx->validation_on_) {
    auto fn = reinterpret_cast<PFN_vkCreateDebugUtilsMessengerEXT>(
        vkGetInstanceProcAddr(ctx->instance_, "vkCreateDebugUtilsMessengerEXT"));
    if (fn) fn(ctx->instance_, &dbg, nullptr, &ctx->messenger_);
  }

  // Physical device: by name when asked, else the best type.
  uint32_t count = 0;
  vkEnumeratePhysicalDevices(ctx->instance_, &count, nullptr);
  std::vector<VkPhysicalDevice> phys(count);
  vkEnumeratePhysicalDevices(ctx->instance_, &count, phys.data());
  std::string list;
  for (VkPhysicalDevice p : phys) {
    VkPhysicalDeviceProperties pr;
    vkGetPhysicalDeviceProperties(p, &pr);
    ctx->found_.push_back({pr.deviceName, pr.deviceType, pr.apiVersion});
    list += (list.empty() ? "" : ", ") + std::string(pr.deviceName) + " (" + type_name(pr.deviceType) + ")";
  }
  if (phys.empty()) return Error{"Vulkan: no physical device found (install mesa-vulkan-drivers for lavapipe)"};

  std::string wanted = options.device_name;
  if (wanted.empty())
    if (const char* e = std::getenv("HVS_VK_DEVICE")) wanted = e;
  int best = -1;
  for (int i = 0; i < static_cast<int>(phys.size()); ++i) {
    // Needs a queue with graphics and compute.
    uint32_t nq = 0;
    vkGetPhysicalDeviceQueueFamilyProperties(phys[i], &nq, nullptr);
    std::vector<VkQueueFamilyProperties> qs(nq);
    vkGetPhysicalDeviceQueueFamilyProperties(phys[i], &nq, qs.data());
    bool ok = false;
    for (const auto& q : qs) ok |= (q.queueFlags & VK_QUEUE_GRAPHICS_BIT) && (q.queueFlags & VK_QUEUE_COMPUTE_BIT);
    if (!ok) continue;
    if (!wanted.empty()) {
      if (lower(ctx->found_[i].name).find(lower(wanted)) == std::string::npos) continue;
    }
    if (best < 0 || type_rank(ctx->found_[i].type) < type_rank(ctx->found_[best].type)) best = i;
  }
  if (best < 0) {
    if (!wanted.empty()) return Error{"Vulkan: no device matches \"" + wanted + "\"; found: " + list, ErrorCode::NotFound};
    return Error{"Vulkan: no device with a graphics+compute queue; found: " + list, ErrorCode::NotFound};
  }
  ctx->physical_ = phys[best];
  ctx->info_ = ctx->found_[best];
  vkGetPhysicalDeviceProperties(ctx->physical_, &ctx->props_);
  vkGetPhysicalDeviceMemoryProperties(ctx->physical_, &ctx->mem_props_);

  VkPhysicalDeviceFeatures have{};
  vkGetPhysicalDeviceFeatures(ctx->physical_, &have);
  if (!have.shaderClipDistance)
    return Error{"Vulkan: device " + ctx->info_.name + " lacks shaderClipDistance, which tile rendering needs"};

  uint32_t nq = 0;
  vkGetPhysicalDeviceQueueFamilyProperties(ctx->physical_, &nq, nullptr);
  std::vector<VkQueueFamilyProperties> qs(nq);
  vkGetPhysicalDeviceQueueFamilyProperties(ctx->physical_, &nq, qs.data());
  for (uint32_t i = 0; i < nq; ++i)
    if ((qs[i].queueFlags & VK_QUEUE_GRAPHICS_BIT) && (qs[i].queueFlags & VK_QUEUE_COMPUTE_BIT)) {
      ctx->queue_family_ = i;
      break;
    }

  const float prio = 1.0f;
  VkDeviceQueueCreateInfo qci{VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO};
  qci.queueFamilyIndex = ctx->queue_family_;
  qci.queueCount = 1;
  qci.pQueuePriorities = &prio;
  VkPhysicalDeviceFeatures enable{};
  enable.shaderClipDistance = VK_TRUE;
  enable.fragmentStoresAndAtomics = have.fragmentStoresAndAtomics;
  enable.shaderInt64 = have.shaderInt64;
  VkDeviceCreateInfo dci{VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO};
  dci.queueCreateInfoCount = 1;
  dci.pQueueCreateInfos = &qci;
  dci.pEnabledFeatures = &enable;
  if (VkResult r = vkCreateDevice(ctx->physical_, &dci, nullptr, &ctx->device_); r != VK_SUCCESS)
    return Error{"Vulkan: vkCreateDevice on " + ctx->info_.name + " failed: " + result_name(r)};
  vkGetDeviceQueue(ctx->device_, ctx->queue_family_, 0, &ctx->queue_);

  VkCommandPoolCreateInfo pci{VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO};
  pci.flags = VK_COMMAND_POOL_CREATE_TRANSIENT_BIT | VK_COMMAND_POOL_CREATE_RESET_COMMAND_BUFFER_BIT;
  pci.queueFamilyIndex = ctx->queue_family_;
  VkCommandPool pool;
  if (VkResult r = vkCreateCommandPool(ctx->device_, &pci, nullptr, &pool); r != VK_SUCCESS)
    return vk_error("vkCreateCommandPool", r);
  ctx->pool_ = CommandPool(ctx->device_, pool);
  return ctx;
}

Context::~Context() {
  if (device_) vkDeviceWaitIdle(device_);
  pool_.reset();
  if (device_) vkDestroyDevice(device_, nullptr);
  if (messenger_) {
    auto fn = reinterpret_cast<PFN_vkDestroyDebugUtilsMessengerEXT>(
        vkGetInstanceProcAddr(instance_, "vkDestroyDebugUtilsMessengerEXT"));
    if (fn) fn(instance_, messenger_, nullptr);
  }
  if (instance_) vkDestroyInstance(instance_, nullptr);
}

std::vector<std::string> Context::validation_messages() const {
  std::lock_guard lock(messages_->mutex);
  return messages_->list;
}

void Context::clear_validation_messages() {
  std::lock_guard lock(messages_->mutex);
  messages_->list.clear();
}

Result<uint32_t> Context::memory_type(uint32_t bits, VkMemoryPropertyFlags want, VkMemoryPropertyFlags prefer) const {
  int fallback = -1;
  for (uint32_t i = 0; i < mem_props_.memoryTypeCount; ++i) {
    if (!(bits & (1u << i))) continue;
    const VkMemoryPropertyFlags f = mem_props_.memoryTypes[i].propertyFlags;
    if ((f & want) != want) continue;
    if ((f & prefer) == prefer) return i;
    if (fallback < 0) fallback = static_cast<int>(i);
  }
  if (fallback < 0) return Error{"Vulkan: no memory type with the required properties"};
  return static_cast<uint32_t>(fallback);
}

Result<BufferAlloc> Context::create_buffer(VkDeviceSize size, VkBufferUsageFlags usage, bool host_visible) const {
  BufferAlloc out;
  out.size = size;
  VkBufferCreateInfo bci{VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO};
  bci.size = std::max<VkDeviceSize>(size, 4);
  bci.usage = usage | VK_BUFFER_USAGE_TRANSFER_DST_BIT | VK_BUFFER_USAGE_TRANSFER_SRC_BIT;
  VkBuffer b;
  if (VkResult r = vkCreateBuffer(device_, &bci, nullptr, &b); r != VK_SUCCESS) return vk_error("vkCreateBuffer", r);
  out.buffer = Buffer(device_, b);
  VkMemoryRequirements req;
  vkGetBufferMemoryRequirements(device_, b, &req);
  auto type = host_visible ? memory_type(req.memoryTypeBits, VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT,
                                         VK_MEMORY_PROPERTY_HOST_COHERENT_BIT | VK_MEMORY_PROPERTY_HOST_CACHED_BIT)
                           : memory_type(req.memoryTypeBits, 0, VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT);
  if (!type) return type.error();
  VkMemoryAllocateInfo mai{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
  mai.allocationSize = req.size;
  mai.memoryTypeIndex = *type;
  VkDeviceMemory mem;
  if (VkResult r = vkAllocateMemory(device_, &mai, nullptr, &mem); r != VK_SUCCESS)
    return vk_error("vkAllocateMemory (" + std::to_string(req.size) + " bytes)", r);
  out.memory = Memory(device_, mem);
  vkBindBufferMemory(device_, b, mem, 0);
  const VkMemoryPropertyFlags flags = mem_props_.memoryTypes[*type].propertyFlags;
  out.host_coherent = flags & VK_MEMORY_PROPERTY_HOST_COHERENT_BIT;
  if (flags & VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT) {
    if (VkResult r = vkMapMemory(device_, mem, 0, VK_WHOLE_SIZE, 0, &out.mapped); r != VK_SUCCESS)
      return vk_error("vkMapMemory", r);
  }
  return out;
}

Result<ImageAlloc> Context::create_image(uint32_t w, uint32_t h, VkFormat format, VkImageUsageFlags usage) const {
  ImageAlloc out;
  out.format = format;
  out.width = w;
  out.height = h;
  VkImageCreateInfo ici{VK_STRUCTURE_TYPE_IMAGE_CREATE_INFO};
  ici.imageType = VK_IMAGE_TYPE_2D;
  ici.format = format;
  ici.extent = {w, h, 1};
  ici.mipLevels = 1;
  ici.arrayLayers = 1;
  ici.samples = VK_SAMPLE_COUNT_1_BIT;
  ici.tiling = VK_IMAGE_TILING_OPTIMAL;
  ici.usage = usage;
  ici.initialLayout = VK_IMAGE_LAYOUT_UNDEFINED;
  VkImage img;
  if (VkResult r = vkCreateImage(device_, &ici, nullptr, &img); r != VK_SUCCESS)
    return vk_error("vkCreateImage " + std::to_string(w) + "x" + std::to_string(h), r);
  out.image = Image(device_, img);
  VkMemoryRequirements req;
  vkGetImageMemoryRequirements(device_, img, &req);
  auto type = memory_type(req.memoryTypeBits, 0, VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT);
  if (!type) return type.error();
  VkMemoryAllocateInfo mai{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
  mai.allocationSize = req.size;
  mai.memoryTypeIndex = *type;
  VkDeviceMemory mem;
  if (VkResult r = vkAllocateMemory(device_, &mai, nullptr, &mem); r != VK_SUCCESS)
    return vk_error("vkAllocateMemory (image, " + std::to_string(req.size) + " bytes)", r);
  out.memory = Memory(device_, mem);
  vkBindImageMemory(device_, img, mem, 0);
  const bool depth = format == VK_FORMAT_D32_SFLOAT || format == VK_FORMAT_D24_UNORM_S8_UINT;
  VkImageViewCreateInfo vci{VK_STRUCTURE_TYPE_IMAGE_VIEW_CREATE_INFO};
  vci.image = img;
  vci.viewType = VK_IMAGE_VIEW_TYPE_2D;
  vci.format = format;
  vci.subresourceRange = {static_cast<VkImageAspectFlags>(depth ? VK_IMAGE_ASPECT_DEPTH_BIT : VK_IMAGE_ASPECT_COLOR_BIT),
                          0, 1, 0, 1};
  VkImageView view;
  if (VkResult r = vkCreateImageView(device_, &vci, nullptr, &view); r != VK_SUCCESS)
    return vk_error("vkCreateImageView", r);
  out.view = ImageView(device_, view);
  return out;
}

Status Context::submit_and_wait(const std::function<void(VkCommandBuffer)>& record) const {
  std::lock_guard lock(submit_mutex_);
  VkCommandBufferAllocateInfo cai{VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
  cai.commandPool = pool_;
  cai.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
  cai.commandBufferCount = 1;
  VkCommandBuffer cb;
  if (VkResult r = vkAllocateCommandBuffers(device_, &cai, &cb); r != VK_SUCCESS)
    return vk_error("vkAllocateCommandBuffers", r);
  VkCommandBufferBeginInfo bi{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
  bi.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
  vkBeginCommandBuffer(cb, &bi);
  record(cb);
  vkEndCommandBuffer(cb);
  VkFenceCreateInfo fci{VK_STRUCTURE_TYPE_FENCE_CREATE_INFO};
  VkFence f;
  vkCreateFence(device_, &fci, nullptr, &f);
  Fence fence(device_, f);
  VkSubmitInfo si{VK_STRUCTURE_TYPE_SUBMIT_INFO};
  si.commandBufferCount = 1;
  si.pCommandBuffers = &cb;
  VkResult r = vkQueueSubmit(queue_, 1, &si, fence);
  if (r == VK_SUCCESS) r = vkWaitForFences(device_, 1, &f, VK_TRUE, UINT64_MAX);
  vkFreeCommandBuffers(device_, pool_, 1, &cb);
  if (r != VK_SUCCESS) return vk_error("vkQueueSubmit/vkWaitForFences", r);
  return {};
}

Status Context::upload(const BufferAlloc& dst, const void* data, VkDeviceSize size) const {
  if (size == 0) return {};
  if (dst.mapped) {
    std::memcpy(dst.mapped, data, size);
    flush(dst);
    return {};
  }
  auto staging = create_buffer(size, VK_BUFFER_USAGE_TRANSFER_SRC_BIT, true);
  if (!staging) return staging.error();
  if (Status s = upload(*staging, data, size); !s) return s;
  return submit_and_wait([&](VkCommandBuffer cb) {
    VkBufferCopy c{0, 0, size};
    vkCmdCopyBuffer(cb, staging->buffer, dst.buffer, 1, &c);
  });
}

void Context::flush(const BufferAlloc& buf) const {
  if (buf.host_coherent || !buf.mapped) return;
  VkMappedMemoryRange range{VK_STRUCTURE_TYPE_MAPPED_MEMORY_RANGE};
  range.memory = buf.memory;
  range.size = VK_WHOLE_SIZE;
  vkFlushMappedMemoryRanges(device_, 1, &range);
}

void Context::invalidate(const BufferAlloc& buf) const {
  if (buf.host_coherent || !buf.mapped) return;
  VkMappedMemoryRange range{VK_STRUCTURE_TYPE_MAPPED_MEMORY_RANGE};
  range.memory = buf.memory;
  range.size = VK_WHOLE_SIZE;
  vkInvalidateMappedMemoryRanges(device_, 1, &range);
}

}  // namespace hvs::vk
