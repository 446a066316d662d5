// The hybrid tracker (fusion/hybrid_tracker.h, paper Section 6): Eq. 6's completion of the
// discriminative pose, and re-acquisition of a hand that leaves the workspace and comes back.
#include "fusion/hybrid_tracker.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "discriminative/palm_frame.h"
#include "generative/tracker_config.h"
#include "handtrack/error.h"
#include "model/kinematics.h"
#include "model/model_io.h"
#include "model/model_test_util.h"
#include "render/renderer.h"
#include "synth/motions.h"

namespace handtrack {
namespace {

using test::MeanSiteErrorMm;

Pose Numbered(double base) {
  Pose p;
  for (int k = 0; k < kNumParams; ++k) p[k] = base + k;
  return p;
}

// Eq. 6: the global part and the fixed fingers from Θ~_D, the other fingers extrapolated.
TEST(CompleteDiscriminativePose, FixedFingersFromRetrievalOthersExtrapolated) {
  const HandModel model = DefaultHandModel();
  DiscriminativeResult d;
  const Pose extrapolated = Numbered(100);
  EXPECT_FALSE(CompleteDiscriminativePose(d, model, extrapolated).has_value());  // no palm

  d.palm = PalmFrame{};
  d.palm->origin = Eigen::Vector3d(10, 20, 400);
  d.retrieval.valid = true;
  d.retrieval.pose = Numbered(1000);
  d.retrieval.fixed = {true, false, true, false, false};
  const Pose p = *CompleteDiscriminativePose(d, model, extrapolated);
  for (int k = kTx; k <= kTz; ++k) EXPECT_EQ(p[k], 1000 + k) << kParamNames[k];
  // The rotation of Θ~_D, written with the angles nearest to the extrapolated pose's.
  EXPECT_TRUE(RotationZYX(p.segment<3>(kRx)).isApprox(RotationZYX(d.retrieval.pose.segment<3>(kRx)), 1e-9));
  EXPECT_EQ(p.segment<3>(kRx), NearestEquivalentRotation(d.retrieval.pose.segment<3>(kRx),
                                                         extrapolated.segment<3>(kRx)));
  for (int f = 0; f < kNumFingers; ++f) {
    const int first = FingerParam(static_cast<Finger>(f));
    for (int k = first; k < first + kParamsPerFinger; ++k) {
      EXPECT_EQ(p[k], (d.retrieval.fixed[f] ? 1000 : 100) + k) << kParamNames[k];
    }
  }

  // No labelled fingertip: the palm frame places the hand, every finger is extrapolated.
  d.retrieval.valid = false;
  const Pose q = *CompleteDiscriminativePose(d, model, extrapolated);
  const Pose palm_global = GlobalPoseFromPalmFrame(model, *d.palm);
  EXPECT_TRUE(q.head<3>().isApprox(palm_global.head<3>()));
  EXPECT_TRUE(RotationZYX(q.segment<3>(kRx)).isApprox(RotationZYX(palm_global.segment<3>(kRx)), 1e-9));
  EXPECT_TRUE(q.tail<kNumParams - kNumGlobalParams>().isApprox(
      extrapolated.tail<kNumParams - kNumGlobalParams>()));
}

// The same rotation, by the angles nearest the reference: checked against every 2π shift of
// both angle branches within two turns, and on the case that made the pose history jump (a hand
// turned near x = π, which the depth estimators write as x = −π).
TEST(NearestEquivalentRotation, SameRotationNearestAngles) {
  constexpr double kPi = 3.14159265358979323846;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-7, 7);
  for (int trial = 0; trial < 200; ++trial) {
    const Eigen::Vector3d xyz(u(rng), u(rng), u(rng)), reference(u(rng), u(rng), u(rng));
    const Eigen::Vector3d r = NearestEquivalentRotation(xyz, reference);
    ASSERT_TRUE(RotationZYX(r).isApprox(RotationZYX(xyz), 1e-9)) << trial;
    double best = HUGE_VAL;
    for (const Eigen::Vector3d& branch : {xyz, Eigen::Vector3d(xyz.x() + kPi, kPi - xyz.y(), xyz.z() + kPi)}) {
      for (int i = -3; i <= 3; ++i)
        for (int j = -3; j <= 3; ++j)
          for (int k = -3; k <= 3; ++k) {
            best = std::min(best, (branch + 2 * kPi * Eigen::Vector3d(i, j, k) - reference).norm());
          }
    }
    EXPECT_NEAR((r - reference).norm(), best, 1e-9) << trial;
  }
  const Eigen::Vector3d near_pi = NearestEquivalentRotation(Eigen::Vector3d(-3.10, -0.2, 3.12),
                                                            Eigen::Vector3d(3.15, -0.25, -3.13));
  EXPECT_NEAR(near_pi.x(), 2 * kPi - 3.10, 1e-12);
  EXPECT_NEAR(near_pi.y(), -0.2, 1e-12);
  EXPECT_NEAR(near_pi.z(), 3.12 - 2 * kPi, 1e-12);
}

TEST(HybridTracker, RigWithoutDepthCameraIsAnError) {
  const HandModel model = DefaultHandModel();
  Rig rig = DefaultRig();
  rig.cameras.erase(rig.cameras.begin() + rig.DepthCameraIndex());
  SogTracker sog(model, rig, DefaultTrackerConfig(), Backend::kCpu, nullptr);
  DiscriminativeEstimator discriminative(model, DefaultDetectorModel(), DiscriminativeOptions(),
                                         Backend::kCpu, nullptr);
  EXPECT_THROW(HybridTracker tracker(&sog, &discriminative, rig), Error);
}

// The hand of a fingerwave sequence leaves the workspace (1 m to the side) for 20 frames and comes
// back 70 mm from where it left. While it is away every frame says no_hand and keeps
// the last pose; within 5 frames of its return the pose is back near the truth.
TEST(HybridTracker, ReacquiresTheHandAfterItLeaves) {
  const HandModel model = DefaultHandModel();
  const Rig rig = DefaultRig();
  MotionOptions motion;
  motion.frames = 50;
  motion.seed = 3;
  std::vector<Pose> truth = GenerateMotion(MotionKind::kFingerWave, model, motion);
  constexpr int kLeave = 10, kBack = 30;
  // It comes back elsewhere: 70 mm from where it left, turned a little.
  for (int i = kBack; i < motion.frames; ++i) {
    truth[i][kTx] += 60;
    truth[i][kTy] -= 35;
    truth[i][kRz] += 0.2;
  }
  const Renderer renderer(model, rig, RenderOptions(), 11);
  std::vector<cv::Mat> backgrounds;
  for (int c : rig.RgbCameraIndices()) backgrounds.push_back(renderer.Background(c));

  SogTracker sog(model, rig, DefaultTrackerConfig(), Backend::kCpu, nullptr);
  sog.SetBackgrounds(backgrounds);
  DiscriminativeOptions options;
  options.segmentation.box = WorkspaceBox{};  // the hand leaves it; the room stays outside it
  DiscriminativeEstimator discriminative(model, DefaultDetectorModel(), options, Backend::kCpu,
                                         nullptr);
  HybridTracker tracker(&sog, &discriminative, rig);
  tracker.Reset(truth[0]);
  int reacquired_at = -1;
  for (int i = 0; i < motion.frames; ++i) {
    Pose shown = truth[i];
    const bool away = i >= kLeave && i < kBack;
    if (away) shown[kTx] += 1000;  // out of every camera's view
    const RenderedFrame r = renderer.Render(shown, i);
    FrameSet frame;
    frame.index = i;
    for (int c : rig.RgbCameraIndices()) {
      frame.rgb.push_back(r.rgb[c]);
      frame.rgb_present.push_back(true);
    }
    frame.depth = r.depth;
    frame.depth_present = true;
    const HybridFrameResult result = tracker.Track(frame);
    ASSERT_TRUE(result.pose.allFinite()) << "frame " << i;
    const double error = MeanSiteErrorMm(model, result.pose, truth[i]);
    if (away) {
      EXPECT_EQ(result.winner, Winner::kNoHand) << "frame " << i;
    } else if (i < kLeave) {
      EXPECT_LT(error, 20.0) << "frame " << i << " before the hand leaves";
    } else if (reacquired_at < 0 && error < 20.0) {
      reacquired_at = i;
    }
  }
  ASSERT_GE(reacquired_at, kBack) << "never re-acquired";
  EXPECT_LE(reacquired_at, kBack + 5);
}

}  // namespace
}  // namespace handtrack
