#include "model/kinematics.h"

#include <cassert>
#include <cmath>

namespace handtrack {
namespace {

double ParamOrZero(const Pose& pose, int param) { return param >= 0 ? pose[param] : 0.0; }

// A bone's frame in its parent's (hand_model.h): T = Trans(offset) * R_rest * Rz(-abd) * Rx(flex).
Eigen::Affine3d BoneToParent(const Bone& bone, const Pose& pose) {
  const double flex = ParamOrZero(pose, bone.flex_param);
  const double abd = ParamOrZero(pose, bone.abd_param);
  Eigen::Affine3d t = Eigen::Affine3d::Identity();
  t.linear() = bone.rest_rotation * Eigen::AngleAxisd(-abd, Eigen::Vector3d::UnitZ()).matrix() *
               Eigen::AngleAxisd(flex, Eigen::Vector3d::UnitX()).matrix();
  t.translation() = bone.offset;
  return t;
}

// T_b(Θ) for every bone, in one pass because parents precede their children.
std::vector<Eigen::Affine3d> BoneToLocal(const HandModel& model, const Pose& pose) {
  std::vector<Eigen::Affine3d> out(model.bones.size());
  for (size_t b = 0; b < model.bones.size(); ++b) {
    const Bone& bone = model.bones[b];
    assert(bone.parent < static_cast<int>(b) && "bones must come after their parents");
    const Eigen::Affine3d to_parent = BoneToParent(bone, pose);
    out[b] = bone.parent < 0 ? to_parent : out[bone.parent] * to_parent;
  }
  return out;
}

}  // namespace

Eigen::Matrix3d RotationZYX(const Eigen::Vector3d& xyz) {
  return (Eigen::AngleAxisd(xyz.z(), Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(xyz.y(), Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(xyz.x(), Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

Eigen::Vector3d EulerZYX(const Eigen::Matrix3d& r) {
  // r = Rz(z) Ry(y) Rx(x): its last row is (-sin y, cos y sin x, cos y cos x) and its first column
  // (cos z cos y, sin z cos y, -sin y).
  const double cos_y = std::hypot(r(0, 0), r(1, 0));
  const double y = std::atan2(-r(2, 0), cos_y);
  if (cos_y > 1e-12) {
    return {std::atan2(r(2, 1), r(2, 2)), y, std::atan2(r(1, 0), r(0, 0))};
  }
  // Gimbal lock: only x - z (or x + z) is determined; put it all into x.
  return {std::atan2(-r(1, 2), r(1, 1)), y, 0.0};
}

std::vector<Eigen::Affine3d> RestBoneToLocal(const HandModel& model) {
  return BoneToLocal(model, Pose::Zero());
}

HandKinematics::HandKinematics(const HandModel& model)
    : model_(&model),
      mirror_(model.Mirror()),
      rest_bone_to_local_(RestBoneToLocal(model)) {
  Update(Pose::Zero());
}

void HandKinematics::Update(const Pose& pose) {
  pose_ = pose;
  global_rotation_ = RotationZYX(pose.segment<3>(kRx));
  bone_to_local_ = BoneToLocal(*model_, pose);
  const Eigen::Matrix3d rm = global_rotation_ * mirror_;
  const Eigen::Vector3d t = pose.segment<3>(kTx);
  bone_to_world_.resize(bone_to_local_.size());
  for (size_t b = 0; b < bone_to_local_.size(); ++b) {
    bone_to_world_[b].linear() = rm * bone_to_local_[b].linear();
    bone_to_world_[b].translation() = t + rm * bone_to_local_[b].translation();
    bone_to_world_[b].makeAffine();
  }
}

Eigen::Vector3d HandKinematics::JointPosition(int bone) const {
  return bone_to_world_[bone].translation();
}

Eigen::Vector3d HandKinematics::PointOnBone(int bone, const Eigen::Vector3d& q) const {
  return bone_to_world_[bone] * q;
}

// Columns of the kinematic chain (kinematics.h). Each revolute parameter turns the point about an
// axis a through a pivot c; in the palm frame that moves it by a x (p - c), which R_global M maps
// to the world. The global rotation R = Rz Ry Rx turns about world z, then Rz y, then Rz Ry x,
// all through the wrist's world position t.
PointJacobian HandKinematics::PointOnBoneJacobian(int bone, const Eigen::Vector3d& q) const {
  PointJacobian jac = PointJacobian::Zero();
  const Eigen::Matrix3d rm = global_rotation_ * mirror_;
  const Eigen::Vector3d local = bone_to_local_[bone] * q;
  const Eigen::Vector3d from_wrist = rm * local;  // p - t

  jac.block<3, 3>(0, kTx).setIdentity();
  const Eigen::Matrix3d rz = Eigen::AngleAxisd(pose_[kRz], Eigen::Vector3d::UnitZ()).matrix();
  const Eigen::Matrix3d ry = Eigen::AngleAxisd(pose_[kRy], Eigen::Vector3d::UnitY()).matrix();
  jac.col(kRz) = Eigen::Vector3d::UnitZ().cross(from_wrist);
  jac.col(kRy) = (rz * Eigen::Vector3d::UnitY()).cross(from_wrist);
  jac.col(kRx) = (rz * ry * Eigen::Vector3d::UnitX()).cross(from_wrist);

  for (int b = bone; b >= 0; b = model_->bones[b].parent) {
    const Bone& joint = model_->bones[b];
    const Eigen::Vector3d lever = local - bone_to_local_[b].translation();
    if (joint.flex_param >= 0) {
      // Rx(flex) is the last factor of T_b, so its axis is the bone's own x axis.
      const Eigen::Vector3d axis = bone_to_local_[b].linear().col(0);
      jac.col(joint.flex_param) += rm * axis.cross(lever);
    }
    if (joint.abd_param >= 0) {
      // Rz(-abd) turns about -z of the frame before it: parent * R_rest.
      const Eigen::Matrix3d before =
          joint.parent >= 0 ? Eigen::Matrix3d(bone_to_local_[joint.parent].linear() * joint.rest_rotation)
                            : joint.rest_rotation;
      const Eigen::Vector3d axis = -before.col(2);
      jac.col(joint.abd_param) += rm * axis.cross(lever);
    }
  }
  return jac;
}

std::array<Eigen::Vector3d, kNumSites> HandKinematics::Sites() const {
  std::array<Eigen::Vector3d, kNumSites> sites;
  for (int f = 0; f < kNumFingers; ++f) {
    const int tip = model_->tip_bone[f];
    sites[f] = PointOnBone(tip, Eigen::Vector3d(0, model_->bones[tip].length, 0));
  }
  sites[kPalmCentre] = PointOnBone(0, model_->palm_centre);
  return sites;
}

std::array<PointJacobian, kNumSites> HandKinematics::SiteJacobians() const {
  std::array<PointJacobian, kNumSites> jacs;
  for (int f = 0; f < kNumFingers; ++f) {
    const int tip = model_->tip_bone[f];
    jacs[f] = PointOnBoneJacobian(tip, Eigen::Vector3d(0, model_->bones[tip].length, 0));
  }
  jacs[kPalmCentre] = PointOnBoneJacobian(0, model_->palm_centre);
  return jacs;
}

std::vector<Eigen::Vector3d> HandKinematics::GaussianCentres() const {
  std::vector<Eigen::Vector3d> centres;
  centres.reserve(model_->gaussians.size());
  for (const ModelGaussian& g : model_->gaussians) centres.push_back(PointOnBone(g.bone, g.offset));
  return centres;
}

std::vector<PointJacobian> HandKinematics::GaussianCentreJacobians() const {
  std::vector<PointJacobian> jacs;
  jacs.reserve(model_->gaussians.size());
  for (const ModelGaussian& g : model_->gaussians) {
    jacs.push_back(PointOnBoneJacobian(g.bone, g.offset));
  }
  return jacs;
}

// Linear blend skinning: v = Σ_k w_k T_k(Θ) T_k(0)^-1 v_rest in the palm frame, then to the world.
std::vector<Eigen::Vector3f> HandKinematics::MeshVertices() const {
  const HandMesh& mesh = model_->mesh;
  std::vector<Eigen::Affine3d> skinning(bone_to_local_.size());
  for (size_t b = 0; b < skinning.size(); ++b) {
    skinning[b] = bone_to_local_[b] * rest_bone_to_local_[b].inverse(Eigen::Isometry);
  }
  const Eigen::Matrix3d rm = global_rotation_ * mirror_;
  const Eigen::Vector3d t = pose_.segment<3>(kTx);
  std::vector<Eigen::Vector3f> out(mesh.rest_vertices.size());
  for (size_t i = 0; i < out.size(); ++i) {
    const Eigen::Vector3d rest = mesh.rest_vertices[i].cast<double>();
    Eigen::Vector3d local = Eigen::Vector3d::Zero();
    for (int k = 0; k < 2; ++k) {
      const int b = mesh.skin[i].bone[k];
      if (b >= 0) local += static_cast<double>(mesh.skin[i].weight[k]) * (skinning[b] * rest);
    }
    out[i] = (t + rm * local).cast<float>();
  }
  return out;
}

}  // namespace handtrack
