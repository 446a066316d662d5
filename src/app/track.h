#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "app/live_track.h"
#include "app/method_tracker.h"
#include "eval/report_io.h"
#include "io/poses_csv.h"
#include "model/kinematics.h"

namespace handtrack::app {

// The flags of `handtrack track`; also what `handtrack demo` and `report` track with.
struct TrackOptions {
  std::string dir;     // dataset directory (docs/design.md); empty with --live
  std::string out;     // the poses file
  std::string stats;   // the stats JSON; empty: none
  std::string init;    // "gt" | "rest"; empty: gt when the dataset has annotations/pose.csv
  std::string stream;  // "" | "jsonl": one JSON object per frame on stdout
  int frames = 0;      // 0: all
  MethodOptions tracker;
  LiveTrackFlags live;  // --live --rig RIG.yaml instead of DIR (app/live_track.h)
};

// Tracks o.dir (or the live rig) and writes the poses file; returns the exit status. Throws
// handtrack::Error on bad input, before the poses file is written.
int RunTrack(const TrackOptions& o);
// The --live half of RunTrack (live_track.cc).
int RunLiveTrack(const TrackOptions& o);

// A poses-file row: the pose, the estimator that won, and the sites through the kinematics.
PoseRecord MakePoseRecord(int frame, const Pose& pose, const std::string& winner, HandKinematics* hand);
// One line of --stream jsonl: what another program needs to follow the hand live.
std::string StreamLine(const PoseRecord& r, double time_s);

// A synthetic sequence tracked and scored against its ground truth (demo and report): with the
// dataset's own hand model (DIR/hand_model.yaml) when `own_model`, else with tracker.model. The
// poses go to POSES_PREFIX.csv, the stats to POSES_PREFIX.stats.json.
struct ScoredTrack {
  EvalRun run;          // label = the method, the evaluation report
  nlohmann::json stats; // what `track --stats` wrote
};
ScoredTrack TrackAndScore(const std::string& dir, const MethodOptions& tracker, const std::string& poses_prefix,
                          bool own_model = true);

}  // namespace handtrack::app
