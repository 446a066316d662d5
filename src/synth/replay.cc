// Dexter 1 replay by inverse kinematics (see replay.h). The parts, in the order they run:
//   ApplyProportions   scales a base model into a person's proportions;
//   KabschStarts       first-frame (and restart) poses: the rigid fit of a few canonical hand
//                      shapes to the annotated points;
//   FrameFitter        per frame, Levenberg-Marquardt on the 26 parameters with the joint angles
//                      projected into their limits, data term + coupling, fan, relaxed and
//                      temporal priors;
//   TrackSequence      runs FrameFitter over the frames, warm-started from the previous frame,
//                      restarting from KabschStarts when a frame fits badly;
//   FitProportions     alternates pose fits on a subset of frames with joint LM steps on the
//                      proportions (global scale, palm width, per-finger scale, palm-centre
//                      offset) and those poses (JointProportionFit).

#include "synth/replay.h"

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <optional>

#include "handtrack/error.h"
#include "model/hand_mesh.h"
#include "model/joint_limits.h"
#include "model/kinematics.h"

namespace handtrack {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180.0;
constexpr int kMinValidPoints = 3;  // a rigid start pose needs three non-collinear points
constexpr std::array<Finger, 4> kLongFingers = {Finger::kIndex, Finger::kMiddle, Finger::kRing,
                                                Finger::kLittle};

using Hessian = Eigen::Matrix<double, kNumParams, kNumParams>;
using Gradient = Eigen::Matrix<double, kNumParams, 1>;

int CountValid(const SiteFrame& frame) {
  return static_cast<int>(std::count(frame.valid.begin(), frame.valid.end(), true));
}

// A hand shape (joint angles only, global part zero), clamped into the limits: `flex` in [0, 1]
// curls the long fingers (DIP = 2/3 PIP) and the thumb.
Pose HandShape(const HandModel& model, double flex) {
  Pose pose = Pose::Zero();
  for (Finger f : kLongFingers) {
    const int p = FingerParam(f);
    pose[p + 0] = flex * 70 * kDeg;
    pose[p + 2] = flex * 80 * kDeg;
    pose[p + 3] = flex * 80 * kDeg * 2.0 / 3.0;
  }
  const int t = FingerParam(Finger::kThumb);
  pose[t + 0] = (15 + flex * 20) * kDeg;
  pose[t + 1] = 15 * kDeg;
  pose[t + 2] = (10 + flex * 30) * kDeg;
  pose[t + 3] = (10 + flex * 30) * kDeg;
  return ClampToLimits(model, pose);
}

// Where the annotator would have clicked a site: Dexter 1's points were picked on the depth
// image, so a fingertip annotation lies on the skin the camera sees, about the tip's skin radius
// in front of the bone tip along the viewing ray (the camera is at the world origin). The palm
// centre is left alone: the palm-centre offset of the proportions absorbs its surface shift,
// which is fixed in the palm frame as the palm keeps facing the camera.
std::array<Eigen::Vector3d, kNumSites> ObservedSites(const HandModel& model,
                                                     std::array<Eigen::Vector3d, kNumSites> sites,
                                                     bool surface_offset) {
  if (!surface_offset) return sites;
  for (int f = 0; f < kNumFingers; ++f) {
    const double norm = sites[f].norm();
    if (norm > 1e-6) sites[f] -= model.bones[model.tip_bone[f]].radius_distal / norm * sites[f];
  }
  return sites;
}

// Angle a + 2πk closest to `reference`: keeps Euler angles continuous from frame to frame.
double Unwrap(double a, double reference) {
  return a + 2.0 * kPi * std::round((reference - a) / (2.0 * kPi));
}

Eigen::Matrix3d GlobalRotation(const Pose& pose) { return RotationZYX(pose.segment<3>(kRx)); }

// Writes rotation r into the pose's Euler angles, continuous with the angles already there.
void SetGlobalRotation(const Eigen::Matrix3d& r, Pose* pose) {
  const Eigen::Vector3d euler = EulerZYX(r);
  (*pose)[kRx] = Unwrap(euler[0], (*pose)[kRx]);
  (*pose)[kRy] = euler[1];
  (*pose)[kRz] = Unwrap(euler[2], (*pose)[kRz]);
}

Eigen::Vector3d RotationLog(const Eigen::Matrix3d& r) {
  const Eigen::AngleAxisd aa(r);
  return aa.angle() * aa.axis();
}

Eigen::Matrix3d RotationExp(const Eigen::Vector3d& w) {
  const double angle = w.norm();
  if (angle < 1e-12) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(angle, w / angle).toRotationMatrix();
}

// The temporal target: the constant-velocity prediction Θ(t-1) + α (Θ(t-1) - Θ(t-2)) of the
// paper, with the rotation extrapolated on SO(3).
struct TemporalTarget {
  Pose pose;
  Eigen::Matrix3d rotation;
};

TemporalTarget Predict(const Pose& previous, const Pose* before, double alpha) {
  TemporalTarget target{previous, GlobalRotation(previous)};
  if (before == nullptr) return target;
  target.pose = previous + alpha * (previous - *before);
  target.pose.segment<3>(kRx) = previous.segment<3>(kRx);
  const Eigen::Matrix3d velocity = GlobalRotation(previous) * GlobalRotation(*before).transpose();
  target.rotation = RotationExp(alpha * RotationLog(velocity)) * GlobalRotation(previous);
  return target;
}

// Per-frame inverse kinematics: Levenberg-Marquardt on
//   E(Θ) = Σ_valid |s_i(Θ) - a_i|²                                   data (mm²)
//        + w_c Σ_fingers (θ_DIP - 2/3 θ_PIP)²                         coupling (Lin, Wu & Huang 2000)
//        + w_a Σ (θ_abd,k-1 - 2 θ_abd,k + θ_abd,k+1)²                  linear abduction fan
//        + w_r |θ_joints - θ_relaxed|²                                 relaxed hand
//        + w_t |θ - θ_pred|² (+ rotation, translation terms)           temporal
// The global rotation is updated multiplicatively, R <- exp([δω]) R, whose Jacobian column for a
// point p is e_k x (p - t): free of the Euler angles' gimbal lock. Joint angles are projected
// into their limits after each step (projected LM); a step is kept only when it lowers E.
class FrameFitter {
 public:
  FrameFitter(const HandModel& model, const ReplayOptions& options)
      : model_(model), options_(options), kin_(model), relaxed_(HandShape(model, 0.15)) {}

