#pragma once

// A second stage for the fingertip detector: boosted trees that re-score each local maximum of
// the HOG + SVM score maps (paper Section 5.3) from its depth neighbourhood and its place relative
// to the palm centre, before non-maximum suppression.
//
// Why: the linear HOG model ranks knuckles and proximal phalanges above real tips. HOG
// normalises each block's contrast away, so a window on the back of a finger and one on its tip
// can look alike; what tells them apart is how much hand surrounds the point, whether and how far
// the hand goes on beyond it (away from the palm), the relief around it and how far it lies from
// the palm centre. And suppressing by the SVM score before re-scoring hides a tip next to a
// knuckle that outscored it, so the trees see every local maximum above the SVM's negative margin
// (score > -1) and suppression follows their score. What each feature family, the tree count and
// the tip depth regressor gained, and what was tried and dropped: docs/decisions.md, "A second
// stage" and "Curled fingers".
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
  // Rays: how far the hand goes on from the candidate, in mm up to kRayReachMm, along 16 image
  // directions; a ray ends where the hand mask or the measured depth ends or where depth jumps
  // by more than kRayDepthJumpMm between neighbouring pixels (a finger in front of the palm).
  // At a tip the ray away from the palm is short and the one toward it long; on a phalanx both
  // sideways rays are short and both along the finger long.
  kRayOutward,            // the ray away from the palm centre
  kRayInward,             // the ray toward it
  kRaySideways,           // the shorter of the two rays at right angles
  kRaySorted,             // then the 16 lengths sorted, kNumSortedRays of them: the shortest,
                          // every second one, the longest (independent of the palm direction)
  // Depths sampled on kNumPolarRadii circles (kPolarRadiiMm) at kNumPolarAngles angles, angle 0
  // away from the palm centre: hand depth minus the surface depth, clipped to +-40 mm, or
  // kPolarNotHand where the sample is off the hand. The finger's outline and relief, turned to
  // the palm's direction, which HOG's block normalisation does not keep.
  kPolarDepth = kRaySorted + 8,
  kNumRankerFeatures = kPolarDepth + 5 * 8
};
inline constexpr double kNearSurfaceMm = 20.0;
inline constexpr double kRayReachMm = 40.0;
inline constexpr double kRayDepthJumpMm = 15.0;
inline constexpr int kNumRays = 16;
inline constexpr int kNumSortedRays = kPolarDepth - kRaySorted;
inline constexpr int kNumPolarRadii = 5, kNumPolarAngles = 8;
inline constexpr std::array<double, kNumPolarRadii> kPolarRadiiMm = {5.0, 10.0, 15.0, 22.0, 30.0};
inline constexpr float kPolarNotHand = 60.0f;
static_assert(kNumRankerFeatures == kPolarDepth + kNumPolarRadii * kNumPolarAngles);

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
  // Score of each of `xs`, the same sums: each tree is read once for all of them (1600 trees are
  // 64 KB, more than a core's first-level cache).
  std::vector<float> Scores(const std::vector<RankerFeatures>& xs) const;
};

// Where the fingertip site lies behind the surface under a candidate, mm: boosted regression
// trees on the ranker's features (squared loss). A constant offset (the tip's radius, about 8 mm)
// fits an extended finger seen from the side; the tip of a finger curled toward the camera points
// into the palm, and its site lies 10-20 mm behind the nail the camera sees.
struct TipDepthRegressor {
  std::vector<RankerTree> trees;           // empty: DetectorModel::tip_depth_offset_mm for all
  float bias = 0;
  bool empty() const { return trees.empty(); }
  float Offset(const RankerFeatures& x) const;
  std::vector<float> Offsets(const std::vector<RankerFeatures>& xs) const;  // as Scores
};

struct RankerTrainingOptions {
  // Trees. 1600 for the detector's second stage: fewer found fewer held-out tips, more at a
  // higher rate overfit (docs/decisions.md, "A second stage").
  int rounds = 1600;
  double learning_rate = 0.1;  // shrinkage, folded into the stored leaves
  double l2 = 1.0;           // Newton leaf regularisation (added to the hessian sum)
  int cuts = 24;             // candidate thresholds per feature: its quantiles
};

// Trains the trees on candidates' features and labels (1: within 10 mm of a visible fingertip).
// Deterministic. The returned ranker's threshold is 0 (probability 1/2); TrainDetector tunes it.
CandidateRanker TrainCandidateRanker(const std::vector<RankerFeatures>& x, const std::vector<uint8_t>& y,
                                     const RankerTrainingOptions& options);
// Trains the regression trees on candidates' features and their sites' depths behind the surface.
// Deterministic.
TipDepthRegressor TrainTipDepthRegressor(const std::vector<RankerFeatures>& x, const std::vector<float>& offset_mm,
                                         const RankerTrainingOptions& options);

}  // namespace handtrack
