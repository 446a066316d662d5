// --hand-shape (synth/hand_shape.h): deterministic per seed, inside its ranges, and a model built
// from it has the finger lengths and palm width it says.
#include "synth/hand_shape.h"

#include <gtest/gtest.h>

#include "model/model_io.h"

namespace handtrack {
namespace {

TEST(HandShape, IsDeterministicPerSeedAndInsideItsRanges) {
  const HandShapeRanges ranges;
  for (uint64_t seed : {0, 1, 2, 3, 1234}) {
    const HandProportions a = RandomHandShape(seed, 0.9), b = RandomHandShape(seed, 0.9);
    EXPECT_EQ(a.global_scale, 0.9);
    EXPECT_EQ(a.palm_width_scale, b.palm_width_scale);
    EXPECT_EQ(a.finger_scale, b.finger_scale);
    EXPECT_GE(a.palm_width_scale, ranges.palm_width_scale_min);
    EXPECT_LT(a.palm_width_scale, ranges.palm_width_scale_max);
    for (double f : a.finger_scale) {
      EXPECT_GE(f, ranges.finger_scale_min);
      EXPECT_LT(f, ranges.finger_scale_max);
    }
  }
  EXPECT_NE(RandomHandShape(1).finger_scale, RandomHandShape(2).finger_scale);
}

TEST(HandShape, TheModelHasTheShapesFingerLengthsAndPalmWidth) {
  const HandModel base = DefaultHandModel();
  const HandProportions shape = RandomHandShape(7, 1.08);
  const HandModel hand = ApplyProportions(base, shape);
  const char* proximal[kNumFingers] = {"thumb_metacarpal", "index_proximal", "middle_proximal", "ring_proximal",
                                       "little_proximal"};
  for (int f = 0; f < kNumFingers; ++f) {
    const int tip = base.tip_bone[f];
    EXPECT_NEAR(hand.bones[tip].length / base.bones[tip].length, 1.08 * shape.finger_scale[f], 1e-9) << f;
    const int b = base.FindBone(proximal[f]);
    ASSERT_GE(b, 0) << proximal[f];
    EXPECT_NEAR(hand.bones[b].length / base.bones[b].length, 1.08 * shape.finger_scale[f], 1e-9) << proximal[f];
  }
  EXPECT_NEAR(hand.palm_half_extents.x() / base.palm_half_extents.x(), 1.08 * shape.palm_width_scale, 1e-9);
  EXPECT_NEAR(hand.palm_half_extents.y() / base.palm_half_extents.y(), 1.08, 1e-9);
}

}  // namespace
}  // namespace handtrack
