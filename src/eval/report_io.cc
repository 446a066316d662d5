#include "eval/report_io.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "common/yaml.h"
#include "handtrack/error.h"
#include "io/poses_csv.h"

namespace handtrack {
namespace {

nlohmann::ordered_json MmOrNull(bool valid, double mm) { return valid ? nlohmann::ordered_json(mm) : nlohmann::ordered_json(nullptr); }

// "10", "20", ...: the JSON keys of the thresholds.
std::string ThresholdKey(double mm) { return std::to_string(static_cast<int>(mm)); }

nlohmann::ordered_json PerFrameJson(const EvalReport& r) {
  nlohmann::ordered_json frames = nlohmann::ordered_json::array();
  for (size_t i = 0; i < r.per_frame.size(); ++i) {
    const FrameError& f = r.per_frame[i];
    const bool any = f.valid_count() > 0;
    nlohmann::ordered_json j = {{"frame", i}, {"mean_mm", MmOrNull(any, any ? f.mean_mm() : 0)},
                        {"max_mm", MmOrNull(any, any ? f.max_mm() : 0)}};
    for (int s = 0; s < kNumSites; ++s) {
      if (r.scored[s]) j[std::string(kSiteNames[s])] = MmOrNull(f.valid[s], f.error_mm[s]);
    }
    frames.push_back(std::move(j));
  }
  return frames;
}

}  // namespace

nlohmann::ordered_json ReportJson(const EvalRun& run) {
  const EvalReport& r = run.report;
  nlohmann::ordered_json j;
  j["label"] = run.label;
  j["ground_truth"] = run.ground_truth;
  j["poses"] = run.poses;
  j["flip_x"] = run.flip_x;
  j["points"] = nlohmann::ordered_json::array();
  for (int s = 0; s < kNumSites; ++s) {
    if (r.scored[s]) j["points"].push_back(std::string(kSiteNames[s]));
  }
  j["frames"] = r.frames;
  j["ground_truth_frames"] = r.ground_truth_frames;
  j["estimate_frames"] = r.estimate_frames;
  j["frames_with_points"] = r.frames_with_points;
  j["frames_without_points"] = r.frames_without_points;
  j["mean_error_mm"] = r.mean_error_mm;
  j["mean_point_error_mm"] = r.mean_point_error_mm;
  for (int s = 0; s < kNumSites; ++s) {
    if (!r.scored[s]) continue;
    j["per_point_mm"][std::string(kSiteNames[s])] = MmOrNull(r.per_point_count[s] > 0, r.per_point_mm[s]);
    j["per_point_count"][std::string(kSiteNames[s])] = r.per_point_count[s];
  }
  for (size_t t = 0; t < kThresholdsMm.size(); ++t) j["fraction_below_mm"][ThresholdKey(kThresholdsMm[t])] = r.fraction_below[t];
  if (!r.warning.empty()) j["warning"] = r.warning;
  j["per_frame"] = PerFrameJson(r);
  return j;
}

void WriteReportJson(const EvalRun& run, const std::string& path) {
  yaml::WriteFileAtomically(path, ReportJson(run).dump(2) + "\n");
}

void WriteReportCsv(const EvalReport& r, const std::string& path) {
  std::string out = "frame";
  for (std::string_view site : kSiteNames) csv::AppendCell(&out, site);
  out += ",mean,max\n";
  for (size_t i = 0; i < r.per_frame.size(); ++i) {
    const FrameError& f = r.per_frame[i];
    out += std::to_string(i);
    for (int s = 0; s < kNumSites; ++s) csv::AppendCell(&out, f.valid[s] ? csv::FormatDouble(f.error_mm[s]) : "");
    const bool any = f.valid_count() > 0;
    csv::AppendCell(&out, any ? csv::FormatDouble(f.mean_mm()) : "");
    csv::AppendCell(&out, any ? csv::FormatDouble(f.max_mm()) : "");
    out += "\n";
  }
  yaml::WriteFileAtomically(path, out);
}

// ---------------------------------------------------------------------------------------------
// The plot

namespace {

const cv::Scalar kBlack(0, 0, 0), kGrid(225, 225, 225), kWhite(255, 255, 255);
constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;
constexpr double kFontScale = 0.45;

cv::Scalar Colour(size_t k) {
  const unsigned char* c = kPlotColours[k % std::size(kPlotColours)];
  return cv::Scalar(c[0], c[1], c[2]);
}

// A tick spacing of 1, 2 or 5 x 10^k that divides [0, range] into about `target` steps.
double NiceStep(double range, int target) {
  const double raw = range / target;
  const double magnitude = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0}) {
    if (m * magnitude >= raw) return m * magnitude;
  }
  return 10 * magnitude;
}

std::string TickText(double v) {
  char text[32];
  std::snprintf(text, sizeof(text), "%g", v);
  return text;
}

void Text(cv::Mat& image, const std::string& text, cv::Point at, double scale = kFontScale) {
  cv::putText(image, text, at, kFont, scale, kBlack, 1, cv::LINE_AA);
}

cv::Size TextSize(const std::string& text, double scale = kFontScale) {
  int baseline = 0;
  return cv::getTextSize(text, kFont, scale, 1, &baseline);
}

// Maps (frame, mm) to pixels inside `area`.
struct Axes {
  cv::Rect area;
  double x_max, y_max;
  cv::Point2d ToPixel(double frame, double mm) const {
    return {area.x + area.width * frame / x_max, area.y + area.height * (1.0 - std::min(mm, y_max) / y_max)};
  }
};

