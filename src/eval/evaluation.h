#pragma once

#include <array>
#include <string>
#include <vector>

#include "handtrack/pose.h"
#include "io/pos3d.h"

// Scoring a tracker against ground truth the way the paper does (Sridhar et al. 2013, Sec. 6 and
// Fig. 6): the Euclidean distance, in mm, between each estimated fingertip / palm centre and the
// annotated one, per frame.
namespace handtrack {

struct EvalOptions {
  // Negate x of every estimated point before comparing. Trackers that use a mirrored x axis need it
  // (the htrack output in ../shared/data/dexter1 does).
  bool flip_x = false;
  // Which sites are scored (Site order). The default is all six; htrack has no palm centre, so its
  // files are scored on the fingertips only (see FingertipsOnly()).
  std::array<bool, kNumSites> scored = {true, true, true, true, true, true};
  // Names of the two inputs, for the warning and the error messages.
  std::string ground_truth_name = "ground truth";
  std::string estimate_name = "estimate";
};

std::array<bool, kNumSites> FingertipsOnly();

// The thresholds of the "fraction of frames below" statistic: 10, 20, ..., 80 mm.
inline constexpr std::array<double, 8> kThresholdsMm = {10, 20, 30, 40, 50, 60, 70, 80};

// The errors of one frame.
struct FrameError {
  std::array<double, kNumSites> error_mm{};  // meaningful where valid
  std::array<bool, kNumSites> valid{};       // scored and valid in both the ground truth and estimate
  int valid_count() const;
  double mean_mm() const;                    // over the valid sites; only when valid_count() > 0
  double max_mm() const;                     // the worst valid site; only when valid_count() > 0
};

struct EvalReport {
  int ground_truth_frames = 0;
  int estimate_frames = 0;
  int frames = 0;              // compared: the first min(ground_truth_frames, estimate_frames)
  int frames_with_points = 0;  // of those, frames with at least one valid site
  int frames_without_points = 0;
  int points = 0;              // valid (site, frame) pairs
  // Mean over frames_with_points of the frame's mean error over its valid sites (the paper's
  // "average error"); frames without a valid site are left out and counted above.
  double mean_error_mm = 0;
  // Mean over every valid (site, frame) pair: weighs frames by how many sites they have.
  double mean_point_error_mm = 0;
  std::array<bool, kNumSites> scored{};
  std::array<double, kNumSites> per_point_mm{};  // mean per site over its valid frames
  std::array<int, kNumSites> per_point_count{};  // 0 -> per_point_mm is meaningless
  // For each of kThresholdsMm: the fraction of frames_with_points whose worst valid site error is
  // below the threshold.
  std::array<double, kThresholdsMm.size()> fraction_below{};
  std::vector<FrameError> per_frame;  // one per compared frame
  // Non-empty when the two inputs have different frame counts, e.g.
  // "poses.csv: scored 392 of 395 ground-truth frames (the estimate has 392)". Print it once.
  std::string warning;
};

// The error of one frame: masks a site that is invalid in either input or not scored.
FrameError FrameErrors(const SiteFrame& ground_truth, const SiteFrame& estimate, const EvalOptions& options);

// Compares frame i of `estimate` with frame i of `ground_truth` for the common frames. Throws
// handtrack::Error when there is no common frame, or no site valid in both in any frame (nothing
// to score: most likely the wrong pair of files or the wrong --fingertips-only).
EvalReport Evaluate(const std::vector<SiteFrame>& ground_truth, const std::vector<SiteFrame>& estimate,
                    const EvalOptions& options = {});

}  // namespace handtrack
