// One evaluation of the SoG similarity E_sim and its gradient (Sridhar et al.
// 2013, Eq. 3-4) at the paper's sizes: 5 cameras x {500, 2000} image Gaussians
// x 30 model Gaussians, and a tracked frame's: 300 image Gaussians and 165 background leaves
// (SimilarityOptions::background_weight) per camera, as the synthetic sequences give after
// KeepBackgroundNearForeground. The double CPU reference, the tracker's vectorised CPU
// path (sog_energy_simd.cc), the fit's per-leaf float path (sog_energy_per_leaf.cc) and the
// Vulkan shader (upload
// + two dispatches + download, what a gradient step pays) side by side; the
// Vulkan rows also report the GPU kernel time (kernel_us). Run:
// build/bench/sog_energy_bench --benchmark_out=sog.json
// --benchmark_out_format=json
#include <benchmark/benchmark.h>

#include <algorithm>
#include <memory>
#include <random>

#include "bench_context.h"
#include "generative/sog_energy.h"
#include "gpu/context.h"
#include "handtrack/error.h"

namespace handtrack {
namespace {

constexpr int kCameras = 5;
constexpr int kModelGaussians = 45;  // what the tracker projects: 30 of the hand, 10 forearm, 5 fingertips

struct Scene {
  std::vector<ImageSoG> images;
  std::vector<CameraSoG> cameras;
};

// Image Gaussians over a 320x240 image, model Gaussians over its middle,
// colours near a few palette colours (so that the colour term is neither always
// 0 nor always 1).
Scene RandomScene(int images_per_camera, int background_per_camera) {
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::normal_distribution<double> noise(0.0, 0.05);
  const double palette[3][3] = {{0.05, 0.5, 0.7}, {0.6, 0.4, 0.5}, {0.3, 0.8, 0.3}};
  auto colour = [&](double* hsv) {
    const double* p = palette[rng() % 3];
    for (int k = 0; k < 3; ++k) hsv[k] = std::clamp(p[k] + noise(rng), 0.0, 1.0);
  };
  Scene scene;
  scene.images.resize(kCameras);
  for (int c = 0; c < kCameras; ++c) {
    for (int i = 0; i < images_per_camera; ++i) {
      double hsv[3];
      colour(hsv);
      scene.images[c].gaussians.push_back(ImageGaussian{float(320 * u(rng)), float(240 * u(rng)),
                                                        float(1 + 7 * u(rng)), float(hsv[0]),
                                                        float(hsv[1]), float(hsv[2])});
    }
    for (int b = 0; b < background_per_camera; ++b) {
      scene.images[c].background.push_back(
          ImageGaussian{float(320 * u(rng)), float(240 * u(rng)), float(1 + 3 * u(rng)), 0, 0, 0});
    }
    CameraSoG camera;
    camera.image = &scene.images[c];
    for (int j = 0; j < kModelGaussians; ++j) {
      double hsv[3];
      colour(hsv);
      camera.model.push_back(ProjectedModelGaussian{
          100 + 120 * u(rng), 70 + 100 * u(rng), 4 + 10 * u(rng), hsv[0], hsv[1], hsv[2], 1, true});
    }
    scene.cameras.push_back(std::move(camera));
  }
  return scene;
}

void Run(benchmark::State& state, SimilarityEvaluator& evaluator) {
  const Scene scene = RandomScene(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
  SimilarityResult result;
  evaluator.Evaluate(scene.cameras,
                     &result);  // buffers and recorded commands, outside the loop
  double kernel_ms = 0;
  for (auto _ : state) {
    evaluator.Evaluate(scene.cameras, &result);
    benchmark::DoNotOptimize(result.e_sim);
    for (const auto& t : evaluator.LastTimings()) kernel_ms += t.ms;
  }
  if (evaluator.backend() == Backend::kVulkan) {
    state.counters["kernel_us"] = 1e3 * kernel_ms / static_cast<double>(state.iterations());
  }
  state.SetItemsProcessed(state.iterations() * kCameras * (state.range(0) + state.range(1)) * kModelGaussians);
}

void BM_SogEnergyCpu(benchmark::State& state) {
  auto cpu = MakeCpuSimilarityEvaluator({});
  Run(state, *cpu);
}

void BM_SogEnergySimd(benchmark::State& state) {
  auto cpu = MakeSimdSimilarityEvaluator({});
  Run(state, *cpu);
}

void BM_SogEnergyPerLeaf(benchmark::State& state) {
  auto cpu = MakePerLeafSimilarityEvaluator({});
  Run(state, *cpu);
}

void BM_SogEnergyVulkan(benchmark::State& state) {
  gpu::Context* ctx = BenchVulkanContext();
  if (ctx == nullptr) {
    state.SkipWithError("no Vulkan device");
    return;
  }
  auto gpu_eval = MakeVulkanSimilarityEvaluator(*ctx, {});
  Run(state, *gpu_eval);
}

BENCHMARK(BM_SogEnergyCpu)->Args({500, 0})->Args({2000, 0})->Args({300, 165})->Unit(benchmark::kMicrosecond)->UseRealTime();
BENCHMARK(BM_SogEnergySimd)->Args({500, 0})->Args({2000, 0})->Args({300, 165})->Unit(benchmark::kMicrosecond)->UseRealTime();
BENCHMARK(BM_SogEnergyPerLeaf)->Args({500, 0})->Args({2000, 0})->Args({300, 165})->Unit(benchmark::kMicrosecond)->UseRealTime();
BENCHMARK(BM_SogEnergyVulkan)->Args({500, 0})->Args({2000, 0})->Args({300, 165})->Unit(benchmark::kMicrosecond)->UseRealTime();

}  // namespace
}  // namespace handtrack

BENCHMARK_MAIN();
