#include "model/hand_model.h"

#include <algorithm>
#include <numbers>

#include "model/joint_limits.h"

namespace handtrack {

std::vector<int> HandModel::FingerChain(int f) const {
  std::vector<int> chain;
  for (int b = tip_bone[f]; b > 0; b = bones[b].parent) chain.push_back(b);
  std::reverse(chain.begin(), chain.end());
  return chain;
}

Eigen::Matrix3d HandModel::Mirror() const {
  return Eigen::Vector3d(handedness == Handedness::kLeft ? -1 : 1, 1, 1).asDiagonal();
}

int HandModel::FindBone(const std::string& bone_name) const {
  for (size_t b = 0; b < bones.size(); ++b) {
    if (bones[b].name == bone_name) return static_cast<int>(b);
  }
  return -1;
}

// The flat, open hand every sequence starts from. Only the joint angles are clamped: a model
// whose limits exclude zero still gets identity rotation and the wrist at `origin`.
Pose RestPose(const HandModel& model, const Eigen::Vector3d& origin) {
  Pose pose = ClampToLimits(model, Pose::Zero());
  pose.segment<3>(kTx) = origin;
  pose.segment<3>(kRx).setZero();
  return pose;
}

Pose PalmTowardDepthCamera(const HandModel& model, const Eigen::Vector3d& wrist) {
  Pose pose = RestPose(model, wrist);
  pose[kRx] = std::numbers::pi;  // local z (palmar) -> world -z, local y (fingers) -> world -y
  return pose;
}

}  // namespace handtrack
