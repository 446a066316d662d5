#pragma once

// Part-based pose retrieval by hypothesise-and-test (paper Section 5.4).
//
// Given r <= 5 fingertip candidates (3D, depth camera frame) and the palm frame, every labelling
// of the candidates with distinct fingers is a hypothesis, partial ones included: a candidate may
// stay unlabelled (a false detection) and fingers may stay unlabelled (not seen). A hypothesis is
// tested by looking each labelled candidate up, in the palm frame, in its finger's database
// (finger_database.h); it is rejected early as soon as one candidate's nearest neighbour is
// farther than μ (paper: 20 mm). The surviving hypotheses are scored by the distance measure
// (the paper's Equation 7, as implemented here):
//
//   D(L) = ( Σ_{i labelled} d_i  +  μ · u ) / r
//
// with d_i the distance from candidate i to its nearest neighbour in its finger's database and u
// the number of unlabelled candidates: the mean fingertip distance over the labelled fingers,
// where every candidate left unlabelled costs μ, the largest distance a labelled one may have. So
// of two labellings that fit equally well the one that labels more fingers wins, and a candidate
// is left unlabelled only when labelling it would force a worse fit elsewhere. The lowest D wins;
// ties go to the labelling with more fingers. Θ~_D is the winner's pose: the global part from the
// palm frame, each labelled finger's four angles from its database entry.
//
// With the depth image at hand (DepthEvidence), each d_i also pays for the free space its finger
// would cross: the retrieved finger's joints and bone midpoints are projected into the depth
// image, and a point the camera sees past (the measured surface farther than the point by more
// than a tolerance) cannot be where the finger is. A tip can be in reach of more than one
// finger's database; the chains that lead to it differ, and a wrong finger's bones may cross air
// the camera looks through. (Not always: a wrong thumb whose bones stay on or behind the hand's
// surface passes the test.)
//
// Each d_i, free space included, judges one finger alone, and a labelling that shifts every
// finger by one (the middle finger's candidate called index, the ring's middle, ...) can fit each
// tip about as well as the right one. What such a labelling leaves out is a finger the camera
// sees: with the hand's points at hand (DepthEvidence::hand_points), the hand's finger points
// (those beyond the palm: past its knuckle line, beside it, or off its plane) are sampled, a
// sample counts as covered when it lies within coverage_radius_mm of a labelled finger's bones,
// and the hypothesis pays
//
//   D'(L) = D(L) + coverage_weight · μ · (share of the samples no labelled finger covers).
//
// The hidden fingers' points stay uncovered under every labelling, so they cost all hypotheses
// alike.
//
// The nearest neighbours and the free-space costs are independent of the rest of a hypothesis,
// so each (candidate, finger) pair is looked up once (r x 5 queries) and the hypotheses reuse
// them; the result is the same as querying inside every hypothesis.

#include <Eigen/Core>
#include <array>
#include <opencv2/core.hpp>
#include <vector>

#include "discriminative/finger_database.h"
#include "discriminative/palm_frame.h"
#include "handtrack/pose.h"
#include "model/hand_model.h"
#include "rig/camera.h"

namespace handtrack {

struct RetrievalOptions {
  // μ: early rejection distance and the cost of an unlabelled candidate, mm (paper: 20 mm).
  double mu_mm = 20.0;
  // At most this many candidates are used (the first ones given), paper: 5.
  int max_candidates = kNumFingers;
  // The palm frame from depth is off by several mm (mostly along the finger axis), which moves
  // every fingertip in the databases' frame. The hypotheses are therefore also tested with the
  // palm centre shifted in the palm plane, on a grid of palm_search_step_mm out to
  // +-palm_search_mm along both axes; the lowest D over all shifts wins (ties: more labels, then
  // the smaller shift), and Θ~_D's global part is the winning shift's. 0 = the given frame only.
  // It helps with the estimated palm frame and costs a little with the true one (the shifts let
  // a wrong labelling fit better too; docs/decisions.md, "The finger retrieval"). The defaults
  // give 3 x 3 shifts; a candidate-finger pair farther than μ plus the shift from the finger's
  // database in the given frame needs no look-up in the shifted one (UnshiftedMatches).
  double palm_search_mm = 5.0;
  double palm_search_step_mm = 5.0;
  // Free-space test (with DepthEvidence): a point of the retrieved finger is in free space when
  // the measured depth around its pixel (the nearest of a 3x3 neighbourhood, so that a finger's
  // edge still counts as seen) lies more than free_space_tolerance_mm behind it; the point's
  // cost is that excess, capped at μ. d_i grows by free_space_weight times the mean cost over
  // the finger's points. 0 turns the test off (the paper's measure). What it gains:
  // docs/decisions.md, "The finger retrieval".
  double free_space_weight = 0.5;
  double free_space_tolerance_mm = 5.0;
  // Coverage test (with DepthEvidence::hand_points). A hand point is a finger point when, in the
  // given palm frame, it lies past the wrist and either beyond the knuckle line less
  // coverage_knuckle_margin_mm, or beside the index..little knuckles by more than
  // coverage_side_margin_mm (the thumb), or farther than coverage_plane_band_mm from the palm's
  // plane (curled fingers); at most kCoverageSamples of them, evenly spaced, are the samples. A
  // sample is covered when it lies within coverage_radius_mm of a labelled finger's bones (its
  // retrieved joints and tip; a finger's skin is 7-11 mm from its bones' axis). 0 turns the test
  // off. What it gains: docs/decisions.md, "The finger retrieval".
  double coverage_weight = 0.25;
  double coverage_radius_mm = 15.0;
  double coverage_knuckle_margin_mm = 10.0;
  double coverage_side_margin_mm = 10.0;
  double coverage_plane_band_mm = 20.0;
};

// The coverage test's largest sample of finger points (RetrievalOptions).
inline constexpr int kCoverageSamples = 256;

// The depth image a retrieval may test its hypotheses against: CV_32FC1 millimetres (0 = no
// measurement) of `camera`, the camera the candidates' coordinates come from.
// `hand_points` (optional): the hand's points C_b (HandSegment::points, world mm), for the
// coverage test.
struct DepthEvidence {
  const cv::Mat* depth_mm = nullptr;
  const Camera* camera = nullptr;
  const std::vector<Eigen::Vector3f>* hand_points = nullptr;
};

struct RetrievalResult {
  bool valid = false;            // false: no candidates, or no hypothesis labels any of them
  Pose pose = Pose::Zero();      // Θ~_D; angles of unfixed fingers are zero (meaningless)
  std::array<bool, kNumFingers> fixed{};  // the fingers Θ~_D fixes
  std::vector<int> labels;       // per candidate: its finger (0 = thumb .. 4 = little) or -1
  std::vector<double> tip_distance_mm;   // per candidate: d_i of its label, or -1
  std::vector<double> free_space_mm;     // per candidate: its label's free-space cost, or -1
  double distance = 0;           // D (D' with the coverage test) of the winner, mm
  double uncovered = -1;         // the winner's share of finger samples left uncovered; -1: no test
  long hypotheses = 0;           // complete labellings scored (none of their tips beyond μ)
  long rejected = 0;             // partial labellings cut by the early rejection (each stands
                                 // for all the labellings that extend it)
};

class PoseRetrieval {
 public:
  PoseRetrieval(const HandModel& model, const FingerDatabases& databases,
                const RetrievalOptions& options = {});

