// handtrack report: the paper's comparison (Sridhar et al. 2013, Section 7) on this machine. It
// renders the seven procedural sequences and the seven Dexter 1 replays (when the Dexter 1
// trajectories are found), tracks each with sog, sog+gpimage and hybrid, and writes
//   DIR/report.md    a Markdown table: mean error per sequence and method, fps per method
//   DIR/report.json  the same numbers, plus per-stage milliseconds and the machine
//   DIR/fingerwave_errors.png  error against frame, sog vs hybrid (the paper's Figure 6)
// The sequences and the tracked poses stay in DIR/sequences and DIR/poses.
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "app/commands.h"
#include "app/synth.h"
#include "app/track.h"
#include "common/yaml.h"
#include "eval/evaluation.h"
#include "eval/report_io.h"
#include "handtrack/error.h"
#include "io/pos3d.h"
#include "io/poses_csv.h"

namespace handtrack::app {
namespace {

namespace fs = std::filesystem;

constexpr const char* kProcedural[] = {"abdadd", "fingercount", "fingerwave", "flexex1",
                                       "pinch",  "random",      "tigergrasp"};
// The Dexter 1 trajectories' file names (the sequence "abdadd" is spelt "adbadd" there).
constexpr const char* kDexter[] = {"adbadd", "fingercount", "fingerwave", "flexex1",
                                   "pinch",  "random",      "tigergrasp"};
// The table's columns: each method with the dataset's own model, then hybrid with the built-in
// model (a person the tracker was not fitted to).
struct Column {
  const char* name;    // the table heading and the JSON key
  const char* method;  // track --method
  bool own_model;      // the dataset's hand_model.yaml, else the built-in one
};
constexpr Column kColumns[] = {{"sog", "sog", true},
                               {"sog+gpimage", "sog+gpimage", true},
                               {"hybrid", "hybrid", true},
                               {"hybrid, default model", "hybrid", false}};

struct ReportOptions {
  std::string out;
  std::string data;  // folder with the Dexter 1 *.Pos3D.txt; empty: ../shared/data/dexter1 if present
  int frames = 150;
  uint64_t seed = 1;
  std::string backend = "cpu";
  std::vector<std::string> only;  // sequence names to run (default: all)
};

struct Sequence {
  std::string name;    // "fingerwave" or "dexter1/fingerwave"
  std::string motion;  // the synth --motion
};

std::vector<Sequence> Sequences(const ReportOptions& o, std::string* data_dir) {
  std::vector<Sequence> out;
  for (const char* m : kProcedural) out.push_back({m, m});
  // As the tests: $HANDTRACK_DATA, else ../shared/data beside the checkout (run from its root).
  const char* env = std::getenv("HANDTRACK_DATA");
  const fs::path shared = env && *env ? fs::path(env) : fs::path("..") / "shared" / "data";
  fs::path data = o.data.empty() ? shared / "dexter1" : fs::path(o.data);
  if (!o.data.empty() && !fs::is_directory(data)) {
    throw Error("--data " + o.data + ": not a directory (it should hold the Dexter 1 *.Pos3D.txt)");
  }
  if (fs::is_directory(data)) {
    *data_dir = data.string();
    for (const char* d : kDexter) {
      const fs::path file = data / (std::string(d) + ".Pos3D.txt");
      if (fs::exists(file)) out.push_back({std::string("dexter1/") + d, "dexter1:" + file.string()});
    }
  }
  if (o.only.empty()) return out;
  std::vector<Sequence> kept;
  for (const std::string& name : o.only) {
    bool found = false;
    for (const Sequence& s : out) {
      if (s.name == name) {
        kept.push_back(s);
        found = true;
      }
    }
    if (!found) throw Error("--sequences: no sequence '" + name + "' (names as in report.md's first column)");
  }
  return kept;
}

struct Cell {
  double mean_error_mm = 0;
  double drift = 0;  // DriftRatio
  double fps = 0;
  nlohmann::json stage_ms;
  EvalRun run;
};

std::string Slug(const std::string& name) {
  std::string s = name;
  for (char& c : s) {
    if (c == '/' || c == '+' || c == ' ') c = '_';
    if (c == ',') c = '-';
  }
  return s;
}

// Mean error of the last 20 % of the frames over that of the first 20 % (1: no drift).
double DriftRatio(const EvalReport& report) {
  const size_t n = report.per_frame.size(), tail = std::max<size_t>(1, n / 5);
  auto mean = [&](size_t begin, size_t end) {
    double sum = 0;
    int count = 0;
    for (size_t i = begin; i < end; ++i) {
      if (report.per_frame[i].valid_count() == 0) continue;
      sum += report.per_frame[i].mean_mm();
      ++count;
    }
    return count > 0 ? sum / count : 0.0;
  };
  const double first = mean(0, std::min(n, tail));
  return n > 0 && first > 0 ? mean(n - std::min(n, tail), n) / first : 0.0;
}

Cell TrackOne(const ReportOptions& o, const fs::path& sequence, const std::string& name, const Column& column) {
  MethodOptions tracker;
  tracker.method = column.method;
  tracker.backend = o.backend;
  ScoredTrack scored = TrackAndScore(sequence.string(), tracker,
                                     (fs::path(o.out) / "poses" / (Slug(name) + "." + Slug(column.name))).string(),
                                     column.own_model);
  Cell cell;
  cell.fps = scored.stats["fps"].get<double>();
  cell.stage_ms = scored.stats["stage_ms"];
  cell.run = std::move(scored.run);
  cell.mean_error_mm = cell.run.report.mean_error_mm;
  cell.drift = DriftRatio(cell.run.report);
  return cell;
}

std::string Fixed(double v, int digits) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(digits) << v;
  return s.str();
}

std::string Markdown(const std::vector<Sequence>& sequences,
                     const std::map<std::string, std::map<std::string, Cell>>& cells,
                     const nlohmann::json& machine, const ReportOptions& o) {
  std::ostringstream md;
  md << "Mean error (mm, fingertips and palm centre) per sequence, " << o.frames
     << " frames each, default sensor noise, the dataset's own hand model (the last error column: the "
        "built-in model), --backend "
     << o.backend << ", on " << machine["description"].get<std::string>()
     << ". Drift: hybrid's mean error over the last 20 % of the frames / the first 20 %.\n\n";
  md << "| sequence |";
  for (const Column& c : kColumns) md << " " << c.name << " |";
  md << " hybrid drift |\n|---|";
  for (size_t k = 0; k <= std::size(kColumns); ++k) md << "---|";
  md << "\n";
  std::map<std::string, std::pair<double, int>> error_sum, fps_sum;
  for (const Sequence& s : sequences) {
    md << "| " << s.name << " |";
    for (const Column& column : kColumns) {
      const std::string m = column.name;
      const Cell& c = cells.at(s.name).at(m);
      md << " " << Fixed(c.mean_error_mm, 1) << " |";
      const std::string group = s.name.rfind("dexter1/", 0) == 0 ? "dexter1" : "procedural";
      error_sum[group + m].first += c.mean_error_mm;
      ++error_sum[group + m].second;
      fps_sum[m].first += c.fps;
      ++fps_sum[m].second;
    }
    md << " " << Fixed(cells.at(s.name).at("hybrid").drift, 2) << " |\n";
  }
  for (const char* group : {"procedural", "dexter1"}) {
    if (!error_sum.count(std::string(group) + kColumns[0].name)) continue;
    md << "| **mean, " << group << "** |";
    for (const Column& c : kColumns) {
      const auto& [sum, n] = error_sum[std::string(group) + c.name];
      md << " **" << Fixed(sum / n, 1) << "** |";
    }
    md << " |\n";
  }
  md << "| fps (mean over sequences) |";
  for (const Column& c : kColumns) md << " " << Fixed(fps_sum[c.name].first / fps_sum[c.name].second, 1) << " |";
  md << " |\n";
  return md.str();
}

// "2-core AMD EPYC 7B13" from /proc/cpuinfo where it exists, else the core count alone.
std::string MachineDescription(unsigned cores) {
  std::ifstream in("/proc/cpuinfo");
  std::string cpu;
  for (std::string line; cpu.empty() && std::getline(in, line);) {
    if (line.rfind("model name", 0) == 0 && line.find(':') != std::string::npos) {
      cpu = line.substr(line.find(':') + 2);
    }
  }
  return std::to_string(cores) + "-core " + (cpu.empty() ? std::string("machine") : cpu);
}

int RunReport(const ReportOptions& o) {
  if (o.out.empty()) throw Error("--out: the report directory is required");
  if (o.frames <= 0) throw Error("--frames: must be > 0");
  std::string data_dir;
  const std::vector<Sequence> sequences = Sequences(o, &data_dir);
  std::error_code ec;
  fs::create_directories(fs::path(o.out) / "poses", ec);
  if (ec) throw Error(o.out + ": cannot create the report directory (" + ec.message() + ")");
  if (data_dir.empty()) {
    std::cerr << "handtrack: warning: no Dexter 1 trajectories (../shared/data/dexter1 or --data): "
                 "the report has the procedural sequences only\n";
  }
  std::map<std::string, std::map<std::string, Cell>> cells;
  nlohmann::json json;
  for (const Sequence& s : sequences) {
    SynthOptions synth;
    synth.motion = s.motion;
    synth.frames = o.frames;
    synth.seed = o.seed;
    synth.out = (fs::path(o.out) / "sequences" / Slug(s.name)).string();
    synth.force = true;
    RunSynth(synth);
    for (const Column& column : kColumns) {
      const std::string m = column.name;
      Cell c = TrackOne(o, synth.out, s.name, column);
      json["sequences"][s.name][m] = {{"mean_error_mm", c.mean_error_mm},
                                      {"drift_ratio", c.drift},
                                      {"fps", c.fps},
                                      {"stage_ms", c.stage_ms},
                                      {"poses", c.run.poses}};
      std::cout << s.name << " " << m << ": " << Fixed(c.mean_error_mm, 2) << " mm, "
                << Fixed(c.fps, 1) << " fps\n";
      cells[s.name][m] = std::move(c);
    }
  }
  const unsigned cores = std::thread::hardware_concurrency();
  nlohmann::json machine = {{"cores", cores}, {"description", MachineDescription(cores)}};
  json["machine"] = machine;
  json["frames"] = o.frames;
  json["seed"] = o.seed;
  json["backend"] = o.backend;
  const fs::path out(o.out);
  yaml::WriteFileAtomically((out / "report.json").string(), json.dump(2) + "\n");
  yaml::WriteFileAtomically((out / "report.md").string(), Markdown(sequences, cells, machine, o));
  if (cells.count("fingerwave")) {
    WriteErrorPlot({cells["fingerwave"]["sog"].run, cells["fingerwave"]["hybrid"].run},
                   (out / "fingerwave_errors.png").string(),
                   PlotOptions{.title = "fingerwave: error per frame, sog vs hybrid"});
  }
  std::cout << "wrote " << (out / "report.md").string() << " and report.json\n";
  return 0;
}

}  // namespace

