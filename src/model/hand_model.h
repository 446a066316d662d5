#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <string>
#include <vector>

#include "handtrack/pose.h"
#include "model/hand_mesh.h"

namespace handtrack {

enum class Handedness { kRight, kLeft };

// One rigid segment of the kinematic skeleton. Its frame sits at its proximal joint: +y runs along
// the bone toward the distal joint, +x is the flexion axis (toward the thumb side of a right hand
// at rest), +z the palmar normal. The palm bone (the root) is the hand's local frame, with its
// origin at the wrist. A left hand uses the same right-hand description, mirrored (x -> -x of the
// local frame) after forward kinematics; see HandKinematics.
//
// The bone's frame relative to its parent: T = Trans(offset) * rest_rotation * Rz(-abd) * Rx(flex),
// so positive flexion curls the bone toward the palm (+z) and positive abduction turns it toward
// the thumb side (+x).
struct Bone {
  std::string name;                                     // e.g. "index_proximal"; unique
  int parent = -1;                                      // index into HandModel::bones; -1: root
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();     // proximal joint in the parent frame, mm
  Eigen::Matrix3d rest_rotation = Eigen::Matrix3d::Identity();
  double length = 0.0;                                  // proximal to distal joint along +y, mm
  int flex_param = -1;                                  // Param index rotating about +x, or -1
  int abd_param = -1;                                   // Param index rotating about -z, or -1
  double radius_proximal = 0.0;                         // skin radius at the proximal joint, mm
  double radius_distal = 0.0;                           // skin radius at the distal joint, mm
};

// An isotropic 3D Gaussian of the Sum-of-Gaussians body model (Stoll et al., ICCV 2011, Eq. 1),
// rigidly attached to a bone.
struct ModelGaussian {
  int bone = -1;                                        // index into HandModel::bones
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();     // centre in the bone frame, mm
  double sigma = 0.0;                                   // standard deviation, mm (> 0)
  Eigen::Vector3d colour_rgb = Eigen::Vector3d::Zero(); // mean colour, each channel in [0, 1]
  double weight = 1.0;                                  // w_j of E_sim (> 0)
};

// Range of one parameter. Angles in radians, translations in mm (unbounded by default).
struct ParamLimit {
  double lower = 0.0;
  double upper = 0.0;
};

// The person-specific hand: skeleton, joint limits, SoG body model, and the parameters of the
// procedural skin mesh. Loaded from YAML (model/model_io.h); config/hand_model.yaml is the default.
struct HandModel {
  std::string name;
  Handedness handedness = Handedness::kRight;
  // bones[0] is the palm (the root); every bone comes after its parent (LoadHandModel sorts them),
  // which lets forward kinematics run in one pass.
  std::vector<Bone> bones;
  std::array<ParamLimit, kNumParams> limits{};
  std::vector<ModelGaussian> gaussians;                 // 30 in the default model
  Eigen::Vector3d palm_centre = Eigen::Vector3d::Zero();// palm-centre site in the palm frame, mm
  // Centre of the palm's skin slab (the mesh), palm frame, mm. The same point as palm_centre in
  // the default model, but a person's annotated palm centre (a point on the skin seen by the
  // depth camera) need not be the slab's centre: fitting moves the site, not the skin.
  Eigen::Vector3d palm_slab_centre = Eigen::Vector3d::Zero();
  // Tip bone of each finger (thumb..little); the fingertip site is (0, length, 0) in its frame.
  std::array<int, kNumFingers> tip_bone{};
  // Palm skin: half extents of the rounded slab in the palm frame (x: width, y: length from the
  // wrist, z: thickness), mm.
  Eigen::Vector3d palm_half_extents = Eigen::Vector3d::Zero();
  Eigen::Vector3d skin_rgb = Eigen::Vector3d(0.85, 0.64, 0.52); // mean skin colour for rendering
  HandMesh mesh;                                        // built from the above by BuildHandMesh
  std::string source;                                   // file it was read from, for messages

  int FindBone(const std::string& bone_name) const;     // -1 when absent
  // The bones of finger f (thumb = 0 .. little = 4), from the one attached to the palm out to
  // its tip bone.
  std::vector<int> FingerChain(int f) const;
  // M of kinematics.h: diag(-1, 1, 1) for a left hand (the right-hand description mirrored in
  // x), the identity for a right one.
  Eigen::Matrix3d Mirror() const;
};

// The rest pose: zero angles (clamped into the limits), identity rotation, the wrist at `origin`.
Pose RestPose(const HandModel& model, const Eigen::Vector3d& origin = Eigen::Vector3d(0, 0, 400));

// The rest pose turned by pi about x, so the palm faces a camera at the world origin looking along
// +z (the depth camera of a dataset) with the fingers up (world -y): the hand of the demo, the
// renderer's and quadtree's tests and the benchmarks. The default wrist position puts the whole
// hand in the default rig's workspace.
Pose PalmTowardDepthCamera(const HandModel& model,
                           const Eigen::Vector3d& wrist = Eigen::Vector3d(0, 80, 380));

}  // namespace handtrack
