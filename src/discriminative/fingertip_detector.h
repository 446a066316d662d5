#pragma once

// Fingertip detection on depth (Sridhar et al., ICCV 2013, Section 5.3): HOG features of 32x32
// windows over an image pyramid, a linear SVM tuned for recall, non-maximum suppression, 3D
// positions, then rejection of candidates too near or too far from the palm centre, at most five.
// A second stage the paper does not have (candidate_ranker.h) re-scores the candidates when the
// model carries one; the shipped model's re-scores the score maps' local maxima, and suppression
// comes after it (Detect returns the maxima, Select thresholds them, re-scores, suppresses and
// picks). Its regression trees also say how deep behind the surface each candidate's site lies,
// which a curled finger's tip needs (TipDepthRegressor), and near the palm centre, where curled
// fingers' tips lie, the SVM's threshold is lower (DetectorModel::near_palm_threshold).
//
//   FingertipDetector detector(DefaultDetectorModel(), DetectorOptions(), Backend::kCpu, nullptr);
//   const Camera& camera = rig.cameras[rig.DepthCameraIndex()];
//   auto candidates = detector.Detect(depth_mm, hand_mask, camera);
//   auto tips = detector.Select(candidates, depth_mm, hand_mask, camera, palm_centre_mm, PalmDistanceOptions());
//
// Depth preprocessing (PreprocessDepth): the detector sees the hand's shape, not its distance.
// Inside the hand mask, where depth is measured, a pixel's value is 100 + 100 (z - z_ref) /
// depth_range_mm, clipped to [0, 200], z_ref being the median depth of the hand; everything else
// (background, holes) is 255, a "far" plane. The 8-bit image is median-filtered (3x3) to close
// single-pixel dropouts. The silhouette thus gives strong, sign-consistent edges and the relief
// inside the hand weaker ones.
//
// Scale (PyramidScales): the window covers window_mm millimetres at the hand's median depth, on
// any camera: the level whose scale is s = window_size / (window_mm f / z_ref) (f the mean focal
// length) shows a fingertip at the same size in pixels for a 224-px-focal ToF camera at 300 mm
// and a 588-px-focal Kinect at 750 mm. The model's scale_factors around s absorb fingers nearer or
// farther than the median and hands of other sizes.

#include <Eigen/Core>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "discriminative/candidate_ranker.h"
#include "discriminative/hog.h"
#include "gpu/backend.h"
#include "rig/camera.h"

