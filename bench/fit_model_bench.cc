// fit-model on four frames of a calibration sequence (the budget: <= 60 s on a 2-core
// machine): a hand 8 % smaller than the default model, rendered with the default rig and sensor
// noise, written as a dataset once; each iteration is one whole fit from depth (tracking the
// sequence for the start poses, the joint fit, the finger re-seeding and palm-length sweep, the
// colours).
#include <benchmark/benchmark.h>

#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <unistd.h>

#include "discriminative/discriminative_config.h"
#include "fitting/hand_model_fit.h"
#include "io/dataset.h"
#include "model/model_io.h"
#include "render/renderer.h"
#include "rig/rig.h"
#include "synth/motions.h"
#include "synth/replay.h"

namespace handtrack {
namespace {

namespace fs = std::filesystem;

// The calibration sequence of an 0.92 hand, 80 frames, as `synth --motion calibration` writes it.
fs::path WriteCalibration() {
  const fs::path dir = fs::temp_directory_path() / ("handtrack_fit_bench_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  HandProportions p;
  p.global_scale = 0.92;
  const HandModel model = ApplyProportions(DefaultHandModel(), p);
  const Rig rig = DefaultRig();
  MotionOptions motion;
  motion.frames = 80;
  const std::vector<Pose> poses = GenerateMotion(MotionKind::kCalibration, model, motion);
  const Renderer renderer(model, rig, RenderOptions(), 1);
  DatasetWriter writer;
  writer.Open(dir.string(), rig, &model, false);
  fs::create_directories(dir / "background");
  for (int c : rig.RgbCameraIndices()) {
    cv::imwrite((dir / "background" / (rig.cameras[c].name + ".png")).string(), renderer.Background(c));
  }
  for (size_t f = 0; f < poses.size(); ++f) {
    const RenderedFrame frame = renderer.Render(poses[f], static_cast<int>(f));
    std::vector<cv::Mat> rgb;
    for (int c : rig.RgbCameraIndices()) rgb.push_back(frame.rgb[c]);
    writer.WriteFrame(static_cast<int>(f), rgb, frame.depth, std::vector<double>(rig.cameras.size(), f / 25.0));
  }
  writer.Finish();
  return dir;
}

void BM_FitModelFourFrames(benchmark::State& state) {
  const fs::path dir = WriteCalibration();
  DatasetReader reader;
  reader.Open(dir.string());
  const std::vector<int> frames = StillFrames(reader, 4);
  for (auto _ : state) {
    const HandModelFitResult fit = FitHandModel(reader, frames, DefaultHandModel(), DefaultDetectorModel(),
                                                DefaultDiscriminativeConfig(), DefaultTrackerConfig());
    benchmark::DoNotOptimize(fit.shape.global_scale);
    state.counters["global_scale"] = fit.shape.global_scale;
    state.counters["frames"] = static_cast<double>(fit.frames.size());
  }
  fs::remove_all(dir);
}
BENCHMARK(BM_FitModelFourFrames)->Unit(benchmark::kSecond)->Iterations(1);

}  // namespace
}  // namespace handtrack

BENCHMARK_MAIN();
