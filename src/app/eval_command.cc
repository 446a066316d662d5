// handtrack eval --gt Pos3D.txt --poses POSES [...]: scores tracked poses against Dexter 1 style
// ground truth and prints the mean fingertip / palm centre error (the paper's Sec. 6 measure).
#include <cstdio>
#include <iostream>

#include "app/commands.h"
#include "eval/evaluation.h"
#include "eval/report_io.h"
#include "handtrack/error.h"
#include "io/poses_csv.h"

namespace handtrack::app {
namespace {

struct EvalCommandOptions {
  std::string gt;
  std::vector<std::string> poses;
  std::vector<std::string> labels;
  std::string json;
  std::string csv;
  std::string plot;
  bool flip_x = false;
  bool fingertips_only = false;
};

std::string Mm(double mm) {
  char text[32];
  std::snprintf(text, sizeof(text), "%.2f mm", mm);
  return text;
}

// The label of the k-th --poses: its --label, or the file name without folders.
std::string LabelOf(const EvalCommandOptions& o, size_t k) {
  if (k < o.labels.size()) return o.labels[k];
  const std::string& path = o.poses[k];
  return path.substr(path.find_last_of('/') + 1);
}

void CheckOptions(const EvalCommandOptions& o) {
  if (!o.labels.empty() && o.labels.size() != o.poses.size()) {
    throw Error("--label: given " + std::to_string(o.labels.size()) + " times for " +
                std::to_string(o.poses.size()) + " --poses; give one per --poses or none");
  }
  if (o.poses.size() > 1 && (!o.json.empty() || !o.csv.empty())) {
    throw Error("--json/--csv: take a single --poses; several --poses are compared with --plot");
  }
}

void PrintRun(const EvalRun& run, bool with_label) {
  const EvalReport& r = run.report;
  std::cout << (with_label ? run.label + ": " : "") << "mean error " << Mm(r.mean_error_mm) << " over "
            << r.frames_with_points << " frames (mean point error " << Mm(r.mean_point_error_mm) << " over "
            << r.points << " points";
  if (r.frames_without_points > 0) std::cout << "; " << r.frames_without_points << " frames without a valid point";
  std::cout << ")\n";
  for (int s = 0; s < kNumSites; ++s) {
    if (!r.scored[s]) continue;
    char name[32];
    std::snprintf(name, sizeof(name), "  %-12s ", std::string(kSiteNames[s]).c_str());
    std::cout << name << (r.per_point_count[s] > 0 ? Mm(r.per_point_mm[s]) : "-") << " ("
              << r.per_point_count[s] << " frames)\n";
  }
  std::cout << "  frames with every point below:";
  for (size_t t = 0; t < kThresholdsMm.size(); ++t) {
    char text[48];
    std::snprintf(text, sizeof(text), " %g mm %.1f%%", kThresholdsMm[t], 100.0 * r.fraction_below[t]);
    std::cout << text << (t + 1 < kThresholdsMm.size() ? "," : "\n");
  }
}

int RunEval(const EvalCommandOptions& o) {
  CheckOptions(o);
  const std::vector<SiteFrame> ground_truth = ReadPos3D(o.gt);
  EvalOptions options;
  options.flip_x = o.flip_x;
  if (o.fingertips_only) options.scored = FingertipsOnly();
  options.ground_truth_name = o.gt;
  std::vector<EvalRun> runs;
  for (size_t k = 0; k < o.poses.size(); ++k) {
    options.estimate_name = o.poses[k];
    EvalRun run{LabelOf(o, k), o.gt, o.poses[k], o.flip_x, {}};
    run.report = Evaluate(ground_truth, ReadPoseSites(o.poses[k]), options);
    if (!run.report.warning.empty()) std::cerr << "handtrack: warning: " << run.report.warning << "\n";
    runs.push_back(std::move(run));
  }
  for (const EvalRun& run : runs) PrintRun(run, runs.size() > 1);
  if (!o.json.empty()) WriteReportJson(runs[0], o.json);
  if (!o.csv.empty()) WriteReportCsv(runs[0].report, o.csv);
  if (!o.plot.empty()) WriteErrorPlot(runs, o.plot);
  return 0;
}

}  // namespace

void AddEvalCommand(CLI::App& app, Run* run) {
  auto o = std::make_shared<EvalCommandOptions>();
  CLI::App* cmd = app.add_subcommand(
      "eval", "Score tracked poses against ground truth: per-frame Euclidean error of the fingertips and "
              "the palm centre (mm), points not annotated or not estimated left out");
  cmd->add_option("--gt", o->gt, "Ground truth in the Dexter 1 layout (annotations/Pos3D.txt)")
      ->required()
      ->type_name("Pos3D.txt");
  cmd->add_option("--poses", o->poses,
                  "Estimated poses: a poses CSV of `handtrack track`, a Pos3D.txt, or an htrack file "
                  "(72 numbers a line). Repeat to compare several runs on one --plot")
      ->required()
      ->type_name("POSES");
  cmd->add_option("--label", o->labels, "Name of each --poses run in the output and the plot legend (repeat)")
      ->type_name("NAME");
  cmd->add_option("--json", o->json, "Write the report (means, per point, thresholds, per frame) as JSON")
      ->type_name("REPORT.json");
  cmd->add_option("--csv", o->csv, "Write the per-frame errors as CSV")->type_name("PER_FRAME.csv");
  cmd->add_option("--plot", o->plot, "Write a PNG of the error per frame (one line per --poses)")
      ->type_name("ERRORS.png");
  cmd->add_flag("--flip-x", o->flip_x, "Negate x of the estimate (for trackers with a mirrored x axis, e.g. htrack)");
  cmd->add_flag("--fingertips-only", o->fingertips_only,
                "Score the five fingertips, not the palm centre (for estimates without one, e.g. htrack)");
  cmd->callback([run, o] { *run = [o] { return RunEval(*o); }; });
}

}  // namespace handtrack::app
