#include "discriminative/fingertip_detector.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>

#include "gpu/context.h"
#include "handtrack/error.h"

namespace handtrack {
namespace {

void CheckInputs(const cv::Mat& depth_mm, const cv::Mat& hand_mask, const Camera& camera) {
  if (depth_mm.type() != CV_32FC1) throw Error("fingertip detector: depth image is not CV_32FC1 (millimetres)");
  if (hand_mask.type() != CV_8UC1) throw Error("fingertip detector: hand mask is not CV_8UC1");
  if (depth_mm.size() != hand_mask.size()) {
    throw Error("fingertip detector: depth image (" + std::to_string(depth_mm.cols) + "x" +
                std::to_string(depth_mm.rows) + ") and hand mask (" + std::to_string(hand_mask.cols) +
                "x" + std::to_string(hand_mask.rows) + ") differ in size");
  }
  if (!(camera.MeanFocal() > 0)) throw Error("fingertip detector: camera '" + camera.name + "' has no focal length");
}

// Sub-cell offset of a maximum from the parabola through three scores, in [-0.5, 0.5].
float ParabolaPeak(float left, float centre, float right) {
  const float curvature = left - 2.f * centre + right;
  if (!(curvature < 0.f)) return 0.f;
  return std::clamp(0.5f * (left - right) / curvature, -0.5f, 0.5f);
}

}  // namespace

double HandReferenceDepth(const cv::Mat& depth_mm, const cv::Mat& hand_mask) {
  std::vector<float> z;
  for (int y = 0; y < depth_mm.rows; ++y) {
    const float* d = depth_mm.ptr<float>(y);
    const uint8_t* m = hand_mask.ptr<uint8_t>(y);
    for (int x = 0; x < depth_mm.cols; ++x) {
      if (m[x] != 0 && d[x] > 0.f) z.push_back(d[x]);
    }
  }
  if (z.empty()) return 0.0;
  std::nth_element(z.begin(), z.begin() + z.size() / 2, z.end());
  return z[z.size() / 2];
}

cv::Mat PreprocessDepth(const cv::Mat& depth_mm, const cv::Mat& hand_mask, const cv::Rect& roi,
                        double reference_mm, double depth_range_mm) {
  cv::Mat out(roi.size(), CV_8UC1, cv::Scalar(255));
  const float gain = static_cast<float>(100.0 / depth_range_mm);
  const float ref = static_cast<float>(reference_mm);
  for (int y = 0; y < roi.height; ++y) {
    const float* z = depth_mm.ptr<float>(roi.y + y) + roi.x;
    const uint8_t* m = hand_mask.ptr<uint8_t>(roi.y + y) + roi.x;
    uint8_t* o = out.ptr<uint8_t>(y);
    for (int x = 0; x < roi.width; ++x) {
      if (m[x] == 0 || !(z[x] > 0.f)) continue;
      const float v = std::clamp(100.f + (z[x] - ref) * gain, 0.f, 200.f);
      o[x] = static_cast<uint8_t>(std::lround(v));
    }
  }
  cv::medianBlur(out, out, 3);
  return out;
}

std::vector<double> PyramidScales(const DetectorModel& model, const Camera& camera, double reference_mm) {
  const double window_px_at_hand = model.window_mm * camera.MeanFocal() / reference_mm;
  const double base = model.hog.window_size / window_px_at_hand;
  std::vector<double> scales;
  for (double f : model.scale_factors) scales.push_back(base * f);
  return scales;
}

double SurfaceDepth(const cv::Mat& depth_mm, const cv::Mat& hand_mask, const cv::Point2f& pixel,
                    double radius_px) {
  const int cx = static_cast<int>(std::lround(pixel.x)), cy = static_cast<int>(std::lround(pixel.y));
  const double r0 = std::max(1.0, radius_px);
  std::vector<float> z;
  for (double r : {r0, 2 * r0, 4 * r0}) {
    const int ri = static_cast<int>(std::ceil(r));
    for (int y = std::max(0, cy - ri); y <= std::min(depth_mm.rows - 1, cy + ri); ++y) {
      const float* d = depth_mm.ptr<float>(y);
      const uint8_t* m = hand_mask.ptr<uint8_t>(y);
      for (int x = std::max(0, cx - ri); x <= std::min(depth_mm.cols - 1, cx + ri); ++x) {
        if ((x - cx) * (x - cx) + (y - cy) * (y - cy) > r * r) continue;
        if (m[x] != 0 && d[x] > 0.f) z.push_back(d[x]);
      }
    }
    if (!z.empty()) break;
  }
  if (z.empty()) return 0.0;
  // The lower quartile, not the median: a fingertip is in front of what surrounds it in the
  // image (the palm behind a curled finger, flying pixels at the silhouette).
  std::nth_element(z.begin(), z.begin() + z.size() / 4, z.end());
  return z[z.size() / 4];
}

HogPyramid BuildHogPyramid(const cv::Mat& depth_mm, const cv::Mat& hand_mask, const Camera& camera,
                           const DetectorModel& model) {
  HogPyramid p;
  p.reference_mm = HandReferenceDepth(depth_mm, hand_mask);
  if (!(p.reference_mm > 0)) return p;
  // Windows over the mask's bounding box plus half a window (at the base scale), so that a tip on
  // the box's edge can be centred in a window.
  const cv::Mat hand = (hand_mask != 0) & (depth_mm > 0);
  const cv::Rect box = cv::boundingRect(hand);
  const int margin = static_cast<int>(std::ceil(0.5 * model.window_mm * camera.MeanFocal() / p.reference_mm)) + 1;
  p.roi = cv::Rect(box.x - margin, box.y - margin, box.width + 2 * margin, box.height + 2 * margin) &
          cv::Rect(0, 0, depth_mm.cols, depth_mm.rows);
  const cv::Mat pre = PreprocessDepth(depth_mm, hand_mask, p.roi, p.reference_mm, model.depth_range_mm);
  p.scales = PyramidScales(model, camera, p.reference_mm);
  for (double s : p.scales) {
    const cv::Size size(std::max(1, static_cast<int>(std::lround(pre.cols * s))),
                        std::max(1, static_cast<int>(std::lround(pre.rows * s))));
    cv::Mat resized, level;
    cv::resize(pre, resized, size, 0, 0, cv::INTER_LINEAR);
    resized.convertTo(level, CV_32F);
    p.levels.push_back(level);
    p.level_scale.emplace_back(static_cast<double>(size.width) / pre.cols, static_cast<double>(size.height) / pre.rows);
  }
  return p;
}

FingertipDetector::FingertipDetector(const DetectorModel& model, const DetectorOptions& options,
                                     Backend backend, gpu::Context* context)
    : model_(model), options_(options) {
  CheckHogParams(model.hog, "fingertip detector model " + model.source);
  if (model.svm.weights.size() != static_cast<size_t>(model.hog.DescriptorLength())) {
    throw Error("fingertip detector model " + model.source + ": wrong number of SVM weights");
  }
  // kAuto: Vulkan on a hardware GPU; on a CPU device (lavapipe) the CPU reference is faster
  // (gpu/backend.h, bench/hog_bench.cc).
  if (backend == Backend::kAuto) {
    backend = context != nullptr && context->info().type != "cpu" ? Backend::kVulkan : Backend::kCpu;
  }
  if (backend == Backend::kVulkan) {
    if (context == nullptr) throw Error("fingertip detector: the Vulkan backend needs a Vulkan device");
    scorer_ = MakeVulkanHogScorer(*context, model.hog);
  } else {
    scorer_ = MakeCpuHogScorer(model.hog);
  }
}

FingertipDetector::~FingertipDetector() = default;

std::vector<FingertipCandidate> FingertipDetector::DetectWindows(const cv::Mat& depth_mm,
                                                                 const cv::Mat& hand_mask,
                                                                 const Camera& camera, float threshold) {
  CheckInputs(depth_mm, hand_mask, camera);
  std::vector<FingertipCandidate> out;
  if (depth_mm.empty()) return out;
  const HogPyramid pyramid = BuildHogPyramid(depth_mm, hand_mask, camera, model_);
  if (pyramid.levels.empty()) return out;
  const double reference = pyramid.reference_mm;
  const cv::Rect& roi = pyramid.roi;
  const std::vector<double>& scales = pyramid.scales;
  const std::vector<cv::Mat>& levels = pyramid.levels;
  const std::vector<cv::Point2d>& level_scale = pyramid.level_scale;
  scorer_->Score(levels, model_.svm, &results_);

  const int stride = model_.hog.block_stride;
  const float half = 0.5f * model_.hog.window_size - 0.5f;
  const double radius_px = options_.depth_radius_mm * camera.MeanFocal() / reference;
  for (size_t k = 0; k < levels.size(); ++k) {
    const cv::Mat& s = results_[k].scores;
    for (int y = 0; y < s.rows; ++y) {
      for (int x = 0; x < s.cols; ++x) {
        const float v = s.at<float>(y, x);
        if (!(v > threshold)) continue;
        // Local maximum of the score map (ties broken toward the top-left).
        bool peak = true;
        for (int dy = -1; dy <= 1 && peak; ++dy) {
          for (int dx = -1; dx <= 1 && peak; ++dx) {
            const int xx = x + dx, yy = y + dy;
            if ((dx == 0 && dy == 0) || xx < 0 || yy < 0 || xx >= s.cols || yy >= s.rows) continue;
            const float n = s.at<float>(yy, xx);
            if (n > v || (n == v && (dy < 0 || (dy == 0 && dx < 0)))) peak = false;
          }
        }
        if (!peak) continue;
        const float ox = (x > 0 && x + 1 < s.cols)
                             ? ParabolaPeak(s.at<float>(y, x - 1), v, s.at<float>(y, x + 1)) : 0.f;
        const float oy = (y > 0 && y + 1 < s.rows)
                             ? ParabolaPeak(s.at<float>(y - 1, x), v, s.at<float>(y + 1, x)) : 0.f;
        const float lx = (x + ox) * stride + half, ly = (y + oy) * stride + half;
        FingertipCandidate c;
        c.pixel = cv::Point2f(static_cast<float>((lx + 0.5) / level_scale[k].x - 0.5 + roi.x),
                              static_cast<float>((ly + 0.5) / level_scale[k].y - 0.5 + roi.y));
        c.score = v;
        c.svm_score = v;
        c.scale = static_cast<float>(scales[k]);
        const double z = SurfaceDepth(depth_mm, hand_mask, c.pixel, radius_px);
        if (!(z > 0)) continue;  // not on the hand
        c.position_mm = camera.Unproject(Eigen::Vector2d(c.pixel.x, c.pixel.y), z + model_.tip_depth_offset_mm);
        out.push_back(c);
      }
    }
  }
  std::stable_sort(out.begin(), out.end(),
                   [](const FingertipCandidate& a, const FingertipCandidate& b) { return a.score > b.score; });
  return out;
}

std::vector<FingertipCandidate> FingertipDetector::Detect(const cv::Mat& depth_mm, const cv::Mat& hand_mask,
                                                          const Camera& camera) {
  std::vector<FingertipCandidate> windows = DetectWindows(depth_mm, hand_mask, camera, LowestSvmThreshold(model_));
  if (model_.rank_local_maxima) return windows;
  return SuppressNonMaxima(std::move(windows), options_.nms_radius_mm, options_.max_candidates);
}

std::vector<FingertipCandidate> FingertipDetector::SecondStageInput(std::vector<FingertipCandidate> candidates,
                                                                    const Eigen::Vector3d& palm_centre_mm) const {
  candidates = ApplySvmThresholds(model_, std::move(candidates), palm_centre_mm);
  if (model_.rank_local_maxima && static_cast<int>(candidates.size()) > options_.max_local_maxima) {
    std::stable_sort(candidates.begin(), candidates.end(),
                     [](const FingertipCandidate& a, const FingertipCandidate& b) { return a.svm_score > b.svm_score; });
    candidates.resize(options_.max_local_maxima);
  }
  return candidates;
}

std::vector<FingertipCandidate> FingertipDetector::Select(std::vector<FingertipCandidate> candidates,
                                                          const cv::Mat& depth_mm, const cv::Mat& hand_mask,
                                                          const Camera& camera,
                                                          const Eigen::Vector3d& palm_centre_mm,
                                                          const PalmDistanceOptions& palm) const {
  candidates = SecondStageInput(std::move(candidates), palm_centre_mm);
  if (!model_.ranker.empty() || !model_.tip_depth.empty()) {
    CheckInputs(depth_mm, hand_mask, camera);
    candidates = RankCandidates(model_.ranker, model_.tip_depth, model_.tip_depth_offset_mm, std::move(candidates),
                                depth_mm, hand_mask, camera, palm_centre_mm, palm, model_.ranker.threshold);
  }
  if (model_.rank_local_maxima) {
    candidates = SuppressNonMaxima(std::move(candidates), options_.nms_radius_mm,
                                   std::numeric_limits<int>::max());
  }
  return SelectFingertips(std::move(candidates), palm_centre_mm, palm);
}

float LowestSvmThreshold(const DetectorModel& model) {
  return model.near_palm_mm > 0 ? std::min(model.threshold, model.near_palm_threshold) : model.threshold;
}

std::vector<FingertipCandidate> ApplySvmThresholds(const DetectorModel& model,
                                                   std::vector<FingertipCandidate> candidates,
                                                   const Eigen::Vector3d& palm_centre_mm) {
  const double r2 = model.near_palm_mm * model.near_palm_mm;
  candidates.erase(std::remove_if(candidates.begin(), candidates.end(),
                                  [&](const FingertipCandidate& c) {
                                    if (c.svm_score > model.threshold) return false;
                                    const bool near = (c.position_mm - palm_centre_mm).squaredNorm() < r2;
                                    return !(near && c.svm_score > model.near_palm_threshold);
                                  }),
                   candidates.end());
  return candidates;
}

std::vector<FingertipCandidate> SuppressNonMaxima(std::vector<FingertipCandidate> candidates, double radius_mm,
                                                  int max_kept) {
  std::stable_sort(candidates.begin(), candidates.end(),
                   [](const FingertipCandidate& a, const FingertipCandidate& b) { return a.score > b.score; });
  std::vector<FingertipCandidate> kept;
  const double r2 = radius_mm * radius_mm;
  for (const FingertipCandidate& c : candidates) {
    if (static_cast<int>(kept.size()) >= max_kept) break;
    bool suppressed = false;
    for (const FingertipCandidate& k : kept) {
      if ((k.position_mm - c.position_mm).squaredNorm() < r2) {
        suppressed = true;
        break;
      }
    }
    if (!suppressed) kept.push_back(c);
  }
  return kept;
}

std::vector<FingertipCandidate> RankCandidates(const CandidateRanker& ranker, const TipDepthRegressor& tip_depth,
                                               double tip_depth_offset_mm,
                                               std::vector<FingertipCandidate> candidates, const cv::Mat& depth_mm,
                                               const cv::Mat& hand_mask, const Camera& camera,
                                               const Eigen::Vector3d& palm_centre_mm,
                                               const PalmDistanceOptions& palm, float min_score) {
  // The rank feature is the place by SVM score among the candidates in the palm filter's range.
  std::stable_sort(candidates.begin(), candidates.end(), [](const FingertipCandidate& a, const FingertipCandidate& b) {
    return a.svm_score > b.svm_score;
  });
  std::vector<FingertipCandidate> out;
  std::vector<RankerFeatures> features;
  for (FingertipCandidate& c : candidates) {
    const double d = (c.position_mm - palm_centre_mm).norm();
    if (d < palm.min_mm || d > palm.max_mm) continue;
    c.score = c.svm_score;
    if (!ranker.empty() || !tip_depth.empty()) {
      features.push_back(CandidateFeatures(depth_mm, hand_mask, camera, c, palm_centre_mm, tip_depth_offset_mm,
                                           static_cast<int>(out.size())));
    }
    out.push_back(c);
  }
  // All candidates' trees at once (CandidateRanker::Scores).
  if (!ranker.empty()) {
    const std::vector<float> scores = ranker.Scores(features);
    for (size_t k = 0; k < out.size(); ++k) out[k].score = scores[k];
  }
  if (!tip_depth.empty()) {
    const std::vector<float> offsets = tip_depth.Offsets(features);
    for (size_t k = 0; k < out.size(); ++k) {
      out[k].position_mm = PlaceAtTipDepth(camera, out[k], tip_depth_offset_mm, offsets[k]);
    }
  }
  out.erase(std::remove_if(out.begin(), out.end(), [&](const FingertipCandidate& c) { return !(c.score > min_score); }),
            out.end());
  std::stable_sort(out.begin(), out.end(),
                   [](const FingertipCandidate& a, const FingertipCandidate& b) { return a.score > b.score; });
  return out;
}

Eigen::Vector3d PlaceAtTipDepth(const Camera& camera, const FingertipCandidate& candidate,
                                double placed_offset_mm, double offset_mm) {
  const double surface = camera.ToCamera(candidate.position_mm).z() - placed_offset_mm;
  return camera.Unproject(Eigen::Vector2d(candidate.pixel.x, candidate.pixel.y), surface + offset_mm);
}

std::vector<FingertipCandidate> SelectFingertips(std::vector<FingertipCandidate> candidates,
                                                 const Eigen::Vector3d& palm_centre_mm,
                                                 const PalmDistanceOptions& options) {
  std::vector<FingertipCandidate> out;
  std::stable_sort(candidates.begin(), candidates.end(),
                   [](const FingertipCandidate& a, const FingertipCandidate& b) { return a.score > b.score; });
  for (const FingertipCandidate& c : candidates) {
    const double d = (c.position_mm - palm_centre_mm).norm();
    if (d < options.min_mm || d > options.max_mm) continue;
    out.push_back(c);
    if (static_cast<int>(out.size()) >= options.max_fingertips) break;
  }
  return out;
}

}  // namespace handtrack
