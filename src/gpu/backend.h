#pragma once

#include <string>

namespace handtrack {

// Where the data-parallel kernels run (docs/design.md: every GPU kernel has a CPU path behind
// the same interface). kAuto picks Vulkan on a hardware GPU and the CPU otherwise: on a CPU-only
// machine the vectorised C++ path beats lavapipe (../shared/notes/lavapipe.md).
enum class Backend { kAuto, kCpu, kVulkan };

// "auto" | "cpu" | "vulkan"; throws handtrack::Error naming the flag for anything else.
Backend ParseBackend(const std::string& text);
const char* BackendName(Backend backend);

}  // namespace handtrack
