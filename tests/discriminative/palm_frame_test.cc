// Hand segmentation and palm frame (paper Section 5.2) against the hand model's ground truth on
// rendered depth, and the bad inputs: holes, all-zero depth, a hand outside the workspace box.
#include <gtest/gtest.h>

#include <algorithm>
#include <numeric>

#include "discriminative/hand_segmentation.h"
#include "discriminative/palm_frame.h"
#include "handtrack/error.h"
#include "model/model_io.h"
#include "synth/hand_shape.h"
#include "synth/replay.h"
#include <opencv2/imgproc.hpp>
#include "synthetic_depth.h"

namespace handtrack {
namespace {

using testing::AngleDeg;
using testing::DepthFrame;

struct PalmErrors {
  std::vector<double> centre_mm, finger_axis_deg, normal_deg;
  int missing = 0;
  int from_wrist = 0;  // frames whose centre was placed from the wrist
};

PalmErrors RunPalm(const HandModel& model, const std::vector<DepthFrame>& frames,
                   const SegmentationOptions& seg_options = {},
                   const PalmFrameOptions& options = PalmFrameOptions()) {
  const Camera camera = testing::DepthOnlyRig().cameras[0];
  PalmFrameEstimator estimator(PalmFrameOptionsForModel(model, options));
  PalmErrors e;
  for (const DepthFrame& f : frames) {
    const auto seg = SegmentHand(f.depth_mm, camera, seg_options);
    const auto palm = seg ? estimator.Estimate(*seg, f.depth_mm, camera) : std::nullopt;
    if (!palm) {
      ++e.missing;
      continue;
    }
    const PalmFrame truth = PalmFrameOfPose(model, f.pose);
    e.from_wrist += palm->centre_from_wrist;
    e.centre_mm.push_back((palm->origin - truth.origin).norm());
    e.finger_axis_deg.push_back(AngleDeg(palm->finger_axis(), truth.finger_axis()));
    e.normal_deg.push_back(AngleDeg(palm->normal(), truth.normal()));
  }
  return e;
}

double Mean(const std::vector<double>& v) {
  return v.empty() ? 0 : std::accumulate(v.begin(), v.end(), 0.0) / v.size();
}
double Max(const std::vector<double>& v) { return v.empty() ? 0 : *std::max_element(v.begin(), v.end()); }

void Print(const char* name, const PalmErrors& e) {
  std::printf("%-12s palm centre mean %.1f max %.1f mm | finger axis mean %.1f max %.1f deg | "
              "normal mean %.1f max %.1f deg | missing %d\n",
              name, Mean(e.centre_mm), Max(e.centre_mm), Mean(e.finger_axis_deg),
              Max(e.finger_axis_deg), Mean(e.normal_deg), Max(e.normal_deg), e.missing);
}

// Open-hand motions (abduction, random), 30 frames each at every 2nd pose, default sensor noise,
// forearm and background: the palm centre and the axes follow the model's palm frame. Measured
// (default model, seed 3): abdadd 3.3 mm / 3.1 deg / 2.5 deg, random 3.4 mm / 3.1 / 2.4 (mean
// centre error / finger axis / normal; the centre was 6.6 and 8.8 mm before it came from the
// wrist).
TEST(PalmFrameTest, FollowsTheModelPalmOnOpenHandSequences) {
  const HandModel model = DefaultHandModel();
  for (MotionKind m : {MotionKind::kAbdAdd, MotionKind::kRandom}) {
    const PalmErrors e = RunPalm(model, testing::RenderMotion(model, m, 30, /*seed=*/3, /*stride=*/2));
    Print(MotionName(m).c_str(), e);
    EXPECT_EQ(e.missing, 0) << MotionName(m);
    EXPECT_LT(Mean(e.centre_mm), 10.0) << MotionName(m);
    EXPECT_LT(Mean(e.finger_axis_deg), 5.0) << MotionName(m);
    EXPECT_LT(Max(e.finger_axis_deg), 10.0) << MotionName(m);
    EXPECT_LT(Mean(e.normal_deg), 5.0) << MotionName(m);
  }
}

// A person's palm-centre site need not be the centre of the palm's skin: the Dexter 1 replay
// models put it about (11, 21) mm off in the palm plane (synth/replay.h, palm_centre_offset_mm).
// The palm frame's origin is the site, not the slab's centre: without the in-plane offset the
// centre error here is about 24 mm. Measured: 2.8 mm.
TEST(PalmFrameTest, OriginIsThePalmCentreSiteWhenItIsOffTheSlabCentre) {
  HandModel model = DefaultHandModel();
  model.palm_centre += Eigen::Vector3d(11, 21, 0);
  const PalmErrors e = RunPalm(model, testing::RenderMotion(model, MotionKind::kAbdAdd, 30, /*seed=*/3, /*stride=*/2));
  Print("offset site", e);
  EXPECT_EQ(e.missing, 0);
  EXPECT_LT(Mean(e.centre_mm), 10.0);
}

// Counting from a fist: curled fingers cover the palm. The plane is fitted to the palm's farther
// points (PalmFrameOptions::plane_far_fraction), so it stays on the palm. Measured: 3.6 mm /
// 3.3 deg / 4.8 deg (with all points it was 22.6 mm / 27.8 / 30.1; 9.0 mm before the centre came
// from the wrist).
TEST(PalmFrameTest, CurledFingersOverThePalm) {
  const HandModel model = DefaultHandModel();
  const PalmErrors e =
      RunPalm(model, testing::RenderMotion(model, MotionKind::kFingerCount, 30, /*seed=*/3, /*stride=*/2));
  Print("fingercount", e);
  EXPECT_EQ(e.missing, 0);
  EXPECT_LT(Mean(e.centre_mm), 12.0);
  EXPECT_LT(Mean(e.finger_axis_deg), 5.0);
  EXPECT_LT(Max(e.finger_axis_deg), 10.0);
  EXPECT_LT(Mean(e.normal_deg), 7.0);
}

// Fingers held together (fingerwave, pinch, tigergrasp) are wider than the opening, so it keeps
// them with the palm, and the palm points alone put the centre 20-60 mm toward the fingers. The
// wrist, where the hand's width steps down to the forearm's, has no such ambiguity. Measured
// (seeds 3 and 5, 30 frames each): mean centre error 3.0-5.7 mm, at most 11.9 mm; from the palm
// points alone 8.7-27.9 mm, and 68 of the 180 frames over 20 mm off.
TEST(PalmFrameTest, FingersHeldTogetherTheWristPlacesTheCentre) {
  const HandModel model = DefaultHandModel();
  PalmFrameOptions points_only;
  points_only.centre_from_wrist = false;
  int off_before = 0;
  for (uint64_t seed : {3, 5}) {
    for (MotionKind motion : {MotionKind::kFingerWave, MotionKind::kPinch, MotionKind::kTigerGrasp}) {
      const auto frames = testing::RenderMotion(model, motion, 30, seed, /*stride=*/2);
      const PalmErrors e = RunPalm(model, frames);
      const PalmErrors before = RunPalm(model, frames, {}, points_only);
      Print(MotionName(motion).c_str(), e);
      const auto over_20 = [](const PalmErrors& p) {
        return std::count_if(p.centre_mm.begin(), p.centre_mm.end(), [](double c) { return c > 20.0; });
      };
      off_before += static_cast<int>(over_20(before));
      EXPECT_EQ(e.missing, 0) << MotionName(motion) << " seed " << seed;
      EXPECT_EQ(e.from_wrist, 30) << MotionName(motion) << " seed " << seed;
      EXPECT_EQ(over_20(e), 0) << MotionName(motion) << " seed " << seed;
      EXPECT_LT(Mean(e.centre_mm), 7.0) << MotionName(motion) << " seed " << seed;
    }
  }
  std::printf("from the palm points alone: %d of 180 frames with the centre over 20 mm off\n", off_before);
  EXPECT_GE(off_before, 40) << "the sequences no longer show the case the wrist is there for";
}

// A fist seen from the palm side: only 27-29 % of its palm points lie on one plane (curled
// fingers cover the palm), which min_confidence accepts; the frame is as good as an open hand's.
// At a minimum consensus of 0.3, 6 of these 30 frames had no palm frame.
TEST(PalmFrameTest, FistFacingTheCamera) {
  const HandModel model = DefaultHandModel();
  const PalmErrors e =
      RunPalm(model, testing::RenderMotion(model, MotionKind::kFingerCount, 30, /*seed=*/5, /*stride=*/2));
  Print("fingercount", e);
  EXPECT_EQ(e.missing, 0);
  EXPECT_LT(Mean(e.centre_mm), 7.0);
  EXPECT_LT(Max(e.centre_mm), 15.0);
}

// Without a forearm in view (cut by the workspace, or a hand alone) the width profile is too short
// to show a wrist: the centre comes from the palm points, as good as before on an open hand.
TEST(PalmFrameTest, WithoutAForearmTheCentreComesFromThePalmPoints) {
  const HandModel model = DefaultHandModel();
  const PalmErrors e = RunPalm(
      model, testing::RenderMotion(model, MotionKind::kAbdAdd, 30, /*seed=*/3, /*stride=*/2, /*forearm=*/false));
  Print("no forearm", e);
  EXPECT_EQ(e.missing, 0);
  EXPECT_EQ(e.from_wrist, 0);
  EXPECT_LT(Mean(e.centre_mm), 10.0);
}

// The wrist is found by a ratio of widths (PalmFrameOptions::wrist_width_ratio) and the centre
// placed by the model's own wrist-to-palm distance, so hands of other sizes and proportions
// (synth --hand-scale, --hand-shape) get their centre as well as the default hand. Measured (mean
// centre error, abdadd / pinch): scale 0.85 2.6 / 4.3 mm, 1.15 3.3 / 6.8, shapes 1-3 3.0-3.2 /
// 4.5-5.3. The found wrist lies 2.6-3.7 mm past the model's wrist on every hand (the palm's heel is
// rounded). Left: one 1.15 pinch frame is 42 mm off. There the palm points' centre lies 64 mm
// past the palm's, on the fingers held together; the profile then reaches the forearm only
// briefly, and its far half, which gives the forearm's width, is partly palm. (Before the scan
// skipped a narrow start, it took those fingers for the wrist: 118 mm.)
TEST(PalmFrameTest, HandsOfOtherSizes) {
  std::vector<std::pair<std::string, HandProportions>> hands;
  for (double scale : {0.85, 1.15}) {
    HandProportions p;
    p.global_scale = scale;
    hands.emplace_back(scale < 1 ? "scale 0.85" : "scale 1.15", p);
  }
  for (uint64_t shape : {1, 2, 3}) hands.emplace_back("shape " + std::to_string(shape), RandomHandShape(shape));
  for (const auto& [name, proportions] : hands) {
    const HandModel model = ApplyProportions(DefaultHandModel(), proportions);
    for (MotionKind motion : {MotionKind::kAbdAdd, MotionKind::kPinch}) {
      const PalmErrors e = RunPalm(model, testing::RenderMotion(model, motion, 30, /*seed=*/3, /*stride=*/2));
      const std::string label = name + " " + MotionName(motion);
      Print(label.c_str(), e);
      EXPECT_EQ(e.missing, 0) << label;
      EXPECT_EQ(e.from_wrist, 30) << label;
      EXPECT_LT(Mean(e.centre_mm), 8.0) << label;
    }
  }
}

Camera TestCamera() { return testing::DepthOnlyRig().cameras[0]; }

TEST(HandSegmentationTest, AllZeroAndEmptyDepthGiveNoHand) {
  const cv::Mat zero(240, 320, CV_32FC1, cv::Scalar(0));
  EXPECT_FALSE(SegmentHand(zero, TestCamera()).has_value());
  EXPECT_FALSE(SegmentHand(cv::Mat(), TestCamera()).has_value());
  SegmentationOptions box;
  box.box = WorkspaceBox();
  EXPECT_FALSE(SegmentHand(zero, TestCamera(), box).has_value());
}

TEST(HandSegmentationTest, DepthUnitsAndNonFiniteValues) {
  cv::Mat raw(2, 2, CV_16UC1);
  raw.at<uint16_t>(0, 0) = 0;
  raw.at<uint16_t>(0, 1) = 4000;
  raw.at<uint16_t>(1, 0) = 1;
  raw.at<uint16_t>(1, 1) = 65535;
  const cv::Mat mm = DepthToMillimetres(raw, 0.125);
  EXPECT_FLOAT_EQ(mm.at<float>(0, 0), 0.f);
  EXPECT_FLOAT_EQ(mm.at<float>(0, 1), 500.f);
  EXPECT_FLOAT_EQ(mm.at<float>(1, 0), 0.125f);
  cv::Mat f(1, 3, CV_32FC1);
  f.at<float>(0) = std::numeric_limits<float>::quiet_NaN();
  f.at<float>(1) = -5.f;
  f.at<float>(2) = std::numeric_limits<float>::infinity();
  const cv::Mat clean = DepthToMillimetres(f, 1.0);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(clean.at<float>(i), 0.f);
  EXPECT_THROW(DepthToMillimetres(cv::Mat(2, 2, CV_8UC3), 1.0), Error);
}

// A hand outside the workspace box is no hand; inside it, the box finds the same hand as the
// nearest blob.
TEST(HandSegmentationTest, WorkspaceBox) {
  const HandModel model = DefaultHandModel();
  const auto frames = testing::RenderMotion(model, MotionKind::kAbdAdd, 1, 3);
  const Camera camera = TestCamera();
  SegmentationOptions far;
  far.box = WorkspaceBox{Eigen::Vector3d(-250, -250, 600), Eigen::Vector3d(250, 250, 900)};
  EXPECT_FALSE(SegmentHand(frames[0].depth_mm, camera, far).has_value());
  SegmentationOptions box;
  box.box = WorkspaceBox{Eigen::Vector3d(-250, -250, 150), Eigen::Vector3d(250, 250, 600)};
  const auto in_box = SegmentHand(frames[0].depth_mm, camera, box);
  const auto nearest = SegmentHand(frames[0].depth_mm, camera);
  ASSERT_TRUE(in_box && nearest);
  const double overlap = cv::countNonZero(in_box->mask & nearest->mask);
  EXPECT_GT(overlap / cv::countNonZero(nearest->mask), 0.95);
}

// Depth with many holes (10 % of the pixels dropped on top of the sensor model's): the palm frame
// barely moves.
TEST(PalmFrameTest, HolesInDepth) {
  const HandModel model = DefaultHandModel();
  auto frames = testing::RenderMotion(model, MotionKind::kAbdAdd, 10, 3, 2);
  cv::RNG rng(5);
  for (auto& f : frames) {
    for (int v = 0; v < f.depth_mm.rows; ++v) {
      for (int u = 0; u < f.depth_mm.cols; ++u) {
        if (rng.uniform(0.0, 1.0) < 0.1) f.depth_mm.at<float>(v, u) = 0.f;
      }
    }
  }
  const PalmErrors e = RunPalm(model, frames);
  Print("abdadd+holes", e);
  EXPECT_EQ(e.missing, 0);
  EXPECT_LT(Mean(e.centre_mm), 10.0);
  EXPECT_LT(Mean(e.finger_axis_deg), 5.0);
}

// The ground-truth helper and the pose it implies agree: GlobalPoseFromPalmFrame inverts
// PalmFrameOfPose (for both hands).
TEST(PalmFrameTest, GlobalPoseRoundTrip) {
  for (const HandModel& model : {DefaultHandModel(), Mirrored(DefaultHandModel())}) {
    Pose pose = PalmTowardDepthCamera(model);
    pose[kRy] = 0.3;
    pose[kRz] = -0.4;
    const Pose global = GlobalPoseFromPalmFrame(model, PalmFrameOfPose(model, pose));
    EXPECT_LT((global.head<6>() - pose.head<6>()).norm(), 1e-9);
  }
}

}  // namespace
}  // namespace handtrack
