#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "common/worker_thread.h"
#include "discriminative/discriminative_estimator.h"
#include "discriminative/global_pose_retrieval.h"
#include "generative/sog_tracker.h"
#include "handtrack/pose.h"
#include "io/dataset.h"
#include "rig/rig.h"

namespace handtrack {

// Which estimate a frame's pose comes from (the poses file's last column).
enum class Winner {
  kSog,             // Θ_G: the generative tracker from the extrapolated pose
  kDiscriminative,  // Θ_D: the generative tracker from the discriminative pose Θ~_D
  kGlobalImage,     // the generative tracker from the global pose-image retrieval (sog+gpimage)
  kNoHand,          // depth shows no hand: the last pose is kept
  kNoImage,         // no image Gaussian in any camera: the last pose is kept
};
// "sog", "discriminative", "gpimage", "no_hand", "none"
const char* WinnerName(Winner winner);

struct HybridOptions {
  // Run the discriminative estimator on a second thread while the first generative run
  // (HSV, quadtree, optimisation from the extrapolated pose) goes on. Only with the CPU backend:
  // the Vulkan context's queue is not shared between threads.
  bool concurrent = true;
  // Re-acquisition: after a frame without a hand the generative start is the discriminative pose
  // alone, when the retrieval gives one (the extrapolated pose is stale).
  bool reacquire_from_discriminative = true;
};

// Milliseconds of the last Track call per stage.
struct HybridTimes {
  double discriminative_ms = 0;  // the whole discriminative stage (its own thread when concurrent)
  double image_sog_ms = 0;       // HSV + quadtree, all cameras
  double sog_ms = 0;             // optimisation from the extrapolated pose
  double sog_from_discriminative_ms = 0;  // optimisation from Θ~_D
  double total_ms = 0;           // wall clock of the frame
};

struct HybridFrameResult {
  Pose pose = Pose::Zero();      // Θ_F
  double energy = 0;             // ε(Θ_F); 0 when nothing was optimised
  Winner winner = Winner::kSog;
  double energy_sog = 0;         // ε(Θ_G)
  double energy_discriminative = 0;  // ε(Θ_D); 0 when there was no Θ~_D
  Pose pose_sog = Pose::Zero();             // Θ_G; zero when it was not run
  Pose pose_discriminative = Pose::Zero();  // Θ_D; zero when there was no Θ~_D
  std::optional<Pose> discriminative_start; // Θ~_D completed by Eq. 6 (the second run's start)
  int iterations_sog = 0;             // energy evaluations of the run from the extrapolated pose
  int iterations_discriminative = 0;  // ... of the run from Θ~_D
  DiscriminativeResult discriminative;  // the part-based estimator's result (hybrid)
  GlobalRetrievalResult global_image;   // the global pose-image retrieval's (sog+gpimage)
  HybridTimes times;
};

// The hybrid tracker (paper Section 6): every frame the generative tracker runs from the
// extrapolated pose Θ0 = Θ(t-1) + α (Θ(t-1) - Θ(t-2)) and gives Θ_G; the discriminative
// estimator gives Θ~_D from depth, whose missing parameters (the fingers it does not fix) are
// taken from Θ0 (Eq. 6); a second generative run from that pose gives Θ_D; the frame's pose is
// the one with the higher ε (Eq. 8). Without a hand in depth the last pose is kept and the
// frame says so; the next frame with a hand starts from the discriminative pose (re-acquisition).
class HybridTracker {
 public:
  // All must outlive the tracker; `rig` must have a depth camera (Error otherwise).
  HybridTracker(SogTracker* sog, DiscriminativeEstimator* discriminative, const Rig& rig,
                const HybridOptions& options = {});
  // The paper's comparison sog+gpimage: the same fusion with the second generative run started
  // from the whole-hand pose that global pose-image retrieval gives (no Eq. 6 completion needed).
  HybridTracker(SogTracker* sog, const GlobalPoseRetrieval* global_image, const Rig& rig,
                const HybridOptions& options = {});

  // The first frame starts from `initial` (Error if not finite).
  void Reset(const Pose& initial);
  // The first frame waits for the discriminative estimator: until depth gives a pose, frames are
  // kNoHand with `fallback` as their pose.
  void ResetWithoutPose(const Pose& fallback);

  // One frame. `frame.depth` must be present (a frame whose depth is missing counts as one
  // without a hand).
  HybridFrameResult Track(const FrameSet& frame);

 private:
  Pose Extrapolated() const;
  void Push(const Pose& pose);
  // Runs the depth estimator on `frame` into `out` (discriminative or global_image); false when
  // depth shows no hand.
  bool EstimateFromDepth(const FrameSet& frame, HybridFrameResult* out);
  // The second generative run's start, from what EstimateFromDepth found.
  std::optional<Pose> DepthStart(const HybridFrameResult& r, const Pose& extrapolated) const;

  SogTracker* sog_;
  DiscriminativeEstimator* discriminative_ = nullptr;
  const GlobalPoseRetrieval* global_image_ = nullptr;
  const Camera& depth_camera_;
  HybridOptions options_;
  std::vector<Pose> history_;  // the last two frames' poses (one before the first frame)
  bool lost_ = false;          // the last frame had no hand (or there was no start pose yet)
  std::unique_ptr<WorkerThread> depth_worker_;  // runs EstimateFromDepth when concurrent
};

// The angles (x, y, z) of the rotation R = Rz(z) Ry(y) Rx(x) that `xyz` gives which lie nearest
// to `reference` (Euclidean in radians). The same rotation has many angle triples: each angle
// may change by 2π, and (x, y, z) -> (x + π, π − y, z + π) gives the other branch. The depth
// estimators return their rotation in one fixed range (EulerZYX: angles in [−π, π], y within
// ±π/2), but a hand whose palm faces the depth camera has x near ±π (PalmTowardDepthCamera),
// right at that range's boundary, and the tracked angles go on past it. A depth pose taken as it
// is makes the pose history jump by 2π, and the next frame's extrapolation Θ0 (Section 6) then
// turns the hand by half a turn (measured: 28 such jumps in the seven Dexter 1 replays).
Eigen::Vector3d NearestEquivalentRotation(const Eigen::Vector3d& xyz, const Eigen::Vector3d& reference);

// Θ~_D completed by Eq. 6: the global parameters from Θ~_D, each finger from Θ~_D where it is
// fixed, from `extrapolated` elsewhere. When the retrieval labelled no fingertip but depth gave a
// palm frame, the global part comes from the palm frame alone (GlobalPoseFromPalmFrame) and every
// finger from `extrapolated`. The global rotation is written with the angles nearest to
// `extrapolated`'s (NearestEquivalentRotation). nullopt without a palm frame.
std::optional<Pose> CompleteDiscriminativePose(const DiscriminativeResult& discriminative,
                                               const HandModel& model, const Pose& extrapolated);

}  // namespace handtrack
