// handtrack train-detector: a short training run writes a model that loads and reproduces
// byte for byte from its seed; bad arguments give one line and exit 1.
#include <gtest/gtest.h>

#include "app/cli_util.h"
#include "discriminative/fingertip_detector.h"

namespace handtrack {
namespace {

using testing::OneLine;
using testing::RunHandtrack;
using testing::Slurp;
using testing::TempDir;

TEST(TrainDetectorCli, HelpNamesTheFlags) {
  const auto r = RunHandtrack("train-detector --help");
  EXPECT_EQ(r.status, 0);
  for (const char* flag : {"--out", "--seed", "--frames", "--test-frames", "--cell-size", "--bins",
                           "--unsigned-gradient", "--scales", "--ranker-frames"}) {
    EXPECT_NE(r.out.find(flag), std::string::npos) << flag;
  }
}

TEST(TrainDetectorCli, MissingOutputDirectoryFailsAtOnce) {
  const auto r = RunHandtrack("train-detector --out /nonexistent-dir/model.yaml --frames 7");
  EXPECT_EQ(r.status, 1);
  EXPECT_TRUE(OneLine(r.err)) << r.err;
  EXPECT_NE(r.err.find("/nonexistent-dir"), std::string::npos) << r.err;
}

TEST(TrainDetectorCli, ShortRunWritesAModelThatReproducesFromItsSeed) {
  const auto dir = TempDir("train_detector");
  const std::string a = (dir / "a.yaml").string(), b = (dir / "b.yaml").string();
  const auto ra = RunHandtrack("train-detector --out " + a + " --frames 7 --test-frames 0 --seed 5");
  ASSERT_EQ(ra.status, 0) << ra.err;
  const auto rb = RunHandtrack("train-detector --out " + b + " --frames 7 --test-frames 0 --seed 5");
  ASSERT_EQ(rb.status, 0) << rb.err;
  EXPECT_EQ(Slurp(a), Slurp(b));
  const DetectorModel m = LoadDetectorModel(a);
  EXPECT_EQ(m.trained_with, "handtrack train-detector --out FILE --seed 5 --frames 7");
  EXPECT_EQ(static_cast<int>(m.svm.weights.size()), m.hog.DescriptorLength());
  EXPECT_NE(Slurp(a).find("# Reproduce with: handtrack train-detector"), std::string::npos);
  // The second stage is trained by default, from its own frames, and its SVM threshold is the
  // negative margin.
  EXPECT_EQ(static_cast<int>(m.ranker.trees.size()), RankerTrainingOptions().rounds);
  EXPECT_EQ(m.threshold, -1.0f);
  EXPECT_TRUE(m.rank_local_maxima);
}

// --ranker-frames 0 trains the SVM alone: no trees, the threshold tuned on the SVM score; the
// command line names the flag, since it is not the default.
TEST(TrainDetectorCli, RankerFramesZeroTrainsTheSvmAlone) {
  const auto dir = TempDir("train_detector_no_ranker");
  const std::string a = (dir / "a.yaml").string();
  const auto r = RunHandtrack("train-detector --out " + a + " --frames 7 --test-frames 0 --ranker-frames 0");
  ASSERT_EQ(r.status, 0) << r.err;
  const DetectorModel m = LoadDetectorModel(a);
  EXPECT_TRUE(m.ranker.empty());
  EXPECT_FALSE(m.rank_local_maxima);
  EXPECT_NE(m.threshold, -1.0f);
  EXPECT_EQ(m.trained_with, "handtrack train-detector --out FILE --seed 1 --frames 7 --ranker-frames 0");
}

// The HOG flags reach the model, and its trained_with names them so that it reproduces.
TEST(TrainDetectorCli, HogFlagsReachTheModelAndItsCommandLine) {
  const auto dir = TempDir("train_detector_hog");
  const std::string a = (dir / "a.yaml").string();
  const auto r = RunHandtrack("train-detector --out " + a +
                              " --frames 7 --test-frames 0 --cell-size 8 --bins 9 --unsigned-gradient --scales 0.9 1.1");
  ASSERT_EQ(r.status, 0) << r.err;
  const DetectorModel m = LoadDetectorModel(a);
  EXPECT_EQ(m.hog.cell_size, 8);
  EXPECT_EQ(m.hog.block_size, 16);
  EXPECT_EQ(m.hog.bins, 9);
  EXPECT_FALSE(m.hog.signed_gradient);
  EXPECT_EQ(m.scale_factors, (std::vector<double>{0.9, 1.1}));
  EXPECT_EQ(m.trained_with, "handtrack train-detector --out FILE --seed 1 --frames 7 --cell-size 8 --bins 9 "
                            "--unsigned-gradient --scales 0.9 1.1");
  EXPECT_EQ(static_cast<int>(m.svm.weights.size()), 3 * 3 * 4 * 9);  // 3x3 blocks of 2x2 cells
}

TEST(TrainDetectorCli, BadHogFlagsAreOneLineErrors) {
  const auto dir = TempDir("train_detector_bad");
  const std::string a = (dir / "a.yaml").string();
  for (const std::string flags : {"--cell-size 5", "--bins 40", "--scales 0", "--ranker-frames -3"}) {
    const auto r = RunHandtrack("train-detector --out " + a + " --frames 7 " + flags);
    EXPECT_EQ(r.status, 1) << flags;
    EXPECT_TRUE(OneLine(r.err)) << flags << ": " << r.err;
  }
}

}  // namespace
}  // namespace handtrack