  struct Outcome {
    Pose pose;
    double energy = 0;
    double mean_residual_mm = 0;   // over the frame's valid points
  };

  Outcome Fit(const SiteFrame& frame, const Pose& start, const TemporalTarget* temporal,
              int iterations) {
    Pose pose = ClampToLimits(model_, start);
    Hessian h;
    Gradient g;
    double energy = Evaluate(frame, pose, temporal, &h, &g);
    double damping = 1e-3;
    for (int it = 0; it < iterations; ++it) {
      Hessian a = h;
      a.diagonal() += damping * (h.diagonal().array() + 1e-6).matrix();
      Gradient b = -g;
      FreezeActiveBounds(pose, &a, &b);
      const Gradient step = a.ldlt().solve(b);
      const Pose candidate = Step(pose, step);
      const double candidate_energy = Evaluate(frame, candidate, temporal, nullptr, nullptr);
      if (candidate_energy < energy) {
        const double gain = energy - candidate_energy;
        pose = candidate;
        energy = Evaluate(frame, pose, temporal, &h, &g);
        damping = std::max(damping / 3.0, 1e-7);
        if (gain < 1e-9 * (1.0 + energy)) break;
      } else {
        damping *= 4.0;
        if (damping > 1e8) break;
      }
    }
    return {pose, energy, MeanResidual(frame, pose)};
  }

  double MeanResidual(const SiteFrame& frame, const Pose& pose) {
    kin_.Update(pose);
    const auto sites = ObservedSites(model_, kin_.Sites(), options_.surface_offset);
    double sum = 0;
    int n = 0;
    for (int s = 0; s < kNumSites; ++s) {
      if (!frame.valid[s]) continue;
      sum += (sites[s] - frame.position[s]).norm();
      ++n;
    }
    return n > 0 ? sum / n : 0.0;
  }

