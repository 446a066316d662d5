#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <vector>

#include "handtrack/pose.h"
#include "model/hand_model.h"

namespace handtrack {

using PointJacobian = Eigen::Matrix<double, 3, kNumParams>;

// Forward kinematics of the hand skeleton and analytic Jacobians of points attached to its bones.
// World position of a point q fixed in bone b:
//   p = t + R_global * M * T_b(Θ) * q,
// with R_global = Rz(rz) Ry(ry) Rx(rx), M = diag(-1, 1, 1) for a left hand (identity for a right
// one) and T_b the chain of bone transforms of hand_model.h. The Jacobian column of a revolute
// parameter is R_global M (a x (p_local - c)) for joint axis a through pivot c in the local frame;
// of a translation, the unit vector.
class HandKinematics {
 public:
  explicit HandKinematics(const HandModel& model);

  // Poses the skeleton. Angles are used as given: clamp with ClampToLimits first if needed.
  void Update(const Pose& pose);

  const Pose& pose() const { return pose_; }
  const HandModel& model() const { return *model_; }

  // Bone frame -> world (the linear part includes M, so it is a reflection for a left hand).
  const Eigen::Affine3d& BoneToWorld(int bone) const { return bone_to_world_[bone]; }
  // World position of bone b's proximal joint.
  Eigen::Vector3d JointPosition(int bone) const;
  // World position of the point `q` given in bone b's frame.
  Eigen::Vector3d PointOnBone(int bone, const Eigen::Vector3d& q) const;
  // d PointOnBone(bone, q) / dΘ, 3 x 26.
  PointJacobian PointOnBoneJacobian(int bone, const Eigen::Vector3d& q) const;

  // The five fingertips and the palm centre (Site order), world, mm.
  std::array<Eigen::Vector3d, kNumSites> Sites() const;
  std::array<PointJacobian, kNumSites> SiteJacobians() const;

  // Centres of the model's 3D Gaussians, world, mm, and their Jacobians.
  std::vector<Eigen::Vector3d> GaussianCentres() const;
  std::vector<PointJacobian> GaussianCentreJacobians() const;

  // Mesh vertices posed by linear blend skinning, world, mm.
  std::vector<Eigen::Vector3f> MeshVertices() const;

 private:
  const HandModel* model_;
  Pose pose_;
  Eigen::Matrix3d global_rotation_;                     // R_global
  Eigen::Matrix3d mirror_;                              // M
  std::vector<Eigen::Affine3d> bone_to_local_;          // T_b(Θ): bone -> palm frame
  std::vector<Eigen::Affine3d> bone_to_world_;
  std::vector<Eigen::Affine3d> rest_bone_to_local_;     // T_b(0), for skinning
};

// R = Rz(z) Ry(y) Rx(x) for angles (x, y, z) in radians: the convention of the global rotation
// (pose.h) and of a bone's rest_rotation in hand_model.yaml.
Eigen::Matrix3d RotationZYX(const Eigen::Vector3d& xyz);

// The angles (x, y, z) with RotationZYX(angles) == r, for a rotation matrix r; y in [-pi/2, pi/2].
Eigen::Vector3d EulerZYX(const Eigen::Matrix3d& r);

// T_b(0) for every bone: bone -> palm frame with all joint angles zero, the frames the rest mesh
// is built in (BuildHandMesh) and skinned from (HandKinematics::MeshVertices).
std::vector<Eigen::Affine3d> RestBoneToLocal(const HandModel& model);

}  // namespace handtrack
