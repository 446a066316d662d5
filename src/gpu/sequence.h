#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "gpu/context.h"

namespace handtrack::gpu {

class Buffer;
class Kernel;

// GPU time of one recorded dispatch, from timestamp queries around it.
struct KernelTiming {
  std::string name;
  double ms = 0.0;
};

// A pre-recorded command buffer: record dispatches once (Begin, Dispatch..., End), then Run it
// every frame without re-recording. Push constants are recorded with the dispatch, so a sequence
// is re-recorded only when sizes change. Each dispatch is bracketed by timestamp queries where
// the queue supports them (Timings after Run).
class Sequence {
 public:
  explicit Sequence(Context& context, uint32_t max_dispatches = 16);
  ~Sequence();
  Sequence(const Sequence&) = delete;
  Sequence& operator=(const Sequence&) = delete;

  void Begin();
  // Records a dispatch of `kernel` over groups_x * groups_y * groups_z workgroups, with
  // `push_bytes` bytes of push constants (must equal kernel.push_constant_bytes()), with the
  // kernel's buffers of `descriptor_set`.
  void Dispatch(const Kernel& kernel, uint32_t groups_x, uint32_t groups_y, uint32_t groups_z,
                const void* push = nullptr, uint32_t push_bytes = 0, uint32_t descriptor_set = 0);
  // Makes the writes of every dispatch recorded so far visible to the dispatches recorded next.
  void Barrier();
  // Records zero-filling of a whole buffer (e.g. counters), followed by a barrier.
  void Fill(const Buffer& buffer, uint32_t value);
  // Ends recording; a final barrier makes shader writes visible to host reads and copies.
  void End();

  // Submits the recorded commands and waits until they have finished.
  void Run();

  bool recorded() const { return recorded_; }
  // Per-dispatch GPU times of the last Run (empty when the device has no timestamps).
  std::vector<KernelTiming> Timings() const;

 private:
  Context& context_;
  uint32_t max_dispatches_;
  VkCommandBuffer commands_ = VK_NULL_HANDLE;
  VkQueryPool queries_ = VK_NULL_HANDLE;
  std::vector<std::string> names_;
  bool recording_ = false;
  bool recorded_ = false;
  bool ran_ = false;
};

}  // namespace handtrack::gpu
