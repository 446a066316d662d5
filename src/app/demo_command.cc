// handtrack demo: the main job on built-in defaults. It poses the default hand model in the
// default rig and writes what every camera sees of the model (projected Gaussians and skeleton),
// times the HSV conversion kernel on the CPU and on Vulkan, synthesises a short default sequence,
// tracks it with the hybrid tracker (and the SoG tracker alone, for comparison), prints fps,
// per-stage milliseconds and the mean error against the ground truth, and writes the overlays
// (mosaics with both skeletons) and the error plot.
#include <algorithm>
#include <chrono>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <numbers>
#include <fstream>
#include <nlohmann/json.hpp>

#include "app/commands.h"
#include "app/overlay.h"
#include "app/synth.h"
#include "app/track.h"
#include "app/view.h"
#include "eval/evaluation.h"
#include "eval/report_io.h"
#include "generative/hsv_image.h"
#include "io/dataset.h"
#include "io/poses_csv.h"
#include "io/pos3d.h"
#include "gpu/backend.h"
#include "gpu/context.h"
#include "handtrack/error.h"
#include "model/kinematics.h"
#include "model/model_io.h"
#include "rig/rig.h"

namespace handtrack::app {
namespace {

struct DemoOptions {
  std::string out = "handtrack-demo";
  std::string model;
  std::string rig;
  std::string backend = "auto";
  std::string device;
  int repeats = 200;
  std::string motion = "fingerwave";
  int frames = 50;
};

// A relaxed open right hand, palm toward the depth camera, fingers up, in the rig's workspace.
Pose DemoPose(const HandModel& model) {
  Pose pose = PalmTowardDepthCamera(model);
  const double deg = std::numbers::pi / 180.0;
  pose[kThumbCmcAbd] = 20 * deg;
  pose[kThumbMcpFlex] = 15 * deg;
  pose[kIndexMcpFlex] = 10 * deg;
  pose[kMiddleMcpFlex] = 20 * deg;
  pose[kMiddlePipFlex] = 25 * deg;
  pose[kRingMcpFlex] = 35 * deg;
  pose[kRingPipFlex] = 45 * deg;
  pose[kLittleMcpFlex] = 50 * deg;
  pose[kLittlePipFlex] = 60 * deg;
  pose[kLittleDipFlex] = 30 * deg;
  return pose;
}

// Median wall time of `repeats` calls, in milliseconds.
template <typename F>
double MedianMs(int repeats, F&& f) {
  std::vector<double> ms;
  for (int i = 0; i < repeats; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    f();
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  std::nth_element(ms.begin(), ms.begin() + ms.size() / 2, ms.end());
  return ms[ms.size() / 2];
}

void TimeHsv(const DemoOptions& o, const cv::Mat& image) {
  CpuHsvConverter cpu;
  cv::Mat hsv;
  cpu.Convert(image, &hsv);
  const double cpu_ms = MedianMs(o.repeats, [&] { cpu.Convert(image, &hsv); });
  std::cout << std::fixed << std::setprecision(3) << "HSV conversion, " << image.cols << "x"
            << image.rows << ", median of " << o.repeats << ":\n"
            << "  cpu:    " << cpu_ms << " ms\n";
  const Backend backend = ParseBackend(o.backend);
  if (backend == Backend::kCpu) return;
  gpu::ContextOptions ctx_options = gpu::ContextOptions::FromEnvironment();
  if (!o.device.empty()) ctx_options.device = o.device;
  std::unique_ptr<gpu::Context> ctx;
  try {
    ctx = std::make_unique<gpu::Context>(ctx_options);
  } catch (const Error& e) {
    // --backend vulkan or a named device: the user asked for it, so its absence is an error.
    if (backend == Backend::kVulkan || !o.device.empty()) throw;
    std::cout << "  vulkan: unavailable (" << e.what() << ")\n";
    return;
  }
  VulkanHsvConverter gpu_hsv(*ctx);  // warmed up in its constructor
  gpu_hsv.Convert(image, &hsv);      // buffers for this size
  double kernel_ms = 0;
  const double vk_ms = MedianMs(o.repeats, [&] {
    gpu_hsv.Convert(image, &hsv);
    const auto t = gpu_hsv.LastTimings();
    if (!t.empty()) kernel_ms = t[0].ms;
  });
  std::cout << "  vulkan: " << vk_ms << " ms (kernel " << kernel_ms << " ms) on " << ctx->info().name << "\n";
}

// A short default sequence in DIR/sequence (the demo owns that folder and rewrites it).
std::string Synthesise(const DemoOptions& o) {
  SynthOptions synth;
  synth.motion = o.motion;
  synth.frames = o.frames;
  synth.out = (std::filesystem::path(o.out) / "sequence").string();
  synth.model = o.model;
  synth.rig = o.rig;
  synth.force = true;
  RunSynth(synth);
  return synth.out;
}

// Tracks the sequence with `method` into DIR/<name>.csv and DIR/<name>.stats.json, prints the
// speed and the stages, and returns the run scored against the ground truth.
// Tracks the demo sequence with `method`, prints the stage times and the mean error.
EvalRun TrackAndReport(const DemoOptions& o, const std::string& sequence, const std::string& method,
                       const std::string& name) {
  MethodOptions tracker;
  tracker.method = method;
  tracker.backend = o.backend;
  tracker.device = o.device;
  const ScoredTrack scored = TrackAndScore(sequence, tracker, (std::filesystem::path(o.out) / name).string());
  std::cout << "  stages, mean ms per frame:";
  for (const auto& [stage, ms] : scored.stats["stage_ms"].items()) {
    std::cout << " " << stage << " " << std::setprecision(2) << ms.get<double>();
  }
  std::cout << "\n  mean error against the ground truth: " << std::setprecision(2)
            << scored.run.report.mean_error_mm << " mm over " << scored.run.report.frames << " frames\n";
  return scored.run;
}

int RunDemo(const DemoOptions& o) {
  const HandModel model = o.model.empty() ? DefaultHandModel() : LoadHandModel(o.model);
  const Rig rig = o.rig.empty() ? DefaultRig() : LoadRig(o.rig);
  ParseBackend(o.backend);  // reject a bad flag before doing any work
  std::error_code ec;
  std::filesystem::create_directories(std::filesystem::path(o.out) / "model", ec);
  if (ec) throw Error(o.out + ": cannot create the output directory (" + ec.message() + ")");

  HandKinematics hand(model);
  hand.Update(DemoPose(model));
  std::cout << "handtrack demo: model '" << model.name << "' (" << model.gaussians.size()
            << " Gaussians, " << model.mesh.rest_vertices.size() << " mesh vertices), rig of "
            << rig.cameras.size() << " cameras\n";
  cv::Mat first_rgb;
  for (const Camera& camera : rig.cameras) {
    cv::Mat image(camera.height, camera.width, CV_8UC3, cv::Scalar(48, 48, 48));
    DrawModelOverlay(hand, camera, &image);
    const std::string path = (std::filesystem::path(o.out) / "model" / (camera.name + ".png")).string();
    WritePng(path, image);
    std::cout << "  wrote " << path << "\n";
    if (first_rgb.empty() && camera.kind == CameraKind::kRgb) first_rgb = image;
  }
  if (!first_rgb.empty()) TimeHsv(o, first_rgb);  // first: a bad --device fails before the long part
  const std::string sequence = Synthesise(o);
  const std::filesystem::path out(o.out);
  const EvalRun hybrid = TrackAndReport(o, sequence, "hybrid", "poses_hybrid");
  const EvalRun sog = TrackAndReport(o, sequence, "sog", "poses_sog");
  const std::string plot = (out / "errors.png").string();
  WriteErrorPlot({hybrid, sog}, plot, PlotOptions{.title = "error per frame, " + o.motion});
  std::cout << "  wrote " << plot << "\n";
  ViewOptions view;
  view.dir = sequence;
  view.poses = hybrid.poses;
  view.out = (out / "mosaics").string();
  RunView(view);
  return 0;
}

}  // namespace

void AddDemoCommand(CLI::App& app, Run* run) {
  auto o = std::make_shared<DemoOptions>();
  CLI::App* cmd = app.add_subcommand(
      "demo", "Run the main job on built-in defaults: pose the default hand in the default rig and "
              "write each camera's view of the model (DIR/model), time the HSV kernel on CPU and "
              "Vulkan, synthesise a short sequence (DIR/sequence), track it with the hybrid tracker "
              "and the SoG tracker alone (DIR/poses_*.csv, *.stats.json), print fps, per-stage ms "
              "and the mean error, write the error plot (DIR/errors.png) and the mosaics with the "
              "hybrid tracker's skeleton (DIR/mosaics)");
  cmd->add_option("--out", o->out, "Output directory (DIR)")->capture_default_str();
  cmd->add_option("--model", o->model, "Hand model (default: the built-in config/hand_model.yaml)")
      ->type_name("MODEL.yaml");
  cmd->add_option("--rig", o->rig, "Camera rig (default: the built-in config/rig_default.yaml)")
      ->type_name("RIG.yaml");
  cmd->add_option("--backend", o->backend,
                  "auto | cpu | vulkan. auto times Vulkan when a device opens and says so when "
                  "none does; vulkan makes a missing device an error; cpu skips Vulkan")
      ->capture_default_str();
  cmd->add_option("--device", o->device,
                  "Vulkan device: index or part of its name (default: $HANDTRACK_VULKAN_DEVICE, "
                  "else the first hardware GPU, else lavapipe)");
  cmd->add_option("--repeats", o->repeats, "Timing repetitions")->check(CLI::PositiveNumber)->capture_default_str();
  cmd->add_option("--motion", o->motion, "Motion of the synthesised sequence (see synth --help)")->capture_default_str();
  cmd->add_option("--frames", o->frames, "Frames of the synthesised sequence")->check(CLI::PositiveNumber)->capture_default_str();
  cmd->callback([run, o] { *run = [o] { return RunDemo(*o); }; });
}

}  // namespace handtrack::app