  // Active set of the box constraints: a joint angle at a limit whose descent direction points
  // out of the box is held fixed for this step (its row and column decoupled), so that the other
  // parameters are solved knowing it will not move; plain clamping after an unconstrained step
  // stalls LM at the limits.
  void FreezeActiveBounds(const Pose& pose, Hessian* a, Gradient* b) const {
    for (int p = kNumGlobalParams; p < kNumParams; ++p) {
      const ParamLimit& limit = model_.limits[p];
      const bool at_lower = pose[p] <= limit.lower + 1e-9 && (*b)[p] < 0;
      const bool at_upper = pose[p] >= limit.upper - 1e-9 && (*b)[p] > 0;
      if (!at_lower && !at_upper) continue;
      const double diagonal = (*a)(p, p);
      a->row(p).setZero();
      a->col(p).setZero();
      (*a)(p, p) = diagonal + 1.0;
      (*b)[p] = 0.0;
    }
  }

  // Θ after the update `step` (translation, rotation vector, joint angles), joints clamped.
  Pose Step(const Pose& pose, const Gradient& step) const {
    Pose next = pose + step;
    next.segment<3>(kRx) = pose.segment<3>(kRx);
    SetGlobalRotation(RotationExp(step.segment<3>(kRx)) * GlobalRotation(pose), &next);
    return ClampToLimits(model_, next);
  }

  // Adds w r² to the energy and, when wanted, the row j (r linear: dr/dΘ = j) to H and g.
  template <typename Row>
  static void AddPrior(double weight, double residual, const Row& row, double* energy, Hessian* h,
                       Gradient* g) {
    *energy += weight * residual * residual;
    if (h == nullptr) return;
    *h += weight * row * row.transpose();
    *g += weight * residual * row;
  }

  double Evaluate(const SiteFrame& frame, const Pose& pose, const TemporalTarget* temporal,
                  Hessian* h, Gradient* g) {
    if (h != nullptr) {
      h->setZero();
      g->setZero();
    }
    double energy = DataTerm(frame, pose, h, g);
    energy += CouplingTerms(pose, h, g);
    if (temporal != nullptr) energy += TemporalTerm(*temporal, pose, h, g);
    return energy;
  }

  // Site Jacobians at the pose last passed to Evaluate, in the step coordinates (the rotation
  // columns those of the rotation vector δω).
  std::array<PointJacobian, kNumSites> StepJacobians(const Pose& pose) {
    kin_.Update(pose);
    std::array<PointJacobian, kNumSites> jacobians = kin_.SiteJacobians();
    const auto sites = kin_.Sites();
    for (int s = 0; s < kNumSites; ++s) {
      const Eigen::Vector3d arm = sites[s] - pose.segment<3>(kTx);
      for (int k = 0; k < 3; ++k) jacobians[s].col(kRx + k) = Eigen::Vector3d::Unit(k).cross(arm);
    }
    return jacobians;
  }

 private:
  double DataTerm(const SiteFrame& frame, const Pose& pose, Hessian* h, Gradient* g) {
    kin_.Update(pose);
    // The Jacobian of the surface shift (~ radius / distance, 2%) is left out: Gauss-Newton
    // only needs a good direction, and the energy itself is exact.
    const auto sites = ObservedSites(model_, kin_.Sites(), options_.surface_offset);
    std::array<PointJacobian, kNumSites> jacobians;
    if (h != nullptr) jacobians = kin_.SiteJacobians();
    const Eigen::Vector3d t = pose.segment<3>(kTx);
    double energy = 0;
    for (int s = 0; s < kNumSites; ++s) {
      if (!frame.valid[s]) continue;
      const Eigen::Vector3d r = sites[s] - frame.position[s];
      energy += r.squaredNorm();
      if (h == nullptr) continue;
      PointJacobian j = jacobians[s];
      const Eigen::Vector3d arm = sites[s] - t;
      for (int k = 0; k < 3; ++k) j.col(kRx + k) = Eigen::Vector3d::Unit(k).cross(arm);
      *h += j.transpose() * j;
      *g += j.transpose() * r;
    }
    return energy;
  }

