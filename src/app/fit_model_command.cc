// handtrack fit-model: a person's hand model from a few frames of static poses (paper Section
// 4.1, fitting/hand_model_fit.h), with no manual placement: the start comes from depth.
#include <algorithm>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <memory>
#include <sstream>

#include "app/commands.h"
#include "discriminative/discriminative_config.h"
#include "fitting/hand_model_fit.h"
#include "generative/tracker_config.h"
#include "handtrack/error.h"
#include "io/dataset.h"
#include "model/model_io.h"

namespace handtrack::app {
namespace {

struct FitModelOptions {
  std::string dir;
  std::string out;
  std::vector<int> frames;  // dataset frame indices; empty: the still frames
  int still_frames = 4;
  std::string model;        // the base; empty: the built-in one
  std::string detector;
  std::string discriminative_config;
  std::string config;
  int iterations = HandModelFitOptions{}.iterations;
};

// --frames names each frame once: a frame given twice would count twice in the fit.
void CheckNoDuplicates(const std::vector<int>& frames) {
  for (size_t k = 0; k < frames.size(); ++k) {
    if (std::find(frames.begin(), frames.begin() + k, frames[k]) != frames.begin() + k) {
      throw Error("--frames: frame " + std::to_string(frames[k]) + " is given twice");
    }
  }
}

// The still frames, or an Error that says why there are fewer than two: StillFrames picks one
// frame per held pose, so a sequence without two held poses is refused here, before the fit
// would blame the depth.
std::vector<int> StillPositions(const DatasetReader& reader, const std::string& dir, int count) {
  StillnessReport report;
  const std::vector<int> positions = StillFrames(reader, count, &report);
  if (positions.size() >= 2) return positions;
  const std::string hint = "; hold each pose still for a second, or give the frames with --frames";
  if (report.scored == 0) {
    throw Error(dir + ": no frame held still: stillness is measured over the 3 frames before and after a frame, "
                "all with depth, and none of its " + std::to_string(reader.frame_count()) + " frames has them" + hint);
  }
  std::ostringstream change;
  change << std::fixed << std::setprecision(1) << report.stillest_change_mm;
  throw Error(dir + ": no frame held still, or only in one pose (fit-model needs two): the stillest, frame " +
              std::to_string(report.stillest) + ", changes by " + change.str() +
              " mm in depth against the 3 frames either side, and no other frame as still shows a different pose" +
              hint);
}

// Dataset frame indices -> positions in the reader's frame list.
std::vector<int> Positions(const DatasetReader& reader, const std::vector<int>& frames) {
  std::vector<int> out;
  for (int frame : frames) {
    int found = -1;
    for (int i = 0; i < reader.frame_count(); ++i) {
      if (reader.frame_index(i) == frame) found = i;
    }
    if (found < 0) throw Error("--frames: " + reader.dir().string() + " has no frame " + std::to_string(frame));
    out.push_back(found);
  }
  return out;
}

int RunFitModel(const FitModelOptions& o) {
  if (o.out.empty()) throw Error("--out: the model file to write is required");
  if (o.iterations < 1) throw Error("--iterations: must be >= 1");
  if (o.still_frames < 2) throw Error("--still-frames: must be >= 2");
  CheckNoDuplicates(o.frames);
  const HandModel base = o.model.empty() ? DefaultHandModel() : LoadHandModel(o.model);
  const DetectorModel detector = o.detector.empty() ? DefaultDetectorModel() : LoadDetectorModel(o.detector);
  DiscriminativeOptions discriminative =
      o.discriminative_config.empty() ? DefaultDiscriminativeConfig() : LoadDiscriminativeConfig(o.discriminative_config);
  const TrackerConfig tracker = o.config.empty() ? DefaultTrackerConfig() : LoadTrackerConfig(o.config);
  DatasetReader reader;
  reader.Open(o.dir, FrameSelection::kCommon);
  if (!reader.has_depth()) throw Error(o.dir + ": the dataset has no depth camera; fit-model needs depth");
  if (reader.frame_count() < 2) throw Error(o.dir + ": fit-model needs at least two frames");
  const std::vector<int> positions =
      o.frames.empty() ? StillPositions(reader, o.dir, o.still_frames) : Positions(reader, o.frames);
  HandModelFitOptions options;
  options.iterations = o.iterations;
  const HandModelFitResult fit = FitHandModel(reader, positions, base, detector, discriminative, tracker, options);
  SaveHandModel(fit.model, o.out);

  std::cout << std::fixed << std::setprecision(3) << "fitted " << fit.frames.size() << " frames of " << o.dir
            << " in " << std::setprecision(1) << fit.seconds << " s; wrote " << o.out << "\n";
  for (int skipped : fit.skipped) std::cout << "  frame " << skipped << ": no hand in depth, skipped\n";
  for (int f : fit.unfitted) std::cout << "  frame " << f << ": its depth did not fit the hand, left out\n";
  for (const FittedFrame& f : fit.frames) {
    std::cout << std::setprecision(2) << "  frame " << f.frame << ": depth RMS " << f.depth_rms_mm << " mm, energy "
              << std::setprecision(3) << f.energy << "\n";
  }
  std::cout << std::setprecision(3) << "  shape: global " << fit.shape.global_scale << ", palm width "
            << fit.shape.palm_width_scale << ", fingers";
  for (double s : fit.shape.finger_scale) std::cout << " " << s;
  std::cout << "\n  skin colour (RGB, 0-1): " << fit.skin_rgb.transpose() << "\n";
  for (const std::string& c : fit.clamped) std::cerr << "handtrack: warning: " << c << ": clamped at its anatomical bound\n";
  return 0;
}

}  // namespace

void AddFitModelCommand(CLI::App& app, Run* run) {
  auto o = std::make_shared<FitModelOptions>();
  CLI::App* cmd = app.add_subcommand(
      "fit-model",
      "Fit a person's hand model (bone lengths, palm width, Gaussian colours) to a few frames in which "
      "the hand holds still (e.g. `synth --motion calibration` or a recording of it); the start comes from "
      "depth, no manual placement");
  cmd->add_option("DIR", o->dir, "Dataset directory with depth and RGB")->required();
  cmd->add_option("--out", o->out, "Model file to write (written only on success, atomically)")->required();
  cmd->add_option("--frames", o->frames,
                  "Frame indices to fit, each once (default: the --still-frames stillest frames, one per held pose)")
      ->delimiter(',');
  cmd->add_option("--still-frames", o->still_frames, "How many still frames to pick when --frames is not given")
      ->capture_default_str();
  cmd->add_option("--model", o->model, "Base hand model (default: the built-in one)");
  cmd->add_option("--detector", o->detector, "Fingertip detector model that tracks the start poses (default: the built-in "
                  "config/fingertip_detector.yaml, the tracker's)");
  cmd->add_option("--discriminative-config", o->discriminative_config,
                  "Discriminative estimator parameters (default: the built-in config/discriminative.yaml)");
  cmd->add_option("--config", o->config, "Tracker parameters (default: the built-in config/tracker.yaml)");
  cmd->add_option("--iterations", o->iterations, "Levenberg-Marquardt iterations over shape and poses")
      ->capture_default_str();
  cmd->callback([run, o] { *run = [o] { return RunFitModel(*o); }; });
}

}  // namespace handtrack::app
