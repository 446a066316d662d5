// `handtrack eval` as a user meets it: the real binary on the real Dexter 1 files, its printout,
// its report files and its one-line errors.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <string>

#include "app/cli_util.h"
#include "eval/evaluation.h"
#include "io/pos3d.h"
#include "io/poses_csv.h"
#include "test_data.h"

namespace {

namespace fs = std::filesystem;
using handtrack::testing::OneLine;
using handtrack::testing::RunHandtrack;
using handtrack::testing::Slurp;
using handtrack::testing::TempDir;
using Result = handtrack::testing::CliResult;

size_t Occurrences(const std::string& text, const std::string& what) {
  size_t n = 0;
  for (size_t pos = text.find(what); pos != std::string::npos; pos = text.find(what, pos + 1)) ++n;
  return n;
}

TEST(EvalCli, HelpNamesTheOptions) {
  EXPECT_NE(RunHandtrack("--help").out.find("eval"), std::string::npos);
  const Result r = RunHandtrack("eval --help");
  EXPECT_EQ(r.status, 0);
  for (const char* flag : {"--gt", "--poses", "--json", "--csv", "--plot", "--flip-x", "--label", "--fingertips-only"}) {
    EXPECT_NE(r.out.find(flag), std::string::npos) << flag;
  }
}

TEST(EvalCli, ScoresHtrackOnFingerwaveLikeTheLibrary) {
  HANDTRACK_SKIP_WITHOUT_DATA(data);
  const std::string gt = data + "/dexter1/fingerwave.Pos3D.txt", poses = data + "/dexter1/fingerwave.htrack.txt";
  const fs::path dir = TempDir("fingerwave");
  const Result r = RunHandtrack("eval --gt " + gt + " --poses " + poses + " --flip-x --fingertips-only --json " +
                                (dir / "out.json").string() + " --csv " + (dir / "out.csv").string() +
                                " --plot " + (dir / "out.png").string());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.out.rfind("mean error ", 0), 0u) << r.out;
  EXPECT_NE(r.out.find("little_tip"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("palm_centre"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("below: 10 mm"), std::string::npos) << r.out;
  // htrack stops 2 frames before the annotations end: said once.
  EXPECT_EQ(Occurrences(r.err, "scored 534 of 536 ground-truth frames"), 1u) << r.err;

  handtrack::EvalOptions options;
  options.flip_x = true;
  options.scored = handtrack::FingertipsOnly();
  const handtrack::EvalReport expected =
      handtrack::Evaluate(handtrack::ReadPos3D(gt), handtrack::ReadPoseSites(poses), options);
  const auto j = nlohmann::json::parse(Slurp(dir / "out.json"));
  EXPECT_DOUBLE_EQ(j["mean_error_mm"].get<double>(), expected.mean_error_mm);
  EXPECT_DOUBLE_EQ(j["mean_point_error_mm"].get<double>(), expected.mean_point_error_mm);
  EXPECT_EQ(j["frames"].get<int>(), 534);
  EXPECT_EQ(j["per_frame"].size(), 534u);
  EXPECT_TRUE(j.contains("per_point_mm"));
  EXPECT_TRUE(j.contains("fraction_below_mm"));
  EXPECT_GT(expected.mean_error_mm, 5.0);  // a real tracker's error, not a degenerate zero
  EXPECT_LT(expected.mean_error_mm, 15.0);
  char mean[32];
  std::snprintf(mean, sizeof(mean), "mean error %.2f mm", expected.mean_error_mm);
  EXPECT_NE(r.out.find(mean), std::string::npos) << r.out;
  EXPECT_EQ(Occurrences(Slurp(dir / "out.csv"), "\n"), 535u);
  EXPECT_FALSE(cv::imread((dir / "out.png").string()).empty());
}

TEST(EvalCli, PlotsSeveralRunsOnOneChart) {
  HANDTRACK_SKIP_WITHOUT_DATA(data);
  const std::string gt = data + "/dexter1/pinch.Pos3D.txt";
  const fs::path dir = TempDir("two_runs");
  const Result r = RunHandtrack("eval --gt " + gt + " --poses " + data + "/dexter1/pinch.htrack.txt --label htrack --poses " +
                                gt + " --label truth --fingertips-only --flip-x --plot " + (dir / "p.png").string());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.out.rfind("htrack: mean error ", 0), 0u) << r.out;
  EXPECT_NE(r.out.find("truth: mean error"), std::string::npos) << r.out;
  const cv::Mat plot = cv::imread((dir / "p.png").string());
  ASSERT_FALSE(plot.empty());
  EXPECT_EQ(plot.cols, 1200);
  const Result bad = RunHandtrack("eval --gt " + gt + " --poses " + gt + " --poses " + gt + " --label one");
  EXPECT_EQ(bad.status, 1);
  EXPECT_TRUE(OneLine(bad.err)) << bad.err;
  EXPECT_NE(bad.err.find("--label"), std::string::npos) << bad.err;
}

TEST(EvalCli, MalformedInputFailsWithOneLineNamingFileAndLine) {
  const fs::path dir = TempDir("bad");
  const fs::path gt = dir / "Pos3D.txt", poses = dir / "poses.csv";
  std::ofstream(gt) << "1, 2, 3\n4, 5, 6\n7, 8, 9\n1, 1, 1\n2, 2, 2\n3, 3, 3\n\n";
  std::ofstream(poses) << handtrack::PosesCsvHeader() << "\n0,1,2\n";
  Result r = RunHandtrack("eval --gt " + gt.string() + " --poses " + poses.string());
  EXPECT_EQ(r.status, 1);
  EXPECT_TRUE(OneLine(r.err)) << r.err;
  EXPECT_NE(r.err.find(poses.string() + ":2"), std::string::npos) << r.err;

  std::ofstream(dir / "bad_gt.txt") << "1, 2, 3\n4, x, 6\n";
  r = RunHandtrack("eval --gt " + (dir / "bad_gt.txt").string() + " --poses " + gt.string());
  EXPECT_EQ(r.status, 1);
  EXPECT_TRUE(OneLine(r.err)) << r.err;
  EXPECT_NE(r.err.find((dir / "bad_gt.txt").string() + ":2"), std::string::npos) << r.err;

  r = RunHandtrack("eval --gt " + (dir / "missing.txt").string() + " --poses " + gt.string());
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("missing.txt"), std::string::npos) << r.err;
}

