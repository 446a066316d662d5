#pragma once

// `handtrack track --live --rig RIG.yaml`: the tracker on a live rig (io/rig_capture.h): each
// newest complete FrameSet through the same MethodTracker as offline `track`, with an overlay
// window where a display exists (app/live_window.h). RunLiveTrack is declared in app/track.h.
#include <CLI/CLI.hpp>
#include <string>

#include "app/capture_flags.h"

namespace handtrack::app {

struct LiveTrackFlags {
  bool enabled = false;       // --live
  std::string rig;            // --rig: cameras with `source:` blocks
  std::string init_pose;      // --init-pose: a pose.csv (frame + 26 parameters); its first row.
                              // Empty: the first pose comes from depth (as --init rest)
  std::string backgrounds;    // --backgrounds: a directory with background/<camera>.png
  std::string display = "auto";  // --display: auto | off (app/live_window.h)
  double timeout_s = 5.0;     // --live-timeout: give up after this long without a set
  CaptureFlags capture;
};

void AddLiveTrackFlags(CLI::App* cmd, LiveTrackFlags* flags);

}  // namespace handtrack::app
