#include "generative/sog_tracker.h"

#include <chrono>
#include <cmath>

#include "handtrack/error.h"
#include "model/joint_limits.h"

namespace handtrack {
namespace {

double MsSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

bool Finite(const Pose& p) { return p.allFinite(); }

void RequireFinite(const Pose& p, const char* what) {
  for (int k = 0; k < kNumParams; ++k) {
    if (!std::isfinite(p[k])) {
      throw Error(std::string(what) + ": parameter " + std::string(kParamNames[k]) + " is not finite");
    }
  }
}

// The parameter groups of the conditioned gradient ascent: [first, first + count).
struct Group {
  int first, count;
};
constexpr Group kTranslation{kTx, 3}, kRotation{kRx, 3}, kFingers{kNumGlobalParams, kNumParams - kNumGlobalParams};

}  // namespace

SogTracker::SogTracker(const HandModel& model, const Rig& rig, const TrackerConfig& config,
                       Backend backend, gpu::Context* context)
    : model_(model),
      rig_(rig),
      config_(config),
      backend_(backend == Backend::kAuto ? (context ? Backend::kVulkan : Backend::kCpu) : backend),
      cameras_(rig.RgbCameraIndices()),
      projection_(model, rig, cameras_, TrackingGaussians(model, config.forearm, config.fingertips)) {
  if (cameras_.empty()) throw Error(rig.source + ": the rig has no RGB camera for the SoG tracker");
  if (backend_ == Backend::kVulkan) {
    if (!context) throw Error("SoG tracker: the Vulkan backend needs a Vulkan context");
    quadtree_ = MakeVulkanQuadtreeBuilder(*context, config_.quadtree);
    similarity_ = MakeVulkanSimilarityEvaluator(*context, config_.similarity);
  } else {
    quadtree_ = MakeCpuQuadtreeBuilder(config_.quadtree);
    similarity_ = config_.similarity.double_precision    ? MakeCpuSimilarityEvaluator(config_.similarity)
                  : config_.similarity.shader_arithmetic ? MakeSimdSimilarityEvaluator(config_.similarity)
                                                         : MakePerLeafSimilarityEvaluator(config_.similarity);
  }
  background_hsv_.resize(cameras_.size());
  image_sogs_.resize(cameras_.size());
  camera_sogs_.resize(cameras_.size());
  for (size_t c = 0; c < cameras_.size(); ++c) {
    image_sogs_[c].width = rig_.cameras[cameras_[c]].width;
    image_sogs_[c].height = rig_.cameras[cameras_[c]].height;
    camera_sogs_[c].image = &image_sogs_[c];
  }
}

SogTracker::~SogTracker() = default;

void SogTracker::SetBackgrounds(const std::vector<cv::Mat>& bgr) {
  if (bgr.size() != cameras_.size()) {
    throw Error("SoG tracker: " + std::to_string(bgr.size()) + " background images for " +
                std::to_string(cameras_.size()) + " RGB cameras");
  }
  for (size_t c = 0; c < cameras_.size(); ++c) {
    background_hsv_[c].release();
    if (bgr[c].empty()) continue;
    const Camera& cam = rig_.cameras[cameras_[c]];
    if (bgr[c].cols != cam.width || bgr[c].rows != cam.height) {
      throw Error("background of camera " + cam.name + ": " + std::to_string(bgr[c].cols) + "x" +
                  std::to_string(bgr[c].rows) + " but the rig says " + std::to_string(cam.width) +
                  "x" + std::to_string(cam.height));
    }
    hsv_.Convert(bgr[c], &background_hsv_[c]);
  }
}

void SogTracker::SetImages(const FrameSet& frame) {
  times_ = SogStageTimes{};
  std::vector<QuadtreeImage> batch;  // Vulkan: every present camera in one submission
  for (size_t c = 0; c < cameras_.size(); ++c) {
    ImageSoG& sog = image_sogs_[c];
    const bool present = c < frame.rgb.size() && !frame.rgb[c].empty() &&
                         (c >= frame.rgb_present.size() || frame.rgb_present[c]);
    if (!present) {
      sog.gaussians.clear();  // a missing camera contributes nothing this frame
      sog.background.clear();
      continue;
    }
    const Camera& cam = rig_.cameras[cameras_[c]];
    if (frame.rgb[c].cols != cam.width || frame.rgb[c].rows != cam.height) {
      throw Error("frame " + std::to_string(frame.index) + ", camera " + cam.name + ": image is " +
                  std::to_string(frame.rgb[c].cols) + "x" + std::to_string(frame.rgb[c].rows) +
                  " but the rig says " + std::to_string(cam.width) + "x" + std::to_string(cam.height));
    }
    if (backend_ == Backend::kVulkan) {
      batch.push_back({&frame.rgb[c], &background_hsv_[c], &sog});
      continue;
    }
    auto t0 = std::chrono::steady_clock::now();
    hsv_.Convert(frame.rgb[c], &hsv_scratch_);
    times_.hsv_ms += MsSince(t0);
    t0 = std::chrono::steady_clock::now();
    quadtree_->Build(hsv_scratch_, background_hsv_[c], &sog);
    times_.image_sog_ms += MsSince(t0);
  }
  if (!batch.empty()) {
    // The HSV images stay on the device; image_sog_ms covers the conversion too.
    const auto t0 = std::chrono::steady_clock::now();
    quadtree_->BuildFromBgr(batch);
    times_.image_sog_ms += MsSince(t0);
  }
  for (ImageSoG& sog : image_sogs_) KeepBackgroundNearForeground(config_.background_reach_px, &sog);
}

void SogTracker::SetImageSoGs(const std::vector<ImageSoG>& sogs) {
  if (sogs.size() != cameras_.size()) {
    throw Error("SoG tracker: " + std::to_string(sogs.size()) + " image SoGs for " +
                std::to_string(cameras_.size()) + " RGB cameras");
  }
  times_ = SogStageTimes{};
  image_sogs_ = sogs;
  for (ImageSoG& sog : image_sogs_) KeepBackgroundNearForeground(config_.background_reach_px, &sog);
}

int SogTracker::ImageGaussianCount() const {
  int n = 0;
  for (const ImageSoG& s : image_sogs_) n += static_cast<int>(s.gaussians.size());
  return n;
}

SogEnergy SogTracker::Evaluate(const Pose& pose) {
  projection_.Project(pose, &camera_sogs_);
  for (size_t c = 0; c < cameras_.size(); ++c) camera_sogs_[c].image = &image_sogs_[c];
  similarity_->Evaluate(camera_sogs_, &similarity_result_);
  SogEnergy e;
  Pose limit_gradient;
  e.limits = JointLimitEnergy(model_, pose, &limit_gradient);
  const double w_l = config_.optimiser.limit_weight;
  const double e_self = similarity_result_.e_self;
  if (e_self > 0) {  // no image Gaussian at all: nothing to fit, ε = −w_l E_lim
    e.similarity = similarity_result_.e_sim / e_self;
    e.gradient = projection_.ChainRule(similarity_result_.gradient) / e_self;
  }
  e.value = e.similarity - w_l * e.limits;
  e.gradient -= w_l * limit_gradient;
  return e;
}

// The step of one conditioned gradient-ascent iteration (after Stoll et al. 2011, Sec. 4): every
// parameter k moves by its own step length λ_k in the direction of its gradient component,
//   Δθ_k = λ_k · sign(g_k) · min(1, |g_k| / rms_G),
// rms_G the root mean square of g over k's group (translation, rotation, fingers): a component
// well below its group's typical size moves proportionally less, so that parameters the images
// barely constrain do not random-walk. The caller has zeroed the components that push a parameter
// held at a joint limit further out, so the clamp does not swallow the step.
Pose SogTracker::AscentStep(const Pose& pose, const Pose& gradient, const Pose& step_length) const {
  Pose step = Pose::Zero();
  for (const Group& group : {kTranslation, kRotation, kFingers}) {
    const double rms = gradient.segment(group.first, group.count).norm() / std::sqrt(double(group.count));
    if (rms == 0) continue;
    for (int k = group.first; k < group.first + group.count; ++k) {
      const double g = gradient[k];
      if (g != 0) step[k] = std::copysign(step_length[k] * std::min(1.0, std::abs(g) / rms), g);
    }
  }
  return ClampToLimits(model_, pose + step);
}

OptimiseResult SogTracker::Optimise(const Pose& start) {
  RequireFinite(start, "SoG tracker start pose");
  const auto t0 = std::chrono::steady_clock::now();
  OptimiseStart s;
  s.pose = ClampToLimits(model_, start);
  s.energy = Evaluate(s.pose);
  times_.optimise_ms += MsSince(t0);
  return Optimise(s);
}

OptimiseStart SogTracker::ChooseStart(const Pose& extrapolated, const Pose& last) {
  RequireFinite(extrapolated, "SoG tracker start pose");
  RequireFinite(last, "SoG tracker last pose");
  const auto t0 = std::chrono::steady_clock::now();
  OptimiseStart s{extrapolated, Evaluate(ClampToLimits(model_, extrapolated))};
  if (last != extrapolated && ImageGaussianCount() > 0) {
    SogEnergy at_last = Evaluate(ClampToLimits(model_, last));
    if (at_last.value > s.energy.value) s = OptimiseStart{last, std::move(at_last)};
  }
  times_.optimise_ms += MsSince(t0);
  return s;
}

// Gradient ascent with a step length per parameter, adapted as in Stoll et al. 2011 (after
// Rprop): after an accepted step, λ_k grows by `grow` where g_k kept its sign since the last
// accepted step and shrinks by `shrink` where it flipped (an overshoot); a step that does not
// raise ε is rejected and every λ_k shrinks. λ_k starts at its group's step (translation_step_mm,
// rotation_step_rad, finger_step_rad) and stays within [min_step_multiplier, max_step_multiplier]
// times it. Stops after max_iterations evaluations, when every λ_k has shrunk to its minimum, or
// when an accepted step gains less than relative_tolerance · |ε|.
OptimiseResult SogTracker::Optimise(const OptimiseStart& start) {
  const auto t0 = std::chrono::steady_clock::now();
  const OptimiserOptions& o = config_.optimiser;
  OptimiseResult r;
  r.pose = ClampToLimits(model_, start.pose);
  SogEnergy best = start.energy;
  r.iterations = 1;
  Pose step = Pose::Zero(), min_step = Pose::Zero(), max_step = Pose::Zero();
  for (const auto& [group, scale] : {std::pair{kTranslation, o.translation_step_mm},
                                     std::pair{kRotation, o.rotation_step_rad},
                                     std::pair{kFingers, o.finger_step_rad}}) {
    step.segment(group.first, group.count).setConstant(scale);
    min_step.segment(group.first, group.count).setConstant(o.min_step_multiplier * scale);
    max_step.segment(group.first, group.count).setConstant(o.max_step_multiplier * scale);
  }
  Pose last_gradient = Pose::Zero();  // of the last accepted step; zero after a rejection
  while (r.iterations < o.max_iterations) {
    Pose g = best.gradient;
    for (int k = 0; k < kNumParams; ++k) {
      const ParamLimit& l = model_.limits[k];
      if ((r.pose[k] >= l.upper && g[k] > 0) || (r.pose[k] <= l.lower && g[k] < 0)) g[k] = 0;
      const double agreement = g[k] * last_gradient[k];
      if (agreement > 0) step[k] = std::min(step[k] * o.grow, max_step[k]);
      if (agreement < 0) step[k] = std::max(step[k] * o.shrink, min_step[k]);
    }
    const Pose trial_pose = AscentStep(r.pose, g, step);
    const SogEnergy trial = Evaluate(trial_pose);
    ++r.iterations;
    if (trial.value > best.value && Finite(trial.gradient)) {
      const double gain = trial.value - best.value;
      r.pose = trial_pose;
      best = trial;
      last_gradient = g;
      if (gain < o.relative_tolerance * std::abs(best.value)) {
        r.converged = true;
        break;
      }
    } else {
      step = (step * o.shrink).cwiseMax(min_step);
      last_gradient.setZero();
      if ((step.array() <= min_step.array()).all()) {
        r.converged = true;
        break;
      }
    }
  }
  r.energy = best.value;
  times_.optimise_ms += MsSince(t0);
  return r;
}

OptimiseResult SogTracker::SearchFinger(const OptimiseResult& current, Finger f) {
  // Parameters 0 and 2, 3 of a finger's four are its flexions on every finger (the thumb:
  // CMC, MCP, IP; the others: MCP, PIP, DIP); 1 is the abduction.
  static constexpr double kLevels[] = {0.1, 0.5, 0.9};  // fractions of a joint's range
  const auto t0 = std::chrono::steady_clock::now();
  const int first = FingerParam(f);
  auto at_level = [&](int k, double level) {
    const ParamLimit& l = model_.limits[first + k];
    return l.lower + level * (l.upper - l.lower);
  };
  OptimiseStart best;  // a candidate only once its ε beats current.energy
  best.energy.value = current.energy;
  int evaluations = 0;
  for (double base : kLevels) {
    for (double distal : kLevels) {
      Pose candidate = current.pose;
      candidate[first] = at_level(0, base);
      candidate[first + 2] = at_level(2, distal);
      candidate[first + 3] = at_level(3, distal);
      const SogEnergy e = Evaluate(candidate);
      ++evaluations;
      if (e.value > best.energy.value && Finite(e.gradient)) best = {candidate, e};
    }
  }
  times_.optimise_ms += MsSince(t0);
  OptimiseResult out = current;
  if (best.energy.value > current.energy) {
    const OptimiseResult refined = Optimise(best);
    evaluations += refined.iterations;
    if (refined.energy > current.energy) out = refined;
  }
  out.iterations = current.iterations + evaluations;
  return out;
}

void SogSequenceTracker::Reset(const Pose& initial) {
  RequireFinite(initial, "initial pose");
  history_.assign(1, initial);
  started_ = false;
  next_finger_ = 0;
}

Pose SogSequenceTracker::StartPose() const {
  if (history_.empty()) throw Error("SoG sequence tracker: no initial pose (call Reset first)");
  if (history_.size() < 2) return history_.back();
  const double alpha = tracker_->config().optimiser.extrapolation;
  const Pose& last = history_[history_.size() - 1];
  const Pose& before = history_[history_.size() - 2];
  return last + alpha * (last - before);
}

SequenceFrameResult SogSequenceTracker::Track(const FrameSet& frame) {
  tracker_->SetImages(frame);
  const OptimiseStart start = tracker_->ChooseStart(StartPose(), history_.back());
  last_start_ = start.pose;
  SequenceFrameResult out;
  if (tracker_->ImageGaussianCount() == 0) {
    out.pose = history_.back();  // nothing to fit to: keep the last pose
  } else {
    OptimiseResult r = tracker_->Optimise(start);
    for (int k = 0; k < tracker_->config().search.fingers_per_frame; ++k) {
      r = tracker_->SearchFinger(r, static_cast<Finger>(next_finger_));
      next_finger_ = (next_finger_ + 1) % kNumFingers;
    }
    out.pose = r.pose;
    out.energy = r.energy;
    out.iterations = r.iterations;
    out.tracked = true;
  }
  // The first result replaces the initial pose, so that the velocity starts at zero.
  if (!started_) history_.clear();
  started_ = true;
  history_.push_back(out.pose);
  if (history_.size() > 2) history_.erase(history_.begin());
  return out;
}

}  // namespace handtrack
