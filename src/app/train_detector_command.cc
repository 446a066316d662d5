// handtrack train-detector: trains the HOG + linear-SVM fingertip detector on synthetic depth
// (src/discriminative/detector_training.h) and writes the model file.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "app/commands.h"
#include "discriminative/detector_training.h"
#include "discriminative/hog.h"
#include "handtrack/error.h"
#include "model/model_io.h"
#include "rig/rig.h"

namespace handtrack::app {
namespace {

struct TrainDetectorOptions {
  std::string out;
  uint64_t seed = 1;
  int frames = DetectorTrainingOptions().frames;
  int test_frames = 70;
  int cell_size = DetectorTrainingOptions().hog.cell_size;
  int bins = DetectorTrainingOptions().hog.bins;
  bool unsigned_gradient = !DetectorTrainingOptions().hog.signed_gradient;
  std::vector<double> scales = DetectorTrainingOptions().scale_factors;
  int ranker_frames = 0;
  bool ranker_frames_given = false;  // else one and a half times frames
};

// The command line that reproduces a model: the flags that differ from their defaults.
std::string TrainedWith(const TrainDetectorOptions& o) {
  const TrainDetectorOptions d;
  std::ostringstream cmd;
  cmd << "handtrack train-detector --out FILE --seed " << o.seed << " --frames " << o.frames;
  if (o.cell_size != d.cell_size) cmd << " --cell-size " << o.cell_size;
  if (o.bins != d.bins) cmd << " --bins " << o.bins;
  if (o.unsigned_gradient != d.unsigned_gradient) cmd << " --unsigned-gradient";
  if (o.scales != d.scales) {
    cmd << " --scales";
    for (double s : o.scales) cmd << " " << s;
  }
  if (o.ranker_frames_given) cmd << " --ranker-frames " << o.ranker_frames;
  return cmd.str();
}

int RunTrainDetector(const TrainDetectorOptions& o) {
  if (o.frames < 1) throw Error("--frames: must be >= 1");
  if (o.test_frames < 0) throw Error("--test-frames: must be >= 0");
  if (o.ranker_frames < 0) throw Error("--ranker-frames: must be >= 0");
  // Fail before the minutes of training, not after.
  const std::filesystem::path dir = std::filesystem::absolute(o.out).parent_path();
  if (!std::filesystem::is_directory(dir)) {
    throw Error("--out " + o.out + ": directory " + dir.string() + " does not exist");
  }
  DetectorTrainingOptions t;
  t.seed = o.seed;
  t.frames = o.frames;
  t.validation_frames = std::max(7, o.frames / 4);  // 140 for the default 560
  t.hog = HogParams::WithCells(o.cell_size, o.bins, !o.unsigned_gradient);
  CheckHogParams(t.hog, "--cell-size / --bins");
  t.scale_factors = o.scales;
  t.ranker_frames = o.ranker_frames_given ? o.ranker_frames : 3 * o.frames / 2;  // 840 for the default 560
  for (double s : o.scales) {
    if (!(s > 0.1 && s < 10)) throw Error("--scales: each factor must be in (0.1, 10)");
  }
  DetectorTrainingReport report;
  DetectorModel model = TrainDetector(t, &report, [](const std::string& s) { std::fprintf(stderr, "%s\n", s.c_str()); });
  model.trained_with = TrainedWith(o);
  SaveDetectorModel(model, o.out);
  std::printf("trained in %.1f s: %d positives, %d random and %d hard negatives (4 rotations each); "
              "SVM threshold %.4f; %zu ranker trees, threshold %.4f; %zu tip depth trees; validation detection "
              "recall %.3f; wrote %s\n",
              report.seconds, report.positives, report.random_negatives, report.hard_negatives, model.threshold,
              model.ranker.trees.size(), model.ranker.threshold, model.tip_depth.trees.size(),
              report.validation_detection_recall, o.out.c_str());
  if (o.test_frames > 0) {
    // Held out: seeds that training and validation never use.
    const Rig rig = DefaultRig();
    const Camera& camera = rig.cameras[static_cast<size_t>(rig.DepthCameraIndex())];
    const auto frames = RenderLabelledFrames(DefaultHandModel(), camera, o.seed + 2000, o.test_frames);
    FingertipDetector detector(model, DetectorOptions(), Backend::kCpu, nullptr);
    std::vector<std::vector<FingertipCandidate>> candidates, selected;
    for (const LabelledDepthFrame& f : frames) {
      candidates.push_back(detector.Detect(f.depth_mm, f.hand_mask, camera));
      selected.push_back(detector.Select(candidates.back(), f.depth_mm, f.hand_mask, camera, f.palm_centre,
                                         PalmDistanceOptions()));
    }
    const DetectionQualityBreakdown b = EvaluateCandidates(selected, frames, PalmDistanceOptions(), 10.0, -1e30f);
    const DetectionQuality& q = b.all;
    std::printf("held-out test (seed %llu, %d frames, ground-truth palm centre): recall %.3f of %d visible "
                "fingertips within 10 mm (mean error %.1f mm; extended fingers, >= %.0f mm from the palm "
                "centre: %.3f of %d), %.2f false candidates per frame, %d candidates at occluded tips\n",
                static_cast<unsigned long long>(o.seed + 2000), q.frames, q.Recall(), q.visible_tips,
                q.mean_error_mm, kExtendedTipDistanceMm, b.ExtendedRecall(), b.visible_extended_tips,
                q.FalsePerFrame(), q.occluded_tip_candidates);
    PalmDistanceOptions everything;
    everything.min_mm = 0;
    everything.max_mm = 1e9;
    everything.max_fingertips = DetectorOptions().max_candidates;
    // The SVM's own best candidates, suppressed by its score (what Detect returns without a second
    // stage on local maxima).
    for (auto& c : candidates) {
      c = SuppressNonMaxima(std::move(c), DetectorOptions().nms_radius_mm, DetectorOptions().max_candidates);
    }
    const DetectionQuality all = EvaluateCandidates(candidates, frames, everything, 10.0, -1e30f).all;
    std::printf("  the SVM alone before the palm filter (up to %d candidates): recall %.3f, %.2f false candidates "
                "per frame\n",
                DetectorOptions().max_candidates, all.Recall(), all.FalsePerFrame());
  }
  return 0;
}

}  // namespace

void AddTrainDetectorCommand(CLI::App& app, Run* run) {
  auto o = std::make_shared<TrainDetectorOptions>();
  CLI::App* cmd = app.add_subcommand(
      "train-detector",
      "Train the HOG + linear-SVM fingertip detector on synthetic depth frames (the seven motion "
      "families rendered with sensor noise; positives at visible fingertips, random and hard "
      "negatives, each in 4 rotations), tune its threshold for recall, train the second stage that "
      "re-scores its candidates and says how deep behind the surface each one's fingertip lies, "
      "write the model, then report "
      "recall and false candidates on held-out frames");
  cmd->add_option("--out", o->out, "Model file to write (YAML; written atomically)")->required();
  cmd->add_option("--seed", o->seed, "Seed of the training frames (validation: seed+1000, test: seed+2000)")
      ->capture_default_str();
  cmd->add_option("--frames", o->frames, "Training frames to render (validation frames: a quarter of it, >= 7)")
      ->capture_default_str();
  cmd->add_option("--test-frames", o->test_frames, "Held-out frames to evaluate on (0 = none)")
      ->capture_default_str();
  cmd->add_option("--cell-size", o->cell_size,
                  "HOG cell size in pixels (blocks of 2x2 cells, stride one cell; the 32 px window a multiple of it)")
      ->capture_default_str();
  cmd->add_option("--bins", o->bins, "HOG orientation bins (2-16)")->capture_default_str();
  cmd->add_flag("--unsigned-gradient", o->unsigned_gradient,
                "Fold gradient orientations onto 0-180 degrees (Dalal and Triggs'), instead of 0-360");
  cmd->add_option("--scales", o->scales, "Pyramid scale factors around the window's size at the hand")
      ->capture_default_str()
      ->expected(1, 8);
  CLI::Option* ranker_frames = cmd->add_option("--ranker-frames", o->ranker_frames,
                  "Frames (seed+6000) whose candidates train the second stage, boosted trees that re-score "
                  "the SVM's local maxima from their depth neighbourhood before non-maximum suppression "
                  "and regress each one's fingertip depth behind the surface (0 = none: the SVM score "
                  "ranks, every tip at a constant depth; default: one and a half times --frames)");
  cmd->callback([run, o, ranker_frames] {
    o->ranker_frames_given = ranker_frames->count() > 0;
    *run = [o] { return RunTrainDetector(*o); };
  });
}

}  // namespace handtrack::app
