#include "fusion/hybrid_tracker.h"

#include <chrono>
#include <cmath>
#include <future>

#include "discriminative/palm_frame.h"
#include "handtrack/error.h"
#include "model/joint_limits.h"

namespace handtrack {
namespace {

double MsSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

const Camera& DepthCamera(const Rig& rig) {
  const int d = rig.DepthCameraIndex();
  if (d < 0) throw Error(rig.source + ": the hybrid tracker needs a depth camera in the rig");
  return rig.cameras[d];
}

}  // namespace

const char* WinnerName(Winner winner) {
  switch (winner) {
    case Winner::kSog: return "sog";
    case Winner::kDiscriminative: return "discriminative";
    case Winner::kGlobalImage: return "gpimage";
    case Winner::kNoHand: return "no_hand";
    case Winner::kNoImage: return "none";
  }
  return "?";
}

Eigen::Vector3d NearestEquivalentRotation(const Eigen::Vector3d& xyz, const Eigen::Vector3d& reference) {
  constexpr double kPi = 3.14159265358979323846;
  const auto nearest = [&](const Eigen::Vector3d& angles) {
    Eigen::Vector3d a = angles;
    for (int k = 0; k < 3; ++k) a[k] += 2 * kPi * std::round((reference[k] - a[k]) / (2 * kPi));
    return a;
  };
  const Eigen::Vector3d first = nearest(xyz);
  const Eigen::Vector3d second = nearest(Eigen::Vector3d(xyz.x() + kPi, kPi - xyz.y(), xyz.z() + kPi));
  return (second - reference).squaredNorm() < (first - reference).squaredNorm() ? second : first;
}

std::optional<Pose> CompleteDiscriminativePose(const DiscriminativeResult& discriminative,
                                               const HandModel& model, const Pose& extrapolated) {
  if (!discriminative.palm) return std::nullopt;
  const RetrievalResult& retrieval = discriminative.retrieval;
  Pose pose = extrapolated;
  if (!retrieval.valid) {
    pose.head<kNumGlobalParams>() = GlobalPoseFromPalmFrame(model, *discriminative.palm).head<kNumGlobalParams>();
  } else {
    pose.head<kNumGlobalParams>() = retrieval.pose.head<kNumGlobalParams>();
    for (int f = 0; f < kNumFingers; ++f) {
      if (!retrieval.fixed[f]) continue;
      const int first = FingerParam(static_cast<Finger>(f));
      pose.segment<kParamsPerFinger>(first) = retrieval.pose.segment<kParamsPerFinger>(first);
    }
  }
  pose.segment<3>(kRx) = NearestEquivalentRotation(pose.segment<3>(kRx), extrapolated.segment<3>(kRx));
  return pose;
}

HybridTracker::HybridTracker(SogTracker* sog, DiscriminativeEstimator* discriminative,
                             const Rig& rig, const HybridOptions& options)
    : sog_(sog), discriminative_(discriminative), depth_camera_(DepthCamera(rig)), options_(options) {}

HybridTracker::HybridTracker(SogTracker* sog, const GlobalPoseRetrieval* global_image,
                             const Rig& rig, const HybridOptions& options)
    : sog_(sog), global_image_(global_image), depth_camera_(DepthCamera(rig)), options_(options) {}

bool HybridTracker::EstimateFromDepth(const FrameSet& frame, HybridFrameResult* out) {
  const auto t = std::chrono::steady_clock::now();
  const bool has_depth = frame.depth_present && !frame.depth.empty();
  bool hand = false;
  if (discriminative_) {
    out->discriminative = has_depth ? discriminative_->Estimate(frame.depth, depth_camera_)
                                    : DiscriminativeResult{};
    hand = out->discriminative.palm.has_value();
  } else if (has_depth) {
    out->global_image = global_image_->Retrieve(
        DepthToMillimetres(frame.depth, depth_camera_.depth_unit_mm), depth_camera_);
    hand = out->global_image.found;
  }
  out->times.discriminative_ms = MsSince(t);
  return hand;
}

std::optional<Pose> HybridTracker::DepthStart(const HybridFrameResult& r, const Pose& extrapolated) const {
  if (discriminative_) return CompleteDiscriminativePose(r.discriminative, discriminative_->model(), extrapolated);
  // The whole-hand pose needs no completion; only its rotation is written near Θ0's.
  if (!r.global_image.found) return std::nullopt;
  Pose pose = r.global_image.pose;
  pose.segment<3>(kRx) = NearestEquivalentRotation(pose.segment<3>(kRx), extrapolated.segment<3>(kRx));
  return pose;
}

void HybridTracker::Reset(const Pose& initial) {
  if (!initial.allFinite()) throw Error("hybrid tracker: the initial pose is not finite");
  history_.assign(1, initial);
  lost_ = false;
  if (discriminative_) discriminative_->Reset();
}

void HybridTracker::ResetWithoutPose(const Pose& fallback) {
  Reset(fallback);
  lost_ = true;
}

Pose HybridTracker::Extrapolated() const {
  if (history_.size() < 2) return history_.back();
  const double alpha = sog_->config().optimiser.extrapolation;
  return history_[1] + alpha * (history_[1] - history_[0]);
}

void HybridTracker::Push(const Pose& pose) {
  history_.push_back(pose);
  if (history_.size() > 2) history_.erase(history_.begin());
}

HybridFrameResult HybridTracker::Track(const FrameSet& frame) {
  const auto t0 = std::chrono::steady_clock::now();
  HybridFrameResult out;

  // The depth estimator needs only depth: it runs beside the first generative run.
  const bool concurrent = options_.concurrent && sog_->backend() == Backend::kCpu;
  std::future<bool> pending;
  if (concurrent) {
    if (!depth_worker_) depth_worker_ = std::make_unique<WorkerThread>();
    pending = depth_worker_->Submit([&] { return EstimateFromDepth(frame, &out); });
  }

  auto t = std::chrono::steady_clock::now();
  sog_->SetImages(frame);
  out.times.image_sog_ms = MsSince(t);
  const bool have_images = sog_->ImageGaussianCount() > 0;
  // As SogSequenceTracker: the extrapolation only where it explains the images better than the
  // last pose (a lost hand must not keep its velocity).
  t = std::chrono::steady_clock::now();
  const OptimiseStart start = sog_->ChooseStart(Extrapolated(), history_.back());
  // After a lost hand the extrapolated pose is stale: only the discriminative start counts.
  const bool reacquiring = lost_ && options_.reacquire_from_discriminative;
  std::optional<OptimiseResult> from_sog;
  if (have_images && !reacquiring) from_sog = sog_->Optimise(start);
  out.times.sog_ms = MsSince(t);
  const bool hand = concurrent ? pending.get() : EstimateFromDepth(frame, &out);

  if (!hand) {  // no hand in depth: keep the last pose, say so
    out.pose = history_.back();
    out.winner = Winner::kNoHand;
    lost_ = true;
    out.times.total_ms = MsSince(t0);
    return out;
  }
  if (!have_images) {
    out.pose = history_.back();
    out.winner = Winner::kNoImage;
    out.times.total_ms = MsSince(t0);
    return out;
  }
  std::optional<OptimiseResult> from_discriminative;
  const std::optional<Pose> discriminative_start = DepthStart(out, start.pose);
  if (discriminative_start) {
    t = std::chrono::steady_clock::now();
    from_discriminative = sog_->Optimise(*discriminative_start);
    out.times.sog_from_discriminative_ms = MsSince(t);
  }
  out.energy_sog = from_sog ? from_sog->energy : 0.0;
  out.energy_discriminative = from_discriminative ? from_discriminative->energy : 0.0;
  if (from_sog) {
    out.pose_sog = from_sog->pose;
    out.iterations_sog = from_sog->iterations;
  }
  if (from_discriminative) {
    out.pose_discriminative = from_discriminative->pose;
    out.iterations_discriminative = from_discriminative->iterations;
  }
  out.discriminative_start = discriminative_start;
  // Eq. 8: the estimate with the higher ε.
  const bool discriminative_wins =
      from_discriminative && (!from_sog || from_discriminative->energy > from_sog->energy);
  const OptimiseResult& best = discriminative_wins ? *from_discriminative : *from_sog;
  out.pose = best.pose;
  out.energy = best.energy;
  out.winner = !discriminative_wins ? Winner::kSog
                                    : (discriminative_ ? Winner::kDiscriminative : Winner::kGlobalImage);
  lost_ = false;  // re-acquired: the pose came from the discriminative path
  if (reacquiring) history_.assign(1, out.pose);  // no velocity across the gap
  else Push(out.pose);
  out.times.total_ms = MsSince(t0);
  return out;
}

}  // namespace handtrack
