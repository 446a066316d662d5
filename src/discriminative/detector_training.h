#pragma once

// Training and evaluation of the fingertip detector on synthetic depth (Sridhar et al., ICCV 2013,
// Section 5.3: "positive samples at fingertips, random and hard negatives, each in 4 rotations",
// a linear SVM, the threshold tuned for recall). The training set is rendered with the synthetic
// renderer (src/render) from the seven Dexter 1 motion families (src/synth) and the hand model's
// kinematics (src/model), so a model is reproducible from its seed alone.

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <functional>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "discriminative/fingertip_detector.h"
#include "discriminative/hog.h"
#include "model/hand_model.h"
#include "rig/camera.h"

namespace handtrack {

// One rendered depth frame with what the detector is scored on.
struct LabelledDepthFrame {
  cv::Mat depth_mm;    // CV_32FC1, with the sensor model's noise, holes and flying pixels
  // CV_8UC1: what a workspace-box segmentation gives (part 1 of the discriminative stage): the
  // measured pixels within [-150, +100] mm of the palm centre's depth: hand and forearm.
  cv::Mat hand_mask;
  std::array<Eigen::Vector3d, 5> tips;   // fingertip sites (thumb..little), camera frame, mm
  std::array<bool, 5> visible{};         // the rendered hand surface at the tip's projection is
                                         // the tip's own (within [-20, +5] mm of its depth)
  Eigen::Vector3d palm_centre = Eigen::Vector3d::Zero();  // ground-truth palm-centre site
};

// Renders `frames` labelled frames of the default hand in `camera` (a depth camera at the world
// origin, e.g. the default rig's), cycling through the seven motion families, every `stride`-th
// pose of each motion; deterministic for a seed. `z_offset_mm` moves the hand away from the
// camera (the motions keep the palm 300-450 mm away).
std::vector<LabelledDepthFrame> RenderLabelledFrames(const HandModel& model, const Camera& camera,
                                                     uint64_t seed, int frames, double z_offset_mm = 0.0,
                                                     int stride = 5);

// The detector's HOG: 4x4 cells, 8x8 blocks with stride 4 (7x7 blocks of 2x2 cells per 32x32
// window), 12 signed orientation bins; 2352 numbers, not Dalal and Triggs' 8x8 cells and 9
// unsigned bins (the recall of each: docs/decisions.md, "HOG cells and bins").
// Signed: in depth the brighter side of an edge is the farther one, so the sign says which side
// the finger is on; a fingertip and the notch between two fingers share an outline and differ
// in sign. 4x4 cells: the windows lie 4 px (about 5 mm at the hand) apart instead of 8, and the
// score map's local maxima, two strides apart at least, no longer straddle a tip.
HogParams FingertipHogParams();

struct DetectorTrainingOptions {
  uint64_t seed = 1;                  // training frames; validation frames use seed + 1000
  int frames = 560;                   // rendered training frames (280: 0.3-0.7 pp less recall)
  int validation_frames = 140;        // rendered frames that tune the threshold
  HogParams hog = FingertipHogParams();  // DetectorModel::hog
  double window_mm = 40.0;            // DetectorModel::window_mm
  // DetectorModel::scale_factors; training samples scales uniformly (in log) between the extremes.
  // Three levels found the most held-out tips (docs/decisions.md, "Curled fingers").
  std::vector<double> scale_factors = {0.84, 1.0, 1.19};
  double depth_range_mm = 50.0;       // DetectorModel::depth_range_mm
  int rotations = 4;                  // every sample also turned by 90, 180, 270 degrees (paper)
  int positives_per_rotation = 2;     // jittered samples per visible tip and rotation
  int random_negatives_per_frame = 16;  // each in 4 rotations
  int hard_negatives_per_frame = 10;    // per frame and round, the best-scoring false windows
  int hard_negative_rounds = 3;
  double positive_jitter_px = 3.0;    // window pixels: positives' centres within +-this of the tip
  double negative_min_distance_px = 10.0;  // window pixels: negatives at least this far from tips
  double target_recall = 0.985;       // of jittered validation positives above the threshold
  double svm_c = 0.1;                 // SVM regularisation (per sample, class-balanced)
  int svm_epochs = 60;                // dual coordinate descent passes (at most)
  // The second stage (candidate_ranker.h), trained on the local maxima of ranker_frames rendered
  // frames of seed + 6000; 0: none (the SVM score ranks, its threshold tuned as above). With it
  // the SVM's threshold is ranker_svm_threshold, the hinge loss's negative margin: every window
  // the SVM does not confidently reject goes to the trees. The threshold and the frame count:
  // docs/decisions.md, "A second stage".
  int ranker_frames = 840;
  float ranker_svm_threshold = -1.0f;
  // DetectorModel::near_palm_threshold and near_palm_mm with the second stage: within 60 mm of the
  // palm centre (kExtendedTipDistanceMm, where curled fingers' tips lie) the trees also see the
  // windows scoring in (-1.5, -1] (docs/decisions.md, "Curled fingers").
  float ranker_near_palm_svm_threshold = -1.5f;
  double ranker_near_palm_mm = 60.0;
  RankerTrainingOptions ranker;
  // The tip depth regressor (candidate_ranker.h), trained on the same frames' local maxima whose
  // ray passes within tip_depth_ray_mm of a visible fingertip, before the trees above, which then
  // learn from the regressed positions; tip_depth.rounds = 0: none (the constant offset). Other
  // radii, frame and tree counts: docs/decisions.md, "Curled fingers".
  double tip_depth_ray_mm = 8.0;
  RankerTrainingOptions tip_depth{.rounds = 200};
  // The trees' threshold: the one with the best recall on the validation frames among those that
  // leave at most this many false candidates per frame (ties: the highest). The method asks for
  // at most one; a quarter is left for frames unlike the validation ones (docs/decisions.md,
  // "A second stage").
  double ranker_max_false_per_frame = 0.75;
};

struct DetectorTrainingReport {
  int positives = 0, random_negatives = 0, hard_negatives = 0;  // samples, rotations included
  double training_accuracy = 0;       // of the final SVM (sign of the score)
  double validation_recall = 0;       // window level, at the recall-tuned window threshold
  double validation_detection_recall = 0;  // whole detector within 10 mm, at the final threshold
  double seconds = 0;
};

// Trains a linear SVM with dual coordinate descent (Hsieh et al., ICML 2008; liblinear's L2-
// regularised L1-loss solver, with the bias as an extra constant feature). x: n rows of d floats;
// y: +1 / -1. Deterministic for a seed.
LinearSvm TrainLinearSvm(const std::vector<float>& x, const std::vector<int>& y, int d, double c,
                         int epochs, uint64_t seed);

// Builds the training set, trains, mines hard negatives, tunes the threshold. `log` (may be
// empty) gets one line per step.
DetectorModel TrainDetector(const DetectorTrainingOptions& options, DetectorTrainingReport* report,
                            const std::function<void(const std::string&)>& log);

// Detection quality on labelled frames: the detector's choice (FingertipDetector::Select: the
// second stage when the model has one, the palm filter; ground-truth palm centre) matched
// greedily, best score first, to the nearest unmatched visible fingertip within
// `radius_mm`.
struct DetectionQuality {
  int frames = 0;
  int visible_tips = 0;
  int found_tips = 0;           // visible tips with a candidate within radius_mm
  int false_candidates = 0;     // candidates within radius_mm of no fingertip at all
  // Candidates within radius_mm of a fingertip that is not visible by the test above (e.g. a tip
  // just behind a neighbour's edge): neither found nor false.
  int occluded_tip_candidates = 0;
  double mean_error_mm = 0;     // over found tips
  double Recall() const { return visible_tips > 0 ? double(found_tips) / visible_tips : 0.0; }
  double FalsePerFrame() const { return frames > 0 ? double(false_candidates) / frames : 0.0; }
};
// A fingertip counts as extended when it is at least this far from the palm centre (a curled
// finger's tip lies on the palm and has no fingertip silhouette for HOG to see).
inline constexpr double kExtendedTipDistanceMm = 60.0;
struct DetectionQualityBreakdown {
  DetectionQuality all;
  int visible_extended_tips = 0, found_extended_tips = 0;
  double ExtendedRecall() const {
    return visible_extended_tips > 0 ? double(found_extended_tips) / visible_extended_tips : 0.0;
  }
};
DetectionQuality EvaluateDetector(FingertipDetector& detector, const std::vector<LabelledDepthFrame>& frames,
                                  const Camera& camera, const PalmDistanceOptions& palm, double radius_mm);
// The same from candidates already detected, ranked and suppressed per frame (Detect's without a
// second stage on local maxima; else SuppressNonMaxima of RankCandidates' scores), keeping only
// those scoring above min_score, then the palm filter: threshold sweeps without detecting again.
DetectionQualityBreakdown EvaluateCandidates(const std::vector<std::vector<FingertipCandidate>>& candidates,
                                             const std::vector<LabelledDepthFrame>& frames,
                                             const PalmDistanceOptions& palm, double radius_mm, float min_score);

}  // namespace handtrack
