// handtrack track: runs the tracker over a dataset directory (docs/cli.md) and writes
// the poses file: the hybrid tracker (--method hybrid, paper Section 6) or the generative SoG
// tracker alone (--method sog, Section 4).
#include <algorithm>
#include <chrono>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>

#include "app/commands.h"
#include "app/method_tracker.h"
#include "app/track.h"
#include "common/yaml.h"
#include "eval/evaluation.h"
#include "gpu/backend.h"
#include "handtrack/error.h"
#include "io/dataset.h"
#include "io/pos3d.h"
#include "io/poses_csv.h"
#include "model/kinematics.h"

namespace handtrack::app {
namespace {

// --init resolved: "gt" when the dataset has annotations/pose.csv and no --init was given, else
// what was asked.
std::string InitMode(const TrackOptions& o, const DatasetReader& reader) {
  const std::string init = o.init.empty() ? (reader.has_pose_annotations() ? "gt" : "rest") : o.init;
  if (init != "gt" && init != "rest") throw Error("--init: '" + init + "' is not gt or rest");
  if (init == "rest" && !reader.has_depth()) {
    throw Error("--init rest: " + reader.rig().source +
                " has no depth camera to find the palm in; use --init gt (annotations/pose.csv)");
  }
  return init;
}

// The ground truth's pose of the first frame (--init gt).
Pose GroundTruthStart(const DatasetReader& reader) {
  if (!reader.has_pose_annotations()) {
    throw Error("--init gt: " + (reader.dir() / "annotations" / "pose.csv").string() + " does not exist");
  }
  const int first = reader.frame_index(0);
  for (const FramePose& p : reader.ReadPoseAnnotations()) {
    if (p.frame == first) return p.pose;
  }
  throw Error("--init gt: annotations/pose.csv has no row for frame " + std::to_string(first));
}

// Running sums of the per-frame stage times, ms.
struct StageStats {
  double hsv = 0, image_sog = 0, optimise = 0, total = 0, read = 0, iterations = 0;
  double discriminative = 0, sog = 0, sog_from_discriminative = 0;
  int frames = 0, tracked = 0;
  std::map<std::string, int> winners;