void AddReportCommand(CLI::App& app, Run* run) {
  auto o = std::make_shared<ReportOptions>();
  CLI::App* cmd = app.add_subcommand(
      "report", "The paper's comparison on this machine: synthesise the seven procedural sequences "
                "and the seven Dexter 1 replays, track each with sog, sog+gpimage and hybrid (and hybrid with the built-in model), write "
                "DIR/report.md (mean error per sequence and method, hybrid's drift, fps), DIR/report.json and "
                "DIR/fingerwave_errors.png (sog vs hybrid, the paper's Figure 6)");
  cmd->add_option("--out", o->out, "Report directory (DIR)")->required();
  cmd->add_option("--data", o->data,
                  "Folder with the Dexter 1 *.Pos3D.txt (default: $HANDTRACK_DATA/dexter1, else "
                  "../shared/data/dexter1, when it exists; without it the report has the procedural "
                  "sequences only)");
  cmd->add_option("--frames", o->frames, "Frames per sequence")->capture_default_str();
  cmd->add_option("--seed", o->seed, "Seed of the synthetic sequences")->capture_default_str();
  cmd->add_option("--backend", o->backend, "cpu | vulkan | auto, as in track")->capture_default_str();
  cmd->add_option("--sequences", o->only,
                  "Only these sequences (e.g. fingerwave dexter1/pinch); default: all");
  cmd->callback([run, o] { *run = [o] { return RunReport(*o); }; });
}

}  // namespace handtrack::app
