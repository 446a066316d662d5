// The generative tracker stage: model projection + chain rule, the objective ε(Θ) and its
// gradient, the optimiser and the sequence tracker (generative/sog_tracker.h).
#include "generative/sog_tracker.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "generative/model_projection.h"
#include "generative/tracker_config.h"
#include "gpu/vulkan_test_env.h"
#include "handtrack/error.h"
#include "model/joint_limits.h"
#include "model/kinematics.h"
#include "model/model_io.h"
#include "model/model_test_util.h"
#include "render/renderer.h"
#include "rig/rig.h"

namespace handtrack {
namespace {

// The hand in the default rig's workspace, palm toward the cameras (the first frame of
// `handtrack synth --motion flexex1`).
Pose ViewedPose(const HandModel& model) {
  Pose p = RestPose(model, Eigen::Vector3d(28.7, 96.3, 370.3));
  p[kRx] = 3.48;
  p[kRy] = -0.19;
  p[kRz] = 0.11;
  return p;
}

// Near ViewedPose, with every angle inside its limits, away from them by `margin` rad.
Pose RandomPose(const HandModel& model, std::mt19937& rng, double margin = 0.05) {
  Pose p = ViewedPose(model);
  std::uniform_real_distribution<double> u(0, 1);
  p[kTx] += 40 * (u(rng) - 0.5);
  p[kTy] += 40 * (u(rng) - 0.5);
  p[kTz] += 40 * (u(rng) - 0.5);
  for (int k = kRx; k <= kRz; ++k) p[k] += 0.4 * (u(rng) - 0.5);
  for (int k = kNumGlobalParams; k < kNumParams; ++k) {
    const ParamLimit& l = model.limits[k];
    const double lo = l.lower + margin, hi = std::min(l.upper - margin, l.lower + 1.0);
    p[k] = lo + (hi - lo) * u(rng);
  }
  return p;
}

// One frame of the rendered hand at `pose`, RGB cameras only (RgbCameraIndices order), and the
// backgrounds.
struct Scene {
  FrameSet frame;
  std::vector<cv::Mat> backgrounds;
};

Scene Render(const HandModel& model, const Rig& rig, const Pose& pose, bool noise = true) {
  const Renderer renderer(model, rig, noise ? RenderOptions() : NoNoise(), 7);
  const RenderedFrame r = renderer.Render(pose, 0);
  Scene s;
  for (int c : rig.RgbCameraIndices()) {
    s.frame.rgb.push_back(r.rgb[c]);
    s.frame.rgb_present.push_back(true);
    s.backgrounds.push_back(renderer.Background(c));
  }
  return s;
}

using test::MeanSiteErrorMm;

// The default hand, rig and tracker configuration, which the tests below vary.
struct DefaultSetup {
  HandModel model_ = DefaultHandModel();
  Rig rig_ = DefaultRig();
  TrackerConfig config_ = DefaultTrackerConfig();
};

class SogTrackerTest : public ::testing::Test, protected DefaultSetup {
 protected:
  // How far (mean site error, mm) the optimiser drifts from `truth` when the frame rendered there
  // is held for five frames, each optimised from the last result.
  double HeldDriftMm(const TrackerConfig& config, const Pose& truth, const Scene& scene) const {
    SogTracker tracker(model_, rig_, config, Backend::kCpu, nullptr);
    tracker.SetBackgrounds(scene.backgrounds);
    tracker.SetImages(scene.frame);
    Pose pose = truth;
    for (int frame = 0; frame < 5; ++frame) pose = tracker.Optimise(pose).pose;
    return MeanSiteErrorMm(model_, pose, truth);
  }
};

// The analytic dε/dΘ (chain rule through Ψ and the kinematic Jacobians) against central finite
// differences of the CPU reference energy (double), over random images and poses.
TEST_F(SogTrackerTest, GradientMatchesCentralFiniteDifferences) {
  std::mt19937 rng(42);
  TrackerConfig reference = config_;
  reference.similarity.double_precision = true;
  SogTracker tracker(model_, rig_, reference, Backend::kCpu, nullptr);
  std::vector<double> relative_errors;
  for (int image = 0; image < 4; ++image) {
    const Pose truth = RandomPose(model_, rng);
    const Scene scene = Render(model_, rig_, truth);
    tracker.SetBackgrounds(scene.backgrounds);
    tracker.SetImages(scene.frame);
    ASSERT_GT(tracker.ImageGaussianCount(), 0);
    for (int trial = 0; trial < 4; ++trial) {
      // Near the truth, so that the energy has a gradient, but not at it.
      Pose pose = RandomPose(model_, rng);
      pose.head<kNumGlobalParams>() = truth.head<kNumGlobalParams>();
      pose[kTx] += 6;
      pose[kRz] += 0.05;
      pose.tail<20>() = 0.5 * (pose.tail<20>() + truth.tail<20>());
      const SogEnergy e = tracker.Evaluate(pose);
      for (int k = 0; k < kNumParams; ++k) {
        const double h = k < kRx ? 1e-3 : 1e-5;
        Pose plus = pose, minus = pose;
        plus[k] += h;
        minus[k] -= h;
        const double fd = (tracker.Evaluate(plus).value - tracker.Evaluate(minus).value) / (2 * h);
        const double scale = std::max({std::abs(fd), std::abs(e.gradient[k]), 1e-9});
        if (scale <= 1e-9) continue;  // a parameter that moves nothing visible
        relative_errors.push_back(std::abs(fd - e.gradient[k]) / scale);
      }
    }
  }
  std::sort(relative_errors.begin(), relative_errors.end());
  const double median = relative_errors[relative_errors.size() / 2];
  const double p90 = relative_errors[relative_errors.size() * 9 / 10];
  std::cout << "gradient check: " << relative_errors.size() << " components, median relative error "
            << median << ", 90th percentile " << p90 << "\n";
  EXPECT_LE(median, 1e-4);
}

// The chain rule alone: ModelProjection::ChainRule of a known 2D gradient equals the finite
// difference of Σ g · (x, y, σ) over the projected Gaussians.
TEST_F(SogTrackerTest, ChainRuleMatchesFiniteDifferencesOfProjection) {
  std::mt19937 rng(3);
  const std::vector<ModelGaussian> gaussians = TrackingGaussians(model_, config_.forearm, config_.fingertips);
  ModelProjection projection(model_, rig_, rig_.RgbCameraIndices(), gaussians);
  const Pose pose = RandomPose(model_, rng);
  std::vector<CameraSoG> cams;
  projection.Project(pose, &cams);
  std::vector<std::vector<Gradient2D>> g(cams.size());
  std::uniform_real_distribution<double> u(-1, 1);
  for (auto& cam : g) {
    cam.resize(gaussians.size());
    for (auto& x : cam) x = {u(rng), u(rng), u(rng)};
  }
  auto linear = [&](const Pose& p) {
    std::vector<CameraSoG> c;
    projection.Project(p, &c);
    double sum = 0;
    for (size_t i = 0; i < c.size(); ++i)
      for (size_t j = 0; j < c[i].model.size(); ++j)
        sum += g[i][j].dx * c[i].model[j].x + g[i][j].dy * c[i].model[j].y + g[i][j].dsigma * c[i].model[j].sigma;
    return sum;
  };
  projection.Project(pose, &cams);
  const Pose analytic = projection.ChainRule(g);
  for (int k = 0; k < kNumParams; ++k) {
    const double h = k < kRx ? 1e-3 : 1e-6;
    Pose plus = pose, minus = pose;
    plus[k] += h;
    minus[k] -= h;
    const double fd = (linear(plus) - linear(minus)) / (2 * h);
    EXPECT_NEAR(analytic[k], fd, 1e-5 * std::max(1.0, std::abs(fd))) << kParamNames[k];
  }
}

TEST_F(SogTrackerTest, ModelColoursConvertLikeImagePixels) {
  const HsvColour white = RgbToHsv(Eigen::Vector3d(1, 1, 1));
  EXPECT_EQ(white.h, 0);
  EXPECT_EQ(white.s, 0);
  EXPECT_FLOAT_EQ(white.v, 1);
  const HsvColour red = RgbToHsv(Eigen::Vector3d(1, 0, 0));
  EXPECT_EQ(red.h, 0);
  EXPECT_FLOAT_EQ(red.s, 1);
  const HsvColour blue = RgbToHsv(Eigen::Vector3d(0, 0, 1));
  EXPECT_NEAR(blue.h, 2.0 / 3.0, 1e-6);
}

// From a perturbed start the optimiser climbs ε and comes back toward the rendered pose. The
// perturbation is mostly global: a finger curled over the palm changes little in the image SoG
// (its leaves are already explained by the palm), so finger angles are recovered less well.
TEST_F(SogTrackerTest, OptimiseRecoversPerturbedPose) {
  std::mt19937 rng(11);
  SogTracker tracker(model_, rig_, config_, Backend::kCpu, nullptr);
  double before_sum = 0, after_sum = 0;
  for (int trial = 0; trial < 3; ++trial) {
    Pose truth = RandomPose(model_, rng, 0.1);
    truth.tail<20>() *= 0.4;  // a mostly open hand
    const Scene scene = Render(model_, rig_, truth);
    tracker.SetBackgrounds(scene.backgrounds);
    tracker.SetImages(scene.frame);
    Pose start = truth;
    start[kTx] += 8;
    start[kTy] -= 5;
    start[kRx] += 0.06;
    for (int k = kNumGlobalParams; k < kNumParams; ++k) start[k] += (k % 2 ? 0.05 : -0.05);
    start = ClampToLimits(model_, start);
    const OptimiseResult r = tracker.Optimise(start);
    EXPECT_GT(r.energy, tracker.Evaluate(start).value);
    EXPECT_TRUE(WithinLimits(model_, r.pose));
    EXPECT_LE(r.iterations, config_.optimiser.max_iterations);
    before_sum += MeanSiteErrorMm(model_, start, truth);
    after_sum += MeanSiteErrorMm(model_, r.pose, truth);
  }
  std::cout << "mean site error: start " << before_sum / 3 << " mm, optimised " << after_sum / 3 << " mm\n";
  // Measured: 13.1 mm -> 3.2 mm (10.1 mm with earlier energies). The optimum of ε itself lies a
  // few mm from the rendered pose (the tracking model's Gaussians are not the rendered mesh; see
  // the stage's notes), so only a decrease is asserted.
  EXPECT_LT(after_sum, before_sum);
}

TEST_F(SogTrackerTest, NonFiniteStartPoseIsAnError) {
  SogTracker tracker(model_, rig_, config_, Backend::kCpu, nullptr);
  Pose start = RestPose(model_);
  start[kIndexPipFlex] = std::nan("");
  EXPECT_THROW(tracker.Optimise(start), Error);
  start[kIndexPipFlex] = INFINITY;
  EXPECT_THROW(tracker.Optimise(start), Error);
  SogSequenceTracker sequence(&tracker);
  EXPECT_THROW(sequence.Reset(start), Error);
}

// A frame that is all background leaves no image Gaussian: the pose is kept, nothing is NaN.
TEST_F(SogTrackerTest, AllBackgroundFrameKeepsThePose) {
  const Scene scene = Render(model_, rig_, ViewedPose(model_));
  SogTracker tracker(model_, rig_, config_, Backend::kCpu, nullptr);
  tracker.SetBackgrounds(scene.backgrounds);
  FrameSet empty;
  empty.rgb = scene.backgrounds;
  empty.rgb_present.assign(scene.backgrounds.size(), true);
  SogSequenceTracker sequence(&tracker);
  const Pose initial = ViewedPose(model_);
  sequence.Reset(initial);
  const SequenceFrameResult r = sequence.Track(empty);
  EXPECT_FALSE(r.tracked);
  EXPECT_EQ(tracker.ImageGaussianCount(), 0);
  EXPECT_TRUE(r.pose.allFinite());
  EXPECT_EQ(r.pose, initial);
  const SogEnergy e = tracker.Evaluate(initial);  // no image: ε = 0, gradient 0, not NaN
  EXPECT_TRUE(std::isfinite(e.value));
  EXPECT_TRUE(e.gradient.allFinite());
}

// A camera without an image this frame contributes nothing; the others still track.
TEST_F(SogTrackerTest, MissingCameraIsSkipped) {
  const Pose truth = ViewedPose(model_);
  Scene scene = Render(model_, rig_, truth);
  SogTracker tracker(model_, rig_, config_, Backend::kCpu, nullptr);
  tracker.SetBackgrounds(scene.backgrounds);
  tracker.SetImages(scene.frame);
  const int all = tracker.ImageGaussianCount();
  scene.frame.rgb[1] = cv::Mat();
  scene.frame.rgb_present[1] = false;
  tracker.SetImages(scene.frame);
  EXPECT_GT(tracker.ImageGaussianCount(), 0);
  EXPECT_LT(tracker.ImageGaussianCount(), all);
  const OptimiseResult r = tracker.Optimise(truth);
  EXPECT_TRUE(r.pose.allFinite());
}

TEST_F(SogTrackerTest, ImageOfTheWrongSizeIsAnError) {
  Scene scene = Render(model_, rig_, ViewedPose(model_));
  SogTracker tracker(model_, rig_, config_, Backend::kCpu, nullptr);
  cv::Mat small(100, 100, CV_8UC3, cv::Scalar(0, 0, 0));
  scene.frame.rgb[2] = small;
  EXPECT_THROW(tracker.SetImages(scene.frame), Error);
  scene.backgrounds[0] = small;
  EXPECT_THROW(tracker.SetBackgrounds(scene.backgrounds), Error);
}

// Θ0 = Θ(t−1) + α (Θ(t−1) − Θ(t−2)) once two frames have been tracked; the initial pose before.
TEST_F(SogTrackerTest, SequenceExtrapolatesTheStartPose) {
  const Scene scene = Render(model_, rig_, ViewedPose(model_));
  SogTracker tracker(model_, rig_, config_, Backend::kCpu, nullptr);
  tracker.SetBackgrounds(scene.backgrounds);
  SogSequenceTracker sequence(&tracker);
  const Pose initial = [this] { Pose p = ViewedPose(model_); p[kTx] += 5; return p; }();
  sequence.Reset(initial);
  EXPECT_EQ(sequence.StartPose(), initial);
  const Pose a = sequence.Track(scene.frame).pose;
  EXPECT_EQ(sequence.StartPose(), a);
  const Pose b = sequence.Track(scene.frame).pose;
  const Pose expected = b + config_.optimiser.extrapolation * (b - a);
  EXPECT_TRUE(sequence.StartPose().isApprox(expected, 1e-12));
}

// A hand that stops: the extrapolation overshoots, and the last pose explains the new images
// better, so the frame starts there. A hand that keeps moving: the extrapolation is kept.
TEST_F(SogTrackerTest, SequenceStartsFromTheLastPoseWhenItFitsBetter) {
  SogTracker tracker(model_, rig_, config_, Backend::kCpu, nullptr);
  const Pose p0 = ViewedPose(model_);
  auto moved = [&](double dx) { Pose p = p0; p[kTx] += dx; return p; };
  const Scene a = Render(model_, rig_, p0), b = Render(model_, rig_, moved(12)),
              on = Render(model_, rig_, moved(30));
  const Scene& still = b;
  tracker.SetBackgrounds(a.backgrounds);
  for (const bool stops : {true, false}) {
    SogSequenceTracker sequence(&tracker);
    sequence.Reset(p0);
    sequence.Track(a.frame);
    const Pose last = sequence.Track(b.frame).pose;
    const Pose extrapolated = sequence.StartPose();
    ASSERT_GT(MeanSiteErrorMm(model_, extrapolated, last), 3.0);  // there is a velocity
    sequence.Track(stops ? still.frame : on.frame);
    EXPECT_EQ(sequence.last_start(), stops ? last : extrapolated) << (stops ? "stops" : "moves on");
  }
}

// ChooseStart takes whichever of the extrapolation and the last pose has the higher ε (both
// clamped), and Optimise from its result equals Optimise from the pose itself, bit for bit: the
// start's ε is evaluated once, not twice.
TEST_F(SogTrackerTest, ChooseStartTakesTheHigherEnergyAndOptimiseReusesIt) {
  SogTracker tracker(model_, rig_, config_, Backend::kCpu, nullptr);
  const Pose truth = ViewedPose(model_);
  const Scene scene = Render(model_, rig_, truth);
  tracker.SetBackgrounds(scene.backgrounds);
  tracker.SetImages(scene.frame);
  Pose far = truth;
  far[kTx] += 25;
  far[kRz] += 0.3;
  for (const bool last_is_truth : {true, false}) {
    const Pose& last = last_is_truth ? truth : far;
    const Pose& extrapolated = last_is_truth ? far : truth;
    const OptimiseStart start = tracker.ChooseStart(extrapolated, last);
    EXPECT_EQ(start.pose, truth) << "the pose whose images fit better";
    EXPECT_EQ(start.energy.value, tracker.Evaluate(ClampToLimits(model_, truth)).value);
    const OptimiseResult from_start = tracker.Optimise(start);
    const OptimiseResult from_pose = tracker.Optimise(truth);
    EXPECT_EQ(from_start.pose, from_pose.pose);
    EXPECT_EQ(from_start.energy, from_pose.energy);
    EXPECT_EQ(from_start.iterations, from_pose.iterations);
  }
  // Equal poses: one evaluation, that pose.
  EXPECT_EQ(tracker.ChooseStart(far, far).pose, far);
  Pose bad = truth;
  bad[kTy] = std::nan("");
  EXPECT_THROW(tracker.ChooseStart(bad, truth), Error);
  EXPECT_THROW(tracker.ChooseStart(truth, bad), Error);
}

// The background term (SimilarityOptions::background_weight): started at the rendered pose of
// flexex1's first frame, the optimiser drifts less far from it with the term than with the
// paper's energy, where model Gaussians over the background cost nothing.
TEST_F(SogTrackerTest, BackgroundTermKeepsTheOptimumNearerTheRenderedPose) {
  const Pose truth = ViewedPose(model_);
  const Scene scene = Render(model_, rig_, truth);
  TrackerConfig paper = config_;
  paper.similarity.background_weight = 0.0;
  const double drift[2] = {HeldDriftMm(paper, truth, scene), HeldDriftMm(config_, truth, scene)};
  std::cout << "drift from the rendered pose over 5 frames: paper's energy " << drift[0]
            << " mm, with the background term " << drift[1] << " mm\n";
  // Measured: 3.94 mm -> 1.63 mm (before the fingertip Gaussians 9.05 -> 6.87 mm).
  EXPECT_GT(config_.similarity.background_weight, 0.0);
  EXPECT_LT(drift[1], 0.8 * drift[0]);
}

// The tracking Gaussians: the model's, the forearm's on the palm, then one on each fingertip
// site with FingertipOptions' sigma and the distal phalanx's colour.
TEST_F(SogTrackerTest, TrackingGaussiansAddOneOnEachFingertip) {
  TrackerConfig off = config_;
  off.fingertips.enabled = false;
  const std::vector<ModelGaussian> without = TrackingGaussians(model_, off.forearm, off.fingertips);
  const std::vector<ModelGaussian> with = TrackingGaussians(model_, config_.forearm, config_.fingertips);
  ASSERT_EQ(without.size(), model_.gaussians.size() + config_.forearm.gaussians);
  ASSERT_EQ(with.size(), without.size() + kNumFingers);
  HandKinematics kinematics(model_);
  const Pose pose = ViewedPose(model_);
  kinematics.Update(pose);
  const auto sites = kinematics.Sites();
  for (int f = 0; f < kNumFingers; ++f) {
    const ModelGaussian& g = with[without.size() + f];
    const int tip = model_.tip_bone[f];
    EXPECT_EQ(g.bone, tip);
    EXPECT_LT((kinematics.PointOnBone(tip, g.offset) - sites[f]).norm(), 1e-9) << kFingerNames[f];
    EXPECT_DOUBLE_EQ(g.sigma, config_.fingertips.sigma_per_radius * model_.bones[tip].radius_distal);
    const auto distal = std::find_if(model_.gaussians.begin(), model_.gaussians.end(),
                                     [&](const ModelGaussian& m) { return m.bone == tip; });
    ASSERT_NE(distal, model_.gaussians.end());
    EXPECT_EQ(g.colour_rgb, distal->colour_rgb);
  }
}

// Held at the rendered open hand of flexex1's first frame, the optimiser slides the hand toward
// the fingertips without the fingertip Gaussians (the model's last Gaussian is mid-phalanx, the
// skin's tip beyond it uncovered), and stays near the pose with them.
TEST_F(SogTrackerTest, FingertipGaussiansKeepTheOpenHandInPlace) {
  const Pose truth = ViewedPose(model_);
  const Scene scene = Render(model_, rig_, truth);
  TrackerConfig without = config_;
  without.fingertips.enabled = false;
  const double drift[2] = {HeldDriftMm(without, truth, scene), HeldDriftMm(config_, truth, scene)};
  std::cout << "drift from the rendered open hand over 5 frames: without fingertip Gaussians "
            << drift[0] << " mm, with " << drift[1] << " mm\n";
  EXPECT_TRUE(config_.fingertips.enabled);
  EXPECT_LT(drift[1], 0.5 * drift[0]);  // measured: 6.87 -> 1.63 mm
}

double SiteErrorMm(const HandModel& model, const Pose& a, const Pose& b, Site site) {
  HandKinematics ka(model), kb(model);
  ka.Update(a);
  kb.Update(b);
  return (ka.Sites()[site] - kb.Sites()[site]).norm();
}

// A finger curled into the palm in the images but straight in the tracker's pose: the gradient
// ascent stays in the straight finger's basin, SearchFinger finds the curled one. A finger that
// is already right keeps its pose, and the search never returns a lower ε than it was given.
TEST_F(SogTrackerTest, SearchFingerBringsBackAFingerInTheWrongBasin) {
  Pose truth = ViewedPose(model_);
  const int index = FingerParam(Finger::kIndex);
  truth[index] = 0.8;      // MCP
  truth[index + 2] = 1.0;  // PIP
  truth[index + 3] = 0.6;  // DIP
  const Scene scene = Render(model_, rig_, truth);
  SogTracker tracker(model_, rig_, config_, Backend::kCpu, nullptr);
  tracker.SetBackgrounds(scene.backgrounds);
  tracker.SetImages(scene.frame);
  Pose straight = truth;
  straight.segment<4>(index).setZero();
  const OptimiseResult lost = tracker.Optimise(tracker.Optimise(straight).pose);
  const double lost_mm = SiteErrorMm(model_, lost.pose, truth, kIndexTip);
  ASSERT_GT(lost_mm, 30.0) << "the optimiser alone found the curled finger: the test shows nothing";

  const OptimiseResult found = tracker.SearchFinger(lost, Finger::kIndex);
  const double found_mm = SiteErrorMm(model_, found.pose, truth, kIndexTip);
  std::cout << "index fingertip: " << lost_mm << " mm after the optimiser, " << found_mm
            << " mm after the search (ε " << lost.energy << " -> " << found.energy << ")\n";
  EXPECT_GT(found.energy, lost.energy);
  EXPECT_LT(found_mm, 5.0);  // measured: 103.7 -> 1.1 mm
  EXPECT_TRUE(WithinLimits(model_, found.pose));
  EXPECT_GT(found.iterations, lost.iterations + 9) << "the nine candidates and the refinement count";

  // The thumb is where the images show it: the search keeps the pose or raises ε.
  const OptimiseResult thumb = tracker.SearchFinger(found, Finger::kThumb);
  EXPECT_GE(thumb.energy, found.energy);
  EXPECT_LT(SiteErrorMm(model_, thumb.pose, found.pose, kThumbTip), 3.0);
}

// The sequence tracker searches one finger a frame, in turn, by default; with the search off it
// is the plain optimisation.
TEST_F(SogTrackerTest, SequenceSearchesFingersInTurn) {
  const Pose truth = ViewedPose(model_);
  const Scene scene = Render(model_, rig_, truth);
  for (const int per_frame : {0, 1}) {
    TrackerConfig config = config_;
    config.search.fingers_per_frame = per_frame;
    SogTracker tracker(model_, rig_, config, Backend::kCpu, nullptr);
    tracker.SetBackgrounds(scene.backgrounds);
    SogSequenceTracker sequence(&tracker);
    sequence.Reset(truth);
    const SequenceFrameResult r = sequence.Track(scene.frame);
    const OptimiseResult plain = tracker.Optimise(truth);
    if (per_frame == 0) {
      EXPECT_EQ(r.pose, plain.pose);
      EXPECT_EQ(r.iterations, plain.iterations);
    } else {
      EXPECT_GE(r.energy, plain.energy);
      EXPECT_GE(r.iterations, plain.iterations + 9);
    }
  }
}

class SogTrackerVulkanTest : public testing::VulkanTest, protected DefaultSetup {};

// The CPU path of the similarity performs the shader's float operations in the shader's order
// (sog_energy_simd.cc), so on lavapipe, whose shader arithmetic is IEEE, the two backends'
// trackers take the same steps, restarts and finger searches: a sequence of a hand closing into
// a fist (where float rounding used to pick between two outcomes) is tracked to the same bits.
// On a GPU the backends agree only to the similarity tests' bounds.
TEST_F(SogTrackerVulkanTest, BothBackendsTrackTheSamePosesOnLavapipe) {
  HANDTRACK_VULKAN_CONTEXT(ctx, false);
  if (ctx->info().type != "cpu") GTEST_SKIP() << "bit-exact agreement is only expected on lavapipe";
  const Pose open = ViewedPose(model_);
  std::vector<Scene> frames;
  for (int t = 0; t < 8; ++t) {
    Pose p = open;
    p[kTx] += 2.0 * t;
    for (int k = kNumGlobalParams; k < kNumParams; ++k) {
      const ParamLimit& l = model_.limits[k];
      if (l.upper > 0.5) p[k] = std::clamp(0.12 * t, l.lower, l.upper);  // flexion toward a fist
    }
    frames.push_back(Render(model_, rig_, p));
  }
  SogTracker cpu(model_, rig_, config_, Backend::kCpu, nullptr);
  SogTracker gpu(model_, rig_, config_, Backend::kVulkan, ctx);
  cpu.SetBackgrounds(frames[0].backgrounds);
  gpu.SetBackgrounds(frames[0].backgrounds);
  SogSequenceTracker a(&cpu), b(&gpu);
  a.Reset(open);
  b.Reset(open);
  int iterations = 0;
  for (size_t t = 0; t < frames.size(); ++t) {
    const SequenceFrameResult ra = a.Track(frames[t].frame);
    const SequenceFrameResult rb = b.Track(frames[t].frame);
    iterations += ra.iterations;
    ASSERT_TRUE(ra.tracked && rb.tracked);
    EXPECT_EQ(ra.energy, rb.energy) << "frame " << t;
    EXPECT_EQ(ra.iterations, rb.iterations) << "frame " << t;
    for (int k = 0; k < kNumParams; ++k) EXPECT_EQ(ra.pose[k], rb.pose[k]) << "frame " << t << ", parameter " << k;
  }
  EXPECT_GT(iterations, 8 * 10);  // the optimiser really ran
}

// A misspelt key would leave its default in force with no sign of it: refused, with the nearest
// known key, in a section and at the top level.
TEST(TrackerConfigTest, UnknownKeysAreErrorsThatSuggestTheNearestKey) {
  const auto message = [](const std::string& text) {
    try {
      ParseTrackerConfig(text, "tracker.yaml");
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_EQ(message("%YAML:1.0\n---\noptimiser:\n  max_iteratons: 5\n"),
            "tracker.yaml: optimiser: unknown key 'max_iteratons' (did you mean 'max_iterations'?)");
  EXPECT_EQ(message("%YAML:1.0\n---\noptimizer:\n  max_iterations: 5\n"),
            "tracker.yaml: unknown key 'optimizer' (did you mean 'optimiser'?)");
  EXPECT_EQ(message("%YAML:1.0\n---\nenergy:\n  colour_radius: 1.0\n  hue_wieght: 2\n"),
            "tracker.yaml: energy: unknown key 'hue_wieght' (did you mean 'hue_weight'?)");
  const std::string far = message("%YAML:1.0\n---\nfingertips:\n  everything: 1\n");
  EXPECT_EQ(far, "tracker.yaml: fingertips: unknown key 'everything' (known keys: enabled, sigma_per_radius)");
}

TEST(TrackerConfigTest, DefaultsAndErrorsNameTheField) {
  const TrackerConfig c = DefaultTrackerConfig();
  EXPECT_GE(c.optimiser.max_iterations, 1);
  EXPECT_DOUBLE_EQ(c.optimiser.limit_weight, 0.1);
  EXPECT_DOUBLE_EQ(c.optimiser.extrapolation, 0.5);
  const TrackerConfig d = ParseTrackerConfig("%YAML:1.0\n---\noptimiser:\n  max_iterations: 7\n", "t.yaml");
  EXPECT_EQ(d.optimiser.max_iterations, 7);
  try {
    ParseTrackerConfig("%YAML:1.0\n---\noptimiser:\n  max_iterations: 0\n", "t.yaml");
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("t.yaml: optimiser.max_iterations"), std::string::npos) << e.what();
  }
  try {
    ParseTrackerConfig("%YAML:1.0\n---\nenergy:\n  colour_radius: abc\n", "t.yaml");
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("colour_radius"), std::string::npos) << e.what();
  }
  EXPECT_THROW(LoadTrackerConfig("/nonexistent/tracker.yaml"), Error);
  EXPECT_DOUBLE_EQ(c.similarity.background_weight, SimilarityOptions().background_weight);
  EXPECT_DOUBLE_EQ(c.background_reach_px, 32.0);
  const TrackerConfig b =
      ParseTrackerConfig("%YAML:1.0\n---\nenergy:\n  background_weight: 0\n  background_reach_px: -1\n", "t.yaml");
  EXPECT_EQ(b.similarity.background_weight, 0.0);
  EXPECT_EQ(b.background_reach_px, -1.0);
  EXPECT_EQ(c.search.fingers_per_frame, FingerSearchOptions().fingers_per_frame);
  EXPECT_EQ(ParseTrackerConfig("%YAML:1.0\n---\nsearch:\n  fingers_per_frame: 0\n", "t.yaml").search.fingers_per_frame, 0);
  try {
    ParseTrackerConfig("%YAML:1.0\n---\nsearch:\n  fingers_per_frame: 6\n", "t.yaml");
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("t.yaml: search.fingers_per_frame"), std::string::npos) << e.what();
  }
  try {
    ParseTrackerConfig("%YAML:1.0\n---\nenergy:\n  background_weight: -0.5\n", "t.yaml");
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("t.yaml: energy.background_weight"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace handtrack
