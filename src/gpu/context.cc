#include "gpu/context.h"

#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <cstring>
#include <iostream>

#include "handtrack/error.h"

namespace handtrack::gpu {
namespace {

constexpr const char* kValidationLayer = "VK_LAYER_KHRONOS_validation";

std::string Env(const char* name) {
  const char* v = std::getenv(name);
  return v == nullptr ? std::string() : std::string(v);
}

bool EnvFlag(const char* name) {
  const std::string v = Env(name);
  return !v.empty() && v != "0" && v != "false" && v != "off";
}

std::string VersionString(uint32_t v) {
  return std::to_string(VK_API_VERSION_MAJOR(v)) + "." + std::to_string(VK_API_VERSION_MINOR(v)) +
         "." + std::to_string(VK_API_VERSION_PATCH(v));
}

const char* TypeName(VkPhysicalDeviceType type) {
  switch (type) {
    case VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU: return "discrete";
    case VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU: return "integrated";
    case VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU: return "virtual";
    case VK_PHYSICAL_DEVICE_TYPE_CPU: return "cpu";
    default: return "other";
  }
}

// Lower is better: hardware GPUs before CPU implementations such as lavapipe.
int TypeRank(VkPhysicalDeviceType type) {
  switch (type) {
    case VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU: return 0;
    case VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU: return 1;
    case VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU: return 2;
    case VK_PHYSICAL_DEVICE_TYPE_CPU: return 3;
    default: return 4;
  }
}

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

bool IsIndex(const std::string& s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), [](unsigned char c) { return std::isdigit(c); });
}

// A bare instance, used for listing devices and as the first step of a Context.
struct Instance {
  VulkanApi api;
  VkInstance handle = VK_NULL_HANDLE;
  ~Instance() {
    if (handle != VK_NULL_HANDLE) api.vkDestroyInstance(handle, nullptr);
  }
};

std::vector<VkPhysicalDevice> EnumerateDevices(const VulkanApi& api, VkInstance instance) {
  uint32_t count = 0;
  Check(api.vkEnumeratePhysicalDevices(instance, &count, nullptr), "vkEnumeratePhysicalDevices");
  std::vector<VkPhysicalDevice> devices(count);
  Check(api.vkEnumeratePhysicalDevices(instance, &count, devices.data()),
        "vkEnumeratePhysicalDevices");
  devices.resize(count);
  return devices;
}

DeviceInfo Describe(const VkPhysicalDeviceProperties& p, uint32_t index) {
  DeviceInfo info;
  info.index = index;
  info.name = p.deviceName;
  info.type = TypeName(p.deviceType);
  info.api_version = VersionString(p.apiVersion);
  info.driver_version = std::to_string(p.driverVersion);
  return info;
}

}  // namespace

ContextOptions ContextOptions::FromEnvironment() {
  ContextOptions o;
  o.device = Env("HANDTRACK_VULKAN_DEVICE");
  o.validation = EnvFlag("HANDTRACK_VULKAN_VALIDATION");
  o.force_staging = EnvFlag("HANDTRACK_VULKAN_FORCE_STAGING");
  o.loader = Env("HANDTRACK_VULKAN_LOADER");
  return o;
}

std::vector<DeviceInfo> ListDevices(const ContextOptions& options) {
  Instance instance;
  instance.api.LoadGlobal(options.loader);
  VkApplicationInfo app{};
  app.sType = VK_STRUCTURE_TYPE_APPLICATION_INFO;
  app.pApplicationName = "handtrack";
  app.apiVersion = VK_API_VERSION_1_1;
  VkInstanceCreateInfo info{};
  info.sType = VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO;
  info.pApplicationInfo = &app;
  Check(instance.api.vkCreateInstance(&info, nullptr, &instance.handle), "vkCreateInstance");
  instance.api.LoadInstance(instance.handle, false);
  std::vector<DeviceInfo> out;
  const auto devices = EnumerateDevices(instance.api, instance.handle);
  for (uint32_t i = 0; i < devices.size(); ++i) {
    VkPhysicalDeviceProperties p;
    instance.api.vkGetPhysicalDeviceProperties(devices[i], &p);
    out.push_back(Describe(p, i));
  }
  return out;
}

