#pragma once

// The palm frame from the hand's depth (paper Section 5.2): erode/dilate the hand mask to remove
// the fingers and leave the palm, fit a plane to the palm's points by RANSAC (5 mm consensus),
// take the palm centre as the centroid of the palm points' bounding box on that plane, and the
// hand's axes from a PCA of the whole hand's points C_b projected onto the plane. A Kalman filter
// smooths the orientation over frames.

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <optional>

#include <opencv2/core.hpp>

#include "discriminative/hand_segmentation.h"
#include "handtrack/pose.h"
#include "model/hand_model.h"
#include "rig/camera.h"

namespace handtrack {

// A palm frame in the depth camera's frame (mm). Its axes are those of the hand model's palm frame
// (hand_model.h): x = y × z (the thumb side of a right hand), y from the wrist toward the fingers,
// z the palmar normal, which points toward the camera (the method assumes the palm faces the depth
// camera, as in the paper's set-up and in every synthetic motion).
struct PalmFrame {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();           // the palm-centre site, mm
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();     // columns: x, y, z axes
  double confidence = 0;           // share of the palm's points in the RANSAC plane's consensus
  // Diagnostics: the palm's visible surface centre (origin before the depth offset), the
  // palm centre's pixel and the palm's radius in pixels (largest inscribed circle).
  Eigen::Vector3d surface_centre = Eigen::Vector3d::Zero();
  cv::Point2f centre_pixel;
  float palm_radius_px = 0;
  bool centre_from_wrist = false;  // the centre was placed from the wrist (see PalmFrameOptions)

