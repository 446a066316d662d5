#pragma once

#include <condition_variable>
#include <deque>
#include <mutex>
#include <string>
#include <vector>

#include "io/frame_source.h"
#include "rig/rig.h"

namespace handtrack {

// How the synchroniser groups images into sets and hands them on.
struct SyncOptions {
  // The cameras' frame period (s). Images belong to one set when their timestamps lie within
  // `tolerance` of each other.
  double frame_period_s = 1.0 / 30.0;
  // The largest spread (max - min) of timestamps inside one set, as a fraction of the frame
  // period. Half a period keeps neighbouring frames apart whatever the phase.
  double tolerance_fraction = 0.5;
  enum class Delivery {
    kNewest,  // the tracker: only the newest complete set; an untaken older one is superseded
    kEvery,   // the recorder: every set, in order, up to `queue_capacity` waiting
  };
  Delivery delivery = Delivery::kNewest;
  int queue_capacity = 8;  // kEvery: sets waiting for the consumer; more are refused, counted
  int history = 4;         // images per camera kept while waiting for the others' images
  enum class Clock {
    // The cameras' own clocks as they are: only for cameras on one clock (PTP, or fakes served
    // by one process). Exact.
    kDevice,
    // Host arrival time: always comparable, but scheduling delays on a loaded host move it.
    kHost,
    // Each camera's clock mapped onto the host's: device time + the smallest host - device
    // difference seen so far (the least-delayed image), allowed to creep up by `drift_ns_per_frame`
    // so that a drifting camera clock is followed. Immune to delayed arrivals, works for cameras
    // on independent clocks. The default.
    kDeviceToHost,
  };
  Clock clock = Clock::kDeviceToHost;
  int64_t drift_ns_per_frame = 2000;
  // Sets without some RGB camera's image. When an image of a depth frame's slot never comes from
  // an active RGB camera (its packets were lost), the depth image and the RGB images that did come
  // form a set once any camera's image `partial_wait_fraction` frame periods newer than the depth
  // image arrives (the next slot's: its own slot is over), flagged partial. The tracker takes any subset of the
  // RGB cameras beside the depth camera; the recorder keeps complete sets only (false).
  bool partial_sets = false;
  double partial_wait_fraction = 0.75;
};

// "device", "host", "mapped" -> Clock; throws handtrack::Error naming `flag` otherwise.
SyncOptions::Clock ParseSyncClock(const std::string& text, const std::string& flag);

// Groups one image per active camera into a LiveFrameSet (issue "synchroniser"). Push is called
// from the cameras' stream threads, Pop from the consumer. Thread-safe.
class Synchroniser {
 public:
  Synchroniser(const Rig& rig, const SyncOptions& options);

  // An image of camera `frame.camera`. Forms and delivers a set as soon as every active camera
  // has an image within the tolerance of this one.
  void Push(CapturedFrame frame);
  // A lost camera is not waited for (its entries in a set are absent); a reconnected one again.
  void SetCameraActive(int camera, bool active);
  // Waits up to `timeout_s` for a set. False on timeout or after Close.
  bool Pop(LiveFrameSet* out, double timeout_s);
  // Wakes Pop for good.
  void Close();
  // The synchroniser's share of the counters (dropped, late, warmup per camera; set counts).
  CaptureStats stats() const;

 private:
  int64_t Stamp(const CapturedFrame& f) const { return f.sync_timestamp_ns; }
  int64_t SyncTimestamp(const CapturedFrame& f);
  bool TryFormSet(int anchor_camera, LiveFrameSet* out);
  bool TryFormPartialSet(int64_t newest, LiveFrameSet* out);
  void TakeSet(const std::vector<int>& chosen, int64_t lo, LiveFrameSet* out);
  void Deliver(LiveFrameSet set);

  const Rig& rig_;
  SyncOptions options_;
  int64_t tolerance_ns_ = 0;
  mutable std::mutex mutex_;
  std::condition_variable ready_;
  std::vector<std::deque<CapturedFrame>> pending_;  // per camera, oldest first
  std::vector<bool> active_;
  std::vector<int64_t> offset_ns_;  // kDeviceToHost: per camera
  std::vector<bool> has_offset_;
  std::deque<LiveFrameSet> out_;
  CaptureStats stats_;
  bool any_set_ = false;     // a set has been formed (before: evictions are warm-up)
  int64_t last_set_ns_ = 0;  // the earliest timestamp of the last set formed
  // The last set's cameras without an image, and its depth image's time: such a camera's image
  // of that slot arriving later is late.
  std::vector<bool> last_set_absent_;
  int64_t last_set_anchor_ns_ = 0;
  int next_index_ = 0;
  bool closed_ = false;
};

}  // namespace handtrack