Context::Context(const ContextOptions& options)
    : options_(options), api_(std::make_unique<VulkanApi>()) {
  try {
    api_->LoadGlobal(options_.loader);
    CreateInstance();
    PickPhysicalDevice();
    CreateDevice();
  } catch (...) {
    Release();  // members are destroyed by the unwinding; the Vulkan handles are not
    throw;
  }
  if (options_.log_device) {
    std::cerr << "handtrack: Vulkan device " << info_.index << ": " << info_.name << " ("
              << info_.type << ", Vulkan " << info_.api_version << ")"
              << (options_.validation ? ", validation on" : "") << "\n";
  }
}

Context::~Context() { Release(); }

void Context::Release() {
  if (device_ != VK_NULL_HANDLE) {
    api_->vkDeviceWaitIdle(device_);
    if (fence_ != VK_NULL_HANDLE) api_->vkDestroyFence(device_, fence_, nullptr);
    if (command_pool_ != VK_NULL_HANDLE) api_->vkDestroyCommandPool(device_, command_pool_, nullptr);
    api_->vkDestroyDevice(device_, nullptr);
    device_ = VK_NULL_HANDLE;
  }
  if (messenger_ != VK_NULL_HANDLE) {
    api_->vkDestroyDebugUtilsMessengerEXT(instance_, messenger_, nullptr);
    messenger_ = VK_NULL_HANDLE;
  }
  if (instance_ != VK_NULL_HANDLE) {
    api_->vkDestroyInstance(instance_, nullptr);
    instance_ = VK_NULL_HANDLE;
  }
}

void Context::CreateInstance() {
  std::vector<const char*> layers;
  std::vector<const char*> extensions;
  if (options_.validation) {
    uint32_t count = 0;
    api_->vkEnumerateInstanceLayerProperties(&count, nullptr);
    std::vector<VkLayerProperties> available(count);
    api_->vkEnumerateInstanceLayerProperties(&count, available.data());
    const bool found = std::any_of(available.begin(), available.end(), [](const auto& l) {
      return std::strcmp(l.layerName, kValidationLayer) == 0;
    });
    if (!found) {
      throw Error(std::string("Vulkan: validation requested but ") + kValidationLayer +
                  " is not installed (apt-get install vulkan-validationlayers)");
    }
    layers.push_back(kValidationLayer);
    extensions.push_back(VK_EXT_DEBUG_UTILS_EXTENSION_NAME);
  }
  VkApplicationInfo app{};
  app.sType = VK_STRUCTURE_TYPE_APPLICATION_INFO;
  app.pApplicationName = "handtrack";
  app.pEngineName = "handtrack";
  app.apiVersion = VK_API_VERSION_1_1;

  // The same messenger is chained into instance creation so that messages from
  // vkCreateInstance/vkDestroyInstance are caught too.
  VkDebugUtilsMessengerCreateInfoEXT messenger{};
  messenger.sType = VK_STRUCTURE_TYPE_DEBUG_UTILS_MESSENGER_CREATE_INFO_EXT;
  messenger.messageSeverity = VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT |
                              VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT;
  messenger.messageType = VK_DEBUG_UTILS_MESSAGE_TYPE_GENERAL_BIT_EXT |
                          VK_DEBUG_UTILS_MESSAGE_TYPE_VALIDATION_BIT_EXT |
                          VK_DEBUG_UTILS_MESSAGE_TYPE_PERFORMANCE_BIT_EXT;
  messenger.pfnUserCallback = &Context::OnDebugMessage;
  messenger.pUserData = this;

  VkInstanceCreateInfo info{};

  info.sType = VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO;
  info.pApplicationInfo = &app;
  info.enabledLayerCount = static_cast<uint32_t>(layers.size());
  info.ppEnabledLayerNames = layers.data();
  info.enabledExtensionCount = static_cast<uint32_t>(extensions.size());
  info.ppEnabledExtensionNames = extensions.data();
  if (options_.validation) info.pNext = &messenger;
  VkResult r = api_->vkCreateInstance(&info, nullptr, &instance_);
  if (r == VK_ERROR_INCOMPATIBLE_DRIVER) {
    throw Error("no Vulkan device: the loader found no driver (install mesa-vulkan-drivers, or use --backend cpu)");
  }
  Check(r, "vkCreateInstance");
  api_->LoadInstance(instance_, options_.validation);
  if (options_.validation) {
    Check(api_->vkCreateDebugUtilsMessengerEXT(instance_, &messenger, nullptr, &messenger_),
          "vkCreateDebugUtilsMessengerEXT");
  }
}

