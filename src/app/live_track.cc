#include "app/live_track.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <csignal>
#include <iomanip>
#include <iostream>
#include <memory>
#include <numeric>
#include <nlohmann/json.hpp>

#include "app/live_window.h"
#include "app/overlay.h"
#include "app/track.h"
#include "common/yaml.h"
#include "handtrack/error.h"
#include "io/poses_csv.h"
#include "io/rig_capture.h"
#include "model/kinematics.h"

namespace handtrack::app {
namespace {

std::atomic<bool> stop_live{false};
void StopLive(int) { stop_live = true; }

int64_t NowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(q * (v.size() - 1) + 0.5))];
}

double Mean(const std::vector<double>& v) {
  return v.empty() ? 0.0 : std::accumulate(v.begin(), v.end(), 0.0) / v.size();
}

// What the loop measured.
struct LiveRun {
  std::vector<PoseRecord> rows;
  std::vector<double> latency_ms;  // the set's last image arriving -> its pose
  std::vector<double> track_ms;    // the tracker's time per set
  int64_t first_ns = 0, last_ns = 0;

  double fps() const {
    const double seconds = (last_ns - first_ns) * 1e-9;
    return rows.size() > 1 && seconds > 0 ? (rows.size() - 1) / seconds : 0.0;
  }
};

void WriteLiveStats(const std::string& path, const LiveRun& run, const CaptureStats& stats,
                    const MethodTracker& tracker, bool window) {
  nlohmann::json j;
  j["method"] = tracker.method();
  j["backend"] = BackendName(tracker.backend());
  j["device"] = tracker.device_name();
  j["window"] = window;
  j["frames"] = run.rows.size();
  j["fps"] = run.fps();
  j["latency_ms"] = {{"mean", Mean(run.latency_ms)},
                     {"p50", Percentile(run.latency_ms, 0.5)},
                     {"p95", Percentile(run.latency_ms, 0.95)}};
  j["track_ms_mean"] = Mean(run.track_ms);
  std::map<std::string, int> winners;
  for (const PoseRecord& r : run.rows) ++winners[r.winner];
  j["winners"] = winners;
  j["sets"] = stats.sets;
  j["sets_superseded"] = stats.sets_superseded;
  j["sets_incomplete"] = stats.sets_incomplete;
  for (size_t i = 0; i < stats.cameras.size(); ++i) {
    const CameraCounters& c = stats.cameras[i];
    j["cameras"][stats.names[i]] = {{"frames", c.frames}, {"failed", c.failed}, {"dropped", c.dropped},
                                    {"late", c.late},     {"lost", c.lost},     {"reconnects", c.reconnects}};
  }
  yaml::WriteFileAtomically(path, j.dump(2) + "\n");
}

// The window's image: every view of the set with the tracked model drawn in blue.
cv::Mat OverlayImage(const FrameSet& frame, const Rig& rig, const HandKinematics& hand) {
  std::vector<const Camera*> cameras;
  std::vector<cv::Mat> views = FrameViews(frame, rig, &cameras);
  for (size_t k = 0; k < views.size(); ++k) {
    DrawModelOverlay(hand, *cameras[k], &views[k], /*draw_gaussians=*/false, {255, 120, 0});
  }
  return Mosaic(views);
}

void Start(MethodTracker* tracker, const std::string& init_pose) {
  if (init_pose.empty()) {
    tracker->ResetFromDepth();
    return;
  }
  const std::vector<FramePose> rows = ReadPoseAnnotations(init_pose);
  if (rows.empty()) throw Error(init_pose + ": no pose rows");
  tracker->Reset(rows.front().pose);
}

}  // namespace

void AddLiveTrackFlags(CLI::App* cmd, LiveTrackFlags* f) {
  cmd->add_flag("--live", f->enabled,
                "Track a live rig (--rig) instead of a dataset directory, printing fps and camera-to-pose "
                "latency; an overlay window where a display exists (--display), q, Esc or Ctrl-C stops and "
                "writes --out");
  cmd->add_option("--rig", f->rig, "--live: rig file whose cameras have `source:` blocks (e.g. from serve-fake)");
  cmd->add_option("--init-pose", f->init_pose,
                  "--live: pose.csv (frame + 26 parameters) whose first row is the first pose (default: "
                  "from depth, as --init rest)");
  cmd->add_option("--backgrounds", f->backgrounds, "--live: directory holding background/<camera>.png");
  cmd->add_option("--display", f->display,
                  "--live: auto (an overlay window when the X display in $DISPLAY accepts a connection, "
                  "else headless) or off")
      ->capture_default_str();
  cmd->add_option("--live-timeout", f->timeout_s, "--live: stop with an error after this long without a frame set (s)")
      ->capture_default_str();
  AddCaptureFlags(cmd, &f->capture);
}