namespace handtrack {

namespace gpu {
class Context;
}

// One detected fingertip: where it is in the depth image, its 3D position (the depth camera's
// world frame, mm), its score, the SVM score of its window, and the pyramid scale that found it.
struct FingertipCandidate {
  cv::Point2f pixel;
  Eigen::Vector3d position_mm = Eigen::Vector3d::Zero();
  // What candidates are ranked by: the SVM score from Detect, the second stage's log-odds after
  // FingertipDetector::Select with a model that has one.
  float score = 0.0f;
  float svm_score = 0.0f;
  float scale = 0.0f;
};

// Everything that defines the trained detector; written by `handtrack train-detector`.
struct DetectorModel {
  HogParams hog;
  LinearSvm svm;
  float threshold = 0.0f;                  // a window with an SVM score above it is a candidate
  // ...and one nearer than near_palm_mm to the palm centre when its score is above
  // near_palm_threshold (<= threshold; Select applies it, the palm centre being known there). A
  // finger curled onto the palm shows the SVM no fingertip outline, and its best windows score
  // lower than an extended finger's. near_palm_mm = 0 (format version 5 and earlier): none.
  float near_palm_threshold = 0.0f;
  double near_palm_mm = 0.0;
  double window_mm = 40.0;                 // millimetres a window spans at the hand's median depth
  std::vector<double> scale_factors = {0.84, 1.0, 1.19};  // pyramid levels around that scale
  double depth_range_mm = 50.0;            // PreprocessDepth: mm per 100 grey levels
  // Added to the surface depth under a candidate to reach the fingertip site (the end of the
  // distal bone, inside the finger): measured on the training positives. Detect places its
  // candidates with it.
  double tip_depth_offset_mm = 0.0;
  // The second stage (candidate_ranker.h); empty: candidates are ranked by their SVM score.
  CandidateRanker ranker;
  // Select's depth of each candidate's site behind the surface (candidate_ranker.h), in place of
  // tip_depth_offset_mm; empty (format version 4 and earlier): the constant offset stays.
  TipDepthRegressor tip_depth;
  // What the second stage re-scores. true: every local maximum of the SVM score maps above the
  // threshold (at most DetectorOptions::max_local_maxima), non-maximum suppression coming after
  // the re-scoring; false: the candidates left after suppression by SVM score (format version 3).
  // Suppressing by the better score keeps the tip that a knuckle's higher SVM score would hide.
  bool rank_local_maxima = false;
  std::string trained_with;                // the command line that produced the model
  std::string source;                      // file it was read from, for messages
};

// The on-disk format version SaveDetectorModel writes. LoadDetectorModel accepts it and every
// earlier one: version 2 added signed_gradient (version 1 files are unsigned), version 3 the
// second stage's trees (earlier files have none), version 4 the rays and polar depths among the
// trees' features and ranker_input (version 3's trees re-score suppressed candidates), version 5
// the tip depth regressor's trees (earlier files keep the constant offset), version 6 the lower
// SVM threshold near the palm (earlier files have one threshold).
inline constexpr int kDetectorModelFormatVersion = 6;

// Reads a model file (YAML). Throws handtrack::Error naming the file: missing, not YAML or
// truncated, an unknown format version, a window size other than 32x32 (the paper's), a wrong number
// of SVM weights for its HOG parameters or of numbers for its trees, a tree on a feature that does
// not exist, non-finite numbers.
DetectorModel LoadDetectorModel(const std::string& path);
DetectorModel ParseDetectorModel(const std::string& yaml, const std::string& source);
// The shipped model (config/fingertip_detector.yaml, embedded at build time).
DetectorModel DefaultDetectorModel();
// Writes `model` so that LoadDetectorModel reads it back equal (temporary file + rename).
void SaveDetectorModel(const DetectorModel& model, const std::string& path);

// Run-time options of the detector.
struct DetectorOptions {
  // Candidates whose 3D positions are nearer than this are one fingertip (the lower score is
  // suppressed): about a fingertip's width.
  double nms_radius_mm = 15.0;
  // The most candidates Detect returns after suppression (highest SVM scores first) for a model
  // without a second stage on local maxima; the second stage and the palm filter pick from them.
  // With 40 or 60 the version 3 model found no more held-out tips, with 10 0.3-0.6 pp fewer.
  int max_candidates = 20;
  // With a model whose second stage re-scores local maxima (DetectorModel::rank_local_maxima),
  // the most of them the second stage re-scores (SecondStageInput: highest SVM scores first),
  // before suppression. The cap bounds the second stage's time, not the recall: the shipped
  // model passes about 75 a frame on average (docs/decisions.md, "A second stage").
  int max_local_maxima = 80;
  // Radius around a candidate pixel whose hand depths give its surface depth (SurfaceDepth), mm.
  double depth_radius_mm = 4.0;
};

// Rejection of candidates by their distance from the palm centre (paper Section 5.3: "candidates
// too near or too far from the palm centre are rejected").
struct PalmDistanceOptions {
  // A fingertip lies at least this far from the palm centre; nearer detections lie on the palm.
  // In a fist the visible curled tips of the default hand model lie 26-32 mm from it. The second
  // stage, trained with the same band, finds some of them and rejects the palm's own maxima
  // (docs/decisions.md, "Curled fingers").
  double min_mm = 20.0;
  // ...and at most this far: the extended middle finger's tip is 141 mm from the palm centre on
  // the default hand model (46 mm to the knuckle, then phalanges of 45, 28 and 22 mm) and a
  // detection lies up to ~10 mm beyond its tip; farther detections lie on the forearm or the
  // background (140 mm dropped visible tips: docs/decisions.md, "Curled fingers").
  double max_mm = 160.0;
  int max_fingertips = 5;
};

// The hand's reference depth (median of measured depths inside the mask), mm; 0 when the mask has
// no measured pixel.
double HandReferenceDepth(const cv::Mat& depth_mm, const cv::Mat& hand_mask);
// The 8-bit HOG input over `roi` of the depth image (see the top of this file).
cv::Mat PreprocessDepth(const cv::Mat& depth_mm, const cv::Mat& hand_mask, const cv::Rect& roi,
                        double reference_mm, double depth_range_mm);
// The pyramid scales (resize factors of the preprocessed image) for a hand at `reference_mm`.
std::vector<double> PyramidScales(const DetectorModel& model, const Camera& camera, double reference_mm);
// The surface depth under `pixel`: the lower quartile of measured hand depths within radius_px (at
// least one pixel), else within 2 or 4 radius_px; 0 when there is none.
double SurfaceDepth(const cv::Mat& depth_mm, const cv::Mat& hand_mask, const cv::Point2f& pixel,
                    double radius_px);

// The pyramid the detector scores: CV_32FC1 levels of the preprocessed depth over `roi` (the
// hand mask's bounding box plus half a window), one per PyramidScales entry. Empty when the mask
// has no measured pixel.
struct HogPyramid {
  std::vector<cv::Mat> levels;
  std::vector<double> scales;         // nominal resize factors
  std::vector<cv::Point2d> level_scale;  // actual x, y factors after rounding the level sizes
  cv::Rect roi;
  double reference_mm = 0;
};
HogPyramid BuildHogPyramid(const cv::Mat& depth_mm, const cv::Mat& hand_mask, const Camera& camera,
                           const DetectorModel& model);

class FingertipDetector {
 public:
  // `context` must be non-null for Backend::kVulkan (kAuto: Vulkan when given a context on a
  // hardware GPU, else the CPU). Throws handtrack::Error on an invalid model.
  FingertipDetector(const DetectorModel& model, const DetectorOptions& options, Backend backend,
                    gpu::Context* context);
  ~FingertipDetector();

