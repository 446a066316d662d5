// handtrack synth: renders a synthetic multi-view RGB-D sequence into the dataset layout of
// docs/design.md: a procedural Dexter 1 motion family, or a replay of a real Dexter 1 trajectory.
#include <algorithm>
#include <chrono>
#include <filesystem>
#include <iomanip>
#include <iostream>

#include "app/commands.h"
#include "app/synth.h"
#include "handtrack/error.h"
#include "io/dataset.h"
#include "io/pos3d.h"
#include "model/kinematics.h"
#include "model/model_io.h"
#include "render/renderer.h"
#include "rig/rig.h"
#include "synth/motions.h"
#include "synth/hand_shape.h"
#include "synth/replay.h"

namespace handtrack::app {
namespace {

constexpr const char* kDexterPrefix = "dexter1:";


// The first `k` RGB cameras of `rig` and its depth camera.
Rig CameraSubset(const Rig& rig, int k) {
  const std::vector<int> rgb = rig.RgbCameraIndices();
  if (k == 0) return rig;
  if (k < 1 || k > static_cast<int>(rgb.size())) {
    throw Error("--cameras: " + std::to_string(k) + " is not between 1 and the rig's " +
                std::to_string(rgb.size()) + " RGB cameras");
  }
  Rig subset;
  subset.source = rig.source;
  for (size_t i = 0; i < rig.cameras.size(); ++i) {
    const bool keep_rgb = std::find(rgb.begin(), rgb.begin() + k, static_cast<int>(i)) != rgb.begin() + k;
    if (keep_rgb || rig.cameras[i].kind == CameraKind::kDepth) subset.cameras.push_back(rig.cameras[i]);
  }
  return subset;
}

// The sensor models of the renderer as the flags ask for. --depth-noise sets the noise of a
// frontal surface at 400 mm; the renderer's distance dependence (a + b z^2) is kept by scaling both.
RenderOptions SensorOptions(const SynthOptions& o) {
  RenderOptions r = o.no_noise ? NoNoise() : RenderOptions();
  if (o.rgb_noise >= 0) r.rgb_noise_sigma = o.rgb_noise;
  if (o.depth_noise >= 0) {
    const RenderOptions d;
    const double at_400 = d.depth_noise_a_mm + d.depth_noise_b_per_mm * 400.0 * 400.0;
    r.depth_noise_a_mm = d.depth_noise_a_mm * o.depth_noise / at_400;
    r.depth_noise_b_per_mm = d.depth_noise_b_per_mm * o.depth_noise / at_400;
  }
  r.motion_blur_subframes = o.motion_blur;
  r.forearm = !o.no_forearm;
  return r;
}

struct Sequence {
  HandModel model;                // exactly the model that is rendered
  std::vector<Pose> poses;
  std::vector<SiteFrame> sites;   // the ground truth written with the images
};

std::vector<SiteFrame> SitesOf(const HandModel& model, const std::vector<Pose>& poses) {
  HandKinematics hand(model);
  std::vector<SiteFrame> out(poses.size());
  for (size_t f = 0; f < poses.size(); ++f) {
    hand.Update(poses[f]);
    const auto sites = hand.Sites();
    for (int s = 0; s < kNumSites; ++s) {
      out[f].position[s] = sites[s];
      out[f].valid[s] = true;
    }
  }
  return out;
}

// A Dexter 1 replay: the model is fitted to the trajectory first, and that person's hand performs
// it. With --hand-scale or --hand-shape (`shape` not the identity) the motion is performed by the
// base model resized instead: those flags describe a hand relative to the base model, whatever
// the replay fitted (a person's palm 24 % wider than the default, say, or a palm-centre site
// placed where Dexter 1's annotators clicked), so a mismatch of F is a mismatch of F.
Sequence Replay(const SynthOptions& o, const HandModel& base, const std::string& file, const HandProportions& shape) {
  std::vector<SiteFrame> annotations = ReadPos3D(file);
  if (o.frames && *o.frames < static_cast<int>(annotations.size())) annotations.resize(*o.frames);
  const auto t0 = std::chrono::steady_clock::now();
  const ReplayResult fit = FitTrajectory(base, annotations);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::cout << std::fixed << std::setprecision(2) << "replay fit of " << file << ": "
            << annotations.size() << " frames in " << s << " s, mean residual "
            << fit.mean_residual_mm << " mm over " << fit.valid_points
            << " annotated points (" << fit.bridged_points << " unannotated points bridged)\n"
            << "  per point (mm):";
  for (int p = 0; p < kNumSites; ++p) std::cout << " " << kSiteNames[p] << " " << fit.per_point_residual_mm[p];
  std::cout << "\n  proportions: global scale " << std::setprecision(3) << fit.proportions.global_scale
            << ", palm width " << fit.proportions.palm_width_scale << "\n";
  if (shape.global_scale == 1.0 && shape.palm_width_scale == 1.0 &&
      std::all_of(shape.finger_scale.begin(), shape.finger_scale.end(), [](double f) { return f == 1.0; })) {
    return {fit.model, fit.poses, fit.sites};
  }
  const HandModel resized = ApplyProportions(base, shape);
  std::vector<SiteFrame> sites = SitesOf(resized, fit.poses);
  return {resized, fit.poses, sites};
}

Sequence Procedural(const SynthOptions& o, const HandModel& model) {
  MotionOptions m;
  m.frames = o.frames.value_or(150);
  m.fps = o.fps;
  m.seed = o.seed;
  Sequence seq{model, GenerateMotion(ParseMotion(o.motion), model, m), {}};
  seq.sites = SitesOf(model, seq.poses);
  return seq;
}

void WriteBackgrounds(const Renderer& renderer, const Rig& rig, const std::string& out) {
  // The static background of every RGB camera without the hand, as the paper records it: the
  // image SoG drops the leaves that match it.
  const std::filesystem::path dir = std::filesystem::path(out) / "background";
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw Error(dir.string() + ": cannot create (" + ec.message() + ")");
  for (int c : rig.RgbCameraIndices()) {
    WritePng((dir / (rig.cameras[c].name + ".png")).string(), renderer.Background(c));
  }
}

}  // namespace

int RunSynth(const SynthOptions& o) {
  if (o.out.empty()) throw Error("--out: the output directory is required");
  if (!(o.fps > 0)) throw Error("--fps: must be > 0");
  if (o.frames && *o.frames < 1) throw Error("--frames: must be at least 1 (got " + std::to_string(*o.frames) + ")");
  if (!(o.hand_scale >= 0.5 && o.hand_scale <= 2.0)) throw Error("--hand-scale: must be in [0.5, 2]");
  const Rig rig = CameraSubset(o.rig.empty() ? DefaultRig() : LoadRig(o.rig), o.cameras);
  HandProportions scale;
  scale.global_scale = o.hand_scale;
  if (o.hand_shape >= 0) scale = RandomHandShape(static_cast<uint64_t>(o.hand_shape), o.hand_scale);
  const HandModel person = o.model.empty() ? DefaultHandModel() : LoadHandModel(o.model);
  const bool replay = o.motion.rfind(kDexterPrefix, 0) == 0;
  if (!replay) ParseMotion(o.motion);  // an unknown motion is an error before anything is written
  const RenderOptions render_options = SensorOptions(o);

  // Everything is validated (rig, model, motion, trajectory, render options) before --out is touched.
  const Sequence seq = replay ? Replay(o, person, o.motion.substr(std::string(kDexterPrefix).size()), scale)
                              : Procedural(o, ApplyProportions(person, scale));
  const Renderer renderer(seq.model, rig, render_options, o.seed);
  DatasetWriter writer;
  writer.Open(o.out, rig, &seq.model, o.force);

  const auto t0 = std::chrono::steady_clock::now();
  const std::vector<int> rgb_cameras = rig.RgbCameraIndices();
  size_t written = 0;
  try {
    WriteBackgrounds(renderer, rig, o.out);
    for (size_t f = 0; f < seq.poses.size(); ++f) {
      const Pose* previous = f > 0 ? &seq.poses[f - 1] : nullptr;
      const RenderedFrame frame = renderer.Render(seq.poses[f], static_cast<int>(f), previous);
      std::vector<cv::Mat> rgb;
      for (int c : rgb_cameras) rgb.push_back(frame.rgb[c]);
      const std::vector<double> timestamps(rig.cameras.size(), static_cast<double>(f) / o.fps);
      writer.WriteFrame(static_cast<int>(f), rgb, frame.depth, timestamps);
      ++written;
    }
    writer.WriteAnnotations(seq.sites, seq.poses);
    writer.Finish();
  } catch (const Error& e) {
    // frames.csv is written last (DatasetWriter::Finish), so the directory does not read as a
    // dataset; say how far it got.
    throw Error(std::string(e.what()) + "; " + std::to_string(written) + " of " + std::to_string(seq.poses.size()) +
                " frames written, " + o.out + " is incomplete (no frames.csv)");
  }
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::cout << std::fixed << std::setprecision(1) << "wrote " << seq.poses.size() << " frames of "
            << rig.cameras.size() << " cameras to " << o.out << " (" << seq.poses.size() / std::max(s, 1e-9)
            << " frames/s rendered and written)\n";
  return 0;
}

void AddSynthCommand(CLI::App& app, Run* run) {
  auto o = std::make_shared<SynthOptions>();
  CLI::App* cmd = app.add_subcommand(
      "synth", "Render a synthetic RGB-D sequence (the hand's skinned mesh, sensor noise on) into "
               "the dataset layout, with ground truth");
  cmd->add_option("--motion", o->motion,
                  "abdadd | fingercount | fingerwave | flexex1 | pinch | random | tigergrasp "
                  "(procedural Dexter 1 families), calibration (four static poses for fit-model: open, "
                  "spread, fist, pinch), or dexter1:FILE to replay a real Dexter 1 "
                  "Pos3D.txt trajectory (the model is fitted to it by inverse kinematics)")
      ->required();
  cmd->add_option("--out", o->out, "Output dataset directory (refused if not empty, unless --force)")->required();
  cmd->add_option_function<int>("--frames", [o](const int& n) { o->frames = n; },
                                "Frames, at least 1 (default: 150; a replay: the whole trajectory, or its first N)");
  cmd->add_option("--seed", o->seed, "Seed of the motion and of the sensor noise")->capture_default_str();
  cmd->add_option("--fps", o->fps, "Frame rate (Dexter 1: 25)")->capture_default_str();
  cmd->add_option("--cameras", o->cameras, "Use the first K RGB cameras of the rig (default: all)");
  cmd->add_option("--hand-scale", o->hand_scale,
                  "Scale the rendered hand by F (every length) against the base model (--model or the "
                  "default; a replay then renders the base model resized, not the hand fitted to the "
                  "trajectory)")
      ->capture_default_str();
  cmd->add_option("--hand-shape", o->hand_shape,
                  "Vary each finger's length and the palm's width by up to 8 % (uniform, deterministic per "
                  "SEED, on top of --hand-scale); hand_model.yaml is the rendered hand")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--rgb-noise", o->rgb_noise, "RGB noise sigma in 8-bit levels (default 2)");
  cmd->add_option("--depth-noise", o->depth_noise,
                  "Depth noise sigma in mm for a frontal surface at 400 mm (default 1.5; grows "
                  "with distance as a + b z^2)");
  cmd->add_flag("--no-noise", o->no_noise, "Turn every sensor effect off (noise, blur, flying and missing pixels)");
  cmd->add_option("--motion-blur", o->motion_blur, "Average N sub-frames for RGB motion blur (1 = off)")
      ->check(CLI::Range(1, 64))
      ->capture_default_str();
  cmd->add_flag("--no-forearm", o->no_forearm, "Render the hand without a forearm");
  cmd->add_flag("--force", o->force,
                "Overwrite an existing dataset in --out (only the dataset's own files are removed)");
  cmd->add_option("--model", o->model, "Hand model to render (default: the built-in one)");
  cmd->add_option("--rig", o->rig, "Camera rig (default: the built-in five RGB + one depth)");
  cmd->callback([run, o] { *run = [o] { return RunSynth(*o); }; });
}

}  // namespace handtrack::app
