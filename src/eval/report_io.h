#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "eval/evaluation.h"

// The files `handtrack eval` writes from an EvalReport.
namespace handtrack {

// What the report is about, for the JSON and the plot legend.
struct EvalRun {
  std::string label;         // e.g. "htrack" or "hybrid"
  std::string ground_truth;  // path
  std::string poses;         // path
  bool flip_x = false;
  EvalReport report;
};

// The report as JSON:
//   label, ground_truth, poses, flip_x, points (the scored site names),
//   frames, ground_truth_frames, estimate_frames, frames_with_points, frames_without_points,
//   mean_error_mm, mean_point_error_mm,
//   per_point_mm {site: mm or null}, per_point_count {site: n},
//   fraction_below_mm {"10": f, ..., "80": f},
//   per_frame [{frame, mean_mm, max_mm, <site>: mm ...}] (null where a site is not valid, and
//   mean_mm / max_mm null in a frame without any), warning (only when there is one).
nlohmann::ordered_json ReportJson(const EvalRun& run);
void WriteReportJson(const EvalRun& run, const std::string& path);  // atomic; throws Error

// Per frame: "frame,thumb_tip,...,palm_centre,mean,max" in mm, an empty cell where not valid.
void WriteReportCsv(const EvalReport& report, const std::string& path);  // atomic; throws Error

// The paper's Figure 6: each frame's mean error (mm) against the frame number, one coloured line
// per run on one chart, with axes, ticks, labels and a legend. Frames without a valid site are
// gaps in the line. Throws Error naming the path when the PNG cannot be written.
struct PlotOptions {
  int width = 1200;
  int height = 500;
  std::string title = "error per frame";
};
void WriteErrorPlot(const std::vector<EvalRun>& runs, const std::string& path, const PlotOptions& options = {});

// The plot's colours (BGR), run k gets kPlotColours[k % size]; exposed for the tests.
inline constexpr unsigned char kPlotColours[][3] = {
    {180, 119, 31}, {14, 127, 255}, {44, 160, 44}, {40, 39, 214}, {189, 103, 148}, {75, 86, 140}};

}  // namespace handtrack