void Context::PickPhysicalDevice() {
  const auto devices = EnumerateDevices(*api_, instance_);
  if (devices.empty()) {
    throw Error("no Vulkan device found (install mesa-vulkan-drivers for lavapipe, or use --backend cpu)");
  }
  std::vector<VkPhysicalDeviceProperties> props(devices.size());
  for (size_t i = 0; i < devices.size(); ++i) api_->vkGetPhysicalDeviceProperties(devices[i], &props[i]);

  int chosen = -1;
  const std::string& want = options_.device;
  if (IsIndex(want)) {
    const unsigned long index = std::stoul(want);
    if (index < devices.size()) chosen = static_cast<int>(index);
  } else if (!want.empty()) {
    for (size_t i = 0; i < devices.size() && chosen < 0; ++i) {
      if (Lower(props[i].deviceName).find(Lower(want)) != std::string::npos) chosen = static_cast<int>(i);
    }
  } else {
    for (size_t i = 0; i < devices.size(); ++i) {
      if (chosen < 0 || TypeRank(props[i].deviceType) < TypeRank(props[chosen].deviceType)) {
        chosen = static_cast<int>(i);
      }
    }
  }
  if (chosen < 0) {
    std::string names;
    for (size_t i = 0; i < props.size(); ++i) {
      names += (i ? ", " : "") + std::to_string(i) + ": " + props[i].deviceName;
    }
    throw Error("Vulkan device '" + want + "' not found (available: " + names + ")");
  }
  physical_device_ = devices[chosen];
  properties_ = props[chosen];
  info_ = Describe(properties_, static_cast<uint32_t>(chosen));
  if (properties_.apiVersion < VK_API_VERSION_1_1) {
    throw Error("Vulkan device '" + info_.name + "' supports only Vulkan " + info_.api_version +
                "; handtrack needs 1.1");
  }
  api_->vkGetPhysicalDeviceMemoryProperties(physical_device_, &memory_properties_);

  VkPhysicalDeviceSubgroupProperties subgroup{};

  subgroup.sType = VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_SUBGROUP_PROPERTIES;
  VkPhysicalDeviceProperties2 props2{};
  props2.sType = VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_PROPERTIES_2;
  props2.pNext = &subgroup;
  api_->vkGetPhysicalDeviceProperties2(physical_device_, &props2);
  subgroup_size_ = std::max(1u, subgroup.subgroupSize);
}

void Context::CreateDevice() {
  uint32_t count = 0;
  api_->vkGetPhysicalDeviceQueueFamilyProperties(physical_device_, &count, nullptr);
  std::vector<VkQueueFamilyProperties> families(count);
  api_->vkGetPhysicalDeviceQueueFamilyProperties(physical_device_, &count, families.data());
  int family = -1;
  for (uint32_t i = 0; i < count; ++i) {
    // Prefer a compute-only family (dedicated async compute on discrete GPUs), else any with compute.
    if (!(families[i].queueFlags & VK_QUEUE_COMPUTE_BIT)) continue;
    const bool compute_only = !(families[i].queueFlags & VK_QUEUE_GRAPHICS_BIT);
    if (family < 0 || (compute_only && (families[family].queueFlags & VK_QUEUE_GRAPHICS_BIT))) {
      family = static_cast<int>(i);
    }
  }
  if (family < 0) throw Error("Vulkan device '" + info_.name + "' has no compute queue");
  queue_family_ = static_cast<uint32_t>(family);
  timestamp_valid_bits_ = families[family].timestampValidBits;

  const float priority = 1.0f;
  VkDeviceQueueCreateInfo queue{};
  queue.sType = VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO;
  queue.queueFamilyIndex = queue_family_;
  queue.queueCount = 1;
  queue.pQueuePriorities = &priority;
  VkDeviceCreateInfo info{};
  info.sType = VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO;
  info.queueCreateInfoCount = 1;
  info.pQueueCreateInfos = &queue;
  Check(api_->vkCreateDevice(physical_device_, &info, nullptr, &device_), "vkCreateDevice");
  api_->LoadDevice(device_);
  api_->vkGetDeviceQueue(device_, queue_family_, 0, &queue_);

  VkCommandPoolCreateInfo pool{};

  pool.sType = VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO;
  pool.flags = VK_COMMAND_POOL_CREATE_RESET_COMMAND_BUFFER_BIT;
  pool.queueFamilyIndex = queue_family_;
  Check(api_->vkCreateCommandPool(device_, &pool, nullptr, &command_pool_), "vkCreateCommandPool");
  VkFenceCreateInfo fence{};
  fence.sType = VK_STRUCTURE_TYPE_FENCE_CREATE_INFO;
  Check(api_->vkCreateFence(device_, &fence, nullptr, &fence_), "vkCreateFence");
}

