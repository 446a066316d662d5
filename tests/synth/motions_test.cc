// The procedural Dexter 1 motion families (synth/motions.h): frame counts, joint limits,
// determinism, smoothness and the slow/fast split, visibility in the default rig, and the
// family-specific events (pinches meeting, counting 0..5).

#include "synth/motions.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <set>

#include "handtrack/error.h"
#include "model/joint_limits.h"
#include "model/kinematics.h"
#include "model/model_io.h"
#include "rig/rig.h"

namespace handtrack {
namespace {

constexpr std::array<MotionKind, 7> kAllKinds = {
    MotionKind::kAbdAdd, MotionKind::kFingerCount, MotionKind::kFingerWave, MotionKind::kFlexEx1,
    MotionKind::kPinch,  MotionKind::kRandom,      MotionKind::kTigerGrasp};

MotionOptions Options(int frames, uint64_t seed = 1) {
  MotionOptions o;
  o.frames = frames;
  o.seed = seed;
  return o;
}

// Mean over frames of the largest per-frame change of any angle (joints and wrist), radians.
double MeanAngularSpeed(const std::vector<Pose>& poses, size_t begin, size_t end) {
  double sum = 0;
  for (size_t i = begin + 1; i < end; ++i) {
    sum += (poses[i] - poses[i - 1]).tail<kNumParams - 3>().cwiseAbs().sum();
  }
  return sum / static_cast<double>(end - begin - 1);
}

TEST(Motions, ParseAcceptsEveryNameAndRoundTrips) {
  for (MotionKind kind : kAllKinds) EXPECT_EQ(ParseMotion(MotionName(kind)), kind);
  EXPECT_EQ(ParseMotion("tigergrasp"), MotionKind::kTigerGrasp);
}

TEST(Motions, UnknownNameThrowsNamingIt) {
  try {
    ParseMotion("wobble");
    FAIL() << "no throw";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("--motion: unknown motion 'wobble'"), std::string::npos) << what;
    EXPECT_NE(what.find("fingercount"), std::string::npos) << what;
  }
  EXPECT_THROW(ParseMotion(""), Error);
  EXPECT_THROW(ParseMotion("Pinch"), Error);
}

TEST(Motions, InvalidOptionsThrow) {
  const HandModel model = DefaultHandModel();
  EXPECT_THROW(GenerateMotion(MotionKind::kPinch, model, Options(0)), Error);
  MotionOptions o = Options(10);
  o.fps = 0;
  EXPECT_THROW(GenerateMotion(MotionKind::kPinch, model, o), Error);
}

TEST(Motions, FrameCountLimitsAndDeterminism) {
  const HandModel model = DefaultHandModel();
  for (MotionKind kind : kAllKinds) {
    SCOPED_TRACE(MotionName(kind));
    const std::vector<Pose> a = GenerateMotion(kind, model, Options(137, 7));
    const std::vector<Pose> b = GenerateMotion(kind, model, Options(137, 7));
    const std::vector<Pose> c = GenerateMotion(kind, model, Options(137, 8));
    ASSERT_EQ(a.size(), 137u);
    ASSERT_EQ(c.size(), 137u);
    double difference = 0;
    for (size_t i = 0; i < a.size(); ++i) {
      EXPECT_TRUE(WithinLimits(model, a[i])) << "frame " << i;
      EXPECT_TRUE(a[i].allFinite());
      EXPECT_EQ(a[i], b[i]) << "frame " << i;
      difference = std::max(difference, (a[i] - c[i]).cwiseAbs().maxCoeff());
    }
    EXPECT_GT(difference, 1e-2) << "seeds 7 and 8 gave the same motion";
  }
}

// C1-smooth with bounded per-frame change, and the fast second half 2-4x the slow first half.
TEST(Motions, SmoothAndFasterInTheSecondHalf) {
  const HandModel model = DefaultHandModel();
  HandKinematics kin(model);
  for (MotionKind kind : kAllKinds) {
    SCOPED_TRACE(MotionName(kind));
    const std::vector<Pose> poses = GenerateMotion(kind, model, Options(300));
    double max_angle_step = 0, max_palm_step = 0;
    Eigen::Vector3d previous_palm = Eigen::Vector3d::Zero();
    for (size_t i = 0; i < poses.size(); ++i) {
      kin.Update(poses[i]);
      const Eigen::Vector3d palm = kin.Sites()[kPalmCentre];
      if (i > 0) {
        max_angle_step = std::max(max_angle_step,
                                  (poses[i] - poses[i - 1]).tail<kNumParams - 3>().cwiseAbs().maxCoeff());
        max_palm_step = std::max(max_palm_step, (palm - previous_palm).norm());
      }
      previous_palm = palm;
    }
    const double slow = MeanAngularSpeed(poses, 0, 150);
    const double fast = MeanAngularSpeed(poses, 150, 300);
    std::printf("%-12s max step %.3f rad, palm %.1f mm/frame, fast/slow speed %.2f\n",
                MotionName(kind).c_str(), max_angle_step, max_palm_step, fast / slow);
    EXPECT_LT(max_angle_step, 0.35);   // 20 degrees per frame at 25 fps, in the fast part
    EXPECT_LT(max_palm_step, 15.0);
    EXPECT_GT(fast / slow, 1.8);
    EXPECT_LT(fast / slow, 4.5);
  }
}

TEST(Motions, PalmInWorkspaceAndFingertipsInTheDepthImage) {
  const HandModel model = DefaultHandModel();
  const Rig rig = DefaultRig();
  const Camera& depth = rig.cameras[rig.DepthCameraIndex()];
  HandKinematics kin(model);
  for (MotionKind kind : kAllKinds) {
    for (uint64_t seed : {1u, 2u, 3u}) {  // NOLINT
      SCOPED_TRACE(MotionName(kind) + " seed " + std::to_string(seed));
      for (const Pose& pose : GenerateMotion(kind, model, Options(300, seed))) {
        kin.Update(pose);
        const auto sites = kin.Sites();
        const Eigen::Vector3d& palm = sites[kPalmCentre];
        ASSERT_TRUE(palm.x() >= -100 && palm.x() <= 100 && palm.y() >= -100 && palm.y() <= 100 &&
                    palm.z() >= 300 && palm.z() <= 450)
            << palm.transpose();
        for (int s = 0; s < kNumSites; ++s) {
          Eigen::Vector2d pixel;
          ASSERT_TRUE(depth.Project(sites[s], &pixel));
          ASSERT_TRUE(depth.InImage(pixel)) << kSiteNames[s] << " at " << pixel.transpose();
        }
        // Palm toward the depth camera: the palmar normal (+z of the hand) points to -z world.
        const Eigen::Vector3d normal = kin.BoneToWorld(0).linear().col(2);
        ASSERT_LT(normal.z(), -0.5);
      }
    }
  }
}

// The sum of the thumb's and finger f's tip skin radii: how far apart touching tips' sites are.
double TipContact(const HandModel& model, int f) {
  return model.bones[model.tip_bone[0]].radius_distal + model.bones[model.tip_bone[f]].radius_distal;
}

// The thumb's tip touches every other fingertip in turn, skin on skin: the sites come to the sum
// of the two tips' radii apart (about 16 mm), and never closer (tips inside each other).
TEST(Motions, PinchTipsTouchEveryFinger) {
  const HandModel model = DefaultHandModel();
  HandKinematics kin(model);
  const std::vector<Pose> poses = GenerateMotion(MotionKind::kPinch, model, Options(300));
  std::array<double, kNumFingers> closest;
  closest.fill(1e9);
  for (const Pose& pose : poses) {
    kin.Update(pose);
    const auto sites = kin.Sites();
    for (int f = 1; f < kNumFingers; ++f) {
      closest[f] = std::min(closest[f], (sites[kThumbTip] - sites[f]).norm());
    }
  }
  for (int f = 1; f < kNumFingers; ++f) {
    std::printf("pinch: closest thumb-%s distance %.2f mm (touching: %.1f mm)\n",
                std::string(kFingerNames[f]).c_str(), closest[f], TipContact(model, f));
    EXPECT_NEAR(closest[f], TipContact(model, f), 0.5) << kFingerNames[f];
  }
}

// A finger counts as extended when its tip is farther from the palm centre than halfway between
// its nearest and farthest over the sequence.
TEST(Motions, FingerCountStepsThroughZeroToFive) {
  const HandModel model = DefaultHandModel();
  HandKinematics kin(model);
  const std::vector<Pose> poses = GenerateMotion(MotionKind::kFingerCount, model, Options(300));
  std::vector<std::array<double, kNumFingers>> reach;
  std::array<double, kNumFingers> lo, hi;
  lo.fill(1e9);
  hi.fill(0);
  for (const Pose& pose : poses) {
    kin.Update(pose);
    const auto sites = kin.Sites();
    std::array<double, kNumFingers> r;
    for (int f = 0; f < kNumFingers; ++f) {
      r[f] = (sites[f] - sites[kPalmCentre]).norm();
      lo[f] = std::min(lo[f], r[f]);
      hi[f] = std::max(hi[f], r[f]);
    }
    reach.push_back(r);
  }
  std::set<int> seen;
  int previous = -1;
  for (const auto& r : reach) {
    int count = 0;
    for (int f = 0; f < kNumFingers; ++f) count += r[f] > 0.5 * (lo[f] + hi[f]);
    if (previous >= 0) {
      EXPECT_LE(std::abs(count - previous), 1);
    }
    previous = count;
    seen.insert(count);
  }
  EXPECT_EQ(reach.front()[1] > 0.5 * (lo[1] + hi[1]), false) << "starts from a fist";
  EXPECT_EQ(seen, (std::set<int>{0, 1, 2, 3, 4, 5}));
}

}  // namespace
}  // namespace handtrack

