// handtrack track as a user meets it: a synthetic sequence tracked with --method sog, the poses
// file and the stats it writes, and the bad inputs it must refuse or survive.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "app/cli_util.h"
#include "io/dataset.h"
#include "io/poses_csv.h"

namespace handtrack {
namespace {

namespace fs = std::filesystem;
using testing::OneLine;
using testing::RunHandtrack;
using testing::TempDir;

// One short synthetic dataset shared by the tests (each test that damages it copies it first).
class TrackCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dataset_ = new fs::path(TempDir("track_data") / "seq");
    const auto r = RunHandtrack("synth --motion flexex1 --frames 6 --seed 1 --out " + dataset_->string());
    ASSERT_EQ(r.status, 0) << r.err;
  }
  static void TearDownTestSuite() { delete dataset_; }
  static fs::path Copy(const std::string& name) {
    const fs::path dst = TempDir(name) / "seq";
    fs::copy(*dataset_, dst, fs::copy_options::recursive);
    return dst;
  }
  static std::string Model(const fs::path& d) { return " --model " + (d / "hand_model.yaml").string(); }
  static fs::path* dataset_;
};
fs::path* TrackCli::dataset_ = nullptr;

TEST_F(TrackCli, TracksASyntheticSequenceAndWritesPosesAndStats) {
  const fs::path out = TempDir("track_ok");
  const auto r = RunHandtrack("track " + dataset_->string() + " --method sog --backend cpu --out " +
                              (out / "poses.csv").string() + " --stats " + (out / "stats.json").string() +
                              Model(*dataset_));
  ASSERT_EQ(r.status, 0) << r.err;
  const std::vector<PoseRecord> rows = ReadPosesCsv((out / "poses.csv").string());
  ASSERT_EQ(rows.size(), 6u);
  for (const PoseRecord& row : rows) {
    EXPECT_EQ(row.winner, "sog");
    EXPECT_TRUE(row.pose.allFinite());
    for (int s = 0; s < kNumSites; ++s) EXPECT_TRUE(row.sites.valid[s]);
  }
  std::ifstream in(out / "stats.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j["frames"], 6);
  EXPECT_GT(j["fps"].get<double>(), 0);
  for (const char* k : {"hsv", "image_sog", "optimise", "total"}) EXPECT_TRUE(j["stage_ms"].contains(k)) << k;
  EXPECT_EQ(j["device"], "cpu");
  EXPECT_EQ(j["backend"], "cpu");
  EXPECT_GT(j["iterations_mean"].get<double>(), 0);
  // And the error against the ground truth stays small on this slow start of a sequence.
  const auto e = RunHandtrack("eval --gt " + (*dataset_ / "annotations/Pos3D.txt").string() + " --poses " +
                              (out / "poses.csv").string() + " --json " + (out / "eval.json").string());
  ASSERT_EQ(e.status, 0) << e.err;
  std::ifstream ej(out / "eval.json");
  // Measured 12.6 mm on these 6 frames (the SoG-only tracker's ~10 mm bias; see sog_tracker.h).
  EXPECT_LT(nlohmann::json::parse(ej)["mean_error_mm"].get<double>(), 20.0);
}

TEST_F(TrackCli, ImageOfTheWrongSizeIsAnError) {
  const fs::path d = Copy("track_size");
  cv::imwrite((d / "rgb" / "rgb2" / "000003.png").string(), cv::Mat(100, 120, CV_8UC3, cv::Scalar(1, 2, 3)));
  const auto r = RunHandtrack("track " + d.string() + " --backend cpu --out " + (d / "p.csv").string() + Model(d));
  EXPECT_NE(r.status, 0);
  EXPECT_TRUE(OneLine(r.err)) << r.err;
  EXPECT_NE(r.err.find("000003.png"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(d / "p.csv"));
}

TEST_F(TrackCli, CameraMissingInSomeFramesIsSkippedAndSaidOnce) {
  const fs::path d = Copy("track_missing");
  fs::remove(d / "rgb" / "rgb1" / "000002.png");
  fs::remove(d / "rgb" / "rgb1" / "000004.png");
  const auto r = RunHandtrack("track " + d.string() + " --backend cpu --out " + (d / "p.csv").string() + Model(d));
  ASSERT_EQ(r.status, 0) << r.err;
  const std::vector<PoseRecord> rows = ReadPosesCsv((d / "p.csv").string());
  EXPECT_EQ(rows.size(), 6u);
  size_t count = 0;
  for (size_t p = r.err.find("rgb1"); p != std::string::npos; p = r.err.find("rgb1", p + 1)) ++count;
  EXPECT_GE(count, 1u) << r.err;
  EXPECT_TRUE(OneLine(r.err)) << r.err;  // said once
  EXPECT_NE(r.err.find("skipped"), std::string::npos) << r.err;
}

TEST_F(TrackCli, AllBackgroundFrameKeepsThePoseAndSaysNone) {
  const fs::path d = Copy("track_background");
  for (const char* cam : {"rgb0", "rgb1", "rgb2", "rgb3", "rgb4"}) {
    fs::copy_file(d / "background" / (std::string(cam) + ".png"), d / "rgb" / cam / "000003.png",
                  fs::copy_options::overwrite_existing);
  }
  const auto r = RunHandtrack("track " + d.string() + " --backend cpu --out " + (d / "p.csv").string() + Model(d));
  ASSERT_EQ(r.status, 0) << r.err;
  const std::vector<PoseRecord> rows = ReadPosesCsv((d / "p.csv").string());  // refuses NaN
  ASSERT_EQ(rows.size(), 6u);
  EXPECT_EQ(rows[3].winner, "none");
  EXPECT_EQ(rows[3].pose, rows[2].pose);
  EXPECT_EQ(rows[4].winner, "sog");
}

TEST_F(TrackCli, NonFiniteStartPoseIsAnError) {
  const fs::path d = Copy("track_nan");
  const fs::path pose_csv = d / "annotations" / "pose.csv";
  std::vector<std::string> lines;
  {
    std::ifstream in(pose_csv);
    for (std::string l; std::getline(in, l);) lines.push_back(l);
  }
  // Replace the first parameter of frame 0 with nan: the reader refuses it by name.
  const size_t comma = lines[1].find(',', lines[1].find(',') + 1);
  lines[1] = "0,nan" + lines[1].substr(comma);
  {
    std::ofstream out(pose_csv);
    for (const auto& l : lines) out << l << "\n";
  }
  const auto r = RunHandtrack("track " + d.string() + " --backend cpu --out " + (d / "p.csv").string() + Model(d));
  EXPECT_NE(r.status, 0);
  EXPECT_TRUE(OneLine(r.err)) << r.err;
}

TEST_F(TrackCli, UnimplementedMethodsAndInitsSaySo) {
  const fs::path out = TempDir("track_methods");
  for (const char* m : {"hybrid", "sog+gpimage"}) {
    const auto r = RunHandtrack("track " + dataset_->string() + " --method " + m + " --out " + (out / "p.csv").string());
    EXPECT_NE(r.status, 0);
    EXPECT_TRUE(OneLine(r.err)) << r.err;
    EXPECT_NE(r.err.find("not implemented yet"), std::string::npos) << r.err;
  }
  const auto rest = RunHandtrack("track " + dataset_->string() + " --init rest --out " + (out / "p.csv").string());
  EXPECT_NE(rest.status, 0);
  EXPECT_NE(rest.err.find("not implemented yet"), std::string::npos) << rest.err;
  const auto bad = RunHandtrack("track " + dataset_->string() + " --backend gpu --out " + (out / "p.csv").string());
  EXPECT_NE(bad.status, 0);
  EXPECT_TRUE(OneLine(bad.err)) << bad.err;
  const auto help = RunHandtrack("track --help");
  EXPECT_EQ(help.status, 0);
  EXPECT_NE(help.out.find("--init"), std::string::npos);
}

}  // namespace
}  // namespace handtrack
