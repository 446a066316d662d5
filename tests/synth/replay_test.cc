// Dexter 1 replay by inverse kinematics (synth/replay.h): a synthetic round trip with known
// proportions, the seven real Dexter 1 trajectories (skipped without the shared data), and the
// errors on malformed input.

#include "synth/replay.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <random>

#include "handtrack/error.h"
#include "io/pos3d.h"
#include "model/joint_limits.h"
#include "model/kinematics.h"
#include "model/model_io.h"
#include "synth/motions.h"
#include "test_data.h"

namespace handtrack {
namespace {

// The sites of `poses` under `model` as annotations, about `invalid_fraction` of them unannotated.
std::vector<SiteFrame> SitesOf(const HandModel& model, const std::vector<Pose>& poses,
                               double invalid_fraction, int* invalid) {
  HandKinematics kin(model);
  std::mt19937_64 rng(3);
  std::vector<SiteFrame> frames;
  *invalid = 0;
  for (const Pose& pose : poses) {
    kin.Update(pose);
    SiteFrame frame;
    frame.position = kin.Sites();
    for (int s = 0; s < kNumSites; ++s) {
      frame.valid[s] = static_cast<double>(rng() >> 11) * 0x1.0p-53 >= invalid_fraction;
      if (!frame.valid[s]) {
        frame.position[s].setConstant(kPos3DInvalid);
        ++*invalid;
      }
    }
    frames.push_back(frame);
  }
  return frames;
}

TEST(ApplyProportions, ScalesLengthsAndRebuildsTheMesh) {
  const HandModel base = DefaultHandModel();
  HandProportions p;
  p.global_scale = 1.1;
  p.finger_scale[2] = 0.9;
  const HandModel scaled = ApplyProportions(base, p);
  const int palm = 0;
  const int middle = base.tip_bone[2];
  EXPECT_NEAR(scaled.bones[palm].length, 1.1 * base.bones[palm].length, 1e-9);
  EXPECT_NEAR(scaled.bones[middle].length, 1.1 * 0.9 * base.bones[middle].length, 1e-9);
  EXPECT_NEAR(scaled.palm_centre.y(), 1.1 * base.palm_centre.y(), 1e-9);
  ASSERT_EQ(scaled.mesh.rest_vertices.size(), base.mesh.rest_vertices.size());
  EXPECT_GT(scaled.mesh.rest_vertices[0].norm(), base.mesh.rest_vertices[0].norm());
}

TEST(ApplyProportions, PalmCentreOffsetMovesTheSiteNotTheSkin) {
  const HandModel base = DefaultHandModel();
  HandProportions p;
  p.palm_centre_offset_mm = Eigen::Vector3d(0, 18, -6);
  const HandModel moved = ApplyProportions(base, p);
  EXPECT_NEAR((moved.palm_centre - base.palm_centre - p.palm_centre_offset_mm).norm(), 0, 1e-9);
  EXPECT_NEAR((moved.palm_slab_centre - base.palm_slab_centre).norm(), 0, 1e-9);
  for (size_t i = 0; i < base.mesh.rest_vertices.size(); ++i) {
    ASSERT_LT((moved.mesh.rest_vertices[i] - base.mesh.rest_vertices[i]).norm(), 1e-6) << i;
  }
}

// Generated with the default model scaled by 1.07, fitted from the default model.
TEST(Replay, SyntheticRoundTripRecoversScaleAndSites) {
  const HandModel base = DefaultHandModel();
  HandProportions truth;
  truth.global_scale = 1.07;
  const HandModel person = ApplyProportions(base, truth);
  MotionOptions motion;
  motion.frames = 200;
  int invalid = 0;
  const std::vector<SiteFrame> annotations =
      SitesOf(person, GenerateMotion(MotionKind::kFlexEx1, person, motion), 0.10, &invalid);
  ASSERT_GT(invalid, 50);

  const ReplayResult result = FitTrajectory(base, annotations);
  std::printf("round trip: mean residual %.3f mm, global scale %.4f, fingers %.3f %.3f %.3f %.3f %.3f\n",
              result.mean_residual_mm, result.proportions.global_scale,
              result.proportions.finger_scale[0], result.proportions.finger_scale[1],
              result.proportions.finger_scale[2], result.proportions.finger_scale[3],
              result.proportions.finger_scale[4]);
  EXPECT_LT(result.mean_residual_mm, 1.0);
  EXPECT_NEAR(result.proportions.global_scale, 1.07, 0.02 * 1.07);
  EXPECT_EQ(result.bridged_points, invalid);
  EXPECT_EQ(result.valid_points, 6 * 200 - invalid);
  ASSERT_EQ(result.poses.size(), annotations.size());
  ASSERT_EQ(result.sites.size(), annotations.size());
  for (const Pose& pose : result.poses) EXPECT_TRUE(WithinLimits(result.model, pose));
}

TEST(Replay, RealDexter1SequencesFitWithinThreeMillimetres) {
  HANDTRACK_SKIP_WITHOUT_DATA(data);
  const HandModel base = DefaultHandModel();
  double total_s = 0;
  for (const char* sequence :
       {"adbadd", "fingercount", "fingerwave", "flexex1", "pinch", "random", "tigergrasp"}) {
    SCOPED_TRACE(sequence);
    const std::vector<SiteFrame> annotations =
        ReadPos3D(data + "/dexter1/" + sequence + ".Pos3D.txt");
    int invalid = 0;
    for (const SiteFrame& f : annotations) {
      for (bool v : f.valid) invalid += !v;
    }
    const auto start = std::chrono::steady_clock::now();
    const ReplayResult result = FitTrajectory(base, annotations);
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    total_s += seconds;
    std::printf("%-12s %4zu frames: mean %.2f mm (tips %.2f %.2f %.2f %.2f %.2f, palm %.2f), "
                "scale %.3f, %.2f s\n",
                sequence, annotations.size(), result.mean_residual_mm,
                result.per_point_residual_mm[0], result.per_point_residual_mm[1],
                result.per_point_residual_mm[2], result.per_point_residual_mm[3],
                result.per_point_residual_mm[4], result.per_point_residual_mm[5],
                result.proportions.global_scale, seconds);
    EXPECT_LE(result.mean_residual_mm, 3.0);
    EXPECT_EQ(result.bridged_points, invalid);
    EXPECT_EQ(result.poses.size(), annotations.size());
    for (const Pose& pose : result.poses) ASSERT_TRUE(WithinLimits(result.model, pose));
  }
  // Reported, not asserted: speed belongs in benchmarks (this takes ~9 s in Release on 2 cores,
  // minutes under the sanitizers).
  std::printf("all seven: %.1f s\n", total_s);
  RecordProperty("seconds_all_seven", std::to_string(total_s));
}

TEST(Replay, MalformedInputGivesAClearError) {
  const HandModel base = DefaultHandModel();
  try {
    FitTrajectory(base, {});
    FAIL() << "no throw";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("no frames"), std::string::npos) << e.what();
  }
  std::vector<SiteFrame> unannotated(10);   // every point invalid in every frame
  try {
    FitTrajectory(base, unannotated);
    FAIL() << "no throw";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("annotated points"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace handtrack
