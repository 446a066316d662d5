#include <gtest/gtest.h>

#include <bit>
#include <cstdlib>
#include <numeric>
#include <vector>

#include "gpu/buffer.h"
#include "gpu/context.h"
#include "gpu/kernel.h"
#include "gpu/sequence.h"
#include "handtrack/error.h"
#include "handtrack/shaders/scale_offset_spv.h"
#include "gpu/vulkan_test_env.h"

namespace handtrack {
namespace {

using testing::VulkanTest;

class GpuLayerTest : public VulkanTest {};

TEST_F(GpuLayerTest, ContextDescribesTheDevice) {
  HANDTRACK_VULKAN_CONTEXT(ctx, false);
  EXPECT_FALSE(ctx->info().name.empty());
  EXPECT_GE(ctx->properties().apiVersion, static_cast<uint32_t>(VK_API_VERSION_1_1));
  EXPECT_GE(ctx->subgroup_size(), 1u);
  const auto devices = gpu::ListDevices(ctx->options());
  ASSERT_FALSE(devices.empty());
  EXPECT_EQ(devices[ctx->info().index].name, ctx->info().name);
}

TEST_F(GpuLayerTest, MessengerCatchesValidationErrors) {
  HANDTRACK_VULKAN_CONTEXT(ctx, false);
  // A zero-sized buffer violates VUID-VkBufferCreateInfo-size-00912: the messenger must see it.
  VkBufferCreateInfo info{};
  info.sType = VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO;
  info.size = 0;
  info.usage = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT;
  VkBuffer buffer = VK_NULL_HANDLE;
  ctx->api().vkCreateBuffer(ctx->device(), &info, nullptr, &buffer);
  if (buffer != VK_NULL_HANDLE) ctx->api().vkDestroyBuffer(ctx->device(), buffer, nullptr);
  const auto messages = ctx->validation_messages();
  ASSERT_FALSE(messages.empty());
  EXPECT_NE(messages[0].find("00912"), std::string::npos) << messages[0];
  ctx->ClearValidationMessages();  // expected here; TearDown fails on anything else
}

void RoundTrip(gpu::Context& ctx) {
  std::vector<uint32_t> data(1000);
  std::iota(data.begin(), data.end(), 7u);
  gpu::Buffer buffer(ctx, data.size() * 4, gpu::BufferUse::kDevice);
  buffer.Upload(data.data(), data.size() * 4);
  std::vector<uint32_t> back(10);
  buffer.Download(back.data(), back.size() * 4, 500 * 4);  // an offset range
  for (int i = 0; i < 10; ++i) EXPECT_EQ(back[i], 507u + i);
  EXPECT_THROW(buffer.Upload(data.data(), 8, data.size() * 4 - 4), Error);
}

TEST_F(GpuLayerTest, BufferRoundTripMapped) {
  HANDTRACK_VULKAN_CONTEXT(ctx, false);
  RoundTrip(*ctx);
  gpu::Buffer upload(*ctx, 64, gpu::BufferUse::kUpload);
  EXPECT_EQ(upload.mapped(), true) << "lavapipe memory is host-visible";
}

TEST_F(GpuLayerTest, BufferRoundTripStaged) {
  HANDTRACK_VULKAN_CONTEXT(ctx, true);
  RoundTrip(*ctx);
  gpu::Buffer upload(*ctx, 64, gpu::BufferUse::kUpload);
  EXPECT_FALSE(upload.mapped());
}

void RunScaleOffset(gpu::Context& ctx) {
  const uint32_t count = 1000;  // not a multiple of the workgroup size
  const float offset = 0.25f;
  gpu::Kernel kernel(ctx, {"scale_offset", shaders::scale_offset_spv, 2, 8,
                           {32u, std::bit_cast<uint32_t>(offset)}});
  std::vector<float> in(count);
  for (uint32_t i = 0; i < count; ++i) in[i] = static_cast<float>(i) * 0.5f;
  gpu::Buffer a(ctx, count * 4, gpu::BufferUse::kUpload);
  gpu::Buffer b(ctx, (count + 8) * 4, gpu::BufferUse::kDownload);
  a.Upload(in.data(), count * 4);
  kernel.Bind({&a, &b});
  struct { uint32_t count; float scale; } push{count, 3.0f};
  gpu::Sequence seq(ctx, 4);
  seq.Begin();
  seq.Fill(b, 0);
  seq.Dispatch(kernel, (count + 31) / 32, 1, 1, &push, sizeof(push));
  seq.End();
  for (int run = 0; run < 2; ++run) {  // a recorded sequence runs again without re-recording
    seq.Run();
    std::vector<float> out(count + 8);
    b.Download(out.data(), out.size() * 4);
    for (uint32_t i = 0; i < count; ++i) ASSERT_FLOAT_EQ(out[i], 3.0f * in[i] + offset) << i;
    for (uint32_t i = count; i < count + 8; ++i) EXPECT_EQ(out[i], 0.0f) << "wrote past count";
  }
  const auto timings = seq.Timings();
  if (ctx.has_timestamps()) {
    ASSERT_EQ(timings.size(), 1u);
    EXPECT_EQ(timings[0].name, "scale_offset");
    EXPECT_GE(timings[0].ms, 0.0);
    EXPECT_LT(timings[0].ms, 1000.0);
  }
  EXPECT_THROW(kernel.Bind({&a}), Error);
  seq.Begin();
  EXPECT_THROW(seq.Dispatch(kernel, 1, 1, 1, &push, 4), Error);
  seq.End();
}

TEST_F(GpuLayerTest, KernelWithPushAndSpecialisationConstants) {
  HANDTRACK_VULKAN_CONTEXT(ctx, false);
  RunScaleOffset(*ctx);
}

TEST_F(GpuLayerTest, KernelThroughStagingBuffers) {
  HANDTRACK_VULKAN_CONTEXT(ctx, true);
  RunScaleOffset(*ctx);
}

TEST(GpuContextErrors, UnknownDeviceNameIsOneLineError) {
  gpu::ContextOptions options;
  options.device = "no-such-gpu-9000";
  options.log_device = false;
  try {
    gpu::Context ctx(options);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("'no-such-gpu-9000' not found"), std::string::npos) << m;
    EXPECT_EQ(m.find('\n'), std::string::npos);
  }
}

TEST(GpuContextErrors, DeviceIndexOutOfRange) {
  gpu::ContextOptions options;
  options.device = "97";
  options.log_device = false;
  try {
    gpu::Context ctx(options);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("'97' not found"), std::string::npos) << e.what();
  }
}

TEST(GpuContextErrors, MissingLoader) {
  gpu::ContextOptions options;
  options.loader = "/nonexistent/libvulkan.so.1";
  try {
    gpu::Context ctx(options);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("no Vulkan loader"), std::string::npos) << e.what();
  }
  EXPECT_THROW(gpu::ListDevices(options), Error);
}

TEST(GpuContextErrors, NoDriver) {
  // The loader finds no ICD: the same as a machine without mesa-vulkan-drivers.
  setenv("VK_ICD_FILENAMES", "/nonexistent/icd.json", 1);
  setenv("VK_DRIVER_FILES", "/nonexistent/icd.json", 1);
  gpu::ContextOptions options;
  try {
    gpu::Context ctx(options);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("no Vulkan device"), std::string::npos) << e.what();
  }
  unsetenv("VK_ICD_FILENAMES");
  unsetenv("VK_DRIVER_FILES");
}

}  // namespace
}  // namespace handtrack
