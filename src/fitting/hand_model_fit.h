#pragma once

// Person-specific hand model from a few frames of static poses (paper Section 4.1: bone lengths
// and the Gaussians are customised once per person), without the paper's manual placement of the
// skeleton: each frame's start pose comes from depth (the palm frame and the part-based finger
// retrieval of Section 5), then the shape shared by all frames and one pose per frame are fitted
// together by Levenberg-Marquardt on
//   E = Σ_frames [ Σ_points ρ(D(p))² + Σ_samples (S(s)² + F(s)²) + w_sog (1 − ε_i) ] + priors,
// where D is the signed distance of a depth point p to the model's surface (a tapered capsule
// per bone, the mesh's rounded slab for the palm) or to the forearm next to the wrist (an elliptic
// cylinder whose size is fitted too), S the distance (mm) outside the depth silhouette of a sample on
// a bone's axis, F how far a sample's front surface lies in front of the depth measured on the
// hand (free space the model must not fill), ε_i the SoG consistency energy of frame i on the RGB views
// (sog_tracker.h). The shape is HandProportions (overall scale, palm width, one scale per
// finger), inside anatomical bounds. The Gaussians' colours are then measured in the RGB images.
#include <string>
#include <vector>

#include "discriminative/discriminative_estimator.h"
#include "generative/tracker_config.h"
#include "handtrack/pose.h"
#include "io/dataset.h"
#include "model/hand_model.h"
#include "rig/rig.h"
#include "synth/replay.h"

namespace handtrack {

struct HandModelFitOptions {
  // The overall scales the fit starts from (the best after `pose_iterations` pose-only and
  // `start_iterations` joint steps goes on), and the Levenberg-Marquardt iterations it then runs
  // over shape and poses together. 8 joint steps were too few to compare the starts by
  // (docs/decisions.md, "The hand-model fit").
  std::vector<double> start_scales = {0.8, 0.9, 1.0, 1.1, 1.2};
  int pose_iterations = 8;
  int start_iterations = 12;
  int iterations = 20;
  // How many of the best starts (by their cost after start_iterations) the fit takes to the end
  // (the rest below, palm sweep included), keeping the one that explains the frames best. The
  // cost after 12 steps does not rank the basins reliably, so all five go on, at twice the time
  // of one (docs/decisions.md, "The hand-model fit").
  int finalists = 5;
  // Then every finger's flexion is re-seeded on a grid, and these palm lengths (factors of the
  // fitted overall scale, the fingers' own lengths kept) are tried from the fitted poses; the
  // best goes on if it explains the frames better (hand_model_fit.cc, SweepPalmLength).
  std::vector<double> palm_sweep = {0.9, 0.94, 0.97, 1.03, 1.06, 1.1};
  // Depth points per frame (a uniform subset of the hand segment) and the distance beyond which a
  // point is an outlier (its residual is capped), mm.
  int points_per_frame = 400;
  double outlier_mm = 15.0;
  // Samples per bone along its axis for the silhouette and free-space terms.
  int samples_per_bone = 4;
  // Weight of the SoG term per frame, mm² per unit of ε (ε is in [0, 1]).
  double sog_weight = 400.0;
  // Anatomical bounds of the shape (relative to the base model); a fit that reaches one is
  // clamped there and reported.
  double global_scale_min = 0.7, global_scale_max = 1.4;
  double finger_scale_min = 0.8, finger_scale_max = 1.2;
  double palm_width_scale_min = 0.8, palm_width_scale_max = 1.25;
  // A frame whose depth RMS after the fit exceeds frame_outlier_factor times the median frame's
  // (and frame_outlier_min_mm) is left out and the others refitted.
  double frame_outlier_factor = 2.0;
  double frame_outlier_min_mm = 4.0;
  // Pull of the shape toward the base model (mm² per unit of each parameter): weak on the overall
  // scale (and the forearm's factors), which the data sets; firm on the proportions (palm width
  // and the finger scales), which a few frames see less well: with a weak one the fitted finger
  // scales scattered about the overall scale (docs/decisions.md, "The hand-model fit").
  double shape_prior_weight = 100.0;
  double proportion_prior_weight = 1e4;
};

// One frame's outcome.
struct FittedFrame {
  int frame = 0;             // dataset frame index
  Pose pose = Pose::Zero();  // the fitted pose
  double depth_rms_mm = 0;   // RMS of the point-to-surface distances (inliers)
  double energy = 0;         // ε on the RGB views
};

struct HandModelFitResult {
  HandModel model;             // the base with the fitted shape and measured colours; mesh built
  HandProportions shape;       // relative to the base model
  std::vector<FittedFrame> frames;
  std::vector<std::string> clamped;  // shape parameters that reached a bound, e.g. "global_scale 1.4 (upper bound)"
  Eigen::Vector3d skin_rgb = Eigen::Vector3d::Zero();  // the measured skin colour, [0, 1]
  std::vector<int> skipped;    // requested frames without a hand in depth
  std::vector<int> unfitted;   // frames left out because the fit could not explain their depth
  double seconds = 0;
};

// What StillFrames measured, for a message when it finds fewer frames than asked for.
struct StillnessReport {
  int scored = 0;              // frames with depth in themselves and the 3 frames either side
  int stillest = -1;           // dataset frame index of the stillest of those, -1 when none
  double stillest_change_mm = 0;  // its largest depth change to those neighbours (mean, mm)
};

// The frames a user held still: up to `count` frames whose depth changes little from their
// neighbours, chosen so that their poses differ as much as possible (one per held pose).
// Needs depth; positions into the reader's frames. `report`, when given, says what was measured.
std::vector<int> StillFrames(const DatasetReader& reader, int count, StillnessReport* report = nullptr);

// Fits `base` to the reader's frames at `positions` (positions into its frame list). The dataset
// needs depth and RGB; frames whose depth shows no hand are skipped (listed in `skipped`); fewer
// than two usable frames is an Error naming the dataset. `starts`, when not empty, gives each
// frame's start pose instead of depth (one per position; for checks against a known pose).
HandModelFitResult FitHandModel(const DatasetReader& reader, const std::vector<int>& positions,
                                const HandModel& base, const DetectorModel& detector,
                                const DiscriminativeOptions& discriminative, const TrackerConfig& tracker,
                                const HandModelFitOptions& options = {}, const std::vector<Pose>& starts = {});

}  // namespace handtrack
