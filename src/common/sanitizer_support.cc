// Linked into every executable of a HANDTRACK_SANITIZE=ON build (CMakeLists.txt).
//
// Vulkan drivers and layers (lavapipe, LLVM, the validation layer) keep a few small allocations
// for the life of the process, and the Vulkan loader dlcloses them when the instance goes away, so
// LeakSanitizer reports them from "<unknown module>" and no suppression can name them. Loading
// those libraries once with RTLD_NODELETE keeps them mapped: their leaks are then attributed to
// them and suppressed below. Leaks in handtrack's own code are still reported.
#include <dlfcn.h>

#include <initializer_list>

namespace {

struct KeepVulkanLibrariesLoaded {
  KeepVulkanLibrariesLoaded() {
    for (const char* lib : {"libvulkan.so.1", "libvulkan_lvp.so", "libVkLayer_khronos_validation.so"}) {
      dlopen(lib, RTLD_NOW | RTLD_NODELETE);  // absent libraries are simply not kept
    }
  }
} keep_vulkan_libraries_loaded;

}  // namespace

extern "C" const char* __lsan_default_suppressions() {
  return "leak:libvulkan_lvp.so\n"
         "leak:libVkLayer_khronos_validation.so\n"
         "leak:libvulkan.so.1\n"
         "leak:libLLVM-15.so\n"
         "leak:libgallium\n"
         // Reached through OpenCV's highgui and GTK (the overlay window): process-lifetime caches.
         "leak:libdbus-1.so\n"
         "leak:libfontconfig.so\n";
}
