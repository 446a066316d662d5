#pragma once

// The synthetic RGB-D renderer: the test data of the project. It draws the hand model's skinned
// MESH (never its Gaussians: the tracker must not be tested on its own representation), a forearm
// and a static textured background into every camera of a rig, then applies models of what real
// sensors do to an image (RGB: optical blur, sensor noise, 8-bit quantisation; time-of-flight
// depth: distance-dependent noise, flying pixels at silhouettes, missing pixels, 1 mm
// quantisation). Everything is deterministic in (seed, frame index, pose).
//
//   Renderer renderer(model, DefaultRig(), RenderOptions(), /*seed=*/7);
//   RenderedFrame frame = renderer.Render(pose, /*frame_index=*/0);
//   cv::imwrite("rgb0.png", frame.rgb[0]);
//
// World frame = the depth camera's frame (x right, y down, z forward, mm); see rig/rig.h.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <memory>
#include <opencv2/core.hpp>
#include <optional>
#include <vector>

#include "handtrack/pose.h"
#include "model/hand_model.h"
#include "render/rasteriser.h"
#include "rig/rig.h"

namespace handtrack {

// How the scene is built and how the sensors corrupt it. The defaults are realistic: every sensor
// effect is on, at the size real 320x240 RGB cameras and a close-range time-of-flight camera
// (Creative Interactive Gesture Camera, the Dexter 1 sensor) show. NoNoise() turns every sensor
// effect off for exact tests. Lengths in mm, angles in radians, colours RGB in [0, 1].
struct RenderOptions {
  // ---- RGB cameras ---------------------------------------------------------------------------
  // Standard deviation of additive Gaussian noise per channel, in 8-bit levels: read noise plus
  // shot noise of a small sensor, lumped and made signal-independent.
  double rgb_noise_sigma = 2.0;
  // Standard deviation of a Gaussian blur, pixels: the lens's point spread, slight defocus and
  // demosaicing. It also antialiases the hand's silhouette. 0 = off.
  double rgb_blur_sigma = 0.6;

  // ---- Time-of-flight depth camera -----------------------------------------------------------
  // Per-pixel depth noise, sigma = depth_noise_a_mm + depth_noise_b_per_mm * z^2 / max(cos, 0.2),
  // with z the depth (mm) and cos the cosine between the surface normal and the line of sight.
  // The a term is the distance-independent electronics (phase jitter) floor; the b term is shot
  // noise of the returned light, whose amplitude falls as cos / z^2 (inverse square law, Lambert).
  // Defaults: 1.5 mm for a frontal surface at 400 mm, 2.75 mm at 600 mm.
  double depth_noise_a_mm = 0.5;
  double depth_noise_b_per_mm = 6.25e-6;
  // Depth discontinuity (mm between 4-neighbours) that makes a pixel a silhouette pixel: its
  // footprint straddles a near and a far surface.
  double depth_edge_threshold_mm = 30.0;
  // Probability that a silhouette pixel becomes a flying pixel: the sensor mixes the phases of
  // both surfaces and reports a depth in between, (1 - a) z_near + a z_far with a ~ U(0.2, 0.8).
  double flying_pixel_probability = 0.35;
  // Probability that a silhouette pixel that did not fly is missing (0): the sensor's confidence
  // filter rejects the mixed return.
  double edge_dropout_probability = 0.3;
  // Probability that any pixel is missing, everywhere (low-amplitude or saturated returns).
  double dropout_fraction = 0.005;
  // Extra missing-pixel probability at grazing incidence: grazing_dropout * (1 - cos)^4, so about
  // 0.05 at 60 degrees and 0.3 at 78 degrees (little light comes back from a tilted surface).
  double grazing_dropout = 0.8;
  // Working range of the sensor: nearer or farther returns are reported as 0 (near: saturation;
  // far: too little light / phase wrap).
  double depth_min_range_mm = 100.0;
  double depth_max_range_mm = 1000.0;
  // Depth is always stored as uint16 in the depth camera's units (Camera::depth_unit_mm, 1 mm in
  // the default rig) and so always quantised to one unit, by rounding; 0 = no measurement.

  // ---- Motion ------------------------------------------------------------------------------
  // Motion blur of the RGB images: with N > 1 and a previous pose given, each RGB image is the
  // mean of N renders at poses interpolated linearly (all 26 parameters) from the previous pose
  // to the current one, both included: an exposure as long as the frame interval. The depth
  // image, hand masks and z-buffers always show the current pose (they are the ground truth).
  // 1 = off. Costs N times the RGB rasterisation.
  int motion_blur_subframes = 1;

  // ---- Scene ---------------------------------------------------------------------------------
  // A forearm: a tapered closed elliptic cylinder rigidly attached to the palm bone, from just
  // inside the palm at the wrist along the palm frame's -y, forearm_length_mm long. Its width
  // and thickness at the wrist come from the palm (about 0.72 of its width, 1.35 of its
  // thickness) and grow by 25% toward the elbow.
  bool forearm = true;
  double forearm_length_mm = 200.0;
  // Forearm colour. Unset: the model's skin colour, slightly darker and redder (a bare forearm).
  // Set it for a sleeve, e.g. (0.20, 0.25, 0.45) for a blue one.
  std::optional<Eigen::Vector3d> forearm_rgb;

