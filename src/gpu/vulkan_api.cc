#include "gpu/vulkan_api.h"

#include <dlfcn.h>

#include "handtrack/error.h"

namespace handtrack::gpu {

VulkanApi::~VulkanApi() {
  if (library != nullptr) dlclose(library);
}

void VulkanApi::LoadGlobal(const std::string& path) {
  const std::string name = path.empty() ? "libvulkan.so.1" : path;
  library = dlopen(name.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (library == nullptr) {
    throw Error("no Vulkan loader: cannot open " + name +
                " (install libvulkan1 and mesa-vulkan-drivers, or use --backend cpu)");
  }
  vkGetInstanceProcAddr =
      reinterpret_cast<PFN_vkGetInstanceProcAddr>(dlsym(library, "vkGetInstanceProcAddr"));
  if (vkGetInstanceProcAddr == nullptr) {
    throw Error("no Vulkan loader: " + name + " has no vkGetInstanceProcAddr");
  }
#define HANDTRACK_VK_LOAD(fn) fn = reinterpret_cast<PFN_##fn>(vkGetInstanceProcAddr(nullptr, #fn));
  HANDTRACK_VK_GLOBAL_FUNCTIONS(HANDTRACK_VK_LOAD)
#undef HANDTRACK_VK_LOAD
  if (vkCreateInstance == nullptr || vkEnumerateInstanceLayerProperties == nullptr) {
    throw Error("no Vulkan loader: " + name + " lacks the global entry points");
  }
}

void VulkanApi::LoadInstance(VkInstance instance, bool debug_utils) {
#define HANDTRACK_VK_LOAD(fn)                                                    \
  fn = reinterpret_cast<PFN_##fn>(vkGetInstanceProcAddr(instance, #fn));        \
  if (fn == nullptr) throw Error("Vulkan: the loader lacks " #fn);
  HANDTRACK_VK_INSTANCE_FUNCTIONS(HANDTRACK_VK_LOAD)
  if (debug_utils) {
    HANDTRACK_VK_DEBUG_FUNCTIONS(HANDTRACK_VK_LOAD)
  }
#undef HANDTRACK_VK_LOAD
}

void VulkanApi::LoadDevice(VkDevice device) {
#define HANDTRACK_VK_LOAD(fn)                                                    \
  fn = reinterpret_cast<PFN_##fn>(vkGetDeviceProcAddr(device, #fn));            \
  if (fn == nullptr) throw Error("Vulkan: the device lacks " #fn);
  HANDTRACK_VK_DEVICE_FUNCTIONS(HANDTRACK_VK_LOAD)
#undef HANDTRACK_VK_LOAD
}

const char* ResultName(VkResult result) {
  switch (result) {
#define HANDTRACK_VK_CASE(r) case r: return #r;
    HANDTRACK_VK_CASE(VK_SUCCESS)
    HANDTRACK_VK_CASE(VK_NOT_READY)
    HANDTRACK_VK_CASE(VK_TIMEOUT)
    HANDTRACK_VK_CASE(VK_INCOMPLETE)
    HANDTRACK_VK_CASE(VK_ERROR_OUT_OF_HOST_MEMORY)
    HANDTRACK_VK_CASE(VK_ERROR_OUT_OF_DEVICE_MEMORY)
    HANDTRACK_VK_CASE(VK_ERROR_INITIALIZATION_FAILED)
    HANDTRACK_VK_CASE(VK_ERROR_DEVICE_LOST)
    HANDTRACK_VK_CASE(VK_ERROR_MEMORY_MAP_FAILED)
    HANDTRACK_VK_CASE(VK_ERROR_LAYER_NOT_PRESENT)
    HANDTRACK_VK_CASE(VK_ERROR_EXTENSION_NOT_PRESENT)
    HANDTRACK_VK_CASE(VK_ERROR_FEATURE_NOT_PRESENT)
    HANDTRACK_VK_CASE(VK_ERROR_INCOMPATIBLE_DRIVER)
    HANDTRACK_VK_CASE(VK_ERROR_TOO_MANY_OBJECTS)
    HANDTRACK_VK_CASE(VK_ERROR_FORMAT_NOT_SUPPORTED)
    HANDTRACK_VK_CASE(VK_ERROR_FRAGMENTED_POOL)
    HANDTRACK_VK_CASE(VK_ERROR_OUT_OF_POOL_MEMORY)
#undef HANDTRACK_VK_CASE
    default: return "VkResult error";
  }
}

void Check(VkResult result, const char* what) {
  if (result != VK_SUCCESS) {
    throw Error(std::string("Vulkan: ") + what + " failed (" + ResultName(result) + ")");
  }
}

}  // namespace handtrack::gpu
