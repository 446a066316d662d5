#include "discriminative/discriminative_estimator.h"

#include <algorithm>
#include <chrono>

namespace handtrack {
namespace {

using Clock = std::chrono::steady_clock;
double Ms(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

}  // namespace

DiscriminativeEstimator::DiscriminativeEstimator(const HandModel& model, const DetectorModel& detector,
                                                 const DiscriminativeOptions& options,
                                                 Backend backend, gpu::Context* context)
    : model_(model),
      options_(options),
      databases_(FingerDatabases::ForModel(model_, options.databases)),
      retrieval_(model_, databases_, options.retrieval),
      palm_estimator_(PalmFrameOptionsForModel(model_, options.palm)),
      detector_(detector, options.detector, backend, context) {
  if (options_.palm_distance_from_model) {
    double lo = 1e30, hi = 0;
    for (int f = 0; f < kNumFingers; ++f) {
      for (const Eigen::Vector3f& tip : databases_.finger(f).tips()) {
        const double d = (tip.cast<double>() - model_.palm_centre).norm();
        lo = std::min(lo, d);
        hi = std::max(hi, d);
      }
    }
    options_.palm_distance.min_mm = std::max(0.0, lo - options_.palm_distance_margin_mm);
    options_.palm_distance.max_mm = hi + options_.palm_distance_margin_mm;
  }
}

DiscriminativeResult DiscriminativeEstimator::Estimate(const cv::Mat& depth, const Camera& camera) {
  return Run(depth, camera, nullptr);
}

DiscriminativeResult DiscriminativeEstimator::EstimateWithCandidates(
    const cv::Mat& depth, const Camera& camera, std::vector<FingertipCandidate> candidates) {
  return Run(depth, camera, &candidates);
}

DiscriminativeResult DiscriminativeEstimator::Run(const cv::Mat& depth, const Camera& camera,
                                                  const std::vector<FingertipCandidate>* given) {
  DiscriminativeResult result;
  const Clock::time_point t0 = Clock::now();
  const cv::Mat depth_mm =
      depth.depth() == CV_32F ? DepthToMillimetres(depth, 1.0) : DepthToMillimetres(depth, camera.depth_unit_mm);
  const std::optional<HandSegment> segment = SegmentHand(depth_mm, camera, options_.segmentation);
  const Clock::time_point t1 = Clock::now();
  result.times.segmentation_ms = Ms(t0, t1);
  if (segment) result.palm = palm_estimator_.Estimate(*segment, depth_mm, camera);
  else palm_estimator_.Estimate(HandSegment(), depth_mm, camera);  // counts a frame without hand
  const Clock::time_point t2 = Clock::now();
  result.times.palm_frame_ms = Ms(t1, t2);
  if (!result.palm) {
    result.times.total_ms = Ms(t0, t2);
    return result;
  }
  // Candidates from elsewhere have no SVM score for the detector's second stage to start from.
  result.candidates =
      given ? SelectFingertips(*given, result.palm->origin, options_.palm_distance)
            : detector_.Select(detector_.Detect(depth_mm, segment->mask, camera), depth_mm, segment->mask, camera,
                               result.palm->origin, options_.palm_distance);
  const Clock::time_point t3 = Clock::now();
  result.times.detection_ms = Ms(t2, t3);

  std::vector<Eigen::Vector3d> points;
  for (const FingertipCandidate& c : result.candidates) points.push_back(c.position_mm);
  result.retrieval = retrieval_.Retrieve(points, *result.palm, DepthEvidence{&depth_mm, &camera, &segment->points});
  result.labels = result.retrieval.labels;
  const Clock::time_point t4 = Clock::now();
  result.times.retrieval_ms = Ms(t3, t4);
  result.times.total_ms = Ms(t0, t4);
  return result;
}

}  // namespace handtrack