  double CouplingTerms(const Pose& pose, Hessian* h, Gradient* g) const {
    double energy = 0;
    Gradient row;
    for (Finger f : kLongFingers) {
      const int p = FingerParam(f);
      row.setZero();
      row[p + 3] = 1.0;
      row[p + 2] = -2.0 / 3.0;
      AddPrior(options_.coupling_weight, pose[p + 3] - 2.0 / 3.0 * pose[p + 2], row, &energy, h, g);
    }
    for (int k = 1; k + 1 < 4; ++k) {
      const int a = FingerParam(kLongFingers[k - 1]) + 1;
      const int b = FingerParam(kLongFingers[k]) + 1;
      const int c = FingerParam(kLongFingers[k + 1]) + 1;
      row.setZero();
      row[a] = 1.0;
      row[b] = -2.0;
      row[c] = 1.0;
      AddPrior(options_.abduction_weight, pose[a] - 2.0 * pose[b] + pose[c], row, &energy, h, g);
    }
    for (int p = kNumGlobalParams; p < kNumParams; ++p) {
      row.setZero();
      row[p] = 1.0;
      AddPrior(options_.relaxed_weight, pose[p] - relaxed_[p], row, &energy, h, g);
    }
    return energy;
  }

  double TemporalTerm(const TemporalTarget& target, const Pose& pose, Hessian* h,
                      Gradient* g) const {
    double energy = 0;
    Gradient row;
    for (int p = 0; p < kNumParams; ++p) {
      if (p >= kRx && p <= kRz) continue;
      const double w =
          p < kRx ? options_.temporal_translation_weight : options_.temporal_joint_weight;
      row.setZero();
      row[p] = 1.0;
      AddPrior(w, pose[p] - target.pose[p], row, &energy, h, g);
    }
    // Rotation: r = log(R R_pred^T), whose derivative under R <- exp([δω]) R is ~ the identity.
    const Eigen::Vector3d r = RotationLog(GlobalRotation(pose) * target.rotation.transpose());
    for (int k = 0; k < 3; ++k) {
      row.setZero();
      row[kRx + k] = 1.0;
      AddPrior(options_.temporal_rotation_weight, r[k], row, &energy, h, g);
    }
    return energy;
  }

