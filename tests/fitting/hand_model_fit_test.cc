// fit-model's core (fitting/hand_model_fit.h) on synthetic calibration sequences
// (`synth --motion calibration`) of hands that differ from the default model, against the
// rendered hand's bone lengths.
#include "fitting/hand_model_fit.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <set>

#include "discriminative/discriminative_config.h"
#include "handtrack/error.h"
#include "model/model_io.h"
#include "render/renderer.h"
#include "scratch_dir.h"

namespace handtrack {
namespace {

namespace fs = std::filesystem;

// Renders `synth --motion calibration` with the given flags into a fresh directory.
fs::path Calibration(const std::string& name, const std::string& flags) {
  const fs::path dir = testing::ScratchPath(name);
  fs::remove_all(dir);
  const std::string cmd = HANDTRACK_BINARY " synth --motion calibration --frames 80 --seed 1 " + flags + " --out " +
                          dir.string() + " >/dev/null";
  EXPECT_EQ(std::system(cmd.c_str()), 0) << cmd;
  return dir;
}

// The finger bones' lengths against `truth`: the bar is 5 % or 3 mm, whichever is larger.
struct LengthErrors {
  double mean_mm = 0;  // mean |fitted - true| over the bones
  double worst_mm = 0;
  int failing = 0;     // bones beyond both 5 % and 3 mm
  double palm_percent = 0;  // the palm bone (wrist to knuckles): fitted / true - 1, in %
};

LengthErrors Compare(const HandModel& fitted, const HandModel& truth) {
  LengthErrors e;
  for (size_t b = 1; b < truth.bones.size(); ++b) {
    const double t = truth.bones[b].length, mm = std::abs(fitted.bones[b].length - t);
    e.mean_mm += mm / (truth.bones.size() - 1);
    e.worst_mm = std::max(e.worst_mm, mm);
    if (mm > 3.0 && mm / t > 0.05) ++e.failing;
  }
  e.palm_percent = 100.0 * (fitted.bones[0].length / truth.bones[0].length - 1.0);
  return e;
}

struct Mismatch {
  const char* name;
  const char* flags;
};

void PrintTo(const Mismatch& m, std::ostream* os) { *os << m.flags; }

void Print(const char* what, const HandModelFitResult& fit, const LengthErrors& e) {
  std::cout << std::fixed << std::setprecision(3) << what << ": global " << fit.shape.global_scale << ", palm width "
            << fit.shape.palm_width_scale << ", fingers";
  for (double f : fit.shape.finger_scale) std::cout << " " << f;
  std::cout << std::setprecision(2) << "; bone length error mean " << e.mean_mm << " mm, worst " << e.worst_mm << " mm, "
            << e.failing << " beyond 5 % and 3 mm; palm bone " << e.palm_percent << " %; skin " << fit.skin_rgb.transpose() << "; " << fit.seconds << " s\n";
}

class HandModelFitTest : public ::testing::TestWithParam<Mismatch> {};

// The hands: four overall sizes and three shapes (finger lengths and palm width varied).
INSTANTIATE_TEST_SUITE_P(Hands, HandModelFitTest,
                         ::testing::Values(Mismatch{"scale085", "--hand-scale 0.85"},
                                           Mismatch{"scale092", "--hand-scale 0.92"},
                                           Mismatch{"scale108", "--hand-scale 1.08"},
                                           Mismatch{"scale115", "--hand-scale 1.15"},
                                           Mismatch{"shape1", "--hand-shape 1"},
                                           Mismatch{"shape2", "--hand-shape 2"},
                                           Mismatch{"shape3", "--hand-shape 3"}),
                         [](const auto& info) { return std::string(info.param.name); });

// The energy's minimum is the rendered hand: started from the true poses (and the default
// model's shape), the joint fit of shape and poses finds every finger bone within 5 % or 3 mm,
// and the palm's own length (wrist to knuckles) within 5 %, which only the forearm next to the
// wrist shows. This checks the objective and the optimiser; the start from depth is the next test.
// Measured palm bone: +0.1, -1.2, -1.5, -1.4 % (scale 0.85, 0.92, 1.08, 1.15), -1.0, +1.0,
// 0.0 % (shape 1-3); before the forearm was in the depth term: -0.9, -4.2, -6.5, -6.2, -3.4,
// -3.8, -3.3 %, the palm always short and the fingers long.
TEST_P(HandModelFitTest, FromTheTruePosesTheFitFindsTheBoneLengths) {
  const fs::path dir = Calibration(GetParam().name, GetParam().flags);
  DatasetReader reader;
  reader.Open(dir.string());
  const HandModel truth = LoadHandModel((dir / "hand_model.yaml").string());
  const std::vector<int> still = StillFrames(reader, 4);
  ASSERT_GE(still.size(), 3u);
  const auto poses = reader.ReadPoseAnnotations();
  std::vector<Pose> starts;
  for (int s : still) starts.push_back(poses[s].pose);
  HandModelFitOptions options;
  options.start_scales = {1.0};
  const HandModelFitResult fit = FitHandModel(reader, still, DefaultHandModel(), DefaultDetectorModel(),
                                              DefaultDiscriminativeConfig(), DefaultTrackerConfig(), options, starts);
  const LengthErrors e = Compare(fit.model, truth);
  Print("from the true poses", fit, e);
  EXPECT_EQ(e.failing, 0) << "worst bone " << e.worst_mm << " mm";
  EXPECT_LE(std::abs(e.palm_percent), 5.0);
  EXPECT_TRUE(fit.clamped.empty());
}

// From depth alone, as fit-model runs: the start poses come from tracking the sequence with the
// default model, the shipped detector and the shipped discriminative options. The bar, every bone within 5 % or 3 mm of the
// rendered hand's, on all seven hands, the palm's own length within 5 % too; a mismatched size
// must also at least halve the default model's length error.
// Measured (mean / worst finger bone length error, mm; the default model's mean in brackets;
// the palm bone's error): scale 0.85 0.39 / 1.21 (4.42; -1.0 %), 0.92 0.61 / 1.19 (2.36; -2.3 %),
// 1.08 1.14 / 2.68 (2.36; -3.5 %), 1.15 0.88 / 1.94 (4.42; -2.3 %); shape 1 0.69 / 2.26 (1.35;
// -1.3 %), 2 0.85 / 1.47 (1.64; +1.2 %), 3 0.42 / 1.24 (0.62: that hand is close to the default
// already, and the fit's scatter is as large as its difference; -1.4 %). With the detector trained
// on pinches whose tips coincided (before its starts were compared after 12 steps instead of 8):
// 0.33 / 0.87, 0.60 / 1.23, 0.18 / 0.36, 0.85 / 2.40, 0.47 / 1.55, 1.18 / 2.32 and 0.80 / 1.72
// (palm bone -2.2 to +0.2 %); the retrained detector's starts compared after 8 steps put the 1.15
// hand's palm bone at -6.5 % (overall scale 1.075, the fingers long to make up). With version 3's second
// stage in the detector the starts gave 0.10 / 0.28, 0.24 / 0.75, 0.40 / 1.13, 0.45 / 1.66,
// 0.70 / 1.72, 0.96 / 2.14 and 0.64 / 1.41 (palm bone -1.6 to +1.5 %), with the SVM alone 0.40 /
// 0.93, 0.67 / 1.16, 0.40 / 1.13, 0.24 / 0.80, 0.71 / 1.57, 1.13 / 2.63 and 0.81 / 2.06 (palm
// bone -2.7 to +0.9 %): which basin a fit ends in depends on its starts. Before the free-space
// term was limited to the hand's outline (and the fingers re-seeded, the palm length swept, the
// proportions held firmer): the palm bone -5.9 % on the 0.85 hand and -9.4 % on shape 1.
TEST_P(HandModelFitTest, FromDepthTheFitFindsTheBoneLengths) {
  const fs::path dir = Calibration(GetParam().name, GetParam().flags);
  DatasetReader reader;
  reader.Open(dir.string());
  const HandModel truth = LoadHandModel((dir / "hand_model.yaml").string());
  const HandModelFitResult fit = FitHandModel(reader, StillFrames(reader, 4), DefaultHandModel(), DefaultDetectorModel(),
                                              DefaultDiscriminativeConfig(), DefaultTrackerConfig());
  const LengthErrors e = Compare(fit.model, truth), before = Compare(DefaultHandModel(), truth);
  Print("from depth", fit, e);
  std::cout << "default model: bone length error mean " << before.mean_mm << " mm; rendered skin albedo "
            << truth.skin_rgb.transpose() << "\n";
  EXPECT_EQ(e.failing, 0) << "worst bone " << e.worst_mm << " mm";
  EXPECT_LE(std::abs(e.palm_percent), 5.0);
  // The skin colour as the images show it: the rendered albedo under the renderer's shading,
  // ambient + diffuse max(0, n . l), so every channel scaled by one factor within those bounds.
  // Measured: 0.80 of the albedo on every hand, the channels within 1.5 % of each other.
  const Eigen::Vector3d ratio = fit.skin_rgb.cwiseQuotient(truth.skin_rgb);
  const RenderOptions render;
  EXPECT_LE(ratio.maxCoeff() - ratio.minCoeff(), 0.03 * ratio.mean()) << "the hue moved: " << ratio.transpose();
  EXPECT_GE(ratio.minCoeff(), render.ambient);
  EXPECT_LE(ratio.maxCoeff(), render.ambient + render.diffuse);
  if (std::string(GetParam().flags).find("--hand-scale") != std::string::npos) {
    EXPECT_LE(e.mean_mm, 0.5 * before.mean_mm);
  }
  // The fit's time is printed, not asserted: the 60 s budget is measured on these seven
  // hands by bench/fit_model_bench.cc.
}

// A shape beyond the anatomical bounds is clamped there and said.
TEST(HandModelFit, ClampsAtTheBoundsAndSaysWhich) {
  const fs::path dir = Calibration("bounds", "--hand-scale 1.15");
  DatasetReader reader;
  reader.Open(dir.string());
  const std::vector<int> still = StillFrames(reader, 4);
  const auto poses = reader.ReadPoseAnnotations();
  std::vector<Pose> starts;
  for (int s : still) starts.push_back(poses[s].pose);
  HandModelFitOptions options;
  options.start_scales = {1.0};
  options.global_scale_max = 1.05;
  const HandModelFitResult fit = FitHandModel(reader, still, DefaultHandModel(), DefaultDetectorModel(),
                                              DefaultDiscriminativeConfig(), DefaultTrackerConfig(), options, starts);
  EXPECT_NEAR(fit.shape.global_scale, 1.05, 1e-9);
  ASSERT_FALSE(fit.clamped.empty());
  EXPECT_NE(fit.clamped[0].find("global_scale"), std::string::npos) << fit.clamped[0];
  EXPECT_NE(fit.clamped[0].find("upper bound"), std::string::npos) << fit.clamped[0];
  // From depth, with the palm-length sweep trying scales beyond the bound: what it reports is
  // the final shape against the bounds, each parameter once. (The bound is set below this
  // hand's size, 1.15, so that the fit from depth must reach it.)
  options.global_scale_max = 0.95;
  const HandModelFitResult from_depth = FitHandModel(reader, still, DefaultHandModel(), DefaultDetectorModel(),
                                                     DefaultDiscriminativeConfig(), DefaultTrackerConfig(), options);
  EXPECT_NEAR(from_depth.shape.global_scale, 0.95, 1e-6);
  int global_lines = 0;
  for (const std::string& c : from_depth.clamped) {
    if (c.find("global_scale") == std::string::npos) continue;
    ++global_lines;
    EXPECT_EQ(c, "global_scale 0.950000 (upper bound)");
  }
  EXPECT_EQ(global_lines, 1);
}

// The still frames of the calibration sequence are one per held pose, never in a transition.
TEST(HandModelFit, StillFramesAreOnePerHeldPose) {
  const fs::path dir = Calibration("still", "");
  DatasetReader reader;
  reader.Open(dir.string());
  const std::vector<int> still = StillFrames(reader, 4);
  ASSERT_GE(still.size(), 3u);
  std::set<int> quarters;
  const auto poses = reader.ReadPoseAnnotations();
  for (int s : still) {
    // Held: the true pose is the same two frames before and after.
    EXPECT_LE((poses[s].pose - poses[s - 2].pose).cwiseAbs().maxCoeff(), 1e-9) << "frame " << s;
    EXPECT_LE((poses[s].pose - poses[s + 2].pose).cwiseAbs().maxCoeff(), 1e-9) << "frame " << s;
    quarters.insert(s / 20);
  }
  EXPECT_EQ(quarters.size(), still.size()) << "two frames of one held pose";
}

}  // namespace
}  // namespace handtrack
