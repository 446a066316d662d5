// handtrack record: captures a live rig (rig.yaml with `source:` blocks) into the dataset layout
// of docs/design.md. Images go through a bounded queue to a writer thread; every set that does not
// make it to disk is counted and reported, never silently missing.
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <csignal>
#include <deque>
#include <fstream>
#include <iostream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>

#include "app/capture_flags.h"
#include "app/commands.h"
#include "handtrack/error.h"
#include "io/dataset.h"
#include "io/rig_capture.h"

namespace handtrack::app {
namespace {

std::atomic<int> stop_signal{0};
void RequestStop(int signal) { stop_signal = signal; }

struct RecordOptions {
  std::string rig;
  std::string out;
  int frames = 0;  // 0: until SIGINT
  bool force = false;
  int queue = 32;
  double timeout_s = 5.0;
  std::string stats;
  CaptureFlags capture;
};

// The writer thread and its bounded queue.
class FrameWriter {
 public:
  FrameWriter(DatasetWriter* writer, int capacity) : writer_(writer), capacity_(capacity) {
    thread_ = std::thread([this] { Loop(); });
  }
  ~FrameWriter() {
    try {
      Finish();
    } catch (const Error&) {
      // already reported by the caller's own Finish(), or unwinding from another error
    }
  }
  // False (and the set is not taken) when the queue is full.
  bool Offer(LiveFrameSet set) {
    {
      std::lock_guard lock(mutex_);
      if (static_cast<int>(queue_.size()) >= capacity_) return false;
      queue_.push_back(std::move(set));
    }
    ready_.notify_one();
    return true;
  }
  // Writes what is queued and joins the thread; rethrows the writer's error.
  void Finish() {
    {
      std::lock_guard lock(mutex_);
      done_ = true;
    }
    ready_.notify_one();
    if (thread_.joinable()) thread_.join();
    if (!error_.empty()) {
      const std::string e = error_;
      error_.clear();
      throw Error(e);
    }
  }
  int written() const { return written_.load(); }

