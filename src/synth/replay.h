#pragma once

#include <Eigen/Core>
#include <array>
#include <vector>

#include "handtrack/pose.h"
#include "io/pos3d.h"
#include "model/hand_model.h"

namespace handtrack {

// Dexter 1 replay: fits the hand model to a real annotated trajectory (Pos3D.txt: five fingertips
// and the palm centre per frame) by inverse kinematics inside the joint limits, so that real hand
// motion can drive synthetic renderings. The fitted model's sites are the ground truth written
// with them.

// Person-specific proportions fitted once per sequence. Applied to a base model by scaling every
// length of it by `global_scale`, each finger's phalanges (bone lengths, the joints along the
// finger, Gaussian offsets along them) additionally by `finger_scale`, and moving the palm-centre
// site by `palm_centre_offset_mm` (palm frame, after scaling). `palm_width_scale` stretches the
// palm across (its x axis): the knuckles spread apart, which real hands vary in independently of
// their length and which a spread hand's fingertips show plainly.
struct HandProportions {
  double global_scale = 1.0;
  double palm_width_scale = 1.0;
  std::array<double, kNumFingers> finger_scale{1.0, 1.0, 1.0, 1.0, 1.0};
  Eigen::Vector3d palm_centre_offset_mm = Eigen::Vector3d::Zero();
};

// The base model with `proportions` applied; the mesh is rebuilt (BuildHandMesh) when asked.
HandModel ApplyProportions(const HandModel& base, const HandProportions& proportions,
                           bool rebuild_mesh = true);

// Weights are in the units of the data term, mm² of squared site residual, per rad² (angles) or
// per mm² (translation): a prior of weight w violated by 0.1 rad costs as much as a site off by
// sqrt(w * 0.01) mm.
struct ReplayOptions {
  // Fingertip annotations lie on the visible skin (Dexter 1 clicked them on the depth image):
  // when true, compare them with the model's tip moved toward the camera by the tip's skin
  // radius. Off by default: on the seven Dexter 1 sequences it fitted worse than letting the
  // per-finger scales absorb the shift.
  bool surface_offset = false;
  // Natural finger coupling, DIP = 2/3 PIP (Lin, Wu & Huang, HUMO 2000), per long finger.
  double coupling_weight = 40.0;
  // Neighbouring-finger abduction: the four long fingers fan out linearly (second differences of
  // their MCP abductions are penalised), so a spread or closed hand costs nothing.
  double abduction_weight = 40.0;
  // Weak pull of every joint angle toward a relaxed, slightly flexed hand: resolves the joints
  // the six points leave undetermined (the thumb's four angles for one tip).
  double relaxed_weight = 2.0;
  // Temporal smoothness toward the constant-velocity prediction Θ(t-1) + α (Θ(t-1) - Θ(t-2))
  // (the paper's start pose, α = 0.5): joint angles (per rad²), global rotation (per rad²),
  // global translation (per mm²). This also bridges points that are not annotated.
  double temporal_joint_weight = 10.0;
  double temporal_rotation_weight = 10.0;
  double temporal_translation_weight = 0.02;
  double prediction_alpha = 0.5;
  // Levenberg-Marquardt iterations per frame (warm-started from the previous frame).
  int iterations = 25;
  // A frame whose mean residual over its valid points stays above this after the warm-started
  // fit is refitted from fresh starts (Kabsch on the open hand), keeping the better result.
  double restart_threshold_mm = 3.0;
  // Proportions: fitted when true on up to `proportion_frames` frames spread over the sequence,
  // `proportion_rounds` rounds of pose refits + joint LM steps on proportions and poses,
  // inside these bounds.
  bool fit_proportions = true;
  int proportion_frames = 40;
  int proportion_rounds = 8;
  double global_scale_min = 0.8, global_scale_max = 1.25;
  double finger_scale_min = 0.85, finger_scale_max = 1.15;
  double palm_width_scale_min = 0.85, palm_width_scale_max = 1.25;
  bool fit_palm_centre_offset = true;
  double palm_centre_offset_max_mm = 25.0;
};

struct ReplayResult {
  HandModel model;                      // the base with the fitted proportions; mesh rebuilt
  HandProportions proportions;          // what was applied to the base
  std::vector<Pose> poses;              // one per annotated frame, inside the joint limits
  std::vector<SiteFrame> sites;         // the fitted model's sites per frame (all valid): the
                                        // ground truth to write
  double mean_residual_mm = 0.0;        // mean fit residual over valid annotated points:
                                        // |observed site - annotation|, the observed fingertip
                                        // on the visible skin when options.surface_offset
  double mean_site_distance_mm = 0.0;   // mean |model site - annotation| (no surface shift)
  std::array<double, kNumSites> per_point_residual_mm{};  // the same per site (0 where none)
  int valid_points = 0;                 // annotated points the residuals are over
  int bridged_points = 0;               // unannotated points filled in by the fit
};

// Fits `base` (proportions, when options.fit_proportions) and one pose per frame to the
// annotations: per frame, damped Gauss-Newton (Levenberg-Marquardt) on the 26 parameters
// minimising the squared site residuals over valid points plus the priors of ReplayOptions, with
// the joint angles projected into their limits after every step. Throws handtrack::Error when
// there are no frames or no frame with at least three annotated points.
ReplayResult FitTrajectory(const HandModel& base, const std::vector<SiteFrame>& annotations,
                           const ReplayOptions& options = {});

}  // namespace handtrack
