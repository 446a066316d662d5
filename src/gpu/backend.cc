#include "gpu/backend.h"

#include "handtrack/error.h"

namespace handtrack {

Backend ParseBackend(const std::string& text) {
  if (text == "auto") return Backend::kAuto;
  if (text == "cpu") return Backend::kCpu;
  if (text == "vulkan") return Backend::kVulkan;
  throw Error("--backend: unknown backend '" + text + "' (expected auto, cpu or vulkan)");
}

const char* BackendName(Backend backend) {
  switch (backend) {
    case Backend::kAuto: return "auto";
    case Backend::kCpu: return "cpu";
    case Backend::kVulkan: return "vulkan";
  }
  return "?";
}

}  // namespace handtrack