  const HandModel& model_;
  const ReplayOptions& options_;
  HandKinematics kin_;
  Pose relaxed_;
};

// Rigid start poses: for a few canonical hand shapes (open, half and mostly curled), the rotation
// and translation that best map the shape's sites onto the frame's valid annotated points
// (weighted Kabsch / Umeyama without scale, via the SVD of the cross-covariance).
std::vector<Pose> KabschStarts(const HandModel& model, const SiteFrame& frame) {
  HandKinematics kin(model);
  std::vector<Pose> starts;
  for (double flex : {0.0, 0.4, 0.8}) {
    Pose shape = HandShape(model, flex);
    kin.Update(shape);
    const auto local = kin.Sites();
    Eigen::Vector3d mean_local = Eigen::Vector3d::Zero(), mean_world = Eigen::Vector3d::Zero();
    int n = 0;
    for (int s = 0; s < kNumSites; ++s) {
      if (!frame.valid[s]) continue;
      mean_local += local[s];
      mean_world += frame.position[s];
      ++n;
    }
    mean_local /= n;
    mean_world /= n;
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    for (int s = 0; s < kNumSites; ++s) {
      if (frame.valid[s]) cov += (frame.position[s] - mean_world) * (local[s] - mean_local).transpose();
    }
    const Eigen::JacobiSVD<Eigen::Matrix3d> svd(cov, Eigen::ComputeFullU | Eigen::ComputeFullV);
    Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
    d(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1.0 : 1.0;
    const Eigen::Matrix3d r = svd.matrixU() * d * svd.matrixV().transpose();
    // With the global part zero the sites are M T_b q (M: the left-hand mirror), so the posed
    // sites are t + R * local: the Kabsch rotation is the global rotation itself.
    Pose pose = shape;
    SetGlobalRotation(r, &pose);
    pose.segment<3>(kTx) = mean_world - r * mean_local;
    starts.push_back(pose);
  }
  return starts;
}

// The best of fits from every Kabsch start of `frame` (no temporal term).
FrameFitter::Outcome FitFromScratch(FrameFitter* fitter, const HandModel& model,
                                    const SiteFrame& frame, int iterations) {
  std::optional<FrameFitter::Outcome> best;
  for (const Pose& start : KabschStarts(model, frame)) {
    FrameFitter::Outcome outcome = fitter->Fit(frame, start, nullptr, iterations);
    if (!best || outcome.energy < best->energy) best = outcome;
  }
  return *best;
}

// Fits every frame in sequence: frame `first` (the first with enough points) from scratch, the
// frames after it forward and the frames before it backward, each warm-started from and pulled
// toward the prediction from its neighbours, refitted from scratch when it fits badly.
std::vector<Pose> TrackSequence(const HandModel& model, const std::vector<SiteFrame>& frames,
                                int first, const ReplayOptions& options) {
  FrameFitter fitter(model, options);
  std::vector<Pose> poses(frames.size());
  poses[first] = FitFromScratch(&fitter, model, frames[first], 4 * options.iterations).pose;
  auto track = [&](int from, int to, int direction) {
    for (int i = from; i != to; i += direction) {
      const Pose& previous = poses[i - direction];
      // Two fitted frames behind i (toward `first`) give a velocity; one gives only a position.
      const int before = i - 2 * direction;
      const bool has_before = direction > 0 ? before >= first : before <= first;
      const TemporalTarget target =
          Predict(previous, has_before ? &poses[before] : nullptr, options.prediction_alpha);
      FrameFitter::Outcome outcome = fitter.Fit(frames[i], target.pose, &target, options.iterations);
      if (outcome.mean_residual_mm > options.restart_threshold_mm &&
          CountValid(frames[i]) >= kMinValidPoints) {
        for (const Pose& start : KabschStarts(model, frames[i])) {
          FrameFitter::Outcome again = fitter.Fit(frames[i], start, &target, 3 * options.iterations);
          if (again.energy < outcome.energy) outcome = again;
        }
      }
      poses[i] = outcome.pose;
    }
  };
  track(first + 1, static_cast<int>(frames.size()), +1);
  track(first - 1, -1, -1);
  return poses;
}

// The proportions as a vector q = (global scale, 5 finger scales, palm-centre offset xyz, palm
// width scale) and its bounds.
constexpr int kNumProportions = 10;
constexpr int kWidth = 9;
using ProportionVector = Eigen::Matrix<double, kNumProportions, 1>;

ProportionVector ToVector(const HandProportions& p) {
  ProportionVector q;
  q[0] = p.global_scale;
  for (int f = 0; f < kNumFingers; ++f) q[1 + f] = p.finger_scale[f];
  q.segment<3>(6) = p.palm_centre_offset_mm;
  q[kWidth] = p.palm_width_scale;
  return q;
}

HandProportions FromVector(const ProportionVector& q) {
  HandProportions p;
  p.global_scale = q[0];
  for (int f = 0; f < kNumFingers; ++f) p.finger_scale[f] = q[1 + f];
  p.palm_centre_offset_mm = q.segment<3>(6);
  p.palm_width_scale = q[kWidth];
  return p;
}

ProportionVector ClampProportions(ProportionVector q, const ReplayOptions& o) {
  q[0] = std::clamp(q[0], o.global_scale_min, o.global_scale_max);
  for (int f = 0; f < kNumFingers; ++f) q[1 + f] = std::clamp(q[1 + f], o.finger_scale_min, o.finger_scale_max);
  const double m = o.fit_palm_centre_offset ? o.palm_centre_offset_max_mm : 0.0;
  for (int k = 6; k < 9; ++k) q[k] = std::clamp(q[k], -m, m);
  q[kWidth] = std::clamp(q[kWidth], o.palm_width_scale_min, o.palm_width_scale_max);
  return q;
}

// Up to n frames with at least five annotated points, evenly spread.
std::vector<int> ProportionSubset(const std::vector<SiteFrame>& frames, int n) {
  std::vector<int> rich;
  for (size_t i = 0; i < frames.size(); ++i) {
    if (CountValid(frames[i]) >= 5) rich.push_back(static_cast<int>(i));
  }
  std::vector<int> subset;
  const int m = static_cast<int>(rich.size());
  for (int k = 0; k < std::min(n, m); ++k) subset.push_back(rich[(k * m) / std::min(n, m)]);
  return subset;
}

// One Levenberg-Marquardt step on the proportions q and the subset's poses Θ_i together:
// the pose-by-pose alternation alone crawls along the valley where a longer hand and more
// flexed fingers explain the same tips. Normal equations in block form, per frame
//   [H_ii  H_iq] [δΘ_i]     [g_i]
//   [H_qi  H_qq] [δq  ] = - [g_q],
// H_ii the frame's Gauss-Newton Hessian with its priors (FrameFitter), H_iq = J_iᵀ J_q with
// J_q the forward-difference site Jacobian in q; the poses are eliminated (Schur complement),
//   (H_qq - Σ H_qi H_ii⁻¹ H_iq) δq = -(g_q - Σ H_qi H_ii⁻¹ g_i),   δΘ_i = -H_ii⁻¹ (g_i + H_iq δq).
// Returns false when no damping gives a lower energy.
class JointProportionFit {
 public:
  JointProportionFit(const HandModel& base, const std::vector<const SiteFrame*>& frames,
                     const ReplayOptions& options)
      : base_(base), frames_(frames), options_(options) {}

  // Σ_i E_i(Θ_i; q) + |prior(q)|².
  double Energy(const ProportionVector& q, const std::vector<Pose>& poses) const {
    const HandModel model = ApplyProportions(base_, FromVector(q), false);
    FrameFitter fitter(model, options_);
    double energy = PriorResiduals(q).squaredNorm();
    for (size_t i = 0; i < frames_.size(); ++i) energy += fitter.Evaluate(*frames_[i], poses[i], nullptr, nullptr, nullptr);
    return energy;
  }

  bool Step(ProportionVector* q, std::vector<Pose>* poses, double* damping) const {
    const HandModel model = ApplyProportions(base_, FromVector(*q), false);
    FrameFitter fitter(model, options_);
    std::vector<HandModel> perturbed;
    for (int k = 0; k < kNumProportions; ++k) {
      ProportionVector qh = *q;
      qh[k] += Delta(k);
      perturbed.push_back(ApplyProportions(base_, FromVector(qh), false));
    }
    const int n = static_cast<int>(frames_.size());
    std::vector<Hessian> h_ii(n);
    std::vector<Gradient> g_i(n);
    std::vector<Eigen::Matrix<double, kNumParams, kNumProportions>> h_iq(n);
    Eigen::Matrix<double, kNumProportions, kNumProportions> h_qq;
    ProportionVector g_q;
    const Eigen::VectorXd prior = PriorResiduals(*q);
    const Eigen::MatrixXd prior_jacobian = PriorJacobian();
    h_qq = prior_jacobian.transpose() * prior_jacobian;
    g_q = prior_jacobian.transpose() * prior;
    for (int i = 0; i < n; ++i) {
      fitter.Evaluate(*frames_[i], (*poses)[i], nullptr, &h_ii[i], &g_i[i]);
      const auto j_theta = fitter.StepJacobians((*poses)[i]);
      HandKinematics kin(model);
      kin.Update((*poses)[i]);
      const auto sites = kin.Sites();
      h_iq[i].setZero();
      std::array<Eigen::Matrix<double, 3, kNumProportions>, kNumSites> j_q;
      for (int k = 0; k < kNumProportions; ++k) {
        HandKinematics kin_k(perturbed[k]);
        kin_k.Update((*poses)[i]);
        const auto sites_k = kin_k.Sites();
        for (int s = 0; s < kNumSites; ++s) j_q[s].col(k) = (sites_k[s] - sites[s]) / Delta(k);
      }
      for (int s = 0; s < kNumSites; ++s) {
        if (!frames_[i]->valid[s]) continue;
        const Eigen::Vector3d r = sites[s] - frames_[i]->position[s];
        h_iq[i] += j_theta[s].transpose() * j_q[s];
        h_qq += j_q[s].transpose() * j_q[s];
        g_q += j_q[s].transpose() * r;
      }
    }
    const double energy = Energy(*q, *poses);
    for (int attempt = 0; attempt < 8; ++attempt, *damping *= 4.0) {
      Eigen::Matrix<double, kNumProportions, kNumProportions> s = h_qq;
      s.diagonal() += *damping * (h_qq.diagonal().array() + 1e-6).matrix();
      ProportionVector rhs = -g_q;
      std::vector<Eigen::LDLT<Hessian>> solvers;
      for (int i = 0; i < n; ++i) {
        Hessian a = h_ii[i];
        a.diagonal() += *damping * (h_ii[i].diagonal().array() + 1e-6).matrix();
        solvers.emplace_back(a);
        s -= h_iq[i].transpose() * solvers[i].solve(h_iq[i]);
        rhs += h_iq[i].transpose() * solvers[i].solve(g_i[i]);
      }
      const ProportionVector dq = s.ldlt().solve(rhs);
      const ProportionVector q_next = ClampProportions(*q + dq, options_);
      std::vector<Pose> next(n);
      for (int i = 0; i < n; ++i) {
        const Gradient dtheta = solvers[i].solve(-g_i[i] - h_iq[i] * (q_next - *q));
        next[i] = fitter.Step((*poses)[i], dtheta);
      }
      if (Energy(q_next, next) < energy) {
        *q = q_next;
        *poses = next;
        *damping = std::max(*damping / 3.0, 1e-7);
        return true;
      }
    }
    return false;
  }

 private:
  static double Delta(int k) { return k >= 6 && k < 9 ? 1e-3 : 1e-5; }

  // A weak pull of the finger and width scales toward 1 and of the offset toward 0, so that a
  // change common to all fingers goes into the global scale, which the palm constrains too.
  static constexpr double kScalePrior = 30.0;   // mm of residual per unit of scale
  static constexpr double kOffsetPrior = 1.0;    // mm of residual per mm of offset

  static Eigen::VectorXd PriorResiduals(const ProportionVector& q) {
    Eigen::VectorXd r(kNumFingers + 4);
    for (int f = 0; f < kNumFingers; ++f) r[f] = kScalePrior * (q[1 + f] - 1.0);
    for (int k = 0; k < 3; ++k) r[kNumFingers + k] = kOffsetPrior * q[6 + k];
    r[kNumFingers + 3] = kScalePrior * (q[kWidth] - 1.0);
    return r;
  }

  static Eigen::MatrixXd PriorJacobian() {
    Eigen::MatrixXd j = Eigen::MatrixXd::Zero(kNumFingers + 4, kNumProportions);
    for (int f = 0; f < kNumFingers; ++f) j(f, 1 + f) = kScalePrior;
    for (int k = 0; k < 3; ++k) j(kNumFingers + k, 6 + k) = kOffsetPrior;
    j(kNumFingers + 3, kWidth) = kScalePrior;
    return j;
  }

  const HandModel& base_;
  const std::vector<const SiteFrame*>& frames_;
  const ReplayOptions& options_;
};

// Person-specific proportions: a few rounds alternating pose refits of a subset of frames
// (warm-started; they also let a pose leave a wrong basin) with joint LM steps on the
// proportions and those poses together (JointProportionFit).
HandProportions FitProportions(const HandModel& base, const std::vector<SiteFrame>& frames,
                               const std::vector<Pose>& initial, const ReplayOptions& options) {
  const std::vector<int> subset = ProportionSubset(frames, options.proportion_frames);
  if (subset.empty()) return {};
  std::vector<const SiteFrame*> subset_frames;
  std::vector<Pose> poses;
  for (int i : subset) {
    subset_frames.push_back(&frames[i]);
    poses.push_back(initial[i]);
  }
  const JointProportionFit joint(base, subset_frames, options);
  ProportionVector q = ToVector(HandProportions{});
  double damping = 1e-3;
  for (int round = 0; round < options.proportion_rounds; ++round) {
    const HandModel model = ApplyProportions(base, FromVector(q), false);
    FrameFitter fitter(model, options);
    for (size_t k = 0; k < subset.size(); ++k) {
      poses[k] = fitter.Fit(*subset_frames[k], poses[k], nullptr, 2 * options.iterations).pose;
    }
    for (int step = 0; step < 5; ++step) {
      if (!joint.Step(&q, &poses, &damping)) break;
    }
  }
  return FromVector(q);
}

void CheckAnnotations(const std::vector<SiteFrame>& annotations, int* first) {
  if (annotations.empty()) throw Error("replay: the trajectory has no frames");
  *first = -1;
  for (size_t i = 0; i < annotations.size(); ++i) {
    for (int s = 0; s < kNumSites; ++s) {
      if (annotations[i].valid[s] && !annotations[i].position[s].allFinite()) {
        throw Error("replay: frame " + std::to_string(i) + " has a non-finite annotated point");
      }
    }
    if (*first < 0 && CountValid(annotations[i]) >= kMinValidPoints) *first = static_cast<int>(i);
  }
  if (*first < 0) {
    throw Error("replay: no frame has at least " + std::to_string(kMinValidPoints) +
                " annotated points; nothing to fit");
  }
}

// Residual statistics and the written sites of the final fit.
void Summarise(const std::vector<SiteFrame>& annotations, const ReplayOptions& options,
               ReplayResult* result) {
  HandKinematics kin(result->model);
  std::array<double, kNumSites> sum{};
  std::array<int, kNumSites> count{};
  double plain_sum = 0;
  for (size_t i = 0; i < annotations.size(); ++i) {
    kin.Update(result->poses[i]);
    SiteFrame out;
    out.position = kin.Sites();
    out.valid.fill(true);
    const auto observed = ObservedSites(result->model, out.position, options.surface_offset);
    for (int s = 0; s < kNumSites; ++s) {
      if (annotations[i].valid[s]) {
        sum[s] += (observed[s] - annotations[i].position[s]).norm();
        plain_sum += (out.position[s] - annotations[i].position[s]).norm();
        ++count[s];
      } else {
        ++result->bridged_points;
      }
    }
    result->sites.push_back(out);
  }
  double total = 0;
  for (int s = 0; s < kNumSites; ++s) {
    result->per_point_residual_mm[s] = count[s] > 0 ? sum[s] / count[s] : 0.0;
    total += sum[s];
    result->valid_points += count[s];
  }
  result->mean_residual_mm = total / result->valid_points;
  result->mean_site_distance_mm = plain_sum / result->valid_points;
}

}  // namespace

HandModel ApplyProportions(const HandModel& base, const HandProportions& p, bool rebuild_mesh) {
  HandModel model = base;
  const double s = p.global_scale;
  for (Bone& bone : model.bones) {
    bone.offset *= s;
    bone.length *= s;
    bone.radius_proximal *= s;
    bone.radius_distal *= s;
  }
  for (ModelGaussian& g : model.gaussians) {
    g.offset *= s;
    g.sigma *= s;
  }
  model.palm_centre *= s;
  model.palm_slab_centre *= s;
  model.palm_half_extents *= s;
  // Per finger: the phalanges lengthen along their axes; the joint where the finger meets the
  // palm stays where the palm puts it.
  for (int f = 0; f < kNumFingers; ++f) {
    const double k = p.finger_scale[f];
    const std::vector<int> chain = model.FingerChain(f);
    for (size_t c = 0; c < chain.size(); ++c) {
      Bone& bone = model.bones[chain[c]];
      bone.length *= k;
      if (c > 0) bone.offset *= k;
    }
    for (ModelGaussian& g : model.gaussians) {
      if (std::find(chain.begin(), chain.end(), g.bone) != chain.end()) g.offset.y() *= k;
    }
  }
  // Palm width: everything the palm carries moves apart across it.
  const double w = p.palm_width_scale;
  for (Bone& bone : model.bones) {
    if (bone.parent == 0) bone.offset.x() *= w;
  }
  for (ModelGaussian& g : model.gaussians) {
    if (g.bone == 0) g.offset.x() *= w;
  }
  model.palm_centre.x() *= w;
  model.palm_slab_centre.x() *= w;
  model.palm_half_extents.x() *= w;
  // The offset moves the palm-centre site only (where the annotation puts it), not the skin.
  model.palm_centre += p.palm_centre_offset_mm;
  if (rebuild_mesh) model.mesh = BuildHandMesh(model);
  return model;
}

ReplayResult FitTrajectory(const HandModel& base, const std::vector<SiteFrame>& annotations,
                           const ReplayOptions& options) {
  int first = 0;
  CheckAnnotations(annotations, &first);
  ReplayResult result;
  if (options.fit_proportions) {
    const std::vector<Pose> initial = TrackSequence(base, annotations, first, options);
    result.proportions = FitProportions(base, annotations, initial, options);
  }
  result.model = ApplyProportions(base, result.proportions, true);
  result.poses = TrackSequence(result.model, annotations, first, options);
  Summarise(annotations, options, &result);
  return result;
}

}  // namespace handtrack