  // depth_mm: CV_32FC1 millimetres (0 = no measurement); hand_mask: CV_8UC1 (non-zero = hand),
  // the same size; `camera`: the depth camera (intrinsics for the scale and unprojection).
  // Evaluates only windows over the mask's bounding box plus half a window. Returns the candidates
  // after non-maximum suppression, best first, at most options.max_candidates; or, for a model
  // whose second stage re-scores local maxima, every local maximum above the lowest SVM threshold
  // (LowestSvmThreshold), best SVM score first, before suppression (Select thresholds them by
  // their distance from the palm centre, caps and suppresses them); empty (no error) for an empty
  // mask or a mask without measured depth. Throws handtrack::Error on wrong types or sizes.
  std::vector<FingertipCandidate> Detect(const cv::Mat& depth_mm, const cv::Mat& hand_mask,
                                         const Camera& camera);

  // What Select's second stage re-scores of Detect's `candidates`: those passing the model's SVM
  // thresholds for their distance from the palm centre (ApplySvmThresholds), at most
  // options.max_local_maxima of them (highest SVM scores first) for a model that re-scores local
  // maxima.
  std::vector<FingertipCandidate> SecondStageInput(std::vector<FingertipCandidate> candidates,
                                                   const Eigen::Vector3d& palm_centre_mm) const;

  // Every candidate window above `threshold` (before non-maximum suppression), for training
  // (hard negatives) and tests; the model's threshold when none is given.
  std::vector<FingertipCandidate> DetectWindows(const cv::Mat& depth_mm, const cv::Mat& hand_mask,
                                                const Camera& camera, float threshold);

  // The detector's choice of fingertips among `candidates` (Detect's, on the same image): those of
  // SecondStageInput, the palm filter's distance range, then the model's second stage when it has
  // one (every candidate re-scored and placed at its regressed tip depth, those at or below the
  // threshold dropped, then non-maximum suppression by the new score when the candidates are
  // local maxima), then SelectFingertips.
  std::vector<FingertipCandidate> Select(std::vector<FingertipCandidate> candidates, const cv::Mat& depth_mm,
                                         const cv::Mat& hand_mask, const Camera& camera,
                                         const Eigen::Vector3d& palm_centre_mm,
                                         const PalmDistanceOptions& palm) const;

  const DetectorModel& model() const { return model_; }
  Backend backend() const { return scorer_->backend(); }

 private:
  DetectorModel model_;
  DetectorOptions options_;
  std::unique_ptr<HogScorer> scorer_;
  std::vector<HogLevelResult> results_;
};

// The candidates whose distance from the palm centre is in [palm.min_mm, palm.max_mm], each with
// `ranker`'s score (computed from `depth_mm` and `hand_mask`, the image they were detected in;
// an empty ranker keeps the SVM score) and, when `tip_depth` is not empty, moved along its ray to
// the regressed depth behind the surface (Detect placed it tip_depth_offset_mm behind), best
// first; those scoring at or below min_score are dropped.
std::vector<FingertipCandidate> RankCandidates(const CandidateRanker& ranker, const TipDepthRegressor& tip_depth,
                                               double tip_depth_offset_mm,
                                               std::vector<FingertipCandidate> candidates, const cv::Mat& depth_mm,
                                               const cv::Mat& hand_mask, const Camera& camera,
                                               const Eigen::Vector3d& palm_centre_mm,
                                               const PalmDistanceOptions& palm, float min_score);

// `candidate`'s fingertip site offset_mm behind the surface under its pixel, the candidate being
// placed placed_offset_mm behind it now.
Eigen::Vector3d PlaceAtTipDepth(const Camera& camera, const FingertipCandidate& candidate,
                                double placed_offset_mm, double offset_mm);

// The lowest SVM score a candidate anywhere may have to pass the model's thresholds.
float LowestSvmThreshold(const DetectorModel& model);
// The candidates whose SVM score passes the model's threshold, or near_palm_threshold when they
// are within near_palm_mm of the palm centre; in their order.
std::vector<FingertipCandidate> ApplySvmThresholds(const DetectorModel& model,
                                                   std::vector<FingertipCandidate> candidates,
                                                   const Eigen::Vector3d& palm_centre_mm);

// Greedy non-maximum suppression in 3D: keeps, best score first, each candidate farther than
// radius_mm from every one kept before it, at most max_kept of them. Returns them best first.
std::vector<FingertipCandidate> SuppressNonMaxima(std::vector<FingertipCandidate> candidates, double radius_mm,
                                                  int max_kept);

// Keeps the candidates whose distance from the palm centre is in [min_mm, max_mm], at most
// max_fingertips of them, by score (best first).
std::vector<FingertipCandidate> SelectFingertips(std::vector<FingertipCandidate> candidates,
                                                 const Eigen::Vector3d& palm_centre_mm,
                                                 const PalmDistanceOptions& options);

}  // namespace handtrack
