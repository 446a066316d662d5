#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "handtrack/pose.h"
#include "model/hand_model.h"

namespace handtrack {

// The seven motion families of the Dexter 1 dataset (Sridhar, Oulasvirta, Theobalt, ICCV 2013,
// Section 6), generated procedurally for synthetic sequences:
//   kAbdAdd       abduction-adduction of all fingers (Dexter 1's "adbadd")
//   kFingerCount  counting 1..5 by extending the fingers one by one from a fist, and back
//   kFingerWave   waves of flexion travelling across the fingers
//   kFlexEx1      flexion-extension of all fingers together
//   kPinch        the thumb tip touching each fingertip in turn
//   kRandom       smooth random motion over the joint ranges
//   kTigerGrasp   the "tiger claw": MCP joints extended, PIP/DIP flexing, opening and closing
// and one more for fitting a person's hand model (`handtrack fit-model`, the paper's Section 4.1
// customises the model from a few static poses):
//   kCalibration  four static poses, each held still for a quarter of the frames after a smooth
//                 transition: open hand, fingers spread, a fist, a thumb-index pinch; the palm
//                 toward the depth camera at the workspace centre, so that every joint shows
enum class MotionKind { kAbdAdd, kFingerCount, kFingerWave, kFlexEx1, kPinch, kRandom, kTigerGrasp, kCalibration };

// "abdadd" | "fingercount" | "fingerwave" | "flexex1" | "pinch" | "random" | "tigergrasp" |
// "calibration".
// Throws handtrack::Error "--motion: unknown motion 'x' (expected ...)" on anything else.
MotionKind ParseMotion(const std::string& name);
// The name ParseMotion accepts for `kind`.
std::string MotionName(MotionKind kind);

// How a motion is timed and placed. As in Dexter 1 ("roughly the first 250 frames are slow"), the
// first `slow_fraction` of the frames move slowly and the rest `fast_speedup` times faster; the
// speed changes smoothly over `speed_ramp_frames` so that the motion stays C1.
struct MotionOptions {
  int frames = 150;                  // number of poses generated (> 0)
  double fps = 25;                   // frame rate the periods below are measured against (> 0)
  uint64_t seed = 1;                 // same seed, same motion; the global path and (random) joints
  double slow_fraction = 0.5;        // share of the frames in the slow part, [0, 1]
  double fast_speedup = 3.0;         // angular speed of the fast part / the slow part (>= 1)
  double speed_ramp_frames = 10;     // frames over which the speed changes (smoothstep)
  double slow_cycle_s = 2.4;         // period of one articulation cycle in the slow part, s
  double global_cycle_s = 6.0;       // period of the global (wrist) motion in the slow part, s
  double translation_amplitude_mm = 45;  // palm-centre excursion, x and y (z: 2/3 of it)
  double rotation_amplitude_rad = 0.35;  // wrist rotation excursion about each axis (~20 deg)
};

// Generates options.frames poses of the family `kind` for `model`. Every pose lies inside the
// model's joint limits, the palm centre stays inside the default rig's workspace box
// (x, y in [-100, 100] mm, z in [300, 450] mm) with the palm roughly toward the depth camera, and
// the motion is deterministic for a given seed. Throws handtrack::Error on invalid options.
std::vector<Pose> GenerateMotion(MotionKind kind, const HandModel& model, const MotionOptions& options);

}  // namespace handtrack