  // `candidates`: fingertip positions in the depth camera's frame (= world of a dataset), mm.
  // `depth`: optional; with it every hypothesis also passes the free-space test.
  RetrievalResult Retrieve(const std::vector<Eigen::Vector3d>& candidates, const PalmFrame& palm,
                           const DepthEvidence& depth = {}) const;

  // The fingertips of Θ~_D's fixed fingers (world, mm; NaN for fingers it does not fix).
  std::array<Eigen::Vector3d, kNumFingers> RetrievedTips(const RetrievalResult& result) const;

  // The free-space cost (mean over the finger's points, mm; RetrievalOptions) of finger f at its
  // database entry `entry` with the hand's palm at `palm`; `depth` must be given.
  double FreeSpaceCost(int f, int entry, const PalmFrame& palm, const DepthEvidence& depth) const;

  const RetrievalOptions& options() const { return options_; }

 private:
  // Each candidate's nearest database tip of each finger in the unshifted palm frame, and how far
  // the frame at hand is shifted from it (mm). A shift of s moves every candidate by s in the
  // databases' frame, so a pair whose unshifted distance exceeds μ + s is rejected without a
  // look-up (about half of them on rendered frames); the unshifted frame reuses the matches.
  struct UnshiftedMatches {
    std::vector<std::array<FingerDatabase::Match, kNumFingers>> match;
    double shift_mm = 0;
  };
  // Hypothesise and test with the palm frame as given; with `free_space_depth` (non-null) every
  // pair also pays its free-space cost, and with `finger_samples` non-empty (world mm) every
  // hypothesis its coverage cost. `unshifted` (may be null) spares look-ups, as said above.
  RetrievalResult RetrieveAt(const std::vector<Eigen::Vector3d>& candidates, const PalmFrame& palm,
                             const DepthEvidence* free_space_depth,
                             const std::vector<Eigen::Vector3d>& finger_samples,
                             const UnshiftedMatches* unshifted = nullptr) const;
  // The coverage test's samples: the finger points among `hand_points` for the palm at `palm`.
  std::vector<Eigen::Vector3d> FingerSamples(const std::vector<Eigen::Vector3f>& hand_points,
                                             const PalmFrame& palm) const;
  double FreeSpaceCost(int f, int entry, const Eigen::Affine3d& palm_to_world,
                       const DepthEvidence& depth) const;
  // The databases' palm frame to the world, for the hand's palm at `palm`.
  Eigen::Affine3d PalmToWorld(const PalmFrame& palm) const;

  const HandModel* model_;
  const FingerDatabases* databases_;
  RetrievalOptions options_;
  // Per finger and database entry: the joints and bone midpoints of the finger's chain, tip
  // excluded, in the databases' palm frame (the free-space test's points).
  std::array<std::vector<std::vector<Eigen::Vector3d>>, kNumFingers> chain_points_;
  // The index..little base joints in the databases' palm frame at the rest pose: the knuckle
  // line's height (y) and their span across the palm (x), for the coverage test's finger points.
  double knuckle_y_ = 0, knuckle_x_min_ = 0, knuckle_x_max_ = 0;
};

}  // namespace handtrack