  // Static background, the same for every frame: a far wall (the world plane z = wall_z_mm)
  // and a table (the world plane y = table_y_mm, below the hand since y points down), each with
  // a smooth multi-scale procedural texture in non-skin hues (blue-green-grey wall, grey-green
  // table), determined by the seed. The depth camera sees the same planes (inside its range).
  // false: nothing behind the hand (black RGB, no depth).
  bool background = true;
  double wall_z_mm = 950.0;
  double table_y_mm = 300.0;

  // ---- Shading -------------------------------------------------------------------------------
  // Per-vertex skin colour: the model's skin_rgb with the mesh's colour_variation v in [-1, 1]
  // as brightness * (1 + skin_brightness_variation v) and a hue shift (red up, blue down by
  // skin_hue_variation v), so the skin has visible but natural texture.
  double skin_brightness_variation = 0.08;
  double skin_hue_variation = 0.03;
  // One distant light, Lambert + ambient: colour = albedo (ambient + diffuse max(0, n . l)).
  // light_direction points from the scene toward the light, world frame (normalised on use):
  // the default is above (-y) and in front (-z, the cameras' side), a little to the left.
  Eigen::Vector3d light_direction = Eigen::Vector3d(-0.3, -0.6, -0.75);
  double ambient = 0.45;
  double diffuse = 0.55;
  // Skip triangles facing away from a camera (the meshes are closed, so the image is the same).
  bool cull_back_faces = true;

  // ---- Execution -----------------------------------------------------------------------------
  // Threads that render cameras in parallel; 0 = std::thread::hardware_concurrency().
  int num_threads = 0;
};

// The defaults with every sensor effect off: no RGB noise or blur, no depth noise, no flying or
// missing pixels. Scene, shading and quantisation to stored depth units stay.
RenderOptions NoNoise();

// One rendered frame of every camera of the rig; vectors are indexed like Rig::cameras.
struct RenderedFrame {
  // CV_8UC3 BGR per RGB camera; an empty Mat at the depth camera's index.
  std::vector<cv::Mat> rgb;
  // CV_16UC1 in the depth camera's units (multiply by Camera::depth_unit_mm for mm), 0 = no
  // measurement. Empty when the rig has no depth camera.
  cv::Mat depth;
  // CV_8UC1 per camera, the depth camera included: 255 where the hand (not the forearm, not the
  // background) is the nearest surface, before any sensor effect; else 0.
  std::vector<cv::Mat> hand_mask;
  // CV_32FC1 per camera: camera-frame z (mm) of the nearest surface (hand, forearm or
  // background), noise-free; 0 where the ray hits nothing.
  std::vector<cv::Mat> zbuffer;
};

// Renders a hand model into a rig. Construction precomputes what never changes (the background of
// every camera, the forearm's rest mesh, the per-vertex skin albedo); Render is const and
// thread-safe, and the same (seed, frame_index, pose, previous) always gives byte-identical
// output. The model and rig are copied.
class Renderer {
 public:
  // Throws handtrack::Error on options out of range (negative sigmas or lengths, probabilities
  // outside [0, 1], motion_blur_subframes < 1, min range >= max range, a zero light direction)
  // or a camera with a non-positive image size.
  Renderer(const HandModel& model, const Rig& rig, const RenderOptions& options = RenderOptions(),
           std::uint64_t seed = 0);

  // Renders `pose` (used as given: angles are not clamped to the limits). `frame_index` selects
  // the noise, so consecutive frames get independent noise. `previous`, the pose one frame
  // earlier, is only used for motion blur. Throws handtrack::Error when a parameter of `pose` or
  // `*previous` is not finite. A camera that does not see the hand gives an empty mask.
  RenderedFrame Render(const Pose& pose, int frame_index, const Pose* previous = nullptr) const;

  // The noise-free static background of camera `camera_index` (CV_8UC3 BGR, the same for every
  // frame), black where nothing is; an empty Mat for the depth camera. Throws handtrack::Error
  // for an index outside the rig.
  const cv::Mat& Background(int camera_index) const;

  const RenderOptions& options() const { return options_; }
  const Rig& rig() const { return rig_; }
  std::uint64_t seed() const { return seed_; }

 private:
  struct PosedScene;
  struct Scratch;
  class ScratchPool;
  PosedScene PoseScene(const Pose& pose) const;
  void RenderCamera(int camera_index, const std::vector<PosedScene>& subframes, int frame_index,
                    Scratch* scratch, RenderedFrame* out) const;
  void RasteriseScene(int camera_index, const PosedScene& scene,
                      render::RasterTarget* target) const;

  HandModel model_;
  Rig rig_;
  RenderOptions options_;
  std::uint64_t seed_;
  std::vector<Eigen::Vector3f> skin_albedo_;          // per hand-mesh vertex, BGR 8-bit levels
  std::vector<Eigen::Vector3f> forearm_rest_;         // palm frame
  std::vector<Eigen::Vector3i> forearm_triangles_;
  std::vector<Eigen::Vector3f> forearm_albedo_;       // per forearm vertex, BGR 8-bit levels
  std::vector<render::RasterTarget> background_;      // per camera
  std::vector<cv::Mat> background_bgr_;               // per camera; empty for the depth camera
  // Working images reused between frames (thread-safe; shared by copies of the renderer).
  std::shared_ptr<ScratchPool> scratch_;
};

}  // namespace handtrack
