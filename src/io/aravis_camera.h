#pragma once

#include <atomic>
#include <functional>
#include <mutex>
#include <string>

#include "io/frame_source.h"
#include "rig/camera.h"

// One live camera through Aravis (GigE Vision or USB3 Vision), set up from the rig camera's
// `source:` block (rig/camera_source.h). See ../shared/notes/aravis.md for the library's quirks
// this class works around.
typedef struct _ArvCamera ArvCamera;
typedef struct _ArvStream ArvStream;
typedef struct _ArvBuffer ArvBuffer;

namespace handtrack {

class AravisCamera {
 public:
  using FrameCallback = std::function<void(CapturedFrame)>;

  // `camera`: the rig camera (its size, kind and source); `rig_index`: its index in the rig.
  // `on_frame` runs in the stream thread for every complete image: keep it short.
  AravisCamera(const Camera& camera, int rig_index, FrameCallback on_frame);
  ~AravisCamera();
  AravisCamera(const AravisCamera&) = delete;
  AravisCamera& operator=(const AravisCamera&) = delete;

  // Opens and configures the camera. Throws handtrack::Error naming the camera and its source
  // when it does not answer, or cannot give the pixel format, region, frame rate or trigger.
  void Open();
  // Creates the stream, queues buffers and starts acquisition.
  void Start();
  // Stops acquisition and releases the stream and the camera (safe to call twice). May block for
  // seconds on a camera that stopped answering; counters() stays safe to call meanwhile.
  void Close();
  // Sends TriggerSoftware (TriggerMode::kSoftware).
  void SoftwareTrigger();

  const std::string& name() const { return camera_.name; }
  // "'rgb0' (127.0.0.2)": how messages name this camera.
  std::string Label() const;
  bool control_lost() const { return control_lost_.load(); }
  int64_t last_frame_host_ns() const { return last_frame_ns_.load(); }
  // Millimetres per depth unit: the camera's scale feature when the rig names one, else the
  // rig's depth_unit_mm.
  double depth_unit_mm() const { return depth_unit_mm_; }
  // frames, failed, failed_by_status, underruns, resent and missing packets (the synchroniser adds
  // the rest). Safe to call from any thread, also while another thread closes the camera.
  CameraCounters counters() const;
  // Whether the open stream asks for resends (PacketResend::kAuto resolved against the camera).
  bool packet_resend() const { return packet_resend_; }
  // Aravis's own stream statistics (completed, failures, underruns), for --stats.
  std::string StreamStatistics() const;

 private:
  static void OnStreamEvent(void* self, int type, ArvBuffer* buffer);
  static void OnControlLost(void* device, void* self);
  void HandleBuffer(ArvBuffer* buffer);
  void Configure();

  Camera camera_;
  int rig_index_;
  FrameCallback on_frame_;
  ArvCamera* arv_camera_ = nullptr;
  ArvStream* stream_ = nullptr;
  std::string pixel_format_;
  double depth_unit_mm_ = 1.0;
  std::atomic<bool> control_lost_{false};
  std::atomic<int64_t> last_frame_ns_{0};
  bool packet_resend_ = false;
  mutable std::mutex counters_mutex_;  // counters_, the closed streams' totals and stats_stream_
  CameraCounters counters_;
  ArvStream* stats_stream_ = nullptr;  // stream_ while its statistics may be read
  uint64_t underruns_closed_ = 0;  // totals of streams already closed (reconnects)
  uint64_t resent_closed_ = 0;
  uint64_t missing_closed_ = 0;
};

// The pixel format a camera of `kind` delivers when the rig does not say (RGB8 / Mono16), and
// whether handtrack can turn `format` into its images (RGB8, BGR8, Mono8 for rgb; Mono16,
// Coord3D_C16 for depth).
std::string DefaultPixelFormat(CameraKind kind);
bool SupportedPixelFormat(CameraKind kind, const std::string& format);

}  // namespace handtrack
