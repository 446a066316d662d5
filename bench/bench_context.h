#pragma once

// The Vulkan context every benchmark of one binary shares: opened once (device choice from
// HANDTRACK_VULKAN_DEVICE, validation off unless HANDTRACK_VULKAN_VALIDATION=1), or null when no
// device opens, in which case the Vulkan benchmarks report an error and the CPU ones still run.
#include <memory>

#include "gpu/context.h"
#include "handtrack/error.h"

namespace handtrack {

inline gpu::Context* BenchVulkanContext() {
  static std::unique_ptr<gpu::Context> ctx = [] {
    try {
      return std::make_unique<gpu::Context>(gpu::ContextOptions::FromEnvironment());
    } catch (const Error&) {
      return std::unique_ptr<gpu::Context>();
    }
  }();
  return ctx.get();
}

}  // namespace handtrack