int RunLiveTrack(const TrackOptions& o) {
  const LiveTrackFlags& live = o.live;
  if (live.rig.empty()) throw Error("track --live: --rig RIG.yaml is required");
  if (!o.dir.empty()) throw Error("track --live: give --rig RIG.yaml or a dataset directory, not both");
  const DisplayMode display = ParseDisplayMode(live.display);
  RigCaptureOptions options = live.capture.ToOptions();
  options.sync.delivery = SyncOptions::Delivery::kNewest;  // never a backlog
  RigCapture capture(LoadRig(live.rig), options);
  const Rig& rig = capture.rig();
  // Everything slow (databases, pipelines) is built before the cameras stream.
  MethodTracker tracker(o.tracker, rig, live.rig);
  tracker.SetBackgrounds(ReadBackgrounds(live.backgrounds, rig));
  Start(&tracker, live.init_pose);
  std::string headless;
  std::unique_ptr<LiveWindow> window = LiveWindow::Open(display, &headless);
  std::cerr << "handtrack: " << (window ? "overlay window open (q or Esc stops)" : "headless: " + headless) << "\n";
  capture.Start();
  std::signal(SIGINT, StopLive);
  std::signal(SIGTERM, StopLive);

  HandKinematics hand(tracker.model());
  LiveRun run;
  int64_t waiting_since = NowNs(), last_report = NowNs();
  bool paused = false;
  std::string error;
  while (!stop_live && (o.frames == 0 || static_cast<int>(run.rows.size()) < o.frames)) {
    for (const std::string& e : capture.TakeEvents()) std::cerr << "handtrack: " << e << "\n";
    LiveFrameSet set;
    if (!capture.Next(&set, 0.2)) {
      const double idle = (NowNs() - waiting_since) * 1e-9;
      if (!paused && idle > 1.0) {
        std::cerr << "handtrack: paused: no complete frame set for " << std::fixed << std::setprecision(1) << idle
                  << " s (" << capture.active_cameras() << " of " << rig.cameras.size() << " cameras streaming)\n";
        paused = true;
      }
      if (idle > live.timeout_s) {
        error = "no complete frame set for " + std::to_string(live.timeout_s) + " s";
        break;
      }
      continue;
    }
    if (paused) std::cerr << "handtrack: resumed\n";
    paused = false;
    const int64_t t0 = NowNs();
    const MethodFrame r = tracker.Track(set.frame);
    const int64_t t1 = NowNs();
    waiting_since = t1;
    if (run.first_ns == 0) run.first_ns = t1;
    run.last_ns = t1;
    run.track_ms.push_back((t1 - t0) * 1e-6);
    run.latency_ms.push_back((t1 - set.newest_host_ns) * 1e-6);
    run.rows.push_back(MakePoseRecord(set.frame.index, r.pose, r.winner, &hand));
    if (!o.stream.empty()) std::cout << StreamLine(run.rows.back(), (set.newest_host_ns - run.first_ns) * 1e-9) << std::endl;
    if (window && !window->Show(OverlayImage(set.frame, rig, hand))) break;
    if (t1 - last_report > 1'000'000'000) {
      std::cerr << std::fixed << std::setprecision(1) << "handtrack: live: " << run.rows.size() << " sets, "
                << run.fps() << " fps, latency " << run.latency_ms.back() << " ms, winner " << r.winner << "\n";
      last_report = t1;
    }
  }
  const CaptureStats stats = capture.stats();
  capture.Stop();
  const bool had_window = window != nullptr;
  window.reset();
  WritePosesCsv(o.out, run.rows);
  if (!o.stats.empty()) WriteLiveStats(o.stats, run, stats, tracker, had_window);
  std::ostream& summary = o.stream.empty() ? std::cout : std::cerr;
  summary << std::fixed << std::setprecision(1) << "tracked " << run.rows.size() << " live frame sets with --method "
          << tracker.method() << " on " << tracker.device_name() << ": " << run.fps()
          << " fps, camera-to-pose latency " << Mean(run.latency_ms) << " ms mean (p95 "
          << Percentile(run.latency_ms, 0.95) << " ms); " << stats.sets_superseded
          << " sets skipped for newer ones; wrote " << o.out << "\n"
          << FormatCaptureStats(stats);
  if (!error.empty()) throw Error("track --live stopped after " + std::to_string(run.rows.size()) + " sets: " + error);
  return 0;
}

}  // namespace handtrack::app
