// handtrack fit-model as a user meets it: a model file that model --check and track accept, and
// clear errors that leave no file (and an existing one untouched) on bad input.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "app/cli_util.h"
#include "model/model_io.h"

namespace handtrack {
namespace {

namespace fs = std::filesystem;
using testing::OneLine;
using testing::RunHandtrack;
using testing::TempDir;

// A calibration sequence of a hand 8 % smaller than the default, shared by the tests.
class FitModelCli : public testing::SharedDatasetTest<FitModelCli> {
 public:
  static constexpr const char* kDir = "fit_model_suite";
  static constexpr const char* kName = "calibration";
  static constexpr const char* kSynth = "--motion calibration --frames 40 --hand-scale 0.92";
};

TEST_F(FitModelCli, WritesAModelThatCheckAndTrackAccept) {
  const fs::path dir = TempDir("fit_model_ok");
  const fs::path model = dir / "me.yaml";
  const auto fit = RunHandtrack("fit-model " + dataset_->string() + " --frames 7,17,27,37 --out " + model.string());
  ASSERT_EQ(fit.status, 0) << fit.err;
  EXPECT_NE(fit.out.find("fitted 4 frames"), std::string::npos) << fit.out;
  EXPECT_NE(fit.out.find("shape: global"), std::string::npos) << fit.out;
  const auto check = RunHandtrack("model --check " + model.string());
  EXPECT_EQ(check.status, 0) << check.out << check.err;
  const HandModel fitted = LoadHandModel(model.string()), base = DefaultHandModel();
  const int b = base.FindBone("middle_proximal");
  EXPECT_LT(fitted.bones[b].length, base.bones[b].length) << "a 0.92 hand is smaller than the default";
  const auto track = RunHandtrack("track " + dataset_->string() + " --model " + model.string() +
                                  " --backend cpu --frames 3 --out " + (dir / "p.csv").string());
  EXPECT_EQ(track.status, 0) << track.err;
}

// Depth without a hand in every chosen frame: one line naming the dataset, no model written, and
// a model file that was there is left as it was.
TEST_F(FitModelCli, FramesWithoutAHandFailCleanlyAndKeepAnExistingFile) {
  const fs::path copy = Copy("fit_model_nohand"), dir = copy.parent_path();
  for (const auto& entry : fs::directory_iterator(copy / "depth")) {
    const cv::Mat depth = cv::imread(entry.path().string(), cv::IMREAD_UNCHANGED);
    ASSERT_FALSE(depth.empty()) << entry.path();
    ASSERT_TRUE(cv::imwrite(entry.path().string(), cv::Mat::zeros(depth.size(), depth.type())));
  }
  const fs::path model = dir / "me.yaml";
  std::ofstream(model) << "previous model\n";
  const auto r = RunHandtrack("fit-model " + copy.string() + " --frames 7,17,27,37 --out " + model.string());
  EXPECT_EQ(r.status, 1);
  EXPECT_TRUE(OneLine(r.err)) << r.err;
  EXPECT_NE(r.err.find("0 of 4 frames show a hand in depth"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(copy.string()), std::string::npos) << r.err;
  EXPECT_EQ(testing::Slurp(model), "previous model\n");
}

TEST_F(FitModelCli, BadInputIsOneLineAndWritesNothing) {
  const fs::path dir = TempDir("fit_model_bad");
  const fs::path model = dir / "me.yaml";
  // Fewer than two frames.
  auto r = RunHandtrack("fit-model " + dataset_->string() + " --frames 7 --out " + model.string());
  EXPECT_EQ(r.status, 1);
  EXPECT_TRUE(OneLine(r.err)) << r.err;
  EXPECT_NE(r.err.find("at least two"), std::string::npos) << r.err;
  // A frame the dataset does not have.
  r = RunHandtrack("fit-model " + dataset_->string() + " --frames 7,900 --out " + model.string());
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("no frame 900"), std::string::npos) << r.err;
  // A dataset without depth.
  const fs::path rgb_only = dir / "rgb_only";
  ASSERT_EQ(RunHandtrack("synth --motion calibration --frames 4 --out " + rgb_only.string()).status, 0);
  fs::remove_all(rgb_only / "depth");
  r = RunHandtrack("fit-model " + rgb_only.string() + " --out " + model.string());
  EXPECT_EQ(r.status, 1);
  EXPECT_TRUE(OneLine(r.err)) << r.err;
  // Not a dataset at all.
  r = RunHandtrack("fit-model " + (dir / "nothing").string() + " --out " + model.string());
  EXPECT_EQ(r.status, 1);
  EXPECT_TRUE(OneLine(r.err)) << r.err;
  EXPECT_FALSE(fs::exists(model));
}

// A frame listed twice would count twice in the fit: refused before any work.
TEST_F(FitModelCli, AFrameGivenTwiceIsRefused) {
  const fs::path model = TempDir("fit_model_twice") / "me.yaml";
  const auto r = RunHandtrack("fit-model " + dataset_->string() + " --frames 7,17,7 --out " + model.string());
  EXPECT_EQ(r.status, 1);
  EXPECT_TRUE(OneLine(r.err)) << r.err;
  EXPECT_NE(r.err.find("--frames: frame 7 is given twice"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(model));
}

// A sequence in which the hand never holds still: the still-frame search finds no second held
// pose, and the message says so rather than that the depth shows no hand.
TEST(FitModelCliMoving, ASequenceWithoutHeldPosesSaysNoFrameHeldStill) {
  const fs::path dir = TempDir("fit_model_moving");
  ASSERT_EQ(RunHandtrack("synth --motion fingerwave --frames 16 --cameras 1 --out " + (dir / "seq").string()).status, 0);
  const fs::path model = dir / "me.yaml";
  const auto r = RunHandtrack("fit-model " + (dir / "seq").string() + " --out " + model.string());
  EXPECT_EQ(r.status, 1);
  EXPECT_TRUE(OneLine(r.err)) << r.err;
  EXPECT_NE(r.err.find((dir / "seq").string() + ": no frame held still"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("--frames"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("show a hand"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(model));
  // Too short to measure stillness at all (3 frames either side).
  ASSERT_EQ(RunHandtrack("synth --motion calibration --frames 5 --cameras 1 --out " + (dir / "short").string()).status, 0);
  const auto s = RunHandtrack("fit-model " + (dir / "short").string() + " --out " + model.string());
  EXPECT_EQ(s.status, 1);
  EXPECT_TRUE(OneLine(s.err)) << s.err;
  EXPECT_NE(s.err.find("no frame held still"), std::string::npos) << s.err;
}

}  // namespace
}  // namespace handtrack
