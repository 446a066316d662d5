// Forward kinematics and analytic Jacobians of HandKinematics (kinematics.h), against finite
// differences, against geometry computed independently from the file's numbers, and under
// mirroring to a left hand.

#include "model/kinematics.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>
#include <set>

#include "model/joint_limits.h"
#include "model/model_io.h"
#include "model_test_util.h"

namespace handtrack {
namespace {

using test::RandomPose;
using test::RelativeError;

constexpr int kRandomPoses = 200;
constexpr double kMaxRelativeError = 1e-5;

// Parameters that can move a point on `bone`: the global six and the joints of its ancestors.
std::set<int> ParamsMoving(const HandModel& model, int bone) {
  std::set<int> params = {kTx, kTy, kTz, kRx, kRy, kRz};
  for (int b = bone; b >= 0; b = model.bones[b].parent) {
    if (model.bones[b].flex_param >= 0) params.insert(model.bones[b].flex_param);
    if (model.bones[b].abd_param >= 0) params.insert(model.bones[b].abd_param);
  }
  return params;
}

// Compares one analytic Jacobian with its finite differences, and checks that the columns of
// parameters that cannot move the point are exactly zero. Returns the relative error.
double CheckJacobian(const HandModel& model, int bone, const PointJacobian& analytic,
                     const PointJacobian& numeric) {
  const std::set<int> moving = ParamsMoving(model, bone);
  for (int k = 0; k < kNumParams; ++k) {
    if (moving.count(k) == 0) {
      EXPECT_EQ(analytic.col(k).norm(), 0.0) << "param " << kParamNames[k] << " bone " << bone;
      EXPECT_LT(numeric.col(k).norm(), 1e-6) << "param " << kParamNames[k] << " bone " << bone;
    }
  }
  return RelativeError(analytic, numeric);
}

}  // namespace

void PrintTo(Handedness h, std::ostream* os) { *os << (h == Handedness::kRight ? "right" : "left"); }

namespace {

class JacobianTest : public ::testing::TestWithParam<Handedness> {
 protected:
  HandModel model_ = GetParam() == Handedness::kRight ? DefaultHandModel()
                                                      : Mirrored(DefaultHandModel());
};

TEST_P(JacobianTest, GaussianCentresMatchFiniteDifferences) {
  std::mt19937 rng(11);
  HandKinematics kin(model_), probe(model_);
  auto centres = [&](const Pose& p) {
    probe.Update(p);
    return probe.GaussianCentres();
  };
  double worst = 0.0;
  for (int n = 0; n < kRandomPoses; ++n) {
    const Pose pose = RandomPose(model_, rng);
    kin.Update(pose);
    const std::vector<PointJacobian> jacs = kin.GaussianCentreJacobians();
    const std::vector<PointJacobian> numeric = test::FiniteDifferences(centres, pose);
    ASSERT_EQ(jacs.size(), model_.gaussians.size());
    ASSERT_EQ(numeric.size(), model_.gaussians.size());
    for (size_t i = 0; i < jacs.size(); ++i) {
      worst = std::max(worst, CheckJacobian(model_, model_.gaussians[i].bone, jacs[i], numeric[i]));
    }
  }
  RecordProperty("max_relative_error", std::to_string(worst));
  std::printf("max relative error %.3g\n", worst);
  EXPECT_LE(worst, kMaxRelativeError);
}

TEST_P(JacobianTest, SitesMatchFiniteDifferences) {
  std::mt19937 rng(12);
  HandKinematics kin(model_), probe(model_);
  auto sites = [&](const Pose& p) {
    probe.Update(p);
    const auto s = probe.Sites();
    return std::vector<Eigen::Vector3d>(s.begin(), s.end());
  };
  double worst = 0.0;
  for (int n = 0; n < kRandomPoses; ++n) {
    const Pose pose = RandomPose(model_, rng);
    kin.Update(pose);
    const auto jacs = kin.SiteJacobians();
    const std::vector<PointJacobian> numeric = test::FiniteDifferences(sites, pose);
    for (int s = 0; s < kNumSites; ++s) {
      const int bone = s == kPalmCentre ? 0 : model_.tip_bone[s];
      worst = std::max(worst, CheckJacobian(model_, bone, jacs[s], numeric[s]));
    }
  }
  RecordProperty("max_relative_error", std::to_string(worst));
  std::printf("max relative error %.3g\n", worst);
  EXPECT_LE(worst, kMaxRelativeError);
}

TEST_P(JacobianTest, ArbitraryPointsOnBonesMatchFiniteDifferences) {
  std::mt19937 rng(13);
  std::uniform_int_distribution<int> any_bone(0, static_cast<int>(model_.bones.size()) - 1);
  std::uniform_real_distribution<double> coord(-30.0, 30.0);
  HandKinematics kin(model_), probe(model_);
  double worst = 0.0;
  for (int n = 0; n < kRandomPoses; ++n) {
    const Pose pose = RandomPose(model_, rng);
    kin.Update(pose);
    std::vector<std::pair<int, Eigen::Vector3d>> points;
    for (int i = 0; i < 5; ++i) {
      points.emplace_back(any_bone(rng), Eigen::Vector3d(coord(rng), coord(rng), coord(rng)));
    }
    auto positions = [&](const Pose& p) {
      probe.Update(p);
      std::vector<Eigen::Vector3d> out;
      for (const auto& [bone, q] : points) out.push_back(probe.PointOnBone(bone, q));
      return out;
    };
    const std::vector<PointJacobian> numeric = test::FiniteDifferences(positions, pose);
    for (size_t i = 0; i < points.size(); ++i) {
      const auto& [bone, q] = points[i];
      worst = std::max(worst, CheckJacobian(model_, bone, kin.PointOnBoneJacobian(bone, q), numeric[i]));
    }
  }
  RecordProperty("max_relative_error", std::to_string(worst));
  std::printf("max relative error %.3g\n", worst);
  EXPECT_LE(worst, kMaxRelativeError);
}

INSTANTIATE_TEST_SUITE_P(BothHands, JacobianTest,
                         ::testing::Values(Handedness::kRight, Handedness::kLeft),
                         [](const auto& info) {
                           return info.param == Handedness::kRight ? "Right" : "Left";
                         });

// Fingertip of finger f at zero angles, from the bones' offsets, rest rotations and lengths
// alone: the rest chain of rigid transforms, without HandKinematics.
Eigen::Vector3d RestTipFromBones(const HandModel& model, int f) {
  const int tip = model.tip_bone[f];
  Eigen::Vector3d p(0, model.bones[tip].length, 0);
  for (int b = tip; b >= 0; b = model.bones[b].parent) {
    p = model.bones[b].offset + model.bones[b].rest_rotation * p;
  }
  return p;
}

TEST(Kinematics, RestFingertipsMatchTheFilesNumbers) {
  const HandModel model = DefaultHandModel();
  HandKinematics kin(model);
  kin.Update(RestPose(model, Eigen::Vector3d::Zero()));
  const auto sites = kin.Sites();
  // From config/hand_model.yaml: MCP offset + (sum of the three lengths) along the rest direction
  // Rz(rz) y = (-sin rz, cos rz, 0); the thumb's Ry(-60) leaves its y axis alone.
  const double d = std::numbers::pi / 180.0;
  const std::array<Eigen::Vector3d, kNumSites> expected = {
      Eigen::Vector3d(24 + 102 * std::sin(40 * d), 20 + 102 * std::cos(40 * d), 8),
      Eigen::Vector3d(27 + 84 * std::sin(3 * d), 88 + 84 * std::cos(3 * d), 0),
      Eigen::Vector3d(8, 92 + 95, 0),
      Eigen::Vector3d(-11 - 91 * std::sin(3 * d), 88 + 91 * std::cos(3 * d), 0),
      Eigen::Vector3d(-28 - 70 * std::sin(8 * d), 79 + 70 * std::cos(8 * d), 0),
      Eigen::Vector3d(1, 46, 0),
  };
  // The same numbers, written out, so a change of the formula above cannot hide a change of FK.
  const std::array<Eigen::Vector3d, kNumSites> literal = {
      Eigen::Vector3d(89.564336188027, 98.13653319813575, 8),
      Eigen::Vector3d(31.39622032440728, 171.88488091938422, 0),
      Eigen::Vector3d(8, 187, 0),
      Eigen::Vector3d(-15.762572018107889, 178.8752876626662, 0),
      Eigen::Vector3d(-37.74211706720458, 148.31876481190994, 0),
      Eigen::Vector3d(1, 46, 0),
  };
  for (int s = 0; s < kNumSites; ++s) {
    EXPECT_LT((sites[s] - expected[s]).norm(), 1e-9) << kSiteNames[s];
    EXPECT_LT((sites[s] - literal[s]).norm(), 1e-9) << kSiteNames[s];
    if (s < kNumFingers) {
      EXPECT_LT((sites[s] - RestTipFromBones(model, s)).norm(), 1e-9);
    }
  }
}

TEST(Kinematics, IndexMcpFlexionOfNinetyDegreesPointsTheFingerPalmar) {
  const HandModel model = DefaultHandModel();
  HandKinematics kin(model);
  Pose pose = RestPose(model, Eigen::Vector3d::Zero());
  pose[kIndexMcpFlex] = std::numbers::pi / 2;
  kin.Update(pose);
  const int mcp = model.FindBone("index_proximal");
  const Eigen::Vector3d joint = kin.JointPosition(mcp);
  EXPECT_LT((joint - Eigen::Vector3d(27, 88, 0)).norm(), 1e-12);
  // The splay is a rotation about z, so a straight finger flexed by 90 degrees points along +z.
  const Eigen::Vector3d tip = kin.Sites()[kIndexTip];
  EXPECT_LT((tip - (joint + Eigen::Vector3d(0, 0, 40 + 24 + 20))).norm(), 1e-9);
  EXPECT_NEAR((tip - joint).norm(), 84.0, 1e-9);
  // The other fingers do not move.
  const HandKinematics rest = [&] {
    HandKinematics k(model);
    k.Update(RestPose(model, Eigen::Vector3d::Zero()));
    return k;
  }();
  EXPECT_LT((kin.Sites()[kMiddleTip] - rest.Sites()[kMiddleTip]).norm(), 1e-12);
}

TEST(Kinematics, PositiveAbductionTurnsEveryFingerTowardTheThumbSide) {
  const HandModel model = DefaultHandModel();
  HandKinematics rest(model), kin(model);
  rest.Update(RestPose(model, Eigen::Vector3d::Zero()));
  for (Finger f : {Finger::kIndex, Finger::kMiddle, Finger::kRing, Finger::kLittle}) {
    Pose pose = RestPose(model, Eigen::Vector3d::Zero());
    pose[FingerParam(f) + 1] = 10.0 * std::numbers::pi / 180.0;
    kin.Update(pose);
    const int s = static_cast<int>(f);
    EXPECT_GT(kin.Sites()[s].x(), rest.Sites()[s].x() + 5.0) << kFingerNames[s];
  }
}

TEST(Kinematics, GlobalTranslationMovesEverySiteByIt) {
  const HandModel model = DefaultHandModel();
  std::mt19937 rng(5);
  HandKinematics a(model), b(model);
  for (int n = 0; n < 20; ++n) {
    Pose pose = RandomPose(model, rng);
    a.Update(pose);
    const Eigen::Vector3d delta(12.5, -40.25, 123.0);
    pose.segment<3>(kTx) += delta;
    b.Update(pose);
    for (int s = 0; s < kNumSites; ++s) {
      EXPECT_LT((b.Sites()[s] - a.Sites()[s] - delta).norm(), 1e-9);
    }
  }
}

TEST(Kinematics, BoneLengthsArePreservedInAnyPose) {
  const HandModel model = DefaultHandModel();
  std::mt19937 rng(6);
  HandKinematics kin(model);
  for (int n = 0; n < kRandomPoses; ++n) {
    kin.Update(RandomPose(model, rng));
    for (size_t c = 1; c < model.bones.size(); ++c) {
      const int p = model.bones[c].parent;
      const double expected = model.bones[c].offset.norm();
      EXPECT_NEAR((kin.JointPosition(static_cast<int>(c)) - kin.JointPosition(p)).norm(), expected,
                  1e-9);
      if (p != 0) {
        EXPECT_NEAR(expected, model.bones[p].length, 1e-12);  // finger chains
      }
    }
    for (int f = 0; f < kNumFingers; ++f) {
      const int tip = model.tip_bone[f];
      EXPECT_NEAR((kin.Sites()[f] - kin.JointPosition(tip)).norm(), model.bones[tip].length, 1e-9);
    }
  }
}

TEST(Kinematics, LeftHandAtIdentityRotationIsTheRightHandMirroredAboutTheWrist) {
  const HandModel right = DefaultHandModel();
  const HandModel left = Mirrored(right);
  std::mt19937 rng(7);
  HandKinematics r(right), l(left);
  for (int n = 0; n < 20; ++n) {
    Pose pose = RandomPose(right, rng);
    pose.segment<3>(kRx).setZero();
    r.Update(pose);
    l.Update(pose);
    const double tx = pose[kTx];
    for (int s = 0; s < kNumSites; ++s) {
      const Eigen::Vector3d a = r.Sites()[s];
      EXPECT_LT((l.Sites()[s] - Eigen::Vector3d(2 * tx - a.x(), a.y(), a.z())).norm(), 1e-9);
    }
  }
}

TEST(Kinematics, LeftHandUnderRotationIsTheRightHandMirroredInTheRotatedFrame) {
  const HandModel right = DefaultHandModel();
  const HandModel left = Mirrored(right);
  const Eigen::Matrix3d m = Eigen::Vector3d(-1, 1, 1).asDiagonal();
  std::mt19937 rng(8);
  HandKinematics r(right), l(left);
  for (int n = 0; n < 50; ++n) {
    const Pose pose = RandomPose(right, rng);
    r.Update(pose);
    l.Update(pose);
    const Eigen::Vector3d t = pose.segment<3>(kTx);
    const Eigen::Matrix3d rot = RotationZYX(pose.segment<3>(kRx));
    for (int s = 0; s < kNumSites; ++s) {
      const Eigen::Vector3d expected = t + rot * m * rot.transpose() * (r.Sites()[s] - t);
      EXPECT_LT((l.Sites()[s] - expected).norm(), 1e-9);
    }
  }
}

TEST(Kinematics, EulerZYXInvertsRotationZYX) {
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> angle(-3.0, 3.0), pitch(-1.5, 1.5);
  for (int n = 0; n < 100; ++n) {
    const Eigen::Vector3d a(angle(rng), pitch(rng), angle(rng));
    EXPECT_LT((EulerZYX(RotationZYX(a)) - a).norm(), 1e-12);
  }
  // Gimbal lock: the angles are not unique, the rotation is.
  const Eigen::Matrix3d lock = RotationZYX(Eigen::Vector3d(0.3, std::numbers::pi / 2, -0.2));
  EXPECT_LT((RotationZYX(EulerZYX(lock)) - lock).norm(), 1e-12);
}

}  // namespace
}  // namespace handtrack