namespace handtrack {
namespace {

// The calibration sequence for fit-model: four distinct poses, each held exactly still after its
// transition, the hand at one place with every fingertip in the depth camera's image.
TEST(Motions, CalibrationHoldsFourDistinctStillPosesInView) {
  EXPECT_EQ(ParseMotion("calibration"), MotionKind::kCalibration);
  const HandModel model = DefaultHandModel();
  constexpr int kFrames = 80;
  const std::vector<Pose> poses = GenerateMotion(MotionKind::kCalibration, model, Options(kFrames));
  ASSERT_EQ(poses.size(), static_cast<size_t>(kFrames));
  const Rig rig = DefaultRig();
  const Camera& depth = rig.cameras[rig.DepthCameraIndex()];
  HandKinematics hand(model);
  std::vector<Pose> held;
  for (int k = 0; k < 4; ++k) {
    const int first_still = k * kFrames / 4 + (k == 0 ? 0 : 7);  // after the 30 % transition
    const int last = (k + 1) * kFrames / 4 - 1;
    for (int i = first_still; i <= last; ++i) {
      EXPECT_LE((poses[i] - poses[first_still]).cwiseAbs().maxCoeff(), 1e-12) << "quarter " << k << " frame " << i;
    }
    held.push_back(poses[last]);
    EXPECT_TRUE(WithinLimits(model, poses[last])) << "quarter " << k;
    hand.Update(poses[last]);
    const auto sites = hand.Sites();
    EXPECT_NEAR((sites[kPalmCentre] - Eigen::Vector3d(0, 30, 375)).norm(), 0.0, 1e-9) << "quarter " << k;
    for (int s = 0; s < kNumSites; ++s) {
      Eigen::Vector2d p;
      ASSERT_TRUE(depth.Project(sites[s], &p));
      EXPECT_TRUE(p.x() >= 0 && p.x() < depth.width && p.y() >= 0 && p.y() < depth.height) << "site " << s;
    }
  }
  // Open, spread, fist and pinch differ from one another by more than 10 degrees somewhere.
  for (int a = 0; a < 4; ++a) {
    for (int b = a + 1; b < 4; ++b) {
      EXPECT_GT((held[a] - held[b]).tail<kNumParams - kNumGlobalParams>().cwiseAbs().maxCoeff(), 10 * M_PI / 180) << a << " vs " << b;
    }
  }
  // The pinch brings the thumb tip to touch the index tip.
  hand.Update(held[3]);
  EXPECT_NEAR((hand.Sites()[kThumbTip] - hand.Sites()[kIndexTip]).norm(), TipContact(model, 1), 0.5);
}

}  // namespace
}  // namespace handtrack
