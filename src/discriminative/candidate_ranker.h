#pragma once

// A second stage for the fingertip detector: boosted trees that re-score each HOG + SVM candidate
// (paper Section 5.3) from its depth neighbourhood and its place relative to the palm centre.
//
// Why: the linear HOG model ranks knuckles and proximal phalanges above real tips. HOG
// normalises each block's contrast away, so a window on the back of a finger and one on its tip
// can look alike; what tells them apart is how much hand surrounds the point, whether the hand
// goes on beyond it (away from the palm) and how far it lies from the palm centre. Measured on
// 140 held-out frames each of seeds 2001, 4001 and 5001 with the shipped model (its SVM's 20 best
// candidates above the SVM's negative margin, score > -1, re-scored by trees trained on the
// candidates of 420 frames of seed 6001), after the palm filter: recall within 10 mm
// 0.827/0.822/0.836 (the same SVM alone, its threshold tuned for it) -> 0.861/0.864/0.882, false
// candidates per frame 0.83/0.98/0.95 -> 0.54/0.69/0.72. What is left is mostly in telling the
// candidates apart: 2.7 % of the visible tips lie within the palm filter's 30 mm of the palm
// centre, but before non-maximum suppression the SVM's local maxima above -1 lie within 10 mm of
// 95.0 and 94.5 % of the visible tips (seeds 2001 and 4001; the 20 kept after it: 92.3 and
// 93.5 %), and these trees trained on all of them, suppressed after ranking, found only 0.2-1.2
// points more: the features below do not tell the remaining tips from knuckles.
//
// The trees are gradient-boosted (logistic loss, Newton leaf values; Friedman, "Greedy function
// approximation", Ann. Statist. 2001, and the second-order form of Chen and Guestrin, KDD 2016),
// each of depth two: a split on one feature, then one split per side. The score is the sum of
// the trees' leaves plus a bias, the log-odds that the candidate is within 10 mm of a visible
// fingertip.

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

#include "rig/camera.h"

namespace handtrack {

struct FingertipCandidate;

// What the trees see of one candidate. Radii are millimetres at the candidate's depth; "hand"
// is a pixel of the hand mask with measured depth, "near" one whose depth is within
// kNearSurfaceMm of the candidate's surface depth (the finger the candidate is on, not the palm
// behind it).
enum RankerFeature : int {
  kSvmScore = 0,          // the HOG window's SVM score
  kPalmDistance,          // mm from the palm centre (3D)
  kPyramidScale,          // the pyramid level's scale
  kSvmRank,               // place among the candidates within the palm filter's range, by score
  kHand8, kNear8,         // share of a disc of 8 mm radius that is hand / near
  kHand14, kNear14,       // ... 14 mm
  kHand22, kNear22,       // ... 22 mm
  kBeyond12, kBeyond24,   // share of near hand in a 6 mm disc 12 / 24 mm beyond the candidate,
                          // away from the palm centre in the image: 0 at a tip, 1 on a knuckle
  kRelief,                // median hand depth in a 12-20 mm ring minus the surface depth, mm
                          // (clipped to +-60): > 0 when the candidate stands out of its ring
  kNumRankerFeatures
};
inline constexpr double kNearSurfaceMm = 20.0;

using RankerFeatures = std::array<float, kNumRankerFeatures>;

// The features of `candidate` (FingertipDetector::Detect's, position = the fingertip site,
// `tip_depth_offset_mm` behind the surface) in the depth image it came from. `rank` is its place
// by SVM score among the candidates that pass the palm filter.
RankerFeatures CandidateFeatures(const cv::Mat& depth_mm, const cv::Mat& hand_mask, const Camera& camera,
                                 const FingertipCandidate& candidate, const Eigen::Vector3d& palm_centre_mm,
                                 double tip_depth_offset_mm, int rank);

// One tree of depth two: x[feature] > threshold goes right; then the side's own split.
struct RankerTree {
  int feature = 0;
  float threshold = 0;
  std::array<int, 2> child_feature{};      // left, right
  std::array<float, 2> child_threshold{};
  std::array<float, 4> leaf{};             // left-left, left-right, right-left, right-right
  float Evaluate(const RankerFeatures& x) const;
};

struct CandidateRanker {
  std::vector<RankerTree> trees;           // empty: no second stage (the SVM score ranks)
  float bias = 0;
  float threshold = 0;                     // a candidate scoring above it is kept
  bool empty() const { return trees.empty(); }
  float Score(const RankerFeatures& x) const;
};

struct RankerTrainingOptions {
  int rounds = 200;          // trees
  double learning_rate = 0.1;  // shrinkage, folded into the stored leaves
  double l2 = 1.0;           // Newton leaf regularisation (added to the hessian sum)
  int cuts = 24;             // candidate thresholds per feature: its quantiles
};

// Trains the trees on candidates' features and labels (1: within 10 mm of a visible fingertip).
// Deterministic. The returned ranker's threshold is 0 (probability 1/2); TrainDetector tunes it.
CandidateRanker TrainCandidateRanker(const std::vector<RankerFeatures>& x, const std::vector<uint8_t>& y,
                                     const RankerTrainingOptions& options);

}  // namespace handtrack
