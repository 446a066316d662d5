#pragma once

#include <cstdint>
#include <map>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "io/dataset.h"
#include "rig/rig.h"

// Frame sources: where FrameSets come from when the tracker or the recorder runs. A live rig
// (io/rig_capture.h: Aravis cameras + the synchroniser) and a dataset directory
// (io/dataset_source.h) sit behind one interface, so `track --live` and `track DIR` run the same
// per-frame code.
namespace handtrack {

// One camera's image as it arrived, before synchronisation.
struct CapturedFrame {
  int camera = -1;                  // rig index
  cv::Mat image;                    // CV_8UC3 (BGR) for rgb cameras, CV_16UC1 for the depth camera
  int64_t device_timestamp_ns = 0;  // the camera's clock
  int64_t host_timestamp_ns = 0;    // arrival on the host, std::chrono::steady_clock
  uint64_t frame_id = 0;            // the camera's counter (wraps: never used for ordering)
  int64_t sync_timestamp_ns = 0;    // set by the synchroniser: the clock it groups by
};

// Per-camera counters (`--stats`). Images that are not passed on are always counted here.
struct CameraCounters {
  uint64_t frames = 0;    // complete images received
  uint64_t failed = 0;    // buffers that came back incomplete (lost packets, timeouts, ...)
  uint64_t underruns = 0; // images Aravis had no free buffer for (arv_stream_get_statistics)
  std::map<std::string, uint64_t> failed_by_status;  // the same, by Aravis buffer status
  uint64_t dropped = 0;   // complete images that never became part of a delivered set
  uint64_t late = 0;      // images older than the last delivered set
  uint64_t warmup = 0;    // images before the first complete set (cameras starting one by one)
  uint64_t lost = 0;      // disconnections (control lost, or no frame for frame_timeout_s)
  std::vector<double> lost_at_s;  // when each of the first kMaxLossTimes losses happened (s after Start)
  uint64_t reconnects = 0;
  uint64_t resent_packets = 0;   // GigE Vision packets the camera resent on request
  uint64_t missing_packets = 0;  // GigE Vision packets that never arrived (resend asked or not)
  static constexpr size_t kMaxLossTimes = 16;
  bool active = true;     // false while lost
};

// Counters of the whole rig.
struct CaptureStats {
  std::vector<std::string> names;       // rig camera names, rig order
  std::vector<CameraCounters> cameras;  // rig order
  uint64_t sets = 0;             // complete sets formed
  uint64_t sets_delivered = 0;   // handed to the consumer
  uint64_t sets_superseded = 0;  // newest-set delivery: replaced by a newer set before being taken
  uint64_t sets_overflow = 0;    // every-set delivery: refused because the queue was full
  uint64_t sets_incomplete = 0;  // time slots some cameras delivered and others did not
  uint64_t sets_partial = 0;     // sets formed without some active RGB camera's image
                                 // (SyncOptions::partial_sets): tracked on the cameras that delivered
};

// One synchronised frame set.
struct LiveFrameSet {
  FrameSet frame;                  // index: the set's sequence number from 0; timestamps in s
  std::vector<bool> present;       // per rig camera: false for a lost camera or a missing image
  bool partial = false;            // some active RGB camera's image is missing (lost packets)
  int64_t newest_host_ns = 0;      // steady_clock arrival of the set's last image (latency origin)
};

// What the tracker and the recorder read from.
class FrameSetSource {
 public:
  virtual ~FrameSetSource() = default;
  virtual const Rig& rig() const = 0;
  // Opens and starts every camera. Throws handtrack::Error naming a camera that is absent or
  // cannot give the asked format, size or rate.
  virtual void Start() = 0;
  // The next set (the newest complete one for a live rig), waiting at most `timeout_s`. False on
  // timeout or at the end of a dataset.
  virtual bool Next(LiveFrameSet* out, double timeout_s) = 0;
  // Faults and recoveries since the last call, one line each, naming the camera.
  virtual std::vector<std::string> TakeEvents() = 0;
  virtual CaptureStats stats() const = 0;
  virtual void Stop() = 0;
  // True when nothing more will come (a dataset's end).
  virtual bool finished() const = 0;
};

// The counters as one JSON-ready summary line per camera, e.g. for `--stats` printing.
std::string FormatCaptureStats(const CaptureStats& stats);

}  // namespace handtrack
