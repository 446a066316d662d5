#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "gpu/vulkan_api.h"

namespace handtrack::gpu {

// How to pick and open a Vulkan device. Every field has an environment-variable twin so that tests,
// benchmarks and the command line behave alike.
struct ContextOptions {
  // Which physical device: an index into the enumeration, or a case-insensitive part of its name.
  // Empty: the first hardware GPU (discrete, then integrated, then virtual), else a CPU device such
  // as lavapipe. Environment: HANDTRACK_VULKAN_DEVICE.
  std::string device;
  // Enable VK_LAYER_KHRONOS_validation with a debug messenger that records every warning and error
  // (see Context::validation_messages). Environment: HANDTRACK_VULKAN_VALIDATION=1.
  bool validation = false;
  // Treat device memory as not host-visible, so that every upload and download goes through a
  // staging buffer as on a discrete GPU. Environment: HANDTRACK_VULKAN_FORCE_STAGING=1.
  bool force_staging = false;
  // The loader library to dlopen; empty: libvulkan.so.1. Environment: HANDTRACK_VULKAN_LOADER.
  std::string loader;
  // Print the chosen device on stderr.
  bool log_device = true;

  // The defaults above overridden by the environment variables.
  static ContextOptions FromEnvironment();
};

// What `handtrack devices` prints for each Vulkan device.
struct DeviceInfo {
  uint32_t index = 0;
  std::string name;
  std::string type;          // "discrete", "integrated", "virtual", "cpu", "other"
  std::string api_version;   // "1.3.230"
  std::string driver_version;
};

// Lists the Vulkan devices. Throws handtrack::Error when there is no loader or no instance.
std::vector<DeviceInfo> ListDevices(const ContextOptions& options);

// One Vulkan instance + logical device + compute queue: the root object of the thin GPU layer
// (Context, Buffer, Kernel, Sequence; after Kompute's manager/tensor/algorithm/sequence).
// Construction throws handtrack::Error with one line ("no Vulkan loader ...", "no Vulkan device
// ...", "Vulkan device 'x' not found ...") so the caller can fall back to the CPU backend.
class Context {
 public:
  explicit Context(const ContextOptions& options = ContextOptions::FromEnvironment());
  ~Context();
  Context(const Context&) = delete;
  Context& operator=(const Context&) = delete;

  const VulkanApi& api() const { return *api_; }
  VkDevice device() const { return device_; }
  VkPhysicalDevice physical_device() const { return physical_device_; }
  VkQueue queue() const { return queue_; }
  uint32_t queue_family() const { return queue_family_; }
  const VkPhysicalDeviceProperties& properties() const { return properties_; }
  const VkPhysicalDeviceMemoryProperties& memory_properties() const { return memory_properties_; }
  const DeviceInfo& info() const { return info_; }
  const ContextOptions& options() const { return options_; }
  uint32_t subgroup_size() const { return subgroup_size_; }
  // Nanoseconds per timestamp tick, and whether the queue supports timestamps at all.
  double timestamp_period_ns() const { return properties_.limits.timestampPeriod; }
  bool has_timestamps() const { return timestamp_valid_bits_ > 0; }

  // Memory type for a buffer: the first that has `required` and as many of `preferred` as
  // possible among those allowed by `type_bits`. Throws when none fits.
  uint32_t FindMemoryType(uint32_t type_bits, VkMemoryPropertyFlags required,
                          VkMemoryPropertyFlags preferred) const;

  // Records commands with `record` into a one-time command buffer, submits it and waits.
  void SubmitOnce(const std::function<void(VkCommandBuffer)>& record);
  // Submits a recorded command buffer and waits for it to finish. Thread-safe.
  void SubmitAndWait(VkCommandBuffer commands);

  VkCommandPool command_pool() const { return command_pool_; }

  // Validation messages (warnings and errors) seen since the last Clear; only with validation on.
  std::vector<std::string> validation_messages() const;
  void ClearValidationMessages();

 private:
  static VKAPI_ATTR VkBool32 VKAPI_CALL OnDebugMessage(
      VkDebugUtilsMessageSeverityFlagBitsEXT severity, VkDebugUtilsMessageTypeFlagsEXT types,
      const VkDebugUtilsMessengerCallbackDataEXT* data, void* user);

  void Release();
  void CreateInstance();
  void PickPhysicalDevice();
  void CreateDevice();

  ContextOptions options_;
  std::unique_ptr<VulkanApi> api_;
  VkInstance instance_ = VK_NULL_HANDLE;
  VkDebugUtilsMessengerEXT messenger_ = VK_NULL_HANDLE;
  VkPhysicalDevice physical_device_ = VK_NULL_HANDLE;
  VkPhysicalDeviceProperties properties_{};
  VkPhysicalDeviceMemoryProperties memory_properties_{};
  DeviceInfo info_;
  uint32_t queue_family_ = 0;
  uint32_t timestamp_valid_bits_ = 0;
  uint32_t subgroup_size_ = 1;
  VkDevice device_ = VK_NULL_HANDLE;
  VkQueue queue_ = VK_NULL_HANDLE;
  VkCommandPool command_pool_ = VK_NULL_HANDLE;
  VkFence fence_ = VK_NULL_HANDLE;
  std::mutex submit_mutex_;
  mutable std::mutex messages_mutex_;
  std::vector<std::string> messages_;
};

}  // namespace handtrack::gpu
