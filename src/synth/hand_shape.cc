#include "synth/hand_shape.h"

#include <random>

namespace handtrack {
namespace {

// Uniform [lo, hi) from the raw 64-bit output: unlike std::uniform_real_distribution, the same on
// every standard library.
double Uniform(std::mt19937_64& rng, double lo, double hi) {
  return lo + (hi - lo) * (static_cast<double>(rng() >> 11) * 0x1.0p-53);
}

}  // namespace

HandProportions RandomHandShape(uint64_t seed, double global_scale, const HandShapeRanges& ranges) {
  std::mt19937_64 rng(seed);
  HandProportions p;
  p.global_scale = global_scale;
  for (double& s : p.finger_scale) s = Uniform(rng, ranges.finger_scale_min, ranges.finger_scale_max);
  p.palm_width_scale = Uniform(rng, ranges.palm_width_scale_min, ranges.palm_width_scale_max);
  return p;
}

}  // namespace handtrack
