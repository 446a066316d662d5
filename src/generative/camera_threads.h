#pragma once

// The CPU similarity paths evaluate cameras independently; with enough work the second half of
// the cameras runs on a second thread. The callers sum the per-camera results in camera order
// afterwards, so the result does not depend on the split. Not a public header.
#include <cstddef>
#include <future>
#include <vector>

#include "common/worker_thread.h"
#include "generative/sog_energy.h"

namespace handtrack::sog_internal {

// The second thread, one for the process: a thread started per evaluation (26 or more a frame)
// costs its start-up every time and leaves the allocator a new arena now and then. Callers that
// evaluate at the same moment queue behind each other; no evaluation calls ForEachCamera itself.
inline WorkerThread& SecondHalfThread() {
  static WorkerThread thread;
  return thread;
}

// Calls evaluate(c) for every camera c, the second half of them on a second thread when the
// cameras hold at least 2 pairs_per_thread pairs (image Gaussians and background leaves times
// model Gaussians): below that, handing work to the other thread costs more than it saves.
template <typename Evaluate>
void ForEachCamera(const std::vector<CameraSoG>& cameras, size_t pairs_per_thread, const Evaluate& evaluate) {
  size_t pairs = 0;
  for (const CameraSoG& c : cameras) {
    pairs += c.model.size() * (c.image ? c.image->gaussians.size() + c.image->background.size() : 0);
  }
  const size_t split = pairs >= 2 * pairs_per_thread && cameras.size() > 1 ? cameras.size() / 2 : cameras.size();
  auto run = [&](size_t begin, size_t end) {
    for (size_t c = begin; c < end; ++c) evaluate(c);
  };
  std::future<void> second;
  if (split < cameras.size()) second = SecondHalfThread().Submit([&] { run(split, cameras.size()); });
  run(0, split);
  if (second.valid()) second.get();
}

}  // namespace handtrack::sog_internal
