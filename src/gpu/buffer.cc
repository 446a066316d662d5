#include "gpu/buffer.h"

#include <cstring>
#include <string>

#include "handtrack/error.h"

namespace handtrack::gpu {
namespace {

// A raw buffer + memory pair, used for the buffer itself and for its staging copies.
struct Allocation {
  VkBuffer buffer = VK_NULL_HANDLE;
  VkDeviceMemory memory = VK_NULL_HANDLE;
  VkMemoryPropertyFlags flags = 0;
};

Allocation Allocate(Context& ctx, size_t bytes, VkBufferUsageFlags usage,
                    VkMemoryPropertyFlags required, VkMemoryPropertyFlags preferred) {
  const VulkanApi& vk = ctx.api();
  Allocation a;
  VkBufferCreateInfo info{};
  info.sType = VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO;
  info.size = bytes;
  info.usage = usage;
  info.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
  Check(vk.vkCreateBuffer(ctx.device(), &info, nullptr, &a.buffer), "vkCreateBuffer");
  VkMemoryRequirements req;
  vk.vkGetBufferMemoryRequirements(ctx.device(), a.buffer, &req);
  uint32_t type = 0;
  try {
    type = ctx.FindMemoryType(req.memoryTypeBits, required, preferred);
  } catch (...) {
    vk.vkDestroyBuffer(ctx.device(), a.buffer, nullptr);
    throw;
  }
  a.flags = ctx.memory_properties().memoryTypes[type].propertyFlags;
  VkMemoryAllocateInfo alloc{};
  alloc.sType = VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO;
  alloc.allocationSize = req.size;
  alloc.memoryTypeIndex = type;
  const VkResult r = vk.vkAllocateMemory(ctx.device(), &alloc, nullptr, &a.memory);
  if (r != VK_SUCCESS) {
    vk.vkDestroyBuffer(ctx.device(), a.buffer, nullptr);
    Check(r, "vkAllocateMemory");
  }
  Check(vk.vkBindBufferMemory(ctx.device(), a.buffer, a.memory, 0), "vkBindBufferMemory");
  return a;
}

void Free(Context& ctx, Allocation& a) {
  if (a.buffer != VK_NULL_HANDLE) ctx.api().vkDestroyBuffer(ctx.device(), a.buffer, nullptr);
  if (a.memory != VK_NULL_HANDLE) ctx.api().vkFreeMemory(ctx.device(), a.memory, nullptr);
  a = Allocation{};
}

constexpr VkBufferUsageFlags kStorageUsage = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT |
                                             VK_BUFFER_USAGE_TRANSFER_SRC_BIT |
                                             VK_BUFFER_USAGE_TRANSFER_DST_BIT;

}  // namespace

Buffer::Buffer(Context& context, size_t bytes, BufferUse use) : context_(context), bytes_(bytes) {
  if (bytes == 0) throw Error("Vulkan: a buffer cannot be empty");
  constexpr VkMemoryPropertyFlags kVisible =
      VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT;
  VkMemoryPropertyFlags required = 0;
  VkMemoryPropertyFlags preferred = VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT;
  if (!context.options().force_staging) {
    switch (use) {
      case BufferUse::kUpload: required = VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT; preferred |= kVisible; break;
      // Host reads are slow from uncached (write-combined) memory: prefer cached system memory.
      case BufferUse::kDownload: required = VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT;
        preferred = kVisible | VK_MEMORY_PROPERTY_HOST_CACHED_BIT; break;
      case BufferUse::kDevice: break;
    }
  }
  Allocation a = Allocate(context, bytes, kStorageUsage, required, preferred);
  buffer_ = a.buffer;
  memory_ = a.memory;
  const bool visible = (a.flags & VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT) && !context.options().force_staging;
  coherent_ = (a.flags & VK_MEMORY_PROPERTY_HOST_COHERENT_BIT) != 0;
  if (visible) {
    const VkResult r = context.api().vkMapMemory(context.device(), memory_, 0, VK_WHOLE_SIZE, 0, &mapped_);
    if (r != VK_SUCCESS) {
      Free(context, a);
      Check(r, "vkMapMemory");
    }
  }
}

Buffer::~Buffer() {
  Allocation a{buffer_, memory_, 0};
  if (mapped_ != nullptr) context_.api().vkUnmapMemory(context_.device(), memory_);
  Free(context_, a);
}

void Buffer::CheckRange(size_t bytes, size_t offset, const char* what) const {
  if (offset > bytes_ || bytes > bytes_ - offset) {
    throw Error(std::string("Vulkan: ") + what + " of " + std::to_string(bytes) + " bytes at " +
                std::to_string(offset) + " exceeds a buffer of " + std::to_string(bytes_));
  }
}

void Buffer::Upload(const void* data, size_t bytes, size_t offset) {
  CheckRange(bytes, offset, "upload");
  if (bytes == 0) return;
  if (mapped_ != nullptr) {
    std::memcpy(static_cast<char*>(mapped_) + offset, data, bytes);
    if (!coherent_) {
      VkMappedMemoryRange range{};
      range.sType = VK_STRUCTURE_TYPE_MAPPED_MEMORY_RANGE;
      range.memory = memory_;
      range.size = VK_WHOLE_SIZE;
      Check(context_.api().vkFlushMappedMemoryRanges(context_.device(), 1, &range), "vkFlushMappedMemoryRanges");
    }
    return;
  }
  Allocation staging = Allocate(context_, bytes, VK_BUFFER_USAGE_TRANSFER_SRC_BIT,
                                VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT, 0);
  void* p = nullptr;
  Check(context_.api().vkMapMemory(context_.device(), staging.memory, 0, VK_WHOLE_SIZE, 0, &p), "vkMapMemory");
  std::memcpy(p, data, bytes);
  context_.api().vkUnmapMemory(context_.device(), staging.memory);
  context_.SubmitOnce([&](VkCommandBuffer cmd) {
    VkBufferCopy copy{0, offset, bytes};
    context_.api().vkCmdCopyBuffer(cmd, staging.buffer, buffer_, 1, &copy);
    // Later submissions on the queue are in this barrier's second scope: their shaders see the copy.
    VkMemoryBarrier barrier{};
    barrier.sType = VK_STRUCTURE_TYPE_MEMORY_BARRIER;
    barrier.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
    barrier.dstAccessMask = VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT;
    context_.api().vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_TRANSFER_BIT,
                                        VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, 0, 1, &barrier, 0,
                                        nullptr, 0, nullptr);
  });
  Free(context_, staging);
}

