#include "eval/evaluation.h"

#include <gtest/gtest.h>

#include <cmath>

#include "handtrack/error.h"

namespace handtrack {
namespace {

SiteFrame AllAt(const Eigen::Vector3d& p, bool valid = true) {
  SiteFrame f;
  for (int s = 0; s < kNumSites; ++s) {
    f.position[s] = p;
    f.valid[s] = valid;
  }
  return f;
}

// Three frames, worked out by hand:
//   frame 0: thumb 5 (3-4-5), index 12, middle masked (not annotated), ring masked (not
//            estimated), little 30, palm 0        -> mean 47/4 = 11.75, worst 30
//   frame 1: only the thumb estimated: 10 (6-8-10) -> mean 10, worst 10
//   frame 2: nothing annotated                      -> left out, counted
struct Case {
  std::vector<SiteFrame> gt, est;
};
Case HandCase() {
  Case c;
  c.gt = {AllAt({0, 0, 0}), AllAt({0, 0, 0}), AllAt({0, 0, 0}, false)};
  c.gt[0].position[kIndexTip] = {10, 0, 0};
  c.gt[0].valid[kMiddleTip] = false;
  c.est = {AllAt({0, 0, 0}), AllAt({0, 0, 0}, false), AllAt({1, 1, 1})};
  c.est[0].position[kThumbTip] = {3, 4, 0};
  c.est[0].position[kIndexTip] = {10, 0, 12};
  c.est[0].position[kMiddleTip] = {1, 1, 1};
  c.est[0].valid[kRingTip] = false;
  c.est[0].position[kLittleTip] = {0, 0, 30};
  c.est[1].position[kThumbTip] = {0, 6, 8};
  c.est[1].valid[kThumbTip] = true;
  return c;
}

TEST(Evaluation, EveryStatisticOfAHandWorkedCase) {
  const Case c = HandCase();
  const EvalReport r = Evaluate(c.gt, c.est);
  EXPECT_EQ(r.frames, 3);
  EXPECT_EQ(r.frames_with_points, 2);
  EXPECT_EQ(r.frames_without_points, 1);
  EXPECT_EQ(r.points, 5);
  EXPECT_TRUE(r.warning.empty()) << r.warning;
  EXPECT_DOUBLE_EQ(r.mean_error_mm, (11.75 + 10) / 2);
  EXPECT_DOUBLE_EQ(r.mean_point_error_mm, 57.0 / 5);
  EXPECT_DOUBLE_EQ(r.per_point_mm[kThumbTip], 7.5);
  EXPECT_EQ(r.per_point_count[kThumbTip], 2);
  EXPECT_DOUBLE_EQ(r.per_point_mm[kIndexTip], 12);
  EXPECT_EQ(r.per_point_count[kMiddleTip], 0);  // masked by the ground truth
  EXPECT_EQ(r.per_point_count[kRingTip], 0);    // masked by the estimate
  EXPECT_DOUBLE_EQ(r.per_point_mm[kLittleTip], 30);
  EXPECT_DOUBLE_EQ(r.per_point_mm[kPalmCentre], 0);
  EXPECT_EQ(r.per_point_count[kPalmCentre], 1);
  // Worst points 30 and 10; "below" is strict.
  const double expected_below[] = {0, 0.5, 0.5, 1, 1, 1, 1, 1};
  for (size_t t = 0; t < kThresholdsMm.size(); ++t) EXPECT_DOUBLE_EQ(r.fraction_below[t], expected_below[t]) << t;
  ASSERT_EQ(r.per_frame.size(), 3u);
  EXPECT_FALSE(r.per_frame[0].valid[kMiddleTip]);
  EXPECT_FALSE(r.per_frame[0].valid[kRingTip]);
  EXPECT_DOUBLE_EQ(r.per_frame[0].error_mm[kIndexTip], 12);
  EXPECT_DOUBLE_EQ(r.per_frame[0].mean_mm(), 11.75);
  EXPECT_DOUBLE_EQ(r.per_frame[0].max_mm(), 30);
  EXPECT_EQ(r.per_frame[2].valid_count(), 0);
}

TEST(Evaluation, FingertipsOnlyLeavesThePalmOut) {
  const Case c = HandCase();
  EvalOptions options;
  options.scored = FingertipsOnly();
  const EvalReport r = Evaluate(c.gt, c.est, options);
  EXPECT_EQ(r.points, 4);
  EXPECT_EQ(r.per_point_count[kPalmCentre], 0);
  EXPECT_DOUBLE_EQ(r.mean_error_mm, (47.0 / 3 + 10) / 2);
  EXPECT_DOUBLE_EQ(r.mean_point_error_mm, 57.0 / 4);
}

TEST(Evaluation, FlipXNegatesTheEstimate) {
  SiteFrame gt = AllAt({0, 0, 0}, false), est = AllAt({0, 0, 0}, false);
  gt.position[kThumbTip] = {100, 0, 0};
  est.position[kThumbTip] = {-103, 4, 0};
  gt.valid[kThumbTip] = est.valid[kThumbTip] = true;
  EXPECT_DOUBLE_EQ(Evaluate({gt}, {est}).mean_error_mm, std::hypot(203.0, 4.0));
  EvalOptions flip;
  flip.flip_x = true;
  EXPECT_DOUBLE_EQ(Evaluate({gt}, {est}, flip).mean_error_mm, 5);
}

TEST(Evaluation, FewerEstimateFramesScoresTheCommonOnesAndWarns) {
  const Case c = HandCase();
  EvalOptions options;
  options.estimate_name = "run.csv";
  const EvalReport r = Evaluate(c.gt, {c.est[0], c.est[1]}, options);
  EXPECT_EQ(r.frames, 2);
  EXPECT_EQ(r.ground_truth_frames, 3);
  EXPECT_EQ(r.estimate_frames, 2);
  EXPECT_EQ(r.warning, "run.csv: scored 2 of 3 ground-truth frames (the estimate has 2)");
  EXPECT_DOUBLE_EQ(r.mean_error_mm, (11.75 + 10) / 2);
}

TEST(Evaluation, NothingToScoreIsAnError) {
  const Case c = HandCase();
  EvalOptions options;
  options.estimate_name = "empty.csv";
  try {
    Evaluate(c.gt, {}, options);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("empty.csv: no frames in common"), std::string::npos) << e.what();
  }
  EXPECT_THROW(Evaluate({c.gt[2]}, {c.est[0]}, options), Error);  // frame 2 has no annotated point
}

}  // namespace
}  // namespace handtrack