void DrawAxes(cv::Mat& image, const Axes& axes) {
  const cv::Rect& a = axes.area;
  const double y_step = NiceStep(axes.y_max, 6), x_step = NiceStep(axes.x_max, 10);
  for (double y = 0; y <= axes.y_max + 1e-9; y += y_step) {
    const int py = static_cast<int>(std::lround(axes.ToPixel(0, y).y));
    cv::line(image, {a.x, py}, {a.x + a.width, py}, kGrid);
    cv::line(image, {a.x - 5, py}, {a.x, py}, kBlack);
    const std::string label = TickText(y);
    Text(image, label, {a.x - 8 - TextSize(label).width, py + 5});
  }
  for (double x = 0; x <= axes.x_max + 1e-9; x += x_step) {
    const int px = static_cast<int>(std::lround(axes.ToPixel(x, 0).x));
    cv::line(image, {px, a.y + a.height}, {px, a.y + a.height + 5}, kBlack);
    const std::string label = TickText(x);
    Text(image, label, {px - TextSize(label).width / 2, a.y + a.height + 20});
  }
  cv::rectangle(image, a, kBlack);
  const std::string x_label = "frame";
  Text(image, x_label, {a.x + a.width / 2 - TextSize(x_label).width / 2, a.y + a.height + 42}, 0.5);
  // The y label, written horizontally into a strip and turned a quarter to read bottom to top.
  const std::string y_label = "error (mm)";
  const cv::Size size = TextSize(y_label, 0.5);
  cv::Mat strip(size.height + 8, size.width + 4, CV_8UC3, kWhite);
  Text(strip, y_label, {2, size.height + 2}, 0.5);
  cv::rotate(strip, strip, cv::ROTATE_90_COUNTERCLOCKWISE);
  const cv::Rect target(8, a.y + a.height / 2 - strip.rows / 2, strip.cols, strip.rows);
  if ((target & cv::Rect(0, 0, image.cols, image.rows)) == target) strip.copyTo(image(target));
}

// One run's per-frame mean error as a polyline, broken at frames without a valid site.
void DrawRun(cv::Mat& image, const Axes& axes, const EvalReport& report, const cv::Scalar& colour) {
  std::vector<cv::Point> piece;
  auto flush = [&] {
    if (piece.size() == 1) cv::circle(image, piece[0], 1, colour, cv::FILLED, cv::LINE_AA);
    if (piece.size() > 1) cv::polylines(image, piece, false, colour, 1, cv::LINE_AA);
    piece.clear();
  };
  for (size_t i = 0; i < report.per_frame.size(); ++i) {
    const FrameError& f = report.per_frame[i];
    if (f.valid_count() == 0) {
      flush();
      continue;
    }
    const cv::Point2d p = axes.ToPixel(static_cast<double>(i), f.mean_mm());
    piece.emplace_back(static_cast<int>(std::lround(p.x)), static_cast<int>(std::lround(p.y)));
  }
  flush();
}

void DrawLegend(cv::Mat& image, const Axes& axes, const std::vector<EvalRun>& runs) {
  std::vector<std::string> lines;
  int width = 0;
  for (size_t k = 0; k < runs.size(); ++k) {
    char mean[64];
    std::snprintf(mean, sizeof(mean), " (mean %.2f mm)", runs[k].report.mean_error_mm);
    lines.push_back((runs[k].label.empty() ? "run " + std::to_string(k + 1) : runs[k].label) + mean);
    width = std::max(width, TextSize(lines.back()).width);
  }
  const int row = 20, swatch = 24;
  const cv::Rect box(axes.area.x + axes.area.width - width - swatch - 26, axes.area.y + 8, width + swatch + 18,
                     row * static_cast<int>(lines.size()) + 8);
  cv::rectangle(image, box, kWhite, cv::FILLED);
  cv::rectangle(image, box, kBlack);
  for (size_t k = 0; k < lines.size(); ++k) {
    const int y = box.y + 4 + row * static_cast<int>(k) + row / 2;
    cv::line(image, {box.x + 6, y}, {box.x + 6 + swatch, y}, Colour(k), 3);
    Text(image, lines[k], {box.x + swatch + 12, y + 5});
  }
}

}  // namespace

void WriteErrorPlot(const std::vector<EvalRun>& runs, const std::string& path, const PlotOptions& options) {
  if (runs.empty()) throw Error(path + ": no runs to plot");
  double y_max = 10, x_max = 1;
  for (const EvalRun& run : runs) {
    x_max = std::max(x_max, static_cast<double>(run.report.per_frame.size() - 1));
    for (const FrameError& f : run.report.per_frame) {
      if (f.valid_count() > 0) y_max = std::max(y_max, f.mean_mm());
    }
  }
  y_max *= 1.08;  // headroom, so that the worst frame is not drawn on the frame of the chart
  const double y_step = NiceStep(y_max, 6);
  y_max = std::ceil(y_max / y_step) * y_step;  // the top of the axis on a tick
  cv::Mat image(options.height, options.width, CV_8UC3, kWhite);
  const Axes axes{cv::Rect(80, 40, options.width - 110, options.height - 100), x_max, y_max};
  DrawAxes(image, axes);
  for (size_t k = 0; k < runs.size(); ++k) DrawRun(image, axes, runs[k].report, Colour(k));
  DrawLegend(image, axes, runs);
  Text(image, options.title, {axes.area.x, 26}, 0.6);
  std::vector<unsigned char> png;
  if (!cv::imencode(".png", image, png)) throw Error(path + ": cannot encode the plot as PNG");
  yaml::WriteFileAtomically(path, std::string_view(reinterpret_cast<const char*>(png.data()), png.size()));
}

}  // namespace handtrack