void Buffer::Download(void* data, size_t bytes, size_t offset) {
  CheckRange(bytes, offset, "download");
  if (bytes == 0) return;
  if (mapped_ != nullptr) {
    if (!coherent_) {
      VkMappedMemoryRange range{};
      range.sType = VK_STRUCTURE_TYPE_MAPPED_MEMORY_RANGE;
      range.memory = memory_;
      range.size = VK_WHOLE_SIZE;
      Check(context_.api().vkInvalidateMappedMemoryRanges(context_.device(), 1, &range), "vkInvalidateMappedMemoryRanges");
    }
    std::memcpy(data, static_cast<const char*>(mapped_) + offset, bytes);
    return;
  }
  Allocation staging = Allocate(context_, bytes, VK_BUFFER_USAGE_TRANSFER_DST_BIT,
                                VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT,
                                VK_MEMORY_PROPERTY_HOST_CACHED_BIT);
  context_.SubmitOnce([&](VkCommandBuffer cmd) {
    VkBufferCopy copy{offset, 0, bytes};
    context_.api().vkCmdCopyBuffer(cmd, buffer_, staging.buffer, 1, &copy);
    VkMemoryBarrier barrier{};
    barrier.sType = VK_STRUCTURE_TYPE_MEMORY_BARRIER;
    barrier.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
    barrier.dstAccessMask = VK_ACCESS_HOST_READ_BIT;
    context_.api().vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_TRANSFER_BIT,
                                        VK_PIPELINE_STAGE_HOST_BIT, 0, 1, &barrier, 0, nullptr, 0,
                                        nullptr);
  });
  void* p = nullptr;
  Check(context_.api().vkMapMemory(context_.device(), staging.memory, 0, VK_WHOLE_SIZE, 0, &p), "vkMapMemory");
  std::memcpy(data, p, bytes);
  context_.api().vkUnmapMemory(context_.device(), staging.memory);
  Free(context_, staging);
}

}  // namespace handtrack::gpu
