#include "app/method_tracker.h"


#include "discriminative/discriminative_config.h"
#include "discriminative/palm_frame.h"
#include "handtrack/error.h"
#include "model/model_io.h"

namespace handtrack::app {
namespace {

// The backend the options ask for, with its Vulkan context (null for the CPU). --backend auto uses
// Vulkan on a hardware GPU only (gpu/backend.h); an explicit vulkan or --device must succeed.
Backend OpenBackend(const MethodOptions& o, std::unique_ptr<gpu::Context>* context) {
  const Backend wanted = ParseBackend(o.backend);
  if (wanted == Backend::kCpu) return Backend::kCpu;
  gpu::ContextOptions options = gpu::ContextOptions::FromEnvironment();
  if (!o.device.empty()) options.device = o.device;
  try {
    *context = std::make_unique<gpu::Context>(options);
  } catch (const Error&) {
    if (wanted == Backend::kVulkan || !o.device.empty()) throw;
    return Backend::kCpu;
  }
  if (wanted == Backend::kAuto && o.device.empty() && (*context)->info().type == "cpu") {
    context->reset();  // a software rasteriser (lavapipe): the CPU path is faster
    return Backend::kCpu;
  }
  return Backend::kVulkan;
}

// The discriminative estimator's options for tracking: --discriminative-config (or the built-in
// config/discriminative.yaml), always segmenting inside a workspace box, so that a hand that
// leaves it is "no hand" rather than the nearest piece of the room: --box, else the config's box,
// else the default WorkspaceBox.
DiscriminativeOptions DiscriminativeSettings(const MethodOptions& o) {
  DiscriminativeOptions options = o.discriminative_config.empty()
                                      ? DefaultDiscriminativeConfig()
                                      : LoadDiscriminativeConfig(o.discriminative_config);
  if (!o.box.empty()) options.segmentation.box = ParseWorkspaceBox(o.box, "--box");
  if (!options.segmentation.box) options.segmentation.box = WorkspaceBox{};
  return options;
}

}  // namespace

void CheckMethodName(const std::string& method) {
  if (method != "sog" && method != "hybrid" && method != "sog+gpimage") {
    throw Error("--method: '" + method + "' is not hybrid, sog or sog+gpimage");
  }
}

MethodTracker::MethodTracker(const MethodOptions& options, const Rig& rig, const std::string& rig_name)
    : options_(options), rig_(rig) {
  CheckMethodName(options_.method);
  ParseBackend(options_.backend);  // a bad flag fails before any work
  const bool needs_depth = options_.method != "sog";
  if (needs_depth && rig_.DepthCameraIndex() < 0) {
    throw Error(rig_name + " has no depth camera: --method " + options_.method +
                " needs depth images (--method sog runs on the RGB cameras alone)");
  }
  const TrackerConfig config = options_.config.empty() ? DefaultTrackerConfig() : LoadTrackerConfig(options_.config);
  model_ = options_.model.empty() ? DefaultHandModel() : LoadHandModel(options_.model);
  backend_ = OpenBackend(options_, &context_);
  sog_ = std::make_unique<SogTracker>(model_, rig_, config, backend_, context_.get());
  if (options_.method == "sog+gpimage") {
    global_database_ = GlobalPoseDatabase::Build(model_, rig_.cameras[rig_.DepthCameraIndex()]);
    GlobalRetrievalOptions retrieval;
    retrieval.segmentation = DiscriminativeSettings(options_).segmentation;
    global_image_ = std::make_unique<GlobalPoseRetrieval>(*global_database_, retrieval);
  }
  // sog needs the part-based estimator only to find the first palm (ResetFromDepth).
  if (options_.method == "hybrid" || (options_.method == "sog" && rig_.DepthCameraIndex() >= 0)) {
    const DetectorModel detector =
        options_.detector.empty() ? DefaultDetectorModel() : LoadDetectorModel(options_.detector);
    discriminative_ = std::make_unique<DiscriminativeEstimator>(model_, detector, DiscriminativeSettings(options_),
                                                                backend_, context_.get());
  }
  if (options_.method == "hybrid") {
    fusion_ = std::make_unique<HybridTracker>(sog_.get(), discriminative_.get(), rig_);
  } else if (global_image_) {
    fusion_ = std::make_unique<HybridTracker>(sog_.get(), global_image_.get(), rig_);
  } else {
    sequence_ = std::make_unique<SogSequenceTracker>(sog_.get());
  }
}

MethodTracker::~MethodTracker() = default;

std::string MethodTracker::device_name() const { return context_ ? context_->info().name : std::string("cpu"); }

void MethodTracker::SetBackgrounds(const std::vector<cv::Mat>& backgrounds) { sog_->SetBackgrounds(backgrounds); }

void MethodTracker::Reset(const Pose& initial) {
  sog_waits_for_palm_ = false;
  last_pose_ = initial;
  if (fusion_) fusion_->Reset(initial);
  else sequence_->Reset(initial);
}

void MethodTracker::ResetFromDepth() {
  last_pose_ = RestPose(model_);
  if (fusion_) {
    fusion_->ResetWithoutPose(last_pose_);
    return;
  }
  if (!discriminative_) {
    throw Error("the rig has no depth camera to find the palm in: give the first pose (--init gt or --init-pose)");
  }
  discriminative_->Reset();
  sog_waits_for_palm_ = true;
}

// The rest pose placed on the palm frame that depth shows in `frame`; nullopt without a hand.
std::optional<Pose> MethodTracker::RestPoseOnPalm(const FrameSet& frame) {
  if (!frame.depth_present) return std::nullopt;
  const DiscriminativeResult r = discriminative_->Estimate(frame.depth, rig_.cameras[rig_.DepthCameraIndex()]);
  if (!r.palm) return std::nullopt;
  Pose pose = RestPose(model_, Eigen::Vector3d::Zero());
  pose.head<kNumGlobalParams>() = GlobalPoseFromPalmFrame(model_, *r.palm).head<kNumGlobalParams>();
  discriminative_->Reset();
  return pose;
}

MethodFrame MethodTracker::Track(const FrameSet& frame) {
  MethodFrame out;
  if (fusion_) {
    const HybridFrameResult r = fusion_->Track(frame);
    out.pose = r.pose;
    out.winner = WinnerName(r.winner);
    out.tracked = r.winner != Winner::kNoHand && r.winner != Winner::kNoImage;
    out.times = r.times;
    return out;
  }
  if (sog_waits_for_palm_) {
    const std::optional<Pose> start = RestPoseOnPalm(frame);
    if (!start) {
      out.pose = last_pose_;
      out.winner = WinnerName(Winner::kNoHand);
      return out;
    }
    sequence_->Reset(*start);
    sog_waits_for_palm_ = false;
  }
  const SequenceFrameResult r = sequence_->Track(frame);
  out.pose = r.pose;
  out.winner = r.tracked ? "sog" : "none";
  out.tracked = r.tracked;
  out.iterations = r.iterations;
  last_pose_ = r.pose;
  return out;
}

}  // namespace handtrack::app
