#include "app/live_track.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <csignal>
#include <iomanip>
#include <iostream>
#include <memory>
#include <map>
#include <sstream>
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

// What stopped the session: 0 while running, else the signal number (SIGINT, SIGTERM).
std::atomic<int> stop_signal{0};
void StopLive(int signal) { stop_signal = signal; }

int64_t NowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

// A series of durations in constant memory, whatever the session's length: the count, the mean
// and percentiles to 0.05 ms (bins of 0.05 ms up to 10 s; longer ones count as 10 s).
class DurationSummary {
 public:
  void Add(double ms) {
    const double clamped = std::clamp(ms, 0.0, kMaxMs);
    ++bins_[std::min(bins_.size() - 1, static_cast<size_t>(clamped / kBinMs))];
    sum_ += ms;
    ++count_;
    last_ = ms;
  }
  uint64_t count() const { return count_; }
  double mean() const { return count_ == 0 ? 0.0 : sum_ / count_; }
  double last() const { return last_; }
  // The bin centre of the q-quantile (nearest rank), 0 when empty.
  double Percentile(double q) const {
    if (count_ == 0) return 0.0;
    const uint64_t rank = static_cast<uint64_t>(q * (count_ - 1) + 0.5);
    uint64_t seen = 0;
    for (size_t b = 0; b < bins_.size(); ++b) {
      seen += bins_[b];
      if (seen > rank) return (b + 0.5) * kBinMs;
    }
    return kMaxMs;
  }

 private:
  static constexpr double kBinMs = 0.05, kMaxMs = 10000.0;
  std::vector<uint32_t> bins_ = std::vector<uint32_t>(static_cast<size_t>(kMaxMs / kBinMs) + 1, 0);
  double sum_ = 0.0, last_ = 0.0;
  uint64_t count_ = 0;
};

// What the loop measured, in constant memory: the poses themselves go to the poses file.
struct LiveRun {
  uint64_t frames = 0;
  uint64_t frames_on_subset = 0;  // tracked without some RGB camera (lost, or its image lost)
  DurationSummary latency_ms;     // the set's last image arriving -> its pose
  DurationSummary track_ms;       // the tracker's time per set
  std::map<std::string, uint64_t> winners;
  int64_t first_ns = 0, last_ns = 0;

  double fps() const {
    const double seconds = (last_ns - first_ns) * 1e-9;
    return frames > 1 && seconds > 0 ? (frames - 1) / seconds : 0.0;
  }
};

void WriteLiveStats(const std::string& path, const LiveRun& run, const CaptureStats& stats,
                    const MethodTracker& tracker, bool window, const std::string& stopped_by) {
  nlohmann::json j;
  j["method"] = tracker.method();
  j["backend"] = BackendName(tracker.backend());
  j["device"] = tracker.device_name();
  j["window"] = window;
  j["stopped_by"] = stopped_by;
  j["frames"] = run.frames;
  j["frames_on_subset"] = run.frames_on_subset;
  j["fps"] = run.fps();
  j["latency_ms"] = {{"mean", run.latency_ms.mean()},
                     {"p50", run.latency_ms.Percentile(0.5)},
                     {"p95", run.latency_ms.Percentile(0.95)}};
  j["track_ms_mean"] = run.track_ms.mean();
  j["winners"] = run.winners;
  j["sets"] = stats.sets;
  j["sets_superseded"] = stats.sets_superseded;
  j["sets_incomplete"] = stats.sets_incomplete;
  j["sets_partial"] = stats.sets_partial;
  for (size_t i = 0; i < stats.cameras.size(); ++i) {
    const CameraCounters& c = stats.cameras[i];
    j["cameras"][stats.names[i]] = {{"frames", c.frames},
                                    {"failed", c.failed},
                                    {"failed_by_status", c.failed_by_status},
                                    {"dropped", c.dropped},
                                    {"late", c.late},
                                    {"lost", c.lost},
                                    {"lost_at_s", c.lost_at_s},
                                    {"reconnects", c.reconnects},
                                    {"resent_packets", c.resent_packets},
                                    {"missing_packets", c.missing_packets}};
  }
  yaml::WriteFileAtomically(path, j.dump(2) + "\n");
}

// "'rgb0' (127.0.0.2) at 3.1 s, 'depth' (127.0.0.7) at 3.2 s": every camera loss of the session.
std::string LostCameras(const CaptureStats& stats, const Rig& rig) {
  std::ostringstream out;
  out << std::fixed << std::setprecision(1);
  for (size_t i = 0; i < stats.cameras.size(); ++i) {
    const CameraCounters& c = stats.cameras[i];
    for (size_t k = 0; k < c.lost_at_s.size(); ++k) {
      out << (out.tellp() > 0 ? ", " : "") << "'" << stats.names[i] << "' (" << rig.cameras[i].source << ") at "
          << c.lost_at_s[k] << " s";
    }
    if (c.lost > c.lost_at_s.size()) out << " and " << c.lost - c.lost_at_s.size() << " times more";
  }
  return out.str();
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
                "latency; an overlay window where a display exists (--display). --out is written as tracking "
                "goes (flushed twice a second, a complete poses file each time); q, Esc, Ctrl-C or SIGTERM "
                "stops within 2 s, exit 0");
  cmd->add_option("--rig", f->rig, "--live: rig file whose cameras have `source:` blocks (e.g. from serve-fake)");
  cmd->add_option("--init-pose", f->init_pose,
                  "--live: pose.csv (frame + 26 parameters) whose first row is the first pose (default: "
                  "from depth, as --init rest)");
  cmd->add_option("--backgrounds", f->backgrounds, "--live: directory holding background/<camera>.png");
  cmd->add_option("--display", f->display,
                  "--live: auto (an overlay window when the X display in $DISPLAY accepts a connection, "
                  "else headless) or off")
      ->capture_default_str();
  cmd->add_option("--live-timeout", f->timeout_s, "--live: stop with an error after this long without a frame set (s, > 0)")
      ->capture_default_str();
  AddCaptureFlags(cmd, &f->capture);
}

