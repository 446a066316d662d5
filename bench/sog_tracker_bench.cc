// One full frame of the generative SoG tracker on the default rig's five 320x240 cameras: HSV
// conversion + quadtree image SoG of every camera + the gradient-ascent optimisation from a
// perturbed start, on the CPU path and on Vulkan side by side. Per-stage milliseconds are reported
// as counters. Run: build/bench/sog_tracker_bench --benchmark_out=sog.json --benchmark_out_format=json
#include <benchmark/benchmark.h>

#include <memory>

#include "bench_context.h"
#include "generative/sog_tracker.h"
#include "generative/tracker_config.h"
#include "gpu/context.h"
#include "handtrack/error.h"
#include "model/model_io.h"
#include "render/renderer.h"
#include "rig/rig.h"

namespace handtrack {
namespace {

struct BenchScene {
  HandModel model = DefaultHandModel();
  Rig rig = DefaultRig();
  Pose truth, start;
  FrameSet frame;
  std::vector<cv::Mat> backgrounds;
  BenchScene() {
    truth = RestPose(model, Eigen::Vector3d(0, 0, 380));
    truth[kIndexPipFlex] = 0.5;
    truth[kMiddlePipFlex] = 0.3;
    start = truth;
    start[kTx] += 5;
    start[kRz] += 0.04;
    for (int k = kNumGlobalParams; k < kNumParams; k += 3) start[k] += 0.08;
    const Renderer renderer(model, rig, RenderOptions(), 1);
    const RenderedFrame r = renderer.Render(truth, 0);
    for (int c : rig.RgbCameraIndices()) {
      frame.rgb.push_back(r.rgb[c]);
      frame.rgb_present.push_back(true);
      backgrounds.push_back(renderer.Background(c));
    }
  }
};

const BenchScene& Scene() {
  static const BenchScene scene;
  return scene;
}

void RunFrame(benchmark::State& state, Backend backend, gpu::Context* ctx) {
  const BenchScene& s = Scene();
  SogTracker tracker(s.model, s.rig, DefaultTrackerConfig(), backend, ctx);
  tracker.SetBackgrounds(s.backgrounds);
  tracker.SetImages(s.frame);  // warm-up: buffers for this size
  tracker.Optimise(s.start);
  double hsv = 0, image_sog = 0, optimise = 0, iterations = 0, leaves = 0;
  for (auto _ : state) {
    tracker.SetImages(s.frame);
    const OptimiseResult r = tracker.Optimise(s.start);
    benchmark::DoNotOptimize(r.energy);
    hsv += tracker.times().hsv_ms;
    image_sog += tracker.times().image_sog_ms;
    optimise += tracker.times().optimise_ms;
    iterations += r.iterations;
    leaves += tracker.ImageGaussianCount();
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["hsv_ms"] = hsv / n;
  state.counters["image_sog_ms"] = image_sog / n;
  state.counters["optimise_ms"] = optimise / n;
  state.counters["iterations"] = iterations / n;
  state.counters["image_gaussians"] = leaves / n;
  state.counters["fps"] = benchmark::Counter(n, benchmark::Counter::kIsRate);
}

void BM_SogFrameCpu(benchmark::State& state) { RunFrame(state, Backend::kCpu, nullptr); }

void BM_SogFrameVulkan(benchmark::State& state) {
  gpu::Context* ctx = BenchVulkanContext();
  if (ctx == nullptr) {
    state.SkipWithError("no Vulkan device");
    return;
  }
  state.SetLabel(ctx->info().name);
  RunFrame(state, Backend::kVulkan, ctx);
}

BENCHMARK(BM_SogFrameCpu)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_SogFrameVulkan)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace handtrack

BENCHMARK_MAIN();