  void Add(const MethodFrame& f, const SogStageTimes& sog_times) {
    hsv += sog_times.hsv_ms;
    image_sog += sog_times.image_sog_ms;
    optimise += sog_times.optimise_ms;
    discriminative += f.times.discriminative_ms;
    sog += f.times.sog_ms;
    sog_from_discriminative += f.times.sog_from_discriminative_ms;
    iterations += f.iterations;
    tracked += f.tracked ? 1 : 0;
    ++winners[f.winner];
    ++frames;
  }
};

void WriteStats(const std::string& path, const StageStats& s, const MethodTracker& tracker) {
  const double n = std::max(1, s.frames);
  nlohmann::json j;
  j["method"] = tracker.method();
  j["frames"] = s.frames;
  j["frames_tracked"] = s.tracked;
  j["fps"] = s.total > 0 ? 1000.0 * s.frames / s.total : 0.0;
  j["stage_ms"] = {{"hsv", s.hsv / n},          {"image_sog", s.image_sog / n},
                   {"optimise", s.optimise / n}, {"total", s.total / n},
                   {"read", s.read / n}};
  if (tracker.fusion()) {
    // The discriminative stage runs beside the first generative run on the CPU backend, so the
    // stages add up to more than the total.
    j["stage_ms"]["discriminative"] = s.discriminative / n;
    j["stage_ms"]["sog_from_extrapolation"] = s.sog / n;
    j["stage_ms"]["sog_from_discriminative"] = s.sog_from_discriminative / n;
  }
  j["winners"] = s.winners;
  j["iterations_mean"] = s.tracked > 0 ? s.iterations / s.tracked : 0.0;
  j["backend"] = BackendName(tracker.backend());
  j["device"] = tracker.device_name();
  yaml::WriteFileAtomically(path, j.dump(2) + "\n");
}

}  // namespace

PoseRecord MakePoseRecord(int frame, const Pose& pose, const std::string& winner, HandKinematics* hand) {
  PoseRecord r;
  r.frame = frame;
  r.pose = pose;
  r.winner = winner;
  hand->Update(pose);
  const auto sites = hand->Sites();
  for (int s = 0; s < kNumSites; ++s) {
    r.sites.position[s] = sites[s];
    r.sites.valid[s] = sites[s].allFinite();
  }
  return r;
}

std::string StreamLine(const PoseRecord& r, double time_s) {
  nlohmann::json j;
  j["frame"] = r.frame;
  j["time"] = time_s;
  nlohmann::json params;
  for (int k = 0; k < kNumParams; ++k) params[std::string(kParamNames[k])] = r.pose[k];
  j["params"] = params;
  static constexpr const char* kSiteNames[kNumSites] = {"thumb_tip", "index_tip", "middle_tip",
                                                        "ring_tip",  "little_tip", "palm_centre"};
  for (int s = 0; s < kNumSites; ++s) {
    const Eigen::Vector3d& p = r.sites.position[s];
    j["sites"][kSiteNames[s]] = {p.x(), p.y(), p.z()};
  }
  j["winner"] = r.winner;
  return j.dump();
}

int RunTrack(const TrackOptions& o) {
  if (!o.stream.empty() && o.stream != "jsonl") throw Error("--stream: '" + o.stream + "' is not jsonl");
  if (o.out.empty()) throw Error("--out: the poses file is required");
  if (o.frames < 0) throw Error("--frames: must be >= 0");
  CheckMethodName(o.tracker.method);
  if (o.live.enabled) return RunLiveTrack(o);
  if (o.dir.empty()) throw Error("DIR: the dataset directory is required (or --live --rig RIG.yaml)");
  // Both fusions need depth; sog+gpimage differs from hybrid only in its depth estimator.
  const bool fusion = o.tracker.method != "sog";
  ParseBackend(o.tracker.backend);  // a bad flag fails before any work
  DatasetReader reader;
  // The fusions need depth in every frame: only the frames every camera has (the reader says
  // which are left out). The SoG tracker skips a missing RGB camera in the frames it lacks.
  reader.Open(o.dir, fusion ? FrameSelection::kCommon : FrameSelection::kAll);
  if (fusion && !reader.has_depth()) {
    throw Error(reader.rig().source + " has no depth camera: --method " + o.tracker.method +
                " needs depth images (--method sog runs on the RGB cameras alone)");
  }
  if (reader.frame_count() == 0) throw Error(o.dir + ": the dataset has no frames");
  const std::string init = InitMode(o, reader);
  MethodTracker tracker(o.tracker, reader.rig(), reader.rig().source);
  if (!reader.warning().empty()) {
    std::cerr << "handtrack: warning: " << reader.warning()
              << (fusion ? "; only the frames every camera has are tracked\n"
                         : "; such cameras are skipped in the frames they lack\n");
  }
  tracker.SetBackgrounds(ReadBackgrounds(reader.dir().string(), reader.rig()));
  if (init == "gt") tracker.Reset(GroundTruthStart(reader));
  else tracker.ResetFromDepth();

  HandKinematics hand(tracker.model());
  std::vector<PoseRecord> rows;
  StageStats stats;
  const int n = o.frames > 0 ? std::min(o.frames, reader.frame_count()) : reader.frame_count();
  for (int i = 0; i < n; ++i) {
    auto t0 = std::chrono::steady_clock::now();
    const FrameSet frame = reader.ReadFrame(i);
    const auto t1 = std::chrono::steady_clock::now();
    const MethodFrame r = tracker.Track(frame);
    const auto t2 = std::chrono::steady_clock::now();
    rows.push_back(MakePoseRecord(reader.frame_index(i), r.pose, r.winner, &hand));
    if (!o.stream.empty()) {
      std::cout << StreamLine(rows.back(), frame.timestamps.empty() ? 0.0 : frame.timestamps[0]) << std::endl;
    }
    stats.read += std::chrono::duration<double, std::milli>(t1 - t0).count();
    stats.total += std::chrono::duration<double, std::milli>(t2 - t1).count();
    stats.Add(r, tracker.sog().times());
  }
  WritePosesCsv(o.out, rows);
  if (!o.stats.empty()) WriteStats(o.stats, stats, tracker);
  // With --stream the poses own stdout; the summary goes to stderr.
  std::ostream& summary = o.stream.empty() ? std::cout : std::cerr;
  summary << std::fixed << std::setprecision(1) << "tracked " << stats.frames << " frames ("
          << stats.frames - stats.tracked << " kept the last pose) with --method " << tracker.method() << " on "
          << tracker.device_name() << ": " << (stats.total > 0 ? 1000.0 * stats.frames / stats.total : 0.0)
          << " fps; wrote " << o.out << "\n";
  return 0;
}

ScoredTrack TrackAndScore(const std::string& dir, const MethodOptions& method, const std::string& poses_prefix,
                          bool own_model) {
  TrackOptions track;
  track.dir = dir;
  track.tracker = method;
  if (own_model) track.tracker.model = (std::filesystem::path(dir) / "hand_model.yaml").string();
  track.out = poses_prefix + ".csv";
  track.stats = poses_prefix + ".stats.json";
  RunTrack(track);
  ScoredTrack scored;
  scored.stats = nlohmann::json::parse(yaml::ReadFileText(track.stats));
  scored.run.label = method.method + (own_model ? "" : ", default model");
  scored.run.ground_truth = (std::filesystem::path(dir) / "annotations" / "Pos3D.txt").string();
  scored.run.poses = track.out;
  scored.run.report = Evaluate(ReadPos3D(scored.run.ground_truth), ReadPoseSites(scored.run.poses));
  return scored;
}

void AddTrackCommand(CLI::App& app, Run* run) {
  auto o = std::make_shared<TrackOptions>();
  CLI::App* cmd = app.add_subcommand(
      "track", "Track the hand through a dataset directory and write the poses file (26 parameters, "
               "fingertips and palm centre per frame)");
  cmd->add_option("DIR", o->dir, "Dataset directory (as `handtrack synth` writes it)");
  cmd->add_option("--out", o->out, "Poses CSV to write")->required();
  cmd->add_option("--method", o->tracker.method,
                  "hybrid: the generative tracker fused with the depth-based part-based retrieval "
                  "(paper Section 6; needs depth); sog: the generative SoG tracker alone (Section 4); "
                  "sog+gpimage: the paper's comparison, the generative tracker fused with global "
                  "pose retrieval on normalised depth images (needs depth)")
      ->capture_default_str();
  cmd->add_option("--backend", o->tracker.backend,
                  "auto | cpu | vulkan (auto: Vulkan on a hardware GPU, else the CPU)")
      ->capture_default_str();
  cmd->add_option("--device", o->tracker.device, "Vulkan device: index or part of its name (implies Vulkan)");
  cmd->add_option("--model", o->tracker.model, "Hand model (default: the built-in one; synthetic data: DIR/hand_model.yaml fits exactly)");
  cmd->add_option("--config", o->tracker.config, "Tracker parameters (default: the built-in config/tracker.yaml)");
  cmd->add_option("--stats", o->stats, "Write timings as JSON: fps, frames, stage_ms, device, backend, iterations_mean");
  cmd->add_option("--frames", o->frames, "Track only the first N frames (default: all)");
  cmd->add_option("--init", o->init,
                  "First frame's pose: gt (DIR/annotations/pose.csv; the default when present) or "
                  "rest (from depth: hybrid takes the discriminative pose of the first frame that "
                  "shows the hand; sog puts the rest pose on the first frame's palm frame)");
  cmd->add_option("--detector", o->tracker.detector,
                  "Fingertip detector model (default: the built-in config/fingertip_detector; "
                  "`handtrack train-detector` writes one)");
  cmd->add_option("--discriminative-config", o->tracker.discriminative_config,
                  "Discriminative estimator parameters (default: the built-in config/discriminative.yaml)");
  cmd->add_option("--box", o->tracker.box,
                  "Workspace box xmin ymin zmin xmax ymax zmax, depth camera frame, mm: the hand is "
                  "looked for inside it only (default: the config's box when it sets use_box, else "
                  "-250 -250 150 250 250 650)")
      ->expected(6);
  cmd->add_option("--stream", o->stream,
                  "jsonl: also write one JSON object per frame on stdout (frame, time, params, "
                  "sites, winner); the summary line then goes to stderr");
  AddLiveTrackFlags(cmd, &o->live);
  cmd->callback([run, o] { *run = [o] { return RunTrack(*o); }; });
}

}  // namespace handtrack::app
