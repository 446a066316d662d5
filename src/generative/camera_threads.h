#pragma once

// The CPU similarity paths evaluate cameras independently; with enough work the second half of
// the cameras runs on a second thread. The callers sum the per-camera results in camera order
// afterwards, so the result does not depend on the split. Not a public header.
#include <cstddef>
#include <future>
#include <vector>

#include "generative/sog_energy.h"

namespace handtrack::sog_internal {

// Calls evaluate(c) for every camera c, the second half of them on a second thread when the
// cameras hold at least 2 pairs_per_thread pairs (image Gaussians and background leaves times
// model Gaussians): below that, starting a thread (std::async) costs more than it saves.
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
  if (split < cameras.size()) second = std::async(std::launch::async, run, split, cameras.size());
  run(0, split);
  if (second.valid()) second.get();
}

}  // namespace handtrack::sog_internal
