#pragma once

#include <atomic>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "io/aravis_camera.h"
#include "io/frame_source.h"
#include "io/synchroniser.h"

namespace handtrack {

struct RigCaptureOptions {
  // Grouping and delivery. frame_period_s <= 0: from the cameras' frame_rate in the rig (the
  // largest), else 1/30 s.
  SyncOptions sync;
  // A lost camera is reopened this often (s); <= 0: never.
  double reconnect_interval_s = 1.0;
  // How often the monitor looks for lost cameras (s).
  double monitor_interval_s = 0.05;
  // Stop waits this long (s) for the cameras to close, all at once. A lost GigE Vision camera can
  // take Aravis many seconds to let go (it polls the dead device); such a camera is left closing
  // on its own thread, and Stop returns in time and names it.
  double stop_timeout_s = 1.0;
};

// A live rig: one AravisCamera per rig camera, their images grouped by the Synchroniser. A
// monitor thread reports a camera whose control channel is lost or that sends nothing for its
// frame_timeout_s, takes it out of the sets (tracking goes on with the others), and tries to
// reopen it every reconnect_interval_s. Software-triggered rigs are triggered by it too.
//
// No call here waits on a camera for longer than its options say: reopening a lost camera runs on
// a thread of its own (Aravis may block on it for seconds), and Stop closes every camera at once
// and waits at most stop_timeout_s.
class RigCapture : public FrameSetSource {
 public:
  RigCapture(Rig rig, const RigCaptureOptions& options);
  ~RigCapture() override;

  const Rig& rig() const override { return rig_; }
  void Start() override;
  bool Next(LiveFrameSet* out, double timeout_s) override;
  std::vector<std::string> TakeEvents() override;
  CaptureStats stats() const override;
  void Stop() override;
  bool finished() const override { return false; }
  // Number of cameras that are streaming now.
  int active_cameras() const;
  // After Stop: the cameras that had not closed within stop_timeout_s, as their labels. The
  // counters (stats()) stay readable after Stop.
  const std::vector<std::string>& left_closing() const { return left_closing_; }

 private:
  // One rig camera and whoever is operating it. Shared with the threads that reopen or close it,
  // so that a thread Aravis keeps busy past Stop never outlives what it touches.
  struct Slot {
    std::shared_ptr<AravisCamera> camera;
    std::mutex operating;                  // held by the thread that opens, starts or closes it
    std::atomic<bool> reopening{false};    // a reopen attempt is running on its own thread
    std::atomic<bool> reopened{false};     // that attempt succeeded; the monitor takes it up
    std::atomic<bool> stopping{false};     // Stop has begun: a reopen closes instead of starting
  };

  void Monitor();
  void Event(const std::string& line);
  void Reopen(size_t i);
  double SecondsSinceStart(int64_t now_ns) const;

  Rig rig_;
  RigCaptureOptions options_;
  std::shared_ptr<Synchroniser> sync_;
  std::vector<std::shared_ptr<Slot>> slots_;
  std::vector<bool> lost_;
  std::vector<int64_t> next_reconnect_ns_;
  std::vector<uint64_t> lost_count_, reconnect_count_;
  std::vector<std::vector<double>> lost_at_s_;
  mutable std::mutex mutex_;  // events_, lost_, the counts and lost_at_s_
  std::vector<std::string> events_;
  std::vector<std::string> left_closing_;
  std::thread monitor_;
  std::atomic<bool> running_{false};
  bool stopped_ = false;
  bool software_trigger_ = false;
  double period_s_ = 1.0 / 30.0;
  int64_t start_ns_ = 0;
};

}  // namespace handtrack