  Eigen::Vector3d x_axis() const { return rotation.col(0); }
  Eigen::Vector3d finger_axis() const { return rotation.col(1); }
  Eigen::Vector3d normal() const { return rotation.col(2); }
};

struct PalmFrameOptions {
  // Diameter of the opening's structuring element, mm at the hand's median depth (converted to
  // pixels with the camera's focal length): wider than a finger (about 20 mm) and narrower than
  // the palm (about 80 mm), so the opening removes the fingers and keeps the palm.
  double opening_diameter_mm = 40.0;
  // Diameter of the closing that fills the mask's holes (missing depth) before the opening, mm.
  double hole_closing_mm = 8.0;
  // The palm is the opened mask within this many palm radii (the largest inscribed circle) of the
  // palm's deepest interior point: it cuts the forearm, which the opening keeps (it is thick),
  // at about the wrist.
  double palm_radius_factor = 1.3;
  // Finger pixels: the pixels the opening removed, in blobs of at least this area (mm², at the
  // hand's median depth); smaller slivers are silhouette noise.
  double min_finger_area_mm2 = 150.0;
  // The palm centre maximises (distance to the silhouette) - w (distance to the fingers), both in
  // pixels: w > 0 makes the palm, where the fingers grow from, win over an equally wide forearm.
  double finger_distance_weight = 0.3;
  // RANSAC plane fit on the palm's points: consensus threshold (paper: 5 mm), iterations, and at
  // most this many points sampled from the palm (for speed; the plane is refitted on all inliers).
  double ransac_threshold_mm = 5.0;
  int ransac_iterations = 60;
  int max_ransac_points = 1500;
  // The plane is fitted to this share of the palm points farthest from the camera (then its
  // consensus is counted over all of them): fingers curled over the palm lie in front of it and
  // would tilt the plane (docs/decisions.md, "The palm frame").
  double plane_far_fraction = 0.6;
  // Fewer palm points than this, or a consensus below min_confidence: no palm frame. A fist seen
  // from the palm side shows curled fingers, not the palm's plane, and less than a third of its
  // palm points are in the consensus, yet its frames are as good as the others'
  // (docs/decisions.md, "The palm frame").
  int min_palm_points = 40;
  double min_confidence = 0.2;
  // Distance from the palm's visible surface to the palm-centre site, along -normal, mm: the
  // origin is the site of the hand model (PalmFrameOptionsForModel sets it from the model).
  double centre_depth_mm = 0.0;
  // The palm-centre site's offset from the palm slab's centre in the palm plane (x, y of the
  // palm frame), mm: a person's annotated palm centre need not be the slab's centre
  // (hand_model.h, palm_slab_centre). PalmFrameOptionsForModel sets it from the model.
  Eigen::Vector2d centre_offset_mm = Eigen::Vector2d::Zero();
  // The palm centre along the finger axis from the wrist (WristAlongFingerAxis, palm_frame.cc):
  // the hand's width across the finger axis, in bins of profile_bin_mm from the palm points'
  // centre toward the forearm, steps down to the forearm's width at the wrist. Fingers held
  // together are as wide as the palm and survive the opening, so the palm points alone put the
  // centre 20-55 mm toward the fingers in fingerwave and pinch frames; the wrist has no such
  // ambiguity (docs/decisions.md, "The palm frame").
  bool centre_from_wrist = true;
  double profile_bin_mm = 3.0;
  // The profile reaches this far beyond the palm points' centre, and must reach at least
  // min_profile_mm for the wrist to be looked for (else the palm points' centre stands).
  double profile_length_mm = 150.0;
  double min_profile_mm = 90.0;
  // The forearm's width is the median width of the profile's far half; the wrist is where the
  // width, going from the palm toward the forearm, first stays below this multiple of it for
  // three bins (a forearm narrows to the wrist and widens toward the elbow: 0.7 of the palm's
  // width at the wrist, hand_model.h's forearm in the fit; the palm's heel is wider at once).
  double wrist_width_ratio = 1.08;
  // The palm slab's centre lies this far from the wrist along the finger axis, mm:
  // PalmFrameOptionsForModel sets it from the model (palm_slab_centre.y).
  double wrist_to_slab_centre_mm = 46.0;
  // Finger direction sign: the fingers are where the pixels the opening removed lie. Their 3D
  // centroid must lie at least this far along the axis from the palm centre to decide the sign;
  // otherwise the previous frame's direction (or, with none, "fingers up in the image") decides.
  double finger_side_min_mm = 12.0;
  int finger_side_min_pixels = 30;
  // Kalman filter on the orientation (the finger axis and normal, 6 numbers, constant model):
  // process and measurement noise variances per component per frame. Their ratio sets the
  // smoothing. An orientation more than 90 degrees from the filtered one restarts the filter.
  bool kalman = true;
  double kalman_process_noise = 4e-3;
  double kalman_measurement_noise = 2e-3;
  // Frames without a hand after which the filter forgets the orientation.
  int reset_after_missed_frames = 5;
  uint64_t seed = 1;  // RANSAC sampling (deterministic)
};

// The options with centre_depth_mm from the model: the palm-centre site's depth below the palm's
// palmar skin (palm slab centre + half thickness - site, along the palm normal).
PalmFrameOptions PalmFrameOptionsForModel(const HandModel& model, PalmFrameOptions options = {});

// Estimates the palm frame frame after frame (it keeps the Kalman filter's state).
class PalmFrameEstimator {
 public:
  explicit PalmFrameEstimator(const PalmFrameOptions& options = {});
  ~PalmFrameEstimator();
  PalmFrameEstimator(PalmFrameEstimator&&) noexcept;
  PalmFrameEstimator& operator=(PalmFrameEstimator&&) noexcept;

  // The palm frame of `segment` (from SegmentHand on the same depth image), or nullopt when the
  // palm cannot be found (too few palm points, no plane consensus).
  std::optional<PalmFrame> Estimate(const HandSegment& segment, const cv::Mat& depth_mm,
                                    const Camera& camera);
  void Reset();
  const PalmFrameOptions& options() const { return options_; }

 private:
  struct Filter;
  PalmFrameOptions options_;
  std::unique_ptr<Filter> filter_;
};

// The global part of Θ (translation = wrist, rotation Rz Ry Rx) that puts the hand model's palm
// frame on `palm`: R_global = palm.rotation, t = origin - R_global M palm_centre (kinematics.h).
// The 20 finger angles are zero.
Pose GlobalPoseFromPalmFrame(const HandModel& model, const PalmFrame& palm);

// The palm frame of the model in pose `pose` (the ground truth of the tests): origin at the
// palm-centre site, rotation = R_global.
PalmFrame PalmFrameOfPose(const HandModel& model, const Pose& pose);

}  // namespace handtrack
