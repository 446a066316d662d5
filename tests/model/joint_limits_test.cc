// The joint-limit penalty of Stoll et al. 2011 (Eq. 6), its gradient, clamping and the default
// model's limits.

#include "model/joint_limits.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "model/model_io.h"
#include "model_test_util.h"

namespace handtrack {
namespace {

TEST(JointLimits, AJointExactlyAtItsLimitIsInsideAndUnchanged) {
  const HandModel model = DefaultHandModel();
  Pose pose = RestPose(model);
  pose[kIndexPipFlex] = model.limits[kIndexPipFlex].upper;
  pose[kRingMcpAbd] = model.limits[kRingMcpAbd].lower;
  EXPECT_TRUE(WithinLimits(model, pose));
  EXPECT_EQ(ClampToLimits(model, pose), pose);
  Pose gradient;
  EXPECT_EQ(JointLimitEnergy(model, pose, &gradient), 0.0);
  EXPECT_EQ(gradient.norm(), 0.0);
}

TEST(JointLimits, BeyondALimitTheEnergyIsTheSquaredViolation) {
  const HandModel model = DefaultHandModel();
  Pose pose = RestPose(model);
  pose[kIndexPipFlex] = model.limits[kIndexPipFlex].upper + 0.1;
  pose[kThumbIpFlex] = model.limits[kThumbIpFlex].lower - 0.25;
  EXPECT_FALSE(WithinLimits(model, pose));

  Pose gradient;
  EXPECT_NEAR(JointLimitEnergy(model, pose, &gradient), 0.1 * 0.1 + 0.25 * 0.25, 1e-12);
  EXPECT_NEAR(gradient[kIndexPipFlex], 2 * 0.1, 1e-12);
  EXPECT_NEAR(gradient[kThumbIpFlex], -2 * 0.25, 1e-12);
  gradient[kIndexPipFlex] = gradient[kThumbIpFlex] = 0.0;
  EXPECT_EQ(gradient.norm(), 0.0);

  const Pose clamped = ClampToLimits(model, pose);
  EXPECT_EQ(clamped[kIndexPipFlex], model.limits[kIndexPipFlex].upper);
  EXPECT_EQ(clamped[kThumbIpFlex], model.limits[kThumbIpFlex].lower);
  EXPECT_TRUE(WithinLimits(model, clamped));
  EXPECT_EQ(JointLimitEnergy(model, clamped), 0.0);
}

TEST(JointLimits, UnboundedGlobalParametersContributeNothing) {
  const HandModel model = DefaultHandModel();
  Pose pose = RestPose(model);
  pose.segment<3>(kTx) = Eigen::Vector3d(1e6, -1e6, 3e5);
  pose.segment<3>(kRx) = Eigen::Vector3d(50.0, -70.0, 9.0);
  EXPECT_EQ(JointLimitEnergy(model, pose), 0.0);
  EXPECT_TRUE(WithinLimits(model, pose));
  EXPECT_EQ(ClampToLimits(model, pose), pose);
}

TEST(JointLimits, GradientMatchesFiniteDifferencesInsideAndOutside) {
  const HandModel model = DefaultHandModel();
  std::mt19937 rng(21);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  int outside = 0;
  for (int n = 0; n < 200; ++n) {
    // Angles up to 0.5 rad beyond either limit, so that about half the poses violate some limit.
    Pose pose = test::RandomPose(model, rng);
    for (int k = kNumGlobalParams; k < kNumParams; ++k) {
      const ParamLimit& l = model.limits[k];
      pose[k] = l.lower - 0.5 + unit(rng) * (l.upper - l.lower + 1.0);
    }
    if (!WithinLimits(model, pose)) ++outside;
    Pose analytic;
    JointLimitEnergy(model, pose, &analytic);
    Pose numeric;
    const double h = 1e-6;
    for (int k = 0; k < kNumParams; ++k) {
      Pose plus = pose, minus = pose;
      plus[k] += h;
      minus[k] -= h;
      numeric[k] = (JointLimitEnergy(model, plus) - JointLimitEnergy(model, minus)) / (2 * h);
    }
    if (numeric.norm() == 0.0) {
      EXPECT_EQ(analytic.norm(), 0.0);
    } else {
      EXPECT_LE(test::RelativeError(analytic, numeric), 1e-5);
    }
  }
  EXPECT_GT(outside, 50);
}

TEST(JointLimits, DefaultModelHasLiteratureRangesWithZeroInside) {
  const HandModel model = DefaultHandModel();
  const double deg = std::numbers::pi / 180.0;
  for (int k = 0; k < kNumParams; ++k) {
    EXPECT_LE(model.limits[k].lower, model.limits[k].upper) << kParamNames[k];
    if (k < kNumGlobalParams) {
      EXPECT_TRUE(std::isinf(model.limits[k].lower) && std::isinf(model.limits[k].upper));
    } else {
      EXPECT_LE(model.limits[k].lower, 0.0) << kParamNames[k];
      EXPECT_GE(model.limits[k].upper, 0.0) << kParamNames[k];
    }
  }
  EXPECT_NEAR(model.limits[kIndexMcpFlex].lower, -20 * deg, 1e-12);
  EXPECT_NEAR(model.limits[kIndexMcpFlex].upper, 90 * deg, 1e-12);
  EXPECT_NEAR(model.limits[kMiddlePipFlex].upper, 110 * deg, 1e-12);
  EXPECT_NEAR(model.limits[kLittleDipFlex].upper, 90 * deg, 1e-12);
  EXPECT_NEAR(model.limits[kRingMcpAbd].lower, -15 * deg, 1e-12);
  EXPECT_NEAR(model.limits[kRingMcpAbd].upper, 15 * deg, 1e-12);
}

TEST(JointLimits, RestPoseIsInsideTheLimitsAtTheOrigin) {
  HandModel model = DefaultHandModel();
  const Eigen::Vector3d origin(10, 20, 300);
  Pose rest = RestPose(model, origin);
  EXPECT_TRUE(WithinLimits(model, rest));
  EXPECT_EQ(rest.segment<3>(kTx), origin);
  EXPECT_EQ(rest.tail<kNumParams - 3>().norm(), 0.0);
  // A model whose limits exclude zero gets its angles clamped, but never its global rotation.
  model.limits[kIndexPipFlex] = {0.2, 1.0};
  model.limits[kRx] = {0.5, 1.0};
  rest = RestPose(model, origin);
  EXPECT_EQ(rest[kIndexPipFlex], 0.2);
  EXPECT_EQ(rest[kRx], 0.0);
}

}  // namespace
}  // namespace handtrack
