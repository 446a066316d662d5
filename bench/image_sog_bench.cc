// The image-SoG stage of the generative tracker for one frame of the default rig (5 RGB cameras,
// 320x240, a rendered hand over the renderer's static background): HSV conversion + quadtree per
// camera, on the CPU and on Vulkan side by side, and the quadtree alone. Times in ms of wall time.
// Run: build/bench/image_sog_bench --benchmark_out=image_sog.json --benchmark_out_format=json
#include <benchmark/benchmark.h>

#include <memory>

#include "bench_context.h"
#include "generative/hsv_image.h"
#include "generative/image_sog.h"
#include "gpu/context.h"
#include "handtrack/error.h"
#include "model/kinematics.h"
#include "model/model_io.h"
#include "render/renderer.h"
#include "rig/rig.h"

namespace handtrack {
namespace {

struct Frame {
  std::vector<cv::Mat> bgr, background_hsv;  // per RGB camera
};

const Frame& RenderedFrame5() {
  static const Frame frame = [] {
    const HandModel model = DefaultHandModel();
    const Renderer renderer(model, DefaultRig(), RenderOptions(), 1);
    const RenderedFrame rendered = renderer.Render(PalmTowardDepthCamera(model), 0);
    Frame f;
    CpuHsvConverter hsv;
    for (size_t c = 0; c < rendered.rgb.size(); ++c) {
      if (rendered.rgb[c].empty()) continue;  // the depth camera
      f.bgr.push_back(rendered.rgb[c]);
      cv::Mat bg;
      hsv.Convert(renderer.Background(static_cast<int>(c)), &bg);
      f.background_hsv.push_back(bg);
    }
    return f;
  }();
  return frame;
}

void Report(benchmark::State& state, size_t leaves, size_t cameras) {
  state.counters["leaves_per_camera"] = static_cast<double>(leaves) / static_cast<double>(cameras);
  state.counters["cameras"] = static_cast<double>(cameras);
}

// range(0): 1 = HSV conversion + quadtree from the BGR images (BuildFromBgr of all five: on
// Vulkan one submission for the frame, as the tracker runs it), 0 = quadtree alone, one Build per
// camera (HSV converted outside the loop).
void RunStage(benchmark::State& state, HsvConverter& hsv, QuadtreeBuilder& quadtree) {
  const Frame& frame = RenderedFrame5();
  const bool with_hsv = state.range(0) != 0;
  std::vector<cv::Mat> images(frame.bgr.size());
  for (size_t c = 0; c < images.size(); ++c) hsv.Convert(frame.bgr[c], &images[c]);
  std::vector<ImageSoG> sogs(images.size());
  std::vector<QuadtreeImage> batch;
  for (size_t c = 0; c < images.size(); ++c) batch.push_back({&frame.bgr[c], &frame.background_hsv[c], &sogs[c]});
  for (auto _ : state) {
    if (with_hsv) {
      quadtree.BuildFromBgr(batch);
    } else {
      for (size_t c = 0; c < images.size(); ++c) quadtree.Build(images[c], frame.background_hsv[c], &sogs[c]);
    }
    benchmark::DoNotOptimize(sogs.data());
  }
  size_t leaves = 0;
  for (const ImageSoG& s : sogs) leaves += s.gaussians.size();
  Report(state, leaves, images.size());
}

void BM_ImageSoG5CamerasCpu(benchmark::State& state) {
  CpuHsvConverter hsv;
  auto quadtree = MakeCpuQuadtreeBuilder(QuadtreeOptions());
  RunStage(state, hsv, *quadtree);
}

void BM_ImageSoG5CamerasVulkan(benchmark::State& state) {
  gpu::Context* ctx = BenchVulkanContext();
  if (ctx == nullptr) {
    state.SkipWithError("no Vulkan device");
    return;
  }
  VulkanHsvConverter hsv(*ctx);
  auto quadtree = MakeVulkanQuadtreeBuilder(*ctx, QuadtreeOptions());
  RunStage(state, hsv, *quadtree);
  state.SetLabel(ctx->info().name);
}

BENCHMARK(BM_ImageSoG5CamerasCpu)->ArgName("with_hsv")->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond);
// The shaders run on the driver's threads: wall time is what a frame pays.
BENCHMARK(BM_ImageSoG5CamerasVulkan)->ArgName("with_hsv")->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond)->UseRealTime();

// The fixed cost of one Vulkan quadtree Build: a 2x2 image still runs every level's dispatch,
// the barriers between them and one submit + wait. On lavapipe this is about half of a
// 320x240 camera's time, the part that one submission for all cameras would share.
void BM_QuadtreeFixedCostVulkan(benchmark::State& state) {
  gpu::Context* ctx = BenchVulkanContext();
  if (ctx == nullptr) {
    state.SkipWithError("no Vulkan device");
    return;
  }
  auto quadtree = MakeVulkanQuadtreeBuilder(*ctx, QuadtreeOptions());
  const cv::Mat tiny(2, 2, CV_32FC3, cv::Scalar(0.5, 0.5, 0.5)), background(2, 2, CV_32FC3, cv::Scalar(0, 0, 0));
  ImageSoG out;
  for (auto _ : state) quadtree->Build(tiny, background, &out);
  state.SetLabel(ctx->info().name);
}
BENCHMARK(BM_QuadtreeFixedCostVulkan)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace handtrack


BENCHMARK_MAIN();
