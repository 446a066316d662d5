// fit-model on four frames of a calibration sequence, for each of the seven hands of
// tests/fitting (overall scales 0.85, 0.92, 1.08, 1.15 and hand shapes 1-3), rendered as
// `handtrack synth --motion calibration --frames 80 --seed 1` renders them (the default rig, sensor
// noise on) and written as a dataset once per hand. Each iteration is one whole fit from depth
// (tracking the sequence for the start poses, the joint fit, the finger re-seeding and palm-length
// sweep, the colours).
//
// The budget is 60 s a fit on a 2-core machine. The unit tests check what the fit finds,
// not how fast: each benchmark reports the fit's own time (fit_seconds, HandModelFitResult::
// seconds) against that budget (budget_seconds, and the label says whether it held).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include <unistd.h>

#include "discriminative/discriminative_config.h"
#include "fitting/hand_model_fit.h"
#include "handtrack/error.h"
#include "io/dataset.h"
#include "model/model_io.h"
#include "render/renderer.h"
#include "rig/rig.h"
#include "synth/hand_shape.h"
#include "synth/motions.h"
#include "synth/replay.h"

namespace handtrack {
namespace {

namespace fs = std::filesystem;

constexpr double kBudgetSeconds = 60.0;  // the budget for four frames on a 2-core machine

// A rendered hand as the synth flags describe it: --hand-scale, and --hand-shape when shape >= 0.
struct Hand {
  const char* name;
  double scale;
  int64_t shape;
};

// The hand's 80-frame calibration sequence (motion and sensor noise seed 1), as `synth --motion
// calibration` writes it.
fs::path WriteCalibration(const Hand& hand) {
  const fs::path dir =
      fs::temp_directory_path() / ("handtrack_fit_bench_" + std::to_string(::getpid()) + "_" + hand.name);
  fs::remove_all(dir);
  HandProportions p;
  p.global_scale = hand.scale;
  if (hand.shape >= 0) p = RandomHandShape(static_cast<uint64_t>(hand.shape), hand.scale);
  const HandModel model = ApplyProportions(DefaultHandModel(), p);
  const Rig rig = DefaultRig();
  MotionOptions motion;
  motion.frames = 80;
  motion.seed = 1;
  const std::vector<Pose> poses = GenerateMotion(MotionKind::kCalibration, model, motion);
  const Renderer renderer(model, rig, RenderOptions(), /*seed=*/1);
  DatasetWriter writer;
  writer.Open(dir.string(), rig, &model, false);
  fs::create_directories(dir / "background");
  for (int c : rig.RgbCameraIndices()) {
    const std::string path = (dir / "background" / (rig.cameras[c].name + ".png")).string();
    if (!cv::imwrite(path, renderer.Background(c))) throw Error(path + ": cannot write image");
  }
  for (size_t f = 0; f < poses.size(); ++f) {
    const Pose* previous = f > 0 ? &poses[f - 1] : nullptr;
    const RenderedFrame frame = renderer.Render(poses[f], static_cast<int>(f), previous);
    std::vector<cv::Mat> rgb;
    for (int c : rig.RgbCameraIndices()) rgb.push_back(frame.rgb[c]);
    writer.WriteFrame(static_cast<int>(f), rgb, frame.depth, std::vector<double>(rig.cameras.size(), f / 25.0));
  }
  writer.Finish();
  return dir;
}

void BM_FitModelFourFrames(benchmark::State& state, Hand hand) {
  const fs::path dir = WriteCalibration(hand);
  DatasetReader reader;
  reader.Open(dir.string());
  const std::vector<int> frames = StillFrames(reader, 4);
  double worst_seconds = 0;
  for (auto _ : state) {
    const HandModelFitResult fit = FitHandModel(reader, frames, DefaultHandModel(), DefaultDetectorModel(),
                                                DefaultDiscriminativeConfig(), DefaultTrackerConfig());
    benchmark::DoNotOptimize(fit.shape.global_scale);
    worst_seconds = std::max(worst_seconds, fit.seconds);
    state.counters["fit_seconds"] = fit.seconds;
    state.counters["global_scale"] = fit.shape.global_scale;
    state.counters["frames"] = static_cast<double>(fit.frames.size());
  }
  state.counters["budget_seconds"] = kBudgetSeconds;
  state.SetLabel(worst_seconds <= kBudgetSeconds ? "within the 60 s budget" : "OVER the 60 s budget");
  fs::remove_all(dir);
}
BENCHMARK_CAPTURE(BM_FitModelFourFrames, scale085, Hand{"scale085", 0.85, -1})->Unit(benchmark::kSecond)->Iterations(1);
BENCHMARK_CAPTURE(BM_FitModelFourFrames, scale092, Hand{"scale092", 0.92, -1})->Unit(benchmark::kSecond)->Iterations(1);
BENCHMARK_CAPTURE(BM_FitModelFourFrames, scale108, Hand{"scale108", 1.08, -1})->Unit(benchmark::kSecond)->Iterations(1);
BENCHMARK_CAPTURE(BM_FitModelFourFrames, scale115, Hand{"scale115", 1.15, -1})->Unit(benchmark::kSecond)->Iterations(1);
BENCHMARK_CAPTURE(BM_FitModelFourFrames, shape1, Hand{"shape1", 1.0, 1})->Unit(benchmark::kSecond)->Iterations(1);
BENCHMARK_CAPTURE(BM_FitModelFourFrames, shape2, Hand{"shape2", 1.0, 2})->Unit(benchmark::kSecond)->Iterations(1);
BENCHMARK_CAPTURE(BM_FitModelFourFrames, shape3, Hand{"shape3", 1.0, 3})->Unit(benchmark::kSecond)->Iterations(1);

}  // namespace
}  // namespace handtrack

BENCHMARK_MAIN();
