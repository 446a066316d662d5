#pragma once

#include <gtest/gtest.h>

#include <cstdlib>
#include <memory>
#include <string>

#include "gpu/context.h"
#include "handtrack/error.h"

namespace handtrack::testing {

// Base fixture of every test that runs a shader: one Vulkan context per test program with
// VK_LAYER_KHRONOS_validation on, and any validation message seen during a test fails it.
// Without a Vulkan device the tests skip, unless HANDTRACK_REQUIRE_VULKAN=1 (set by .ci/run),
// in which case they fail: CI must never pass by skipping the GPU path.
class VulkanTest : public ::testing::Test {
 protected:
  static gpu::Context* SharedContext(bool force_staging = false) {
    static std::string error[2];
    std::unique_ptr<gpu::Context>* contexts = SharedContexts();
    const int k = force_staging ? 1 : 0;
    if (!contexts[k] && error[k].empty()) {
      gpu::ContextOptions options = gpu::ContextOptions::FromEnvironment();
      options.validation = true;
      options.force_staging = force_staging;
      try {
        contexts[k] = std::make_unique<gpu::Context>(options);
      } catch (const Error& e) {
        error[k] = e.what();
      }
    }
    last_error() = error[k];
    return contexts[k].get();
  }

  // The shared contexts, one per staging mode. SharedContextRelease (below) releases them when
  // the tests are done, before the exit handlers run: destroyed among those, the second of two
  // contexts crashed inside the validation layer (a test program that used both modes exited
  // with SIGSEGV after all its tests had passed).
  static std::unique_ptr<gpu::Context>* SharedContexts() {
    static std::unique_ptr<gpu::Context> contexts[2];
    return contexts;
  }

 public:
  static void ReleaseSharedContexts() {
    for (int k = 1; k >= 0; --k) SharedContexts()[k].reset();
  }

 protected:
  static std::string& last_error() {
    static std::string e;
    return e;
  }

  // The shared context with its messages cleared, or null (see HANDTRACK_VULKAN_CONTEXT).
  gpu::Context* AcquireContext(bool force_staging = false) {
    gpu::Context* ctx = SharedContext(force_staging);
    if (ctx == nullptr) return nullptr;
    ctx->ClearValidationMessages();
    used_.push_back(ctx);
    return ctx;
  }

  static bool VulkanRequired() {
    const char* require = std::getenv("HANDTRACK_REQUIRE_VULKAN");
    return require != nullptr && std::string(require) == "1";
  }

  void TearDown() override {
    for (gpu::Context* ctx : used_) {
      for (const std::string& m : ctx->validation_messages()) ADD_FAILURE() << m;
      ctx->ClearValidationMessages();
    }
  }

 private:
  std::vector<gpu::Context*> used_;
};

// Releases the shared contexts at the end of RUN_ALL_TESTS (gtest calls an environment's TearDown
// there, before main returns), registered once per test program by the inline variable below.
class SharedContextRelease : public ::testing::Environment {
 public:
  void TearDown() override { VulkanTest::ReleaseSharedContexts(); }
};
inline ::testing::Environment* const kSharedContextRelease =
    ::testing::AddGlobalTestEnvironment(new SharedContextRelease);

}  // namespace handtrack::testing

// Declares `gpu::Context* var` in a VulkanTest; skips the test (fails it under
// HANDTRACK_REQUIRE_VULKAN=1) when no device can be opened.
#define HANDTRACK_VULKAN_CONTEXT(var, force_staging)                                   \
  ::handtrack::gpu::Context* var = AcquireContext(force_staging);                      \
  if (var == nullptr) {                                                                \
    if (VulkanRequired()) FAIL() << "no Vulkan context: " << last_error();             \
    GTEST_SKIP() << "no Vulkan device: " << last_error();                              \
  }