 private:
  void Loop() {
    while (true) {
      LiveFrameSet set;
      {
        std::unique_lock lock(mutex_);
        ready_.wait(lock, [this] { return done_ || !queue_.empty(); });
        if (queue_.empty()) return;
        set = std::move(queue_.front());
        queue_.pop_front();
      }
      if (!error_.empty()) continue;  // after a failure, nothing more is written
      try {
        writer_->WriteFrame(set.frame.index, set.frame.rgb, set.frame.depth, set.frame.timestamps);
        ++written_;
      } catch (const Error& e) {
        error_ = e.what();
      }
    }
  }
  DatasetWriter* writer_;
  int capacity_;
  std::mutex mutex_;
  std::condition_variable ready_;
  std::deque<LiveFrameSet> queue_;
  bool done_ = false;
  std::string error_;
  std::atomic<int> written_{0};
  std::thread thread_;
};

void WriteStatsJson(const std::string& path, const CaptureStats& s, int written, uint64_t refused) {
  nlohmann::json j;
  j["frames_written"] = written;
  j["sets_refused_by_writer"] = refused;
  j["sets"] = s.sets;
  j["sets_superseded"] = s.sets_superseded;
  j["sets_overflow"] = s.sets_overflow;
  j["sets_incomplete"] = s.sets_incomplete;
  j["sets_partial"] = s.sets_partial;
  for (size_t i = 0; i < s.cameras.size(); ++i) {
    const CameraCounters& c = s.cameras[i];
    j["cameras"][s.names[i]] = {{"frames", c.frames}, {"failed", c.failed}, {"failed_by_status", c.failed_by_status}, {"underruns", c.underruns},
                                {"dropped", c.dropped}, {"late", c.late}, {"before_first_set", c.warmup},
                                {"lost", c.lost}, {"lost_at_s", c.lost_at_s}, {"reconnects", c.reconnects},
                                {"resent_packets", c.resent_packets}, {"missing_packets", c.missing_packets}};
  }
  std::ofstream out(path);
  out << j.dump(2) << "\n";
  if (!out) throw Error(path + ": cannot write the stats");
}

int RunRecord(const RecordOptions& o) {
  if (o.frames < 0) throw Error("--frames: must be >= 0");
  if (o.queue < 1) throw Error("--queue: must be >= 1");
  if (!(o.timeout_s > 0.0)) throw Error("--timeout: must be positive (seconds)");
  std::signal(SIGINT, RequestStop);
  std::signal(SIGTERM, RequestStop);
  RigCaptureOptions options = o.capture.ToOptions();
  options.sync.delivery = SyncOptions::Delivery::kEvery;
  options.reconnect_interval_s = 0.0;  // a recording stops at a lost camera (below)
  RigCapture capture(LoadRig(o.rig), options);
  capture.Start();
  DatasetWriter writer;
  writer.Open(o.out, capture.rig(), nullptr, o.force);
  uint64_t refused = 0;
  int offered = 0;
  std::string fault;
  auto last_set = std::chrono::steady_clock::now();
  {
    FrameWriter thread(&writer, o.queue);
    while (stop_signal == 0 && (o.frames == 0 || offered < o.frames)) {
      for (const std::string& e : capture.TakeEvents()) {
        std::cerr << "handtrack: " << e << "\n";
        if (fault.empty() && e.find(" lost") != std::string::npos) fault = e;
      }
      if (!fault.empty()) break;
      LiveFrameSet set;
      if (!capture.Next(&set, 0.1)) {
        if (std::chrono::steady_clock::now() - last_set > std::chrono::duration<double>(o.timeout_s)) {
          fault = "no complete frame set for " + std::to_string(o.timeout_s) + " s";
          break;
        }
        continue;
      }
      last_set = std::chrono::steady_clock::now();
      if (thread.Offer(std::move(set))) {
        ++offered;
      } else {
        ++refused;  // the disk is slower than the cameras: counted, reported below
      }
    }
    thread.Finish();
    const int written = thread.written();
    const CaptureStats stats = capture.stats();
    capture.Stop();
    for (const std::string& e : capture.TakeEvents()) std::cerr << "handtrack: " << e << "\n";
    for (const std::string& c : capture.left_closing()) {
      std::cerr << "handtrack: " << c << " had not let go within " << options.stop_timeout_s
                << " s of the stop; not waited for\n";
    }
    writer.Finish();
    if (!o.stats.empty()) WriteStatsJson(o.stats, stats, written, refused);
    uint64_t lost = refused + stats.sets_overflow + stats.sets_incomplete;
    for (const CameraCounters& c : stats.cameras) lost += c.failed + c.underruns;
    std::cout << "recorded " << written << " frames to " << o.out
              << (stop_signal == SIGINT ? " (stopped by SIGINT)" : stop_signal == SIGTERM ? " (stopped by SIGTERM)" : "")
              << "\n" << FormatCaptureStats(stats);
    if (refused > 0) std::cout << "  writer: " << refused << " sets refused (queue of " << o.queue << " full)\n";
    if (lost > 0) {
      std::cerr << "handtrack: warning: " << lost << " frame sets or images were lost during the recording "
                << "(counted above; frames.csv lists exactly the frames written)\n";
    }
    if (!fault.empty()) {
      throw Error("recording stopped after " + std::to_string(written) + " frames: " + fault + "; " + o.out +
                  " holds the frames written before");
    }
  }
  return 0;
}

}  // namespace

void AddRecordCommand(CLI::App& app, Run* run) {
  auto o = std::make_shared<RecordOptions>();
  CLI::App* cmd = app.add_subcommand(
      "record", "Record a live rig (cameras opened from the `source:` blocks of RIG.yaml) into the dataset "
                "layout, losslessly: a writer thread with a bounded queue; every lost set or image is counted "
                "and reported; a camera lost mid-way stops the recording with an error naming it");
  cmd->add_option("--rig", o->rig, "Rig file whose cameras have `source:` blocks (e.g. from serve-fake)")->required();
  cmd->add_option("--out", o->out, "Dataset directory to write")->required();
  cmd->add_option("--frames", o->frames,
                  "Stop after N frame sets (default 0: until SIGINT/SIGTERM, which stop within 2 s, exit 0)");
  cmd->add_flag("--force", o->force, "Replace the dataset entries of an existing directory");
  cmd->add_option("--queue", o->queue, "Frame sets the writer may have waiting")->capture_default_str();
  cmd->add_option("--timeout", o->timeout_s, "Give up when no complete set comes for this long (s, > 0)")
      ->capture_default_str();
  cmd->add_option("--stats", o->stats, "Write the per-camera counters as JSON");
  AddCaptureFlags(cmd, &o->capture);
  cmd->callback([run, o] { *run = [o] { return RunRecord(*o); }; });
}

}  // namespace handtrack::app
