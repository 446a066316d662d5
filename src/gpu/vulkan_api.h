#pragma once

// The Vulkan entry points handtrack uses, loaded at run time with dlopen so that the binary starts
// (and the CPU backend works) on a machine without a Vulkan loader. VK_NO_PROTOTYPES is defined for
// every target that links handtrack_gpu.
#include <vulkan/vulkan.h>

#include <string>

namespace handtrack::gpu {

#define HANDTRACK_VK_GLOBAL_FUNCTIONS(X)      \
  X(vkCreateInstance)                         \
  X(vkEnumerateInstanceLayerProperties)       \
  X(vkEnumerateInstanceExtensionProperties)   \
  X(vkEnumerateInstanceVersion)

#define HANDTRACK_VK_INSTANCE_FUNCTIONS(X)    \
  X(vkDestroyInstance)                        \
  X(vkEnumeratePhysicalDevices)               \
  X(vkGetPhysicalDeviceProperties)            \
  X(vkGetPhysicalDeviceProperties2)           \
  X(vkGetPhysicalDeviceQueueFamilyProperties) \
  X(vkGetPhysicalDeviceMemoryProperties)      \
  X(vkCreateDevice)                           \
  X(vkGetDeviceProcAddr)

#define HANDTRACK_VK_DEBUG_FUNCTIONS(X)       \
  X(vkCreateDebugUtilsMessengerEXT)           \
  X(vkDestroyDebugUtilsMessengerEXT)

#define HANDTRACK_VK_DEVICE_FUNCTIONS(X)      \
  X(vkDestroyDevice)                          \
  X(vkGetDeviceQueue)                         \
  X(vkCreateBuffer)                           \
  X(vkDestroyBuffer)                          \
  X(vkGetBufferMemoryRequirements)            \
  X(vkAllocateMemory)                         \
  X(vkFreeMemory)                             \
  X(vkBindBufferMemory)                       \
  X(vkMapMemory)                              \
  X(vkUnmapMemory)                            \
  X(vkFlushMappedMemoryRanges)                \
  X(vkInvalidateMappedMemoryRanges)           \
  X(vkCreateShaderModule)                     \
  X(vkDestroyShaderModule)                    \
  X(vkCreateDescriptorSetLayout)              \
  X(vkDestroyDescriptorSetLayout)             \
  X(vkCreatePipelineLayout)                   \
  X(vkDestroyPipelineLayout)                  \
  X(vkCreateComputePipelines)                 \
  X(vkDestroyPipeline)                        \
  X(vkCreateDescriptorPool)                   \
  X(vkDestroyDescriptorPool)                  \
  X(vkAllocateDescriptorSets)                 \
  X(vkUpdateDescriptorSets)                   \
  X(vkCreateCommandPool)                      \
  X(vkDestroyCommandPool)                     \
  X(vkAllocateCommandBuffers)                 \
  X(vkFreeCommandBuffers)                     \
  X(vkBeginCommandBuffer)                     \
  X(vkEndCommandBuffer)                       \
  X(vkCmdBindPipeline)                        \
  X(vkCmdBindDescriptorSets)                  \
  X(vkCmdPushConstants)                       \
  X(vkCmdDispatch)                            \
  X(vkCmdPipelineBarrier)                     \
  X(vkCmdCopyBuffer)                          \
  X(vkCmdFillBuffer)                          \
  X(vkCmdResetQueryPool)                      \
  X(vkCmdWriteTimestamp)                      \
  X(vkCreateQueryPool)                        \
  X(vkDestroyQueryPool)                       \
  X(vkGetQueryPoolResults)                    \
  X(vkCreateFence)                            \
  X(vkDestroyFence)                           \
  X(vkResetFences)                            \
  X(vkWaitForFences)                          \
  X(vkQueueSubmit)                            \
  X(vkDeviceWaitIdle)

// A table of function pointers filled in three steps: the loader's global functions, then the
// instance's, then the device's.
struct VulkanApi {
  void* library = nullptr;
  PFN_vkGetInstanceProcAddr vkGetInstanceProcAddr = nullptr;
#define HANDTRACK_VK_DECLARE(name) PFN_##name name = nullptr;
  HANDTRACK_VK_GLOBAL_FUNCTIONS(HANDTRACK_VK_DECLARE)
  HANDTRACK_VK_INSTANCE_FUNCTIONS(HANDTRACK_VK_DECLARE)
  HANDTRACK_VK_DEBUG_FUNCTIONS(HANDTRACK_VK_DECLARE)
  HANDTRACK_VK_DEVICE_FUNCTIONS(HANDTRACK_VK_DECLARE)
#undef HANDTRACK_VK_DECLARE

  VulkanApi() = default;
  VulkanApi(const VulkanApi&) = delete;
  VulkanApi& operator=(const VulkanApi&) = delete;
  ~VulkanApi();

  // Opens the loader library (`path`, or libvulkan.so.1 when empty). Throws handtrack::Error
  // ("no Vulkan loader ...") when it cannot be opened.
  void LoadGlobal(const std::string& path);
  void LoadInstance(VkInstance instance, bool debug_utils);
  void LoadDevice(VkDevice device);
};

// "VK_ERROR_OUT_OF_DEVICE_MEMORY" and so on.
const char* ResultName(VkResult result);

// Throws handtrack::Error("Vulkan: <what> failed (<result>)") unless result is VK_SUCCESS.
void Check(VkResult result, const char* what);

}  // namespace handtrack::gpu
