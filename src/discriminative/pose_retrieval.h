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
// the camera looks through. (Not always: of the 13 frames of pose_retrieval_test where exact
// tips and the true palm frame give a thumb/index swap, the test repairs 3; in the others the
// wrong thumb stays on or behind the hand's surface.)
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
  // Measured on rendered sequences (pose_retrieval_test): +-5 mm raises the frames labelled
  // right from 77 % to 83 % with the estimated palm frame and lowers them from 94 % to 91 % with
  // the true one (the shifts let a wrong labelling fit better too). 25 shifts cost 25 times the
  // look-ups (about 0.5 ms for 5 candidates).
  double palm_search_mm = 5.0;
  double palm_search_step_mm = 5.0;
  // Free-space test (with DepthEvidence): a point of the retrieved finger is in free space when
  // the measured depth around its pixel (the nearest of a 3x3 neighbourhood, so that a finger's
  // edge still counts as seen) lies more than free_space_tolerance_mm behind it; the point's
  // cost is that excess, capped at μ. d_i grows by free_space_weight times the mean cost over
  // the finger's points. 0 turns the test off (the paper's measure). Measured on rendered
  // sequences of the seven motions (pose_retrieval_test, 3 mm noise on the true tips), frames
  // labelled right with the true palm frame, weight 0 -> 0.5 at 5 mm: 90.8 -> 92.7 % (seed 5),
  // 89.3 -> 93.2, 93.3 -> 96.7, 83.6 -> 92.8 % (seeds 3, 7, 9); with the estimated palm frame
  // 83.0 -> 86.9 %, 91.7 -> 91.2, 83.8 -> 85.2, 86.2 -> 92.3 %. Weight 1 did worse with the
  // estimated frame: its errors of 20-60 mm put even the right finger in free space.
  double free_space_weight = 0.5;
  double free_space_tolerance_mm = 5.0;
};

// The depth image a retrieval may test its hypotheses against: CV_32FC1 millimetres (0 = no
// measurement) of `camera`, the camera the candidates' coordinates come from.
struct DepthEvidence {
  const cv::Mat* depth_mm = nullptr;
  const Camera* camera = nullptr;
};

struct RetrievalResult {
  bool valid = false;            // false: no candidates, or no hypothesis labels any of them
  Pose pose = Pose::Zero();      // Θ~_D; angles of unfixed fingers are zero (meaningless)
  std::array<bool, kNumFingers> fixed{};  // the fingers Θ~_D fixes
  std::vector<int> labels;       // per candidate: its finger (0 = thumb .. 4 = little) or -1
  std::vector<double> tip_distance_mm;   // per candidate: d_i of its label, or -1
  std::vector<double> free_space_mm;     // per candidate: its label's free-space cost, or -1
  double distance = 0;           // D of the winner, mm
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
  // Hypothesise and test with the palm frame as given; with `free_space_depth` (non-null) every
  // pair also pays its free-space cost.
  RetrievalResult RetrieveAt(const std::vector<Eigen::Vector3d>& candidates, const PalmFrame& palm,
                             const DepthEvidence* free_space_depth) const;
  double FreeSpaceCost(int f, int entry, const Eigen::Affine3d& palm_to_world,
                       const DepthEvidence& depth) const;

  const HandModel* model_;
  const FingerDatabases* databases_;
  RetrievalOptions options_;
  // Per finger and database entry: the joints and bone midpoints of the finger's chain, tip
  // excluded, in the databases' palm frame (the free-space test's points).
  std::array<std::vector<std::vector<Eigen::Vector3d>>, kNumFingers> chain_points_;
};

}  // namespace handtrack
