#pragma once

#include <cstdint>
#include <optional>
#include <string>

namespace handtrack::app {

// What `handtrack synth` renders; the flags of the command, also used by `handtrack demo`.
struct SynthOptions {
  std::string motion;
  // At least 1; unset: 150 for a procedural motion, the whole trajectory for a replay.
  std::optional<int> frames;
  uint64_t seed = 1;
  double fps = 25.0;
  int cameras = 0;  // 0: every RGB camera of the rig
  double hand_scale = 1.0;
  int64_t hand_shape = -1;    // >= 0: vary finger lengths and palm width by this seed (synth/hand_shape.h)
  double rgb_noise = -1.0;    // < 0: the renderer's default
  double depth_noise = -1.0;  // < 0: the renderer's default
  bool no_noise = false;
  int motion_blur = 1;
  bool no_forearm = false;
  bool force = false;
  std::string out;
  std::string model;
  std::string rig;
};

// Renders the sequence into o.out (the dataset layout of docs/design.md). Returns the exit status;
// throws handtrack::Error on bad input before anything is written, and on a failed write an Error
// that says how many frames were written (the directory then has no frames.csv: incomplete).
int RunSynth(const SynthOptions& o);

}  // namespace handtrack::app
