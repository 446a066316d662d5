#pragma once

// The tracker that `track --method` names, built once for a rig and fed one FrameSet at a time,
// so that offline `track DIR` and live `track --live` run exactly the same code per frame.
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "discriminative/discriminative_estimator.h"
#include "discriminative/global_pose_retrieval.h"
#include "fusion/hybrid_tracker.h"
#include "generative/sog_tracker.h"
#include "generative/tracker_config.h"
#include "gpu/backend.h"
#include "gpu/context.h"
#include "handtrack/pose.h"
#include "io/dataset.h"
#include "model/hand_model.h"
#include "rig/rig.h"

namespace handtrack::app {

// What selects and configures the tracker (the `track` flags of the same names).
struct MethodOptions {
  std::string method = "hybrid";  // hybrid | sog | sog+gpimage
  std::string backend = "auto";   // auto | cpu | vulkan (gpu/backend.h)
  std::string device;             // a Vulkan device name or index; empty: the first
  std::string model;              // hand model file; empty: the built-in config/hand_model.yaml
  std::string config;             // tracker config; empty: the built-in config/tracker.yaml
  std::string detector;           // fingertip detector model; empty: the built-in one
  std::string discriminative_config;  // empty: the built-in config/discriminative.yaml
  std::vector<double> box;        // workspace box (mm, 6 numbers); empty: the config's or the default
};

// Throws Error unless `method` is hybrid, sog or sog+gpimage.
void CheckMethodName(const std::string& method);

// One frame's outcome, whichever method ran.
struct MethodFrame {
  Pose pose = Pose::Zero();
  std::string winner;   // the poses file's column: sog, discriminative, gpimage, no_hand, none
  bool tracked = false; // false: the last pose was kept (no hand or no image)
  int iterations = 0;   // optimiser iterations (sog)
  HybridTimes times;    // the fusion's stages (hybrid, sog+gpimage)
};

class MethodTracker {
 public:
  // Loads the model, the configs and (for the fusions) the depth estimators, and opens the
  // backend. The fusions need a depth camera in `rig` (Error naming `rig_name` otherwise).
  MethodTracker(const MethodOptions& options, const Rig& rig, const std::string& rig_name);
  ~MethodTracker();

  // Each RGB camera's static background (rig order of RgbCameraIndices; empty Mat: none).
  void SetBackgrounds(const std::vector<cv::Mat>& backgrounds);
  // The first frame starts from `initial`.
  void Reset(const Pose& initial);
  // The first pose comes from depth: the fusions wait for their depth estimator; sog puts the rest
  // pose on the first palm frame that depth shows. Until then frames are "no_hand". Error for sog
  // on a rig without depth.
  void ResetFromDepth();
  MethodFrame Track(const FrameSet& frame);

  const std::string& method() const { return options_.method; }
  bool fusion() const { return fusion_ != nullptr; }
  Backend backend() const { return backend_; }
  // The Vulkan device's name, or "cpu".
  std::string device_name() const;
  const gpu::Context* context() const { return context_.get(); }
  const HandModel& model() const { return model_; }
  const SogTracker& sog() const { return *sog_; }

 private:
  std::optional<Pose> RestPoseOnPalm(const FrameSet& frame);

  MethodOptions options_;
  const Rig& rig_;
  HandModel model_;
  std::unique_ptr<gpu::Context> context_;
  Backend backend_ = Backend::kCpu;
  std::unique_ptr<SogTracker> sog_;
  std::unique_ptr<DiscriminativeEstimator> discriminative_;
  std::optional<GlobalPoseDatabase> global_database_;
  std::unique_ptr<GlobalPoseRetrieval> global_image_;
  std::unique_ptr<SogSequenceTracker> sequence_;
  std::unique_ptr<HybridTracker> fusion_;
  bool sog_waits_for_palm_ = false;  // sog after ResetFromDepth, until depth shows a palm
  Pose last_pose_ = Pose::Zero();
};

}  // namespace handtrack::app