TEST(EvalCli, NoCommonFramesIsAnError) {
  const fs::path dir = TempDir("nothing_common");
  const fs::path gt = dir / "Pos3D.txt", poses = dir / "poses.csv";
  std::ofstream(gt) << "1, 2, 3\n4, 5, 6\n7, 8, 9\n1, 1, 1\n2, 2, 2\n3, 3, 3\n\n";
  std::ofstream(poses) << handtrack::PosesCsvHeader() << "\n";
  const Result r = RunHandtrack("eval --gt " + gt.string() + " --poses " + poses.string());
  EXPECT_EQ(r.status, 1);
  EXPECT_TRUE(OneLine(r.err)) << r.err;
  EXPECT_NE(r.err.find(poses.string()), std::string::npos) << r.err;
  // Every ground-truth point unannotated: nothing to score.
  std::ofstream(dir / "empty_gt.txt") << std::string(6, ' ') + "3.2001e+007, 3.2001e+007, 3.2001e+007\n"
                                      << "3.2001e+007, 3.2001e+007, 3.2001e+007\n3.2001e+007, 3.2001e+007, 3.2001e+007\n"
                                      << "3.2001e+007, 3.2001e+007, 3.2001e+007\n3.2001e+007, 3.2001e+007, 3.2001e+007\n"
                                      << "3.2001e+007, 3.2001e+007, 3.2001e+007\n\n";
  const Result none = RunHandtrack("eval --gt " + (dir / "empty_gt.txt").string() + " --poses " + gt.string());
  EXPECT_EQ(none.status, 1);
  EXPECT_NE(none.err.find("nothing to score"), std::string::npos) << none.err;
}

}  // namespace
