#pragma once

#include <string>
#include <string_view>

#include "generative/image_sog.h"
#include "generative/sog_energy.h"

namespace handtrack {

// The optimiser of the generative tracker (sog_tracker.h): Stoll et al.'s (ICCV 2011, Sec. 4)
// conditioned gradient ascent, with one step scale per parameter group. From config/tracker.yaml,
// section optimiser.
struct OptimiserOptions {
  int max_iterations = 20;          // energy + gradient evaluations per Optimise call
  // The first step length of every parameter of a group (sog_tracker.cc, SogTracker::Optimise):
  double translation_step_mm = 2.0; // each of tx, ty, tz, mm
  double rotation_step_rad = 0.02;  // each of rx, ry, rz, rad
  double finger_step_rad = 0.06;    // each finger angle, rad
  double grow = 1.2;                // a step length after two gradients of the same sign
  double shrink = 0.5;              // after a sign flip; every step length after a rejected step
  double max_step_multiplier = 6.0; // a step length stays within [min, max] x its first value
  double min_step_multiplier = 0.04;// converged when every step length is at its minimum
  double relative_tolerance = 1e-5; // converged when an accepted step gains less than this * |ε|
  double limit_weight = 0.1;        // w_l of ε (sog_tracker.h, SogEnergy; paper Eq. 2)
  double extrapolation = 0.5;       // α of Θ0 = Θ(t-1) + α (Θ(t-1) - Θ(t-2))
};

// The forearm is not part of the hand model, but the cameras see it, skin-coloured, beside the
// palm: left unexplained it pulls the palm's Gaussians onto it. The tracker therefore adds a row
// of Gaussians rigidly attached to the palm bone along its -y axis (the forearm's direction; the
// wrist is not articulated in the 26-parameter hand). From config/tracker.yaml, section forearm.
//
// Nearer or wider Gaussians overlap the palm's own at the wrist, and the palm slides along the
// arm; fewer, with the background term (SimilarityOptions::background_weight), leave the image's
// arm beyond the model's to pull the palm along it wherever the fingers do not hold it, most in a
// fist; narrower ones leave the arm's sides (0.72 of the palm's width) to the palm. How each
// default was chosen: docs/decisions.md, "Forearm Gaussians".
struct ForearmOptions {
  int gaussians = 10;         // 0: no forearm Gaussians
  double first_mm = 35.0;     // centre of the first one, mm below the wrist (palm frame -y)
  double spacing_mm = 25.0;   // between centres, mm
  double sigma_per_palm_width = 0.5;  // sigma = this * the palm's half width
};

// The hand model's Gaussian on a distal phalanx sits mid-bone (config/hand_model.yaml, the paper's
// layout), but the skin runs on past the fingertip site in a rounded tip of the bone's distal
// radius: the last 7-9 mm of every finger were left uncovered, and their image Gaussians pulled
// the whole hand toward the fingertips. The tracker therefore adds a Gaussian on each fingertip
// site (the end of the tip bone), sigma = sigma_per_radius times that bone's distal radius,
// coloured like the phalanx's own Gaussian (what it gained: docs/decisions.md, "Fingertip
// Gaussians"). From config/tracker.yaml, section fingertips.
struct FingertipOptions {
  bool enabled = true;
  double sigma_per_radius = 0.6;
};

// The generative tracker alone (method sog) has no way back from a lost finger: folded the wrong
// way, or curled where the images show it straight, the finger sits in another basin of ε that
// no gradient step from the last pose reaches (the fusion has the depth retrieval for that).
// Each frame, after the optimisation, SogSequenceTracker therefore tries `fingers_per_frame`
// fingers in turn, thumb to little, at other flexions (SogTracker::SearchFinger): one a frame
// (each finger every five frames) does as well as all five (docs/decisions.md, "A finger search
// for sog alone"). From config/tracker.yaml, section search.
struct FingerSearchOptions {
  int fingers_per_frame = 1;  // 0: no search; at most 5
};

struct TrackerConfig {
  QuadtreeOptions quadtree;
  SimilarityOptions similarity;
  // Background leaves farther than this from every image Gaussian are left out of the energy
  // (KeepBackgroundNearForeground; -1 keeps all). 32 px is about a finger's length at the
  // synthetic rig's working distance: as far as a model part strays off the hand in one frame.
  // Far leaves are most of the background's and change the pose by nothing measurable.
  double background_reach_px = 32.0;
  OptimiserOptions optimiser;
  ForearmOptions forearm;
  FingertipOptions fingertips;
  FingerSearchOptions search;
};

// config/tracker.yaml as built into the binary.
TrackerConfig DefaultTrackerConfig();
// A tracker.yaml from disk or memory. Every section and field is optional (the defaults above);
// a present field must be a finite number in range. Throws handtrack::Error naming the source and
// the field ("tracker.yaml: optimiser.max_iterations must be >= 1").
TrackerConfig LoadTrackerConfig(const std::string& path);
TrackerConfig ParseTrackerConfig(std::string_view yaml, const std::string& source);

}  // namespace handtrack
