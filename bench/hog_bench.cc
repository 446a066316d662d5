// Multiscale HOG + linear SVM (the fingertip detector, paper Section 5.3) on one 320x240 depth
// frame of the default rig with a rendered hand (open palm toward the camera, 3 pyramid levels
// over the hand's bounding box): the CPU reference, Vulkan, and a baseline built on OpenCV's
// cv::HOGDescriptor (its compute() over the same windows, dotted with the same SVM), side by side;
// then the whole detection (preprocessing, pyramid, scores, peaks, 3D, NMS, palm filter).
// Times in ms of wall time.
// Run: build/bench/hog_bench --benchmark_out=hog.json --benchmark_out_format=json
#include <benchmark/benchmark.h>

#include <opencv2/objdetect.hpp>

#include "bench_context.h"
#include "discriminative/fingertip_detector.h"
#include "model/kinematics.h"
#include "model/model_io.h"
#include "render/renderer.h"
#include "rig/rig.h"

namespace handtrack {
namespace {

struct Frame {
  cv::Mat depth_mm, mask;
  Camera camera;
  Eigen::Vector3d palm_centre;
};

const Frame& DepthFrame() {
  static const Frame frame = [] {
    const HandModel model = DefaultHandModel();
    const Rig rig = DefaultRig();
    Frame f;
    f.camera = rig.cameras[static_cast<size_t>(rig.DepthCameraIndex())];
    Rig depth_only;
    depth_only.cameras = {f.camera};
    const Renderer renderer(model, depth_only, RenderOptions(), 1);
    const Pose pose = PalmTowardDepthCamera(model);
    const RenderedFrame r = renderer.Render(pose, 0);
    r.depth.convertTo(f.depth_mm, CV_32F, f.camera.depth_unit_mm);
    HandKinematics kin(model);
    kin.Update(pose);
    f.palm_centre = kin.Sites()[kPalmCentre];
    // What a workspace-box segmentation gives: hand and forearm near the palm's depth.
    f.mask = (f.depth_mm > f.palm_centre.z() - 150) & (f.depth_mm < f.palm_centre.z() + 100);
    return f;
  }();
  return frame;
}

const HogPyramid& Pyramid() {
  static const HogPyramid p = BuildHogPyramid(DepthFrame().depth_mm, DepthFrame().mask, DepthFrame().camera,
                                              DefaultDetectorModel());
  return p;
}

void Report(benchmark::State& state, const std::vector<HogLevelResult>& out) {
  double windows = 0, blocks = 0;
  for (const HogLevelResult& r : out) {
    windows += r.scores.total();
    blocks += static_cast<double>(r.blocks_x) * r.blocks_y;
  }
  state.counters["windows"] = windows;
  state.counters["blocks"] = blocks;
}

// HOG cell histograms + block normalisation + SVM scores of every window of the pyramid.
void BM_HogSvmCpu(benchmark::State& state) {
  const DetectorModel model = DefaultDetectorModel();
  auto scorer = MakeCpuHogScorer(model.hog);
  std::vector<HogLevelResult> out;
  for (auto _ : state) {
    scorer->Score(Pyramid().levels, model.svm, &out);
    benchmark::DoNotOptimize(out.data());
  }
  Report(state, out);
}
BENCHMARK(BM_HogSvmCpu)->Unit(benchmark::kMillisecond);

void BM_HogSvmVulkan(benchmark::State& state) {
  gpu::Context* ctx = BenchVulkanContext();
  if (ctx == nullptr) {
    state.SkipWithError("no Vulkan device");
    return;
  }
  const DetectorModel model = DefaultDetectorModel();
  auto scorer = MakeVulkanHogScorer(*ctx, model.hog);
  std::vector<HogLevelResult> out;
  scorer->Score(Pyramid().levels, model.svm, &out);  // records the command buffer for these sizes
  for (auto _ : state) {
    scorer->Score(Pyramid().levels, model.svm, &out);
    benchmark::DoNotOptimize(out.data());
  }
  Report(state, out);
}
BENCHMARK(BM_HogSvmVulkan)->Unit(benchmark::kMillisecond)->UseRealTime();

// The baseline: cv::HOGDescriptor::compute on the same 8-bit levels, every window location, then
// the same SVM dot product per window.
void BM_HogSvmOpenCvBaseline(benchmark::State& state) {
  const DetectorModel model = DefaultDetectorModel();
  cv::HOGDescriptor hog = MakeOpenCvHogDescriptor(model.hog);
  std::vector<cv::Mat> levels8;
  std::vector<std::vector<cv::Point>> locations;
  for (const cv::Mat& l : Pyramid().levels) {
    cv::Mat l8;
    l.convertTo(l8, CV_8U);
    levels8.push_back(l8);
    locations.emplace_back();
    for (int y = 0; y + model.hog.window_size <= l.rows; y += model.hog.block_stride)
      for (int x = 0; x + model.hog.window_size <= l.cols; x += model.hog.block_stride) locations.back().emplace_back(x, y);
  }
  const size_t d = model.svm.weights.size();
  std::vector<float> descriptors, scores;
  double windows = 0;
  for (auto _ : state) {
    scores.clear();
    for (size_t k = 0; k < levels8.size(); ++k) {
      if (locations[k].empty()) continue;
      hog.compute(levels8[k], descriptors, cv::Size(model.hog.block_stride, model.hog.block_stride), cv::Size(0, 0),
                  locations[k]);
      for (size_t w = 0; w < locations[k].size(); ++w) {
        float s = model.svm.bias;
        for (size_t i = 0; i < d; ++i) s += model.svm.weights[i] * descriptors[w * d + i];
        scores.push_back(s);
      }
    }
    benchmark::DoNotOptimize(scores.data());
    windows = static_cast<double>(scores.size());
  }
  state.counters["windows"] = windows;
}
BENCHMARK(BM_HogSvmOpenCvBaseline)->Unit(benchmark::kMillisecond);

// The whole fingertip detection of one frame (pyramid, scores, the second stage, suppression, palm
// filter): range(0) 0 = CPU, 1 = Vulkan.
void BM_FingertipDetection(benchmark::State& state) {
  gpu::Context* ctx = state.range(0) == 1 ? BenchVulkanContext() : nullptr;
  if (state.range(0) == 1 && ctx == nullptr) {
    state.SkipWithError("no Vulkan device");
    return;
  }
  const Frame& f = DepthFrame();
  FingertipDetector det(DefaultDetectorModel(), DetectorOptions(), ctx ? Backend::kVulkan : Backend::kCpu, ctx);
  auto detect = [&] {
    return det.Select(det.Detect(f.depth_mm, f.mask, f.camera), f.depth_mm, f.mask, f.camera, f.palm_centre,
                      PalmDistanceOptions());
  };
  std::vector<FingertipCandidate> tips = detect();
  for (auto _ : state) {
    tips = detect();
    benchmark::DoNotOptimize(tips.data());
  }
  state.counters["fingertips"] = static_cast<double>(tips.size());
}
BENCHMARK(BM_FingertipDetection)->ArgName("vulkan")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace handtrack

BENCHMARK_MAIN();
