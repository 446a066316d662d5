#include "eval/evaluation.h"

#include <algorithm>

#include "handtrack/error.h"

namespace handtrack {

std::array<bool, kNumSites> FingertipsOnly() { return {true, true, true, true, true, false}; }

int FrameError::valid_count() const { return static_cast<int>(std::count(valid.begin(), valid.end(), true)); }

double FrameError::mean_mm() const {
  double sum = 0;
  for (int s = 0; s < kNumSites; ++s) sum += valid[s] ? error_mm[s] : 0.0;
  return sum / valid_count();
}

double FrameError::max_mm() const {
  double worst = 0;
  for (int s = 0; s < kNumSites; ++s) worst = valid[s] ? std::max(worst, error_mm[s]) : worst;
  return worst;
}

FrameError FrameErrors(const SiteFrame& ground_truth, const SiteFrame& estimate, const EvalOptions& options) {
  FrameError frame;
  for (int s = 0; s < kNumSites; ++s) {
    frame.valid[s] = options.scored[s] && ground_truth.valid[s] && estimate.valid[s];
    if (!frame.valid[s]) continue;
    Eigen::Vector3d p = estimate.position[s];
    if (options.flip_x) p.x() = -p.x();
    frame.error_mm[s] = (p - ground_truth.position[s]).norm();
  }
  return frame;
}

namespace {

std::string CountWarning(const EvalReport& r, const EvalOptions& options) {
  if (r.ground_truth_frames == r.estimate_frames) return "";
  return options.estimate_name + ": scored " + std::to_string(r.frames) + " of " +
         std::to_string(r.ground_truth_frames) + " ground-truth frames (the estimate has " +
         std::to_string(r.estimate_frames) + ")";
}

// The means and fractions, from the per-frame errors.
void Summarise(EvalReport* r) {
  double sum_of_frame_means = 0, sum_of_points = 0;
  std::array<double, kNumSites> per_point_sum{};
  std::array<int, kThresholdsMm.size()> below{};
  for (const FrameError& f : r->per_frame) {
    if (f.valid_count() == 0) {
      ++r->frames_without_points;
      continue;
    }
    ++r->frames_with_points;
    sum_of_frame_means += f.mean_mm();
    for (int s = 0; s < kNumSites; ++s) {
      if (!f.valid[s]) continue;
      sum_of_points += f.error_mm[s];
      per_point_sum[s] += f.error_mm[s];
      ++r->per_point_count[s];
      ++r->points;
    }
    for (size_t t = 0; t < kThresholdsMm.size(); ++t) below[t] += f.max_mm() < kThresholdsMm[t];
  }
  r->mean_error_mm = sum_of_frame_means / r->frames_with_points;
  r->mean_point_error_mm = sum_of_points / r->points;
  for (int s = 0; s < kNumSites; ++s) {
    r->per_point_mm[s] = r->per_point_count[s] > 0 ? per_point_sum[s] / r->per_point_count[s] : 0.0;
  }
  for (size_t t = 0; t < kThresholdsMm.size(); ++t) {
    r->fraction_below[t] = static_cast<double>(below[t]) / r->frames_with_points;
  }
}

}  // namespace

EvalReport Evaluate(const std::vector<SiteFrame>& ground_truth, const std::vector<SiteFrame>& estimate,
                    const EvalOptions& options) {
  EvalReport r;
  r.ground_truth_frames = static_cast<int>(ground_truth.size());
  r.estimate_frames = static_cast<int>(estimate.size());
  r.frames = std::min(r.ground_truth_frames, r.estimate_frames);
  r.scored = options.scored;
  if (r.frames == 0) {
    throw Error(options.estimate_name + ": no frames in common with " + options.ground_truth_name + " (" +
                std::to_string(r.estimate_frames) + " and " + std::to_string(r.ground_truth_frames) +
                " frames)");
  }
  for (int i = 0; i < r.frames; ++i) r.per_frame.push_back(FrameErrors(ground_truth[i], estimate[i], options));
  Summarise(&r);
  if (r.points == 0) {
    throw Error(options.estimate_name + ": no point is valid in both it and " + options.ground_truth_name +
                " in any of the " + std::to_string(r.frames) + " common frames: nothing to score");
  }
  r.warning = CountWarning(r, options);
  return r;
}

}  // namespace handtrack
