#pragma once

// The discriminative pose estimator (paper Section 5) for one depth image: hand segmentation ->
// palm frame -> HOG + SVM fingertip candidates -> palm-distance filter -> hypothesise-and-test
// retrieval in the per-finger databases -> Θ~_D (complete or partial) and the fingers it fixes.
// It keeps state between frames (the palm orientation's Kalman filter), so give it the frames of
// one sequence in order; Reset() between sequences. The fusion calls Estimate every frame.
//
//   DiscriminativeEstimator estimator(model, DefaultDetectorModel(), DiscriminativeOptions(),
//                                     Backend::kCpu, nullptr);
//   DiscriminativeResult r = estimator.Estimate(frame.depth, rig.cameras[rig.DepthCameraIndex()]);
//   if (r.retrieval.valid) { ... r.retrieval.pose, r.retrieval.fixed ... }

#include <optional>
#include <vector>

#include <opencv2/core.hpp>

#include "discriminative/finger_database.h"
#include "discriminative/fingertip_detector.h"
#include "discriminative/hand_segmentation.h"
#include "discriminative/palm_frame.h"
#include "discriminative/pose_retrieval.h"
#include "gpu/backend.h"
#include "model/hand_model.h"
#include "rig/camera.h"

namespace handtrack {

struct DiscriminativeOptions {
  SegmentationOptions segmentation;
  // centre_depth_mm is replaced by the hand model's (PalmFrameOptionsForModel).
  PalmFrameOptions palm;
  DetectorOptions detector;
  PalmDistanceOptions palm_distance;
  // Replace palm_distance's band by the one the hand model allows: the smallest and largest
  // distance of any database fingertip from the palm-centre site, widened by the margin (the
  // palm centre from depth is off by several mm): a fixed band fits one hand size only (the
  // default model's extended middle fingertip lies 141 mm from its palm centre).
  bool palm_distance_from_model = true;
  double palm_distance_margin_mm = 15.0;
  RetrievalOptions retrieval;
  FingerDatabaseOptions databases;
};

// Wall-clock time of each step of one Estimate, milliseconds.
struct DiscriminativeTimes {
  double segmentation_ms = 0;
  double palm_frame_ms = 0;
  double detection_ms = 0;   // HOG + SVM + NMS + palm-distance filter
  double retrieval_ms = 0;
  double total_ms = 0;
};

struct DiscriminativeResult {
  std::optional<PalmFrame> palm;                  // nullopt: no hand
  std::vector<FingertipCandidate> candidates;     // after the palm-distance filter, <= 5
  std::vector<int> labels;                        // per candidate: finger 0..4 or -1
  RetrievalResult retrieval;                      // Θ~_D, fixed fingers, distance
  DiscriminativeTimes times;
};

class DiscriminativeEstimator {
 public:
  // Builds or loads the finger databases for `model` (finger_database.h: cached on disk).
  // `context` as FingertipDetector. Throws handtrack::Error on an invalid detector model.
  DiscriminativeEstimator(const HandModel& model, const DetectorModel& detector,
                          const DiscriminativeOptions& options, Backend backend,
                          gpu::Context* context);
  DiscriminativeEstimator(const DiscriminativeEstimator&) = delete;
  DiscriminativeEstimator& operator=(const DiscriminativeEstimator&) = delete;

  // `depth`: the depth camera's image, CV_16UC1 in the camera's units (camera.depth_unit_mm) or
  // CV_32FC1 millimetres; 0 = no measurement. An image without a hand gives a result without a
  // palm frame and no candidates (no error). Throws handtrack::Error on another image type.
  DiscriminativeResult Estimate(const cv::Mat& depth, const Camera& camera);

  // The same from candidates found elsewhere (tests, other detectors): segmentation, palm frame
  // and retrieval only; the candidates are filtered by the palm distance.
  DiscriminativeResult EstimateWithCandidates(const cv::Mat& depth, const Camera& camera,
                                              std::vector<FingertipCandidate> candidates);

  void Reset() { palm_estimator_.Reset(); }
  const FingerDatabases& databases() const { return databases_; }
  const HandModel& model() const { return model_; }

 private:
  DiscriminativeResult Run(const cv::Mat& depth, const Camera& camera,
                           const std::vector<FingertipCandidate>* given);

  HandModel model_;
  DiscriminativeOptions options_;
  FingerDatabases databases_;
  PoseRetrieval retrieval_;
  PalmFrameEstimator palm_estimator_;
  FingertipDetector detector_;
};

}  // namespace handtrack
