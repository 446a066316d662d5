// HSV conversion of one camera image: the CPU reference, the Vulkan shader (upload + dispatch +
// download, what a frame pays) and OpenCV's cvtColor on float input as a baseline, side by side in
// one run. Run: build/bench/hsv_bench --benchmark_out=hsv.json --benchmark_out_format=json
#include <benchmark/benchmark.h>

#include <memory>
#include <opencv2/imgproc.hpp>

#include "bench_context.h"
#include "generative/hsv_image.h"
#include "gpu/context.h"
#include "handtrack/error.h"

namespace handtrack {
namespace {

cv::Mat RandomImage(int width, int height) {
  cv::Mat bgr(height, width, CV_8UC3);
  cv::randu(bgr, 0, 256);
  return bgr;
}

void BM_HsvCpu(benchmark::State& state) {
  const cv::Mat bgr = RandomImage(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
  CpuHsvConverter cpu;
  cv::Mat hsv;
  for (auto _ : state) {
    cpu.Convert(bgr, &hsv);
    benchmark::DoNotOptimize(hsv.data);
  }
  state.SetItemsProcessed(state.iterations() * bgr.total());
}

void BM_HsvVulkan(benchmark::State& state) {
  gpu::Context* ctx = BenchVulkanContext();
  if (ctx == nullptr) {
    state.SkipWithError("no Vulkan device");
    return;
  }
  const cv::Mat bgr = RandomImage(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
  VulkanHsvConverter gpu_hsv(*ctx);
  cv::Mat hsv;
  gpu_hsv.Convert(bgr, &hsv);  // buffers for this size and the recorded commands, outside the loop
  double kernel_ms = 0;
  for (auto _ : state) {
    gpu_hsv.Convert(bgr, &hsv);
    benchmark::DoNotOptimize(hsv.data);
    const auto t = gpu_hsv.LastTimings();
    if (!t.empty()) kernel_ms += t[0].ms;
  }
  state.SetItemsProcessed(state.iterations() * bgr.total());
  state.counters["kernel_ms"] = kernel_ms / static_cast<double>(state.iterations());
  state.SetLabel(ctx->info().name);
}

void BM_HsvOpenCvFloat(benchmark::State& state) {
  const cv::Mat bgr = RandomImage(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
  cv::Mat bgr_f, hsv;
  for (auto _ : state) {
    bgr.convertTo(bgr_f, CV_32FC3, 1.0 / 255.0);
    cv::cvtColor(bgr_f, hsv, cv::COLOR_BGR2HSV_FULL);
    benchmark::DoNotOptimize(hsv.data);
  }
  state.SetItemsProcessed(state.iterations() * bgr.total());
}

#define HANDTRACK_HSV_SIZES ->Args({320, 240})->Args({640, 480})->Unit(benchmark::kMicrosecond)
BENCHMARK(BM_HsvCpu) HANDTRACK_HSV_SIZES;
// The shader runs on the driver's threads: wall time is what a frame pays.
BENCHMARK(BM_HsvVulkan) HANDTRACK_HSV_SIZES->UseRealTime();
BENCHMARK(BM_HsvOpenCvFloat) HANDTRACK_HSV_SIZES;

}  // namespace
}  // namespace handtrack

BENCHMARK_MAIN();
