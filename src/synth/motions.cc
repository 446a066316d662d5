// Procedural hand motions after the seven Dexter 1 families (Sridhar, Oulasvirta, Theobalt,
// ICCV 2013, Section 6). A motion is built in three layers:
//   1. a clock: "slow seconds" elapsed at each frame. It runs at speed 1 in the slow first part
//      and `fast_speedup` in the fast second part, with a smoothstep ramp between, so every angle
//      driven by it stays C1 and moves 2-4x faster in the second half (as in Dexter 1);
//   2. the family's articulation: the 20 joint angles as a function of the clock;
//   3. a global path: a smooth Lissajous-like wander of the palm centre inside the workspace box
//      and wrist rotations of about +-20 degrees around "palm toward the depth camera, fingers up",
//      with per-seed phases.
// Every pose is clamped into the model's joint limits at the end. The calibration sequence (for
// fit-model) replaces layers 1 and 3: four held poses at one place.

#include "synth/motions.h"

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <optional>
#include <random>
#include <sstream>

#include "handtrack/error.h"
#include "model/joint_limits.h"
#include "model/kinematics.h"

namespace handtrack {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180.0;

struct NamedMotion {
  const char* name;
  MotionKind kind;
};
constexpr std::array<NamedMotion, 8> kMotions = {{
    {"abdadd", MotionKind::kAbdAdd},
    {"fingercount", MotionKind::kFingerCount},
    {"fingerwave", MotionKind::kFingerWave},
    {"flexex1", MotionKind::kFlexEx1},
    {"pinch", MotionKind::kPinch},
    {"random", MotionKind::kRandom},
    {"tigergrasp", MotionKind::kTigerGrasp},
    {"calibration", MotionKind::kCalibration},
}};

// The long fingers in order index..little; their first parameter.
constexpr std::array<Finger, 4> kLongFingers = {Finger::kIndex, Finger::kMiddle, Finger::kRing,
                                                Finger::kLittle};

// Hermite smoothstep on [0, 1] (C1 at both ends), clamped outside.
double SmoothStep(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * (3.0 - 2.0 * x);
}

// 0 at whole cycles, 1 at half cycles, C-infinity: the flexion profile of the cyclic families.
double Raised(double cycles) { return 0.5 - 0.5 * std::cos(2.0 * kPi * cycles); }

// Uniform [0, 1) from the raw 64-bit generator output: unlike std::uniform_real_distribution,
// identical on every standard library, so a seed means the same motion everywhere.
double Uniform(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

// Layer 1: slow seconds elapsed at each frame. speed(i) = 1 in the slow part, fast_speedup in the
// fast one, blended by a smoothstep over speed_ramp_frames around the split; integrated by the
// midpoint rule so that the per-frame advance is exactly speed / fps.
std::vector<double> SlowClock(const MotionOptions& options) {
  const double split = options.slow_fraction * options.frames;
  const double ramp = std::max(options.speed_ramp_frames, 1e-9);
  std::vector<double> clock(options.frames, 0.0);
  for (int i = 1; i < options.frames; ++i) {
    const double mid = i - 0.5;
    const double speed =
        1.0 + (options.fast_speedup - 1.0) * SmoothStep((mid - split) / ramp + 0.5);
    clock[i] = clock[i - 1] + speed / options.fps;
  }
  return clock;
}

void SetFinger(Pose* pose, Finger f, double base_flex, double base_abd, double mid_flex,
               double distal_flex) {
  const int p = FingerParam(f);
  (*pose)[p + 0] = base_flex;
  (*pose)[p + 1] = base_abd;
  (*pose)[p + 2] = mid_flex;
  (*pose)[p + 3] = distal_flex;
}

// A long finger flexed by `amount` in [0, 1] of a full grip, with the distal joint following the
// middle one as DIP = 2/3 PIP (Lin, Wu & Huang, HUMO 2000).
void FlexLongFinger(Pose* pose, Finger f, double amount, double mcp_full, double pip_full) {
  const double pip = amount * pip_full;
  SetFinger(pose, f, amount * mcp_full, 0.0, pip, 2.0 / 3.0 * pip);
}

// The thumb curled by `amount` in [0, 1] toward the palm.
void FlexThumb(Pose* pose, double amount) {
  SetFinger(pose, Finger::kThumb, amount * 35 * kDeg, amount * 20 * kDeg, amount * 40 * kDeg,
            amount * 45 * kDeg);
}

// Layer 2, one function per family: joint angles (the global six left zero) at `cycles`
// articulation cycles since the start.

// Abduction-adduction: every finger swings between a spread hand and fingers together; the thumb
// opens and closes with them. Positive abduction turns a finger toward the thumb (hand_model.h).
Pose AbdAdd(double cycles) {
  Pose pose = Pose::Zero();
  const double a = std::sin(2.0 * kPi * cycles);   // +1 spread, -1 together
  const std::array<double, 4> together = {-3, 0, 3, 8};   // cancels the model's rest splay
  const std::array<double, 4> spread = {15, 3, -12, -15};
  for (int i = 0; i < 4; ++i) {
    const double abd = (together[i] + 0.5 * (a + 1.0) * (spread[i] - together[i])) * kDeg;
    SetFinger(&pose, kLongFingers[i], 5 * kDeg, abd, 5 * kDeg, 3 * kDeg);
  }
  SetFinger(&pose, Finger::kThumb, 5 * kDeg, (10 + 20 * 0.5 * (a + 1.0)) * kDeg, 5 * kDeg, 5 * kDeg);
  return pose;
}

// Counting: from a fist, extend index, middle, ring, little, thumb one by one (a count of 0..5
// held at each integer), then fold them back. One step takes 3/4 of a cycle, most of it moving.
Pose FingerCount(double cycles) {
  const double steps = cycles / 0.75;
  const double triangle = std::fmod(steps, 10.0);
  const double v = triangle <= 5.0 ? triangle : 10.0 - triangle;   // 0..5..0
  // Staircase: hold at each integer, move between them with a smoothstep (C1 everywhere; the
  // kinks of the triangle fall inside the holds).
  const double whole = std::floor(v);
  const double count = whole + SmoothStep((v - whole - 0.15) / 0.7);
  Pose pose = Pose::Zero();
  for (int i = 0; i < 4; ++i) {
    const double extension = std::clamp(count - i, 0.0, 1.0);
    FlexLongFinger(&pose, kLongFingers[i], 1.0 - extension, 85 * kDeg, 100 * kDeg);
  }
  const double thumb_extension = std::clamp(count - 4.0, 0.0, 1.0);
  FlexThumb(&pose, 1.0 - thumb_extension);
  return pose;
}

// A wave of flexion running from the index to the little finger, the thumb leading it.
Pose FingerWave(double cycles) {
  Pose pose = Pose::Zero();
  for (int i = 0; i < 4; ++i) {
    FlexLongFinger(&pose, kLongFingers[i], Raised(cycles - 0.15 * i), 60 * kDeg, 80 * kDeg);
  }
  FlexThumb(&pose, 0.6 * Raised(cycles + 0.15));
  return pose;
}

// Flexion-extension of all fingers together, from a flat hand to a loose fist.
Pose FlexEx(double cycles) {
  Pose pose = Pose::Zero();
  const double w = Raised(cycles);
  for (Finger f : kLongFingers) FlexLongFinger(&pose, f, w, 80 * kDeg, 95 * kDeg);
  FlexThumb(&pose, w);
  return pose;
}

// Tiger claw: MCP joints stay (nearly) extended while PIP and DIP flex, opening and closing.
Pose TigerGrasp(double cycles) {
  Pose pose = Pose::Zero();
  const double w = Raised(cycles);
  for (Finger f : kLongFingers) {
    SetFinger(&pose, f, (-5 + 10 * w) * kDeg, 0.0, 100 * w * kDeg, 75 * w * kDeg);
  }
  SetFinger(&pose, Finger::kThumb, 15 * w * kDeg, 10 * kDeg, 30 * w * kDeg, 40 * w * kDeg);
  return pose;
}

// Smooth random motion: each joint angle is a normalised sum of three sinusoids with random
// frequencies (0.3-1.2 per cycle), amplitudes and phases, spanning 80% of its range around the
// middle of its limits.
class RandomArticulation {
 public:
  RandomArticulation(const HandModel& model, std::mt19937_64& rng) {
    for (int p = kNumGlobalParams; p < kNumParams; ++p) {
      Joint& joint = joints_[p - kNumGlobalParams];
      joint.middle = 0.5 * (model.limits[p].lower + model.limits[p].upper);
      joint.half_range = 0.4 * (model.limits[p].upper - model.limits[p].lower);
      for (Term& term : joint.terms) {
        term.frequency = 0.3 + 0.9 * Uniform(rng);
        term.amplitude = 0.5 + 0.5 * Uniform(rng);
        term.phase = 2.0 * kPi * Uniform(rng);
      }
    }
  }

  Pose operator()(double cycles) const {
    Pose pose = Pose::Zero();
    for (int p = kNumGlobalParams; p < kNumParams; ++p) {
      const Joint& joint = joints_[p - kNumGlobalParams];
      double sum = 0.0, norm = 0.0;
      for (const Term& term : joint.terms) {
        sum += term.amplitude * std::sin(2.0 * kPi * term.frequency * cycles + term.phase);
        norm += term.amplitude;
      }
      pose[p] = joint.middle + joint.half_range * sum / norm;
    }
    return pose;
  }

 private:
  struct Term {
    double frequency = 0, amplitude = 0, phase = 0;
  };
  struct Joint {
    double middle = 0, half_range = 0;
    std::array<Term, 3> terms{};
  };
  std::array<Joint, kNumParams - kNumGlobalParams> joints_{};
};

// Pinch key poses: for each long finger, the thumb and that finger posed so that their tips
// touch, solved by damped Gauss-Newton on the 8 joint angles involved:
//   min (|tip_thumb(Θ) - tip_f(Θ)| - d)² + λ |Θ - Θ_nominal|²,  Θ clamped into the limits each step,
// with the site Jacobians of HandKinematics. The tip sites are the centres of the fingertips'
// ends, so touching skins put them d = the sum of the two tip bones' distal skin radii apart
// (about 16 mm; Dexter 1's annotated real pinch never brings the thumb and index tips closer
// than 10 mm, 5 % of its frames closer than 15 mm). Sites at one point would be two fingertips
// inside each other, and which of two coincident tips is the thumb could not be told. The small
// λ only picks, among the many ways to touch, one near a natural pinch.
class PinchPoses {
 public:
  explicit PinchPoses(const HandModel& model) {
    open_ = Pose::Zero();
    for (Finger f : kLongFingers) FlexLongFinger(&open_, f, 0.1, 80 * kDeg, 90 * kDeg);
    open_ = ClampToLimits(model, open_);
    for (int i = 0; i < 4; ++i) pinch_[i] = Solve(model, kLongFingers[i]);
  }

  const Pose& open() const { return open_; }
  const Pose& pinch(int long_finger) const { return pinch_[long_finger]; }

 private:
  // (|tip_thumb - tip_f| - d)² + λ |Θ - Θ_nominal|² over the solved angles; updates `kin`.
  static double Cost(HandKinematics& kin, const std::vector<int>& params, const Pose& nominal,
                     const Pose& pose, int tip, double contact, double lambda) {
    kin.Update(pose);
    const auto sites = kin.Sites();
    const double gap = (sites[kThumbTip] - sites[tip]).norm() - contact;
    double prior = 0;
    for (int p : params) prior += (pose[p] - nominal[p]) * (pose[p] - nominal[p]);
    return gap * gap + lambda * prior;
  }

  static Pose Solve(const HandModel& model, Finger finger) {
    Pose nominal = Pose::Zero();
    // The farther from the thumb, the more the finger curls to meet it.
    const double curl = 0.45 + 0.1 * (static_cast<int>(finger) - 1);
    FlexLongFinger(&nominal, finger, curl, 70 * kDeg, 80 * kDeg);
    SetFinger(&nominal, Finger::kThumb, 35 * kDeg, 30 * kDeg, 20 * kDeg, 15 * kDeg);
    nominal = ClampToLimits(model, nominal);

    std::vector<int> params;
    for (int k = 0; k < kParamsPerFinger; ++k) params.push_back(FingerParam(Finger::kThumb) + k);
    for (int k = 0; k < kParamsPerFinger; ++k) params.push_back(FingerParam(finger) + k);
    const int n = static_cast<int>(params.size());
    const int tip = static_cast<int>(finger);
    const double contact = model.bones[model.tip_bone[0]].radius_distal +
                           model.bones[model.tip_bone[tip]].radius_distal;
    constexpr double kLambda = 1.0;   // mm² per rad²: weak, the touching dominates

    HandKinematics kin(model);
    Pose pose = nominal;
    double cost = Cost(kin, params, nominal, pose, tip, contact, kLambda);
    for (int iteration = 0; iteration < 100; ++iteration) {
      kin.Update(pose);
      const auto sites = kin.Sites();
      const auto jac = kin.SiteJacobians();
      const Eigen::Vector3d r = sites[kThumbTip] - sites[tip];
      const double gap = r.norm() - contact;                       // the residual, mm
      const Eigen::Vector3d along = r / std::max(r.norm(), 1e-9);  // d|r| / dr
      const PointJacobian dr = jac[kThumbTip] - jac[tip];
      Eigen::VectorXd j(n);
      for (int a = 0; a < n; ++a) j[a] = along.dot(dr.col(params[a]));
      Eigen::MatrixXd A = kLambda * Eigen::MatrixXd::Identity(n, n) + j * j.transpose();
      Eigen::VectorXd b(n);
      for (int a = 0; a < n; ++a) b[a] = j[a] * gap + kLambda * (pose[params[a]] - nominal[params[a]]);
      const Eigen::VectorXd step = A.ldlt().solve(-b);
      // The residual is not linear in Θ (the tips swing past each other): halve the step until
      // the cost goes down.
      bool moved = false;
      for (double scale = 1.0; scale > 1e-3 && !moved; scale *= 0.5) {
        Pose trial = pose;
        for (int a = 0; a < n; ++a) trial[params[a]] += scale * step[a];
        trial = ClampToLimits(model, trial);
        const double trial_cost = Cost(kin, params, nominal, trial, tip, contact, kLambda);
        if (trial_cost < cost) {
          pose = trial;
          cost = trial_cost;
          moved = true;
        }
      }
      if (!moved) break;
    }
    return pose;
  }

  Pose open_;
  std::array<Pose, 4> pinch_{};
};

// Pinch: one pinch per cycle, index, middle, ring, little in turn. Within a cycle the hand goes
// open -> pinch (first 35%), holds the pinch (30%), and opens again (35%).
Pose Pinch(const PinchPoses& poses, double cycles) {
  const double whole = std::floor(cycles);
  const double x = cycles - whole;
  const double blend = x < 0.5 ? SmoothStep(x / 0.35) : SmoothStep((1.0 - x) / 0.35);
  const int finger = static_cast<int>(std::fmod(whole, 4.0));
  return poses.open() + blend * (poses.pinch(finger) - poses.open());
}

// Layer 3: the global path. Palm centre and wrist rotation are sums of sinusoids with
// incommensurate frequencies and per-seed phases around a centre that keeps the whole hand in the
// depth camera's view (palm centre (0, 30, 375) mm, fingers up at y < 0).
class GlobalPath {
 public:
  GlobalPath(const MotionOptions& options, std::mt19937_64& rng) : options_(options) {
    for (double& phase : phases_) phase = 2.0 * kPi * Uniform(rng);
  }

  Eigen::Vector3d PalmCentre(double cycles) const {
    const double a = options_.translation_amplitude_mm;
    return Eigen::Vector3d(0, 30, 375) +
           Eigen::Vector3d(a * Wave(cycles, 1.00, 0), a * Wave(cycles, 1.31, 1),
                           2.0 / 3.0 * a * Wave(cycles, 0.77, 2));
  }

  // (rx, ry, rz): rx = pi turns the palm (+z of the hand) toward the camera and the fingers up.
  Eigen::Vector3d Rotation(double cycles) const {
    const double a = options_.rotation_amplitude_rad;
    return Eigen::Vector3d(kPi + a * Wave(cycles, 0.90, 3), a * Wave(cycles, 1.13, 4),
                           a * Wave(cycles, 0.67, 5));
  }

 private:
  double Wave(double cycles, double frequency, int k) const {
    return std::sin(2.0 * kPi * frequency * cycles + phases_[k]);
  }

  MotionOptions options_;
  std::array<double, 6> phases_{};
};

// Calibration: the four held poses, each reached by a smoothstep over the first
// kCalibrationTransition of its quarter of the frames and then held still.
constexpr double kCalibrationTransition = 0.3;

std::array<Pose, 4> CalibrationPoses(const HandModel& model, const PinchPoses& pinch) {
  Pose open = Pose::Zero();
  for (Finger f : kLongFingers) FlexLongFinger(&open, f, 0.05, 80 * kDeg, 90 * kDeg);
  FlexThumb(&open, 0.1);
  Pose fist = Pose::Zero();
  for (Finger f : kLongFingers) FlexLongFinger(&fist, f, 1.0, 80 * kDeg, 95 * kDeg);
  FlexThumb(&fist, 1.0);
  return {ClampToLimits(model, open), ClampToLimits(model, AbdAdd(0.25)), ClampToLimits(model, fist),
          pinch.pinch(0)};
}

Pose Calibration(const std::array<Pose, 4>& held, int frame, int frames) {
  const double quarter = std::max(1.0, frames / 4.0);
  const int k = std::min(3, static_cast<int>(frame / quarter));
  const double x = (frame - k * quarter) / quarter;
  if (k == 0) return held[0];
  return held[k - 1] + SmoothStep(x / kCalibrationTransition) * (held[k] - held[k - 1]);
}

void Validate(const MotionOptions& o) {
  auto fail = [](const std::string& what) { throw Error("motion options: " + what); };
  if (o.frames <= 0) fail("frames must be positive");
  if (!(o.fps > 0)) fail("fps must be positive");
  if (!(o.slow_fraction >= 0 && o.slow_fraction <= 1)) fail("slow_fraction must be in [0, 1]");
  if (!(o.fast_speedup >= 1)) fail("fast_speedup must be >= 1");
  if (!(o.slow_cycle_s > 0) || !(o.global_cycle_s > 0)) fail("cycle periods must be positive");
  if (!(o.translation_amplitude_mm >= 0 && o.translation_amplitude_mm <= 60)) {
    fail("translation_amplitude_mm must be in [0, 60] (the workspace box)");
  }
  if (!(o.rotation_amplitude_rad >= 0 && o.rotation_amplitude_rad <= 0.8)) {
    fail("rotation_amplitude_rad must be in [0, 0.8]");
  }
}

// Sets the global translation so that the palm-centre site lands on `palm_centre`.
void PlacePalmCentre(HandKinematics* kin, const Eigen::Vector3d& palm_centre, Pose* pose) {
  pose->segment<3>(kTx).setZero();
  kin->Update(*pose);
  pose->segment<3>(kTx) = palm_centre - kin->Sites()[kPalmCentre];
}

}  // namespace

MotionKind ParseMotion(const std::string& name) {
  for (const NamedMotion& m : kMotions) {
    if (name == m.name) return m.kind;
  }
  std::ostringstream expected;
  for (size_t i = 0; i < kMotions.size(); ++i) expected << (i ? " | " : "") << kMotions[i].name;
  throw Error("--motion: unknown motion '" + name + "' (expected " + expected.str() + ")");
}

std::string MotionName(MotionKind kind) {
  for (const NamedMotion& m : kMotions) {
    if (kind == m.kind) return m.name;
  }
  return "unknown";
}

std::vector<Pose> GenerateMotion(MotionKind kind, const HandModel& model,
                                 const MotionOptions& options) {
  Validate(options);
  std::mt19937_64 rng(options.seed);
  const GlobalPath path(options, rng);
  const RandomArticulation random(model, rng);
  std::optional<PinchPoses> pinch;   // solved only when needed: a few ms of IK
  if (kind == MotionKind::kPinch || kind == MotionKind::kCalibration) pinch.emplace(model);
  std::optional<std::array<Pose, 4>> calibration;
  if (kind == MotionKind::kCalibration) calibration = CalibrationPoses(model, *pinch);
  const std::vector<double> clock = SlowClock(options);
  // A random start offset of the global path, so different seeds also start differently.
  const double global_offset = Uniform(rng);

  HandKinematics kin(model);
  std::vector<Pose> poses;
  poses.reserve(options.frames);
  for (int i = 0; i < options.frames; ++i) {
    const double cycles = clock[i] / options.slow_cycle_s;
    Pose pose;
    switch (kind) {
      case MotionKind::kAbdAdd: pose = AbdAdd(cycles); break;
      case MotionKind::kFingerCount: pose = FingerCount(cycles); break;
      case MotionKind::kFingerWave: pose = FingerWave(cycles); break;
      case MotionKind::kFlexEx1: pose = FlexEx(cycles); break;
      case MotionKind::kPinch: pose = Pinch(*pinch, cycles); break;
      case MotionKind::kRandom: pose = random(cycles); break;
      case MotionKind::kTigerGrasp: pose = TigerGrasp(cycles); break;
      case MotionKind::kCalibration: pose = Calibration(*calibration, i, options.frames); break;
    }
    const double global_cycles = clock[i] / options.global_cycle_s + global_offset;
    // The calibration hand holds still at the path's centre: its own seed-free global pose.
    const bool still = kind == MotionKind::kCalibration;
    pose.segment<3>(kRx) = still ? Eigen::Vector3d(kPi, 0, 0) : path.Rotation(global_cycles);
    pose = ClampToLimits(model, pose);
    PlacePalmCentre(&kin, still ? Eigen::Vector3d(0, 30, 375) : path.PalmCentre(global_cycles), &pose);
    poses.push_back(pose);
  }
  return poses;
}

}  // namespace handtrack