int RunLiveTrack(const TrackOptions& o) {
  const LiveTrackFlags& live = o.live;
  if (live.rig.empty()) throw Error("track --live: --rig RIG.yaml is required");
  if (!o.dir.empty()) throw Error("track --live: give --rig RIG.yaml or a dataset directory, not both");
  if (!(live.timeout_s > 0.0)) throw Error("--live-timeout: must be positive (seconds)");
  std::signal(SIGINT, StopLive);
  std::signal(SIGTERM, StopLive);
  const DisplayMode display = ParseDisplayMode(live.display);
  RigCaptureOptions options = live.capture.ToOptions();
  options.sync.delivery = SyncOptions::Delivery::kNewest;  // never a backlog
  options.sync.partial_sets = true;                         // a set an RGB camera missed is still tracked
  RigCapture capture(LoadRig(live.rig), options);
  const Rig& rig = capture.rig();
  // Everything slow (databases, pipelines) is built before the cameras stream.
  MethodTracker tracker(o.tracker, rig, live.rig);
  tracker.SetBackgrounds(ReadBackgrounds(live.backgrounds, rig));
  Start(&tracker, live.init_pose);
  PosesCsvWriter poses(o.out);  // written as tracking goes: a killed session keeps its poses
  std::string headless;
  std::unique_ptr<LiveWindow> window = LiveWindow::Open(display, &headless);
  std::cerr << "handtrack: " << (window ? "overlay window open (q or Esc stops)" : "headless: " + headless) << "\n";
  capture.Start();

  HandKinematics hand(tracker.model());
  LiveRun run;
  int64_t waiting_since = NowNs(), last_report = NowNs(), last_flush = NowNs();
  bool paused = false, window_closed = false;
  std::string error;
  while (stop_signal == 0 && (o.frames == 0 || run.frames < static_cast<uint64_t>(o.frames))) {
    for (const std::string& e : capture.TakeEvents()) std::cerr << "handtrack: " << e << "\n";
    if (NowNs() - last_flush > 500'000'000) {  // twice a second: at most the last second is lost
      poses.Flush();
      last_flush = NowNs();
    }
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
    ++run.frames;
    ++run.winners[r.winner];
    if (std::find(set.frame.rgb_present.begin(), set.frame.rgb_present.end(), false) != set.frame.rgb_present.end()) {
      ++run.frames_on_subset;
    }
    run.track_ms.Add((t1 - t0) * 1e-6);
    run.latency_ms.Add((t1 - set.newest_host_ns) * 1e-6);
    const PoseRecord row = MakePoseRecord(set.frame.index, r.pose, r.winner, &hand);
    poses.Append(row);
    if (!o.stream.empty()) std::cout << StreamLine(row, (set.newest_host_ns - run.first_ns) * 1e-9) << std::endl;
    if (window && !window->Show(OverlayImage(set.frame, rig, hand))) {
      window_closed = true;
      break;
    }
    if (t1 - last_report > 1'000'000'000) {
      std::cerr << std::fixed << std::setprecision(1) << "handtrack: live: " << run.frames << " sets, " << run.fps()
                << " fps, latency " << run.latency_ms.last() << " ms, winner " << r.winner << "\n";
      last_report = t1;
    }
  }
  const std::string stopped_by = stop_signal == SIGINT    ? "SIGINT"
                                 : stop_signal == SIGTERM ? "SIGTERM"
                                 : window_closed          ? "window"
                                 : !error.empty()         ? "error"
                                                          : "frames";
  poses.Close();
  const CaptureStats stats = capture.stats();
  capture.Stop();
  for (const std::string& e : capture.TakeEvents()) std::cerr << "handtrack: " << e << "\n";
  const bool had_window = window != nullptr;
  window.reset();
  if (!o.stats.empty()) WriteLiveStats(o.stats, run, stats, tracker, had_window, stopped_by);
  std::ostream& summary = o.stream.empty() ? std::cout : std::cerr;
  summary << std::fixed << std::setprecision(1) << "tracked " << run.frames << " live frame sets with --method "
          << tracker.method() << " on " << tracker.device_name() << ": " << run.fps()
          << " fps, camera-to-pose latency " << run.latency_ms.mean() << " ms mean (p95 "
          << run.latency_ms.Percentile(0.95) << " ms); " << stats.sets_superseded << " sets skipped for newer ones, "
          << run.frames_on_subset << " tracked without some RGB camera; stopped by " << stopped_by << "; wrote "
          << o.out << "\n"
          << FormatCaptureStats(stats);
  const std::string lost = LostCameras(stats, rig);
  if (!lost.empty()) std::cerr << "handtrack: cameras lost during the session: " << lost << "\n";
  for (const std::string& c : capture.left_closing()) {
    std::cerr << "handtrack: " << c << " had not let go within " << options.stop_timeout_s
              << " s of the stop; not waited for\n";
  }
  if (!error.empty()) throw Error("track --live stopped after " + std::to_string(run.frames) + " sets: " + error);
  return 0;
}

}  // namespace handtrack::app