uint32_t Context::FindMemoryType(uint32_t type_bits, VkMemoryPropertyFlags required,
                                 VkMemoryPropertyFlags preferred) const {
  int best = -1;
  int best_score = -1;
  for (uint32_t i = 0; i < memory_properties_.memoryTypeCount; ++i) {
    if (!(type_bits & (1u << i))) continue;
    const VkMemoryPropertyFlags flags = memory_properties_.memoryTypes[i].propertyFlags;
    if ((flags & required) != required) continue;
    const int score = __builtin_popcount(flags & preferred);
    if (score > best_score) {
      best = static_cast<int>(i);
      best_score = score;
    }
  }
  if (best < 0) throw Error("Vulkan device '" + info_.name + "' has no suitable memory type");
  return static_cast<uint32_t>(best);
}

void Context::SubmitAndWait(VkCommandBuffer commands) {
  std::lock_guard<std::mutex> lock(submit_mutex_);
  VkSubmitInfo submit{};
  submit.sType = VK_STRUCTURE_TYPE_SUBMIT_INFO;
  submit.commandBufferCount = 1;
  submit.pCommandBuffers = &commands;
  Check(api_->vkResetFences(device_, 1, &fence_), "vkResetFences");
  Check(api_->vkQueueSubmit(queue_, 1, &submit, fence_), "vkQueueSubmit");
  Check(api_->vkWaitForFences(device_, 1, &fence_, VK_TRUE, UINT64_MAX), "vkWaitForFences");
}

void Context::SubmitOnce(const std::function<void(VkCommandBuffer)>& record) {
  VkCommandBufferAllocateInfo alloc{};
  alloc.sType = VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO;
  alloc.commandPool = command_pool_;
  alloc.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
  alloc.commandBufferCount = 1;
  VkCommandBuffer cmd = VK_NULL_HANDLE;
  {
    // Command pools are externally synchronised.
    std::lock_guard<std::mutex> lock(submit_mutex_);
    Check(api_->vkAllocateCommandBuffers(device_, &alloc, &cmd), "vkAllocateCommandBuffers");
  }
  VkCommandBufferBeginInfo begin{};
  begin.sType = VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO;
  begin.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
  api_->vkBeginCommandBuffer(cmd, &begin);
  record(cmd);
  api_->vkEndCommandBuffer(cmd);
  SubmitAndWait(cmd);
  std::lock_guard<std::mutex> lock(submit_mutex_);
  api_->vkFreeCommandBuffers(device_, command_pool_, 1, &cmd);
}

std::vector<std::string> Context::validation_messages() const {
  std::lock_guard<std::mutex> lock(messages_mutex_);
  return messages_;
}

void Context::ClearValidationMessages() {
  std::lock_guard<std::mutex> lock(messages_mutex_);
  messages_.clear();
}

VKAPI_ATTR VkBool32 VKAPI_CALL Context::OnDebugMessage(
    VkDebugUtilsMessageSeverityFlagBitsEXT severity, VkDebugUtilsMessageTypeFlagsEXT,
    const VkDebugUtilsMessengerCallbackDataEXT* data, void* user) {
  auto* self = static_cast<Context*>(user);
  const std::string text = std::string(severity >= VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT
                                           ? "validation error: "
                                           : "validation warning: ") +
                           (data && data->pMessage ? data->pMessage : "");
  std::cerr << "handtrack: " << text << "\n";
  std::lock_guard<std::mutex> lock(self->messages_mutex_);
  self->messages_.push_back(text);
  return VK_FALSE;
}

}  // namespace handtrack::gpu
