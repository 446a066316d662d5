#pragma once

#include <cstddef>

#include "gpu/context.h"

namespace handtrack::gpu {

// What the host does with a buffer; decides its memory type.
enum class BufferUse {
  kUpload,    // host writes, shaders read (images, parameters)
  kDownload,  // shaders write, host reads (results)
  kDevice,    // shaders only (intermediate results)
};

// A storage buffer. Where the chosen memory is host-visible (lavapipe, integrated GPUs, resizable
// BAR) it stays mapped for its whole life and Upload/Download are memcpy; otherwise they go through
// a staging buffer and a copy submission. Both paths sit behind the same calls, and
// ContextOptions::force_staging exercises the staged one on any device.
class Buffer {
 public:
  Buffer(Context& context, size_t bytes, BufferUse use);
  ~Buffer();
  Buffer(const Buffer&) = delete;
  Buffer& operator=(const Buffer&) = delete;

  // Copies `bytes` from host memory into the buffer at `offset` (synchronous).
  void Upload(const void* data, size_t bytes, size_t offset = 0);
  // Copies `bytes` from the buffer at `offset` into host memory (synchronous; call after the
  // submission that wrote it has finished).
  void Download(void* data, size_t bytes, size_t offset = 0);

  VkBuffer handle() const { return buffer_; }
  size_t size() const { return bytes_; }
  bool mapped() const { return mapped_ != nullptr; }

 private:
  void CheckRange(size_t bytes, size_t offset, const char* what) const;

  Context& context_;
  size_t bytes_;
  VkBuffer buffer_ = VK_NULL_HANDLE;
  VkDeviceMemory memory_ = VK_NULL_HANDLE;
  void* mapped_ = nullptr;
  bool coherent_ = true;
};

}  // namespace handtrack::gpu
