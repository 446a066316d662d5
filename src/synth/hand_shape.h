#pragma once

#include <cstdint>

#include "synth/replay.h"

namespace handtrack {

// A person's hand that differs from the default model in its parts, not only in its overall size
// (`handtrack synth --hand-shape SEED`): each finger's length and the palm's width scaled
// independently, uniformly within the ranges below, deterministically per seed. The ranges are
// about two standard deviations of adult finger lengths and palm breadth relative to hand length
// (anthropometric surveys put one SD at 3-5 %).
struct HandShapeRanges {
  double finger_scale_min = 0.92, finger_scale_max = 1.08;
  double palm_width_scale_min = 0.92, palm_width_scale_max = 1.08;
};

// The proportions of shape `seed` at overall scale `global_scale` (HandProportions, applied by
// ApplyProportions). The same seed gives the same hand on every machine.
HandProportions RandomHandShape(uint64_t seed, double global_scale = 1.0, const HandShapeRanges& ranges = {});

}  // namespace handtrack
