// The discriminative stage (paper Section 5) per frame on one 320x240 synthetic depth frame of the
// default rig (default sensor noise, forearm and background): the whole stage (segmentation, palm
// frame, HOG + SVM on the CPU path, palm filter, retrieval), the same over 150 frames of three
// rendered motions, the stage without the detector, and the hypothesis testing alone (5
// candidates). Per-step milliseconds are reported as counters.
//
// The whole stage uses the shipped detector model (config/fingertip_detector.yaml), or
// $HANDTRACK_DETECTOR_MODEL (a file written by `handtrack train-detector --out FILE`) when set.
// Run: build/bench/discriminative_bench --benchmark_out=disc.json --benchmark_out_format=json
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstdlib>
#include <memory>
#include <random>

#include "discriminative/discriminative_estimator.h"
#include "model/kinematics.h"
#include "model/model_io.h"
#include "render/renderer.h"
#include "synth/motions.h"
#include "rig/rig.h"

namespace handtrack {
namespace {

struct BenchScene {
  HandModel model = DefaultHandModel();
  Rig rig;
  Camera camera;
  Pose truth;
  cv::Mat depth;  // CV_16UC1
  std::vector<FingertipCandidate> tips;  // the true fingertips as candidates
  BenchScene() {
    const Rig full = DefaultRig();
    camera = full.cameras[full.DepthCameraIndex()];
    rig.cameras.push_back(camera);
    truth = PalmTowardDepthCamera(model);
    truth[kIndexPipFlex] = 0.4;
    truth[kRingMcpFlex] = 0.5;
    truth[kThumbCmcAbd] = 0.3;
    depth = Renderer(model, rig, RenderOptions(), 1).Render(truth, 0).depth;
    HandKinematics kin(model);
    kin.Update(truth);
    const auto sites = kin.Sites();
    std::mt19937 rng(3);
    std::normal_distribution<double> noise(0, 3);
    for (int f = 0; f < kNumFingers; ++f) {
      FingertipCandidate c;
      c.position_mm = sites[f] + Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
      Eigen::Vector2d px;
      camera.Project(c.position_mm, &px);
      c.pixel = cv::Point2f(px.x(), px.y());
      c.score = 1;
      tips.push_back(c);
    }
  }
};

const BenchScene& Scene() {
  static const BenchScene scene;
  return scene;
}

DetectorModel NullDetector() {
  DetectorModel m;
  m.svm.weights.assign(m.hog.DescriptorLength(), 0.0f);
  m.threshold = 1.0f;
  return m;
}

void Counters(benchmark::State& state, const DiscriminativeTimes& sum, int n) {
  state.counters["segmentation_ms"] = sum.segmentation_ms / n;
  state.counters["palm_frame_ms"] = sum.palm_frame_ms / n;
  state.counters["detection_ms"] = sum.detection_ms / n;
  state.counters["retrieval_ms"] = sum.retrieval_ms / n;
  state.counters["total_ms"] = sum.total_ms / n;
}

void Accumulate(const DiscriminativeTimes& t, DiscriminativeTimes* sum) {
  sum->segmentation_ms += t.segmentation_ms;
  sum->palm_frame_ms += t.palm_frame_ms;
  sum->detection_ms += t.detection_ms;
  sum->retrieval_ms += t.retrieval_ms;
  sum->total_ms += t.total_ms;
}

// The shipped detector model, or $HANDTRACK_DETECTOR_MODEL's.
DetectorModel StageDetector() {
  const char* path = std::getenv("HANDTRACK_DETECTOR_MODEL");
  return path ? LoadDetectorModel(path) : DefaultDetectorModel();
}

// The whole stage, CPU path, with the trained detector.
void RunStage(benchmark::State& state, const DiscriminativeOptions& options) {
  const BenchScene& s = Scene();
  DiscriminativeEstimator estimator(s.model, StageDetector(), options, Backend::kCpu, nullptr);
  DiscriminativeTimes sum;
  int n = 0, candidates = 0, labelled = 0;
  for (auto _ : state) {
    const DiscriminativeResult r = estimator.Estimate(s.depth, s.camera);
    benchmark::DoNotOptimize(r.retrieval.pose.data());
    Accumulate(r.times, &sum);
    ++n;
    candidates = static_cast<int>(r.candidates.size());
    labelled = static_cast<int>(std::count_if(r.labels.begin(), r.labels.end(), [](int l) { return l >= 0; }));
  }
  Counters(state, sum, n);
  state.counters["candidates"] = candidates;
  state.counters["labelled"] = labelled;
}

void BM_DiscriminativeStage(benchmark::State& state) { RunStage(state, DiscriminativeOptions()); }
BENCHMARK(BM_DiscriminativeStage)->Unit(benchmark::kMillisecond);

// The whole stage over rendered sequences instead of one frame: 50 frames (every third pose) of
// each of fingerwave, fingercount and pinch (seed 1, default sensor noise, forearm), in order,
// the palm frame's filter reset at each sequence's start; one iteration is one frame, after one
// untimed pass over all of them. The counters are the steps' means per frame and worst_ms the
// slowest frame.
struct BenchSequences {
  std::vector<cv::Mat> depth;  // CV_16UC1
  static constexpr int kFramesPerMotion = 50;
  BenchSequences() {
    const BenchScene& s = Scene();
    const Renderer renderer(s.model, s.rig, RenderOptions(), 1);
    for (MotionKind kind : {MotionKind::kFingerWave, MotionKind::kFingerCount, MotionKind::kPinch}) {
      MotionOptions options;
      options.frames = 3 * kFramesPerMotion;
      const std::vector<Pose> poses = GenerateMotion(kind, s.model, options);
      for (int i = 0; i < options.frames; i += 3) depth.push_back(renderer.Render(poses[i], i).depth);
    }
  }
};

void BM_DiscriminativeStageOverSequences(benchmark::State& state) {
  static const BenchSequences sequences;
  const BenchScene& s = Scene();
  DiscriminativeEstimator estimator(s.model, StageDetector(), DiscriminativeOptions(), Backend::kCpu, nullptr);
  // One untimed pass first: the first frames of a new estimator pay for allocations and cold
  // caches (28 ms for the very first), which worst_ms is not about.
  for (size_t frame = 0; frame < sequences.depth.size(); ++frame) {
    if (frame % BenchSequences::kFramesPerMotion == 0) estimator.Reset();
    estimator.Estimate(sequences.depth[frame], s.camera);
  }
  DiscriminativeTimes sum;
  int n = 0;
  double worst = 0;
  for (auto _ : state) {
    const int frame = n % static_cast<int>(sequences.depth.size());
    if (frame % BenchSequences::kFramesPerMotion == 0) estimator.Reset();
    const DiscriminativeResult r = estimator.Estimate(sequences.depth[frame], s.camera);
    benchmark::DoNotOptimize(r.retrieval.pose.data());
    Accumulate(r.times, &sum);
    worst = std::max(worst, r.times.total_ms);
    ++n;
  }
  Counters(state, sum, n);
  state.counters["worst_ms"] = worst;
}
BENCHMARK(BM_DiscriminativeStageOverSequences)->Unit(benchmark::kMillisecond);

// The same without the retrieval's coverage test: what the test costs.
void BM_StageWithoutCoverageTest(benchmark::State& state) {
  DiscriminativeOptions options;
  options.retrieval.coverage_weight = 0;
  RunStage(state, options);
}
BENCHMARK(BM_StageWithoutCoverageTest)->Unit(benchmark::kMillisecond);

// Segmentation + palm frame + retrieval, with the five true fingertips (3 mm noise) as candidates.
void BM_StageWithoutDetector(benchmark::State& state) {
  const BenchScene& s = Scene();
  DiscriminativeEstimator estimator(s.model, NullDetector(), DiscriminativeOptions(), Backend::kCpu,
                                    nullptr);
  DiscriminativeTimes sum;
  int n = 0;
  for (auto _ : state) {
    const DiscriminativeResult r = estimator.EstimateWithCandidates(s.depth, s.camera, s.tips);
    benchmark::DoNotOptimize(r.retrieval.pose.data());
    Accumulate(r.times, &sum);
    ++n;
  }
  Counters(state, sum, n);
}
BENCHMARK(BM_StageWithoutDetector)->Unit(benchmark::kMillisecond);

// Hypothesise and test alone: 5 candidates (at most 1546 labellings, partial ones included, per
// palm shift; the early rejection cuts most), 3 x 3 palm shifts (RetrievalOptions defaults).
void BM_HypothesisTesting(benchmark::State& state) {
  const BenchScene& s = Scene();
  const FingerDatabases dbs = FingerDatabases::Build(s.model);
  const PoseRetrieval retrieval(s.model, dbs);
  const PalmFrame palm = PalmFrameOfPose(s.model, s.truth);
  std::vector<Eigen::Vector3d> points;
  for (const auto& c : s.tips) points.push_back(c.position_mm);
  long hypotheses = 0;
  for (auto _ : state) {
    const RetrievalResult r = retrieval.Retrieve(points, palm);
    benchmark::DoNotOptimize(r.distance);
    hypotheses = r.hypotheses;
  }
  state.counters["hypotheses"] = static_cast<double>(hypotheses);
}
BENCHMARK(BM_HypothesisTesting)->Unit(benchmark::kMicrosecond);

// Building the five databases from the model (what the disk cache saves at start-up).
void BM_BuildFingerDatabases(benchmark::State& state) {
  const BenchScene& s = Scene();
  for (auto _ : state) benchmark::DoNotOptimize(FingerDatabases::Build(s.model).levels());
}
BENCHMARK(BM_BuildFingerDatabases)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace handtrack

BENCHMARK_MAIN();
