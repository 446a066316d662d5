#pragma once

// Synthetic depth frames with ground truth for the discriminative stage's tests: the default
// hand rendered by the mesh renderer (sensor noise, forearm and background on) into the default
// rig's depth camera, along the procedural Dexter 1 motions.

#include <vector>

#include <opencv2/core.hpp>

#include "discriminative/hand_segmentation.h"
#include "handtrack/pose.h"
#include "model/kinematics.h"
#include "render/renderer.h"
#include "rig/rig.h"
#include "synth/motions.h"

namespace handtrack::testing {

struct DepthFrame {
  Pose pose;
  cv::Mat depth_mm;                                  // CV_32FC1, 0 = none
  std::array<Eigen::Vector3d, kNumSites> sites;      // ground truth, depth camera frame
  std::array<bool, kNumFingers> tip_visible{};       // tip on the rendered hand's visible surface
};

inline Rig DepthOnlyRig() {
  const Rig full = DefaultRig();
  Rig rig;
  rig.cameras.push_back(full.cameras[full.DepthCameraIndex()]);
  return rig;
}

// A fingertip counts as visible when its pixel shows the hand (not the forearm or the background)
// within `tolerance_mm` of the tip's depth: the site is inside the finger, about one finger radius
// behind the skin the camera sees.
inline std::array<bool, kNumFingers> VisibleTips(const Camera& camera, const RenderedFrame& frame,
                                                 const std::array<Eigen::Vector3d, kNumSites>& sites,
                                                 double tolerance_mm = 20.0) {
  std::array<bool, kNumFingers> visible{};
  for (int f = 0; f < kNumFingers; ++f) {
    Eigen::Vector2d px;
    if (!camera.Project(sites[f], &px) || !camera.InImage(px)) continue;
    const int u = static_cast<int>(px.x()), v = static_cast<int>(px.y());
    const float z = frame.zbuffer[0].at<float>(v, u);
    visible[f] = frame.hand_mask[0].at<uint8_t>(v, u) != 0 &&
                 std::abs(z - camera.ToCamera(sites[f]).z()) < tolerance_mm;
  }
  return visible;
}

// `frames` frames of `motion` (seed `seed`), rendered with default sensor noise (and a forearm
// unless `forearm` is false).
inline std::vector<DepthFrame> RenderMotion(const HandModel& model, MotionKind motion, int frames,
                                            uint64_t seed, int stride = 1, bool forearm = true) {
  MotionOptions mo;
  mo.frames = frames * stride;
  mo.seed = seed;
  const std::vector<Pose> poses = GenerateMotion(motion, model, mo);
  const Rig rig = DepthOnlyRig();
  RenderOptions ro;
  ro.num_threads = 1;
  ro.forearm = forearm;
  const Renderer renderer(model, rig, ro, seed);
  HandKinematics kin(model);
  std::vector<DepthFrame> out;
  for (int i = 0; i < mo.frames; i += stride) {
    const RenderedFrame r = renderer.Render(poses[i], i);
    DepthFrame f;
    f.pose = poses[i];
    f.depth_mm = DepthToMillimetres(r.depth, rig.cameras[0].depth_unit_mm);
    kin.Update(poses[i]);
    f.sites = kin.Sites();
    f.tip_visible = VisibleTips(rig.cameras[0], r, f.sites);
    out.push_back(std::move(f));
  }
  return out;
}

inline double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) * 180.0 / M_PI;
}

}  // namespace handtrack::testing
