// handtrack track as a user meets it: a synthetic sequence tracked with each method, the poses
// file, the stats and the stream it writes, and the bad inputs it must refuse or survive.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "app/cli_util.h"
#include "io/dataset.h"
#include "io/poses_csv.h"
#include "model/model_io.h"
#include <sstream>

namespace handtrack {
namespace {

namespace fs = std::filesystem;
using testing::OneLine;
using testing::RunHandtrack;
using testing::TempDir;

// One short synthetic dataset shared by the tests (each test that damages it copies it first).
class TrackCli : public testing::SharedDatasetTest<TrackCli> {
 public:
  static constexpr const char* kDir = "track_data";
  static constexpr const char* kName = "seq";
  static constexpr const char* kSynth = "--motion flexex1 --frames 6 --seed 1";

 protected:
  static std::string Model(const fs::path& d) { return " --model " + (d / "hand_model.yaml").string(); }
};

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
  const auto r = RunHandtrack("track " + d.string() + " --method sog --backend cpu --out " + (d / "p.csv").string() + Model(d));
  ASSERT_EQ(r.status, 0) << r.err;
  const std::vector<PoseRecord> rows = ReadPosesCsv((d / "p.csv").string());
  EXPECT_EQ(rows.size(), 6u);
  size_t count = 0;
  for (size_t p = r.err.find("rgb1"); p != std::string::npos; p = r.err.find("rgb1", p + 1)) ++count;
  EXPECT_GE(count, 1u) << r.err;
  EXPECT_TRUE(OneLine(r.err)) << r.err;  // said once
  EXPECT_NE(r.err.find("skipped"), std::string::npos) << r.err;
}

// RGB and depth counts differ (depth missing in two frames): the fusion tracks the frames every
// camera has, with one warning, and the poses file has exactly those frames.
TEST_F(TrackCli, HybridTracksTheCommonFramesWhenDepthIsMissingInSome) {
  const fs::path d = Copy("track_missing_depth");
  fs::remove(d / "depth" / "000002.png");
  fs::remove(d / "depth" / "000004.png");
  const auto r = RunHandtrack("track " + d.string() + " --method hybrid --backend cpu --out " + (d / "p.csv").string() + Model(d));
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_TRUE(OneLine(r.err)) << r.err;
  EXPECT_NE(r.err.find("warning"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("only the frames every camera has are tracked"), std::string::npos) << r.err;
  const std::vector<PoseRecord> rows = ReadPosesCsv((d / "p.csv").string());
  ASSERT_EQ(rows.size(), 4u);
  for (const PoseRecord& row : rows) EXPECT_TRUE(row.frame != 2 && row.frame != 4) << row.frame;
}

TEST_F(TrackCli, AllBackgroundFrameKeepsThePoseAndSaysNone) {
  const fs::path d = Copy("track_background");
  for (const char* cam : {"rgb0", "rgb1", "rgb2", "rgb3", "rgb4"}) {
    fs::copy_file(d / "background" / (std::string(cam) + ".png"), d / "rgb" / cam / "000003.png",
                  fs::copy_options::overwrite_existing);
  }
  const auto r = RunHandtrack("track " + d.string() + " --method sog --backend cpu --out " + (d / "p.csv").string() + Model(d));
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

TEST_F(TrackCli, BadFlagsAreOneLineErrors) {
  const fs::path out = TempDir("track_flags");
  for (const char* flags : {"--method bogus", "--backend gpu", "--stream xml", "--init guess"}) {
    const auto r = RunHandtrack("track " + dataset_->string() + " " + flags + " --out " + (out / "p.csv").string());
    EXPECT_NE(r.status, 0) << flags;
    EXPECT_TRUE(OneLine(r.err)) << flags << ": " << r.err;
  }
  EXPECT_FALSE(fs::exists(out / "p.csv"));
  const auto help = RunHandtrack("track --help");
  EXPECT_EQ(help.status, 0);
  for (const char* k : {"--init", "--stream", "sog+gpimage", "hybrid", "--detector"}) {
    EXPECT_NE(help.out.find(k), std::string::npos) << k;
  }
}

// A misspelt key in --config once left its default in force in silence: now one line naming the
// file, the section, the key and the nearest known key, and no poses written. The shipped file
// itself loads.
TEST_F(TrackCli, UnknownConfigKeyNamesTheKeyTheFileAndTheNearestKey) {
  const fs::path dir = TempDir("track_config_typo");
  std::string text = testing::Slurp(HANDTRACK_SOURCE_DIR "/config/tracker.yaml");
  const size_t at = text.find("max_iterations:");
  ASSERT_NE(at, std::string::npos);
  text.replace(at, 15, "max_iteratons:");
  const fs::path config = dir / "tracker.yaml";
  std::ofstream(config) << text;
  const auto r = RunHandtrack("track " + dataset_->string() + " --method sog --frames 1 --config " + config.string() +
                              " --out " + (dir / "p.csv").string());
  EXPECT_EQ(r.status, 1) << r.err;
  EXPECT_TRUE(OneLine(r.err)) << r.err;
  EXPECT_EQ(r.err, "handtrack: error: " + config.string() +
                       ": optimiser: unknown key 'max_iteratons' (did you mean 'max_iterations'?)\n");
  EXPECT_FALSE(fs::exists(dir / "p.csv"));
  const auto shipped = RunHandtrack("track " + dataset_->string() + " --method sog --backend cpu --frames 1 --config " +
                                    HANDTRACK_SOURCE_DIR "/config/tracker.yaml --out " + (dir / "p.csv").string());
  EXPECT_EQ(shipped.status, 0) << shipped.err;
}

// Both fusions say per frame which estimate won, and time the depth stage.
TEST_F(TrackCli, HybridAndGlobalImageFusionsTrackAndSayWhoWon) {
  const fs::path out = TempDir("track_fusions");
  for (const std::string method : {"hybrid", "sog+gpimage"}) {
    const auto r = RunHandtrack("track " + dataset_->string() + " --method " + method + " --backend cpu --out " +
                                (out / "p.csv").string() + " --stats " + (out / "s.json").string() + Model(*dataset_));
    ASSERT_EQ(r.status, 0) << method << ": " << r.err;
    const std::vector<PoseRecord> rows = ReadPosesCsv((out / "p.csv").string());
    ASSERT_EQ(rows.size(), 6u) << method;
    const std::string depth_winner = method == "hybrid" ? "discriminative" : "gpimage";
    for (const PoseRecord& row : rows) {
      EXPECT_TRUE(row.winner == "sog" || row.winner == depth_winner) << method << ": " << row.winner;
    }
    std::ifstream in(out / "s.json");
    const nlohmann::json j = nlohmann::json::parse(in);
    EXPECT_EQ(j["method"], method);
    EXPECT_GT(j["stage_ms"]["discriminative"].get<double>(), 0) << method;
    int counted = 0;
    for (const auto& [name, n] : j["winners"].items()) counted += n.get<int>();
    EXPECT_EQ(counted, 6) << method;
    const auto e = RunHandtrack("eval --gt " + (*dataset_ / "annotations/Pos3D.txt").string() + " --poses " +
                                (out / "p.csv").string() + " --json " + (out / "e.json").string());
    ASSERT_EQ(e.status, 0) << e.err;
    std::ifstream ej(out / "e.json");
    EXPECT_LT(nlohmann::json::parse(ej)["mean_error_mm"].get<double>(), 25.0) << method;
  }
}

// A rig without a depth camera: the fusions refuse it by name, the SoG tracker runs.
TEST_F(TrackCli, FusionsRefuseADatasetWithoutDepth) {
  DatasetReader reader;
  reader.Open(dataset_->string());
  Rig rig = reader.rig();
  rig.cameras.erase(rig.cameras.begin() + rig.DepthCameraIndex());
  const fs::path d = TempDir("track_nodepth") / "seq";
  DatasetWriter writer;
  const HandModel model = LoadHandModel((*dataset_ / "hand_model.yaml").string());
  writer.Open(d.string(), rig, &model, false);
  std::vector<FramePose> poses = reader.ReadPoseAnnotations();
  std::vector<Pose> gt;
  for (int i = 0; i < reader.frame_count(); ++i) {
    const FrameSet f = reader.ReadFrame(i);
    std::vector<double> stamps(f.timestamps.begin(), f.timestamps.end());
    stamps.erase(stamps.begin() + reader.rig().DepthCameraIndex());
    writer.WriteFrame(f.index, f.rgb, cv::Mat(), stamps);
    gt.push_back(poses[i].pose);
  }
  writer.WriteAnnotations(reader.ReadPos3DAnnotations(), gt);
  writer.Finish();
  for (const char* method : {"hybrid", "sog+gpimage"}) {
    const auto r = RunHandtrack("track " + d.string() + " --method " + method + " --out " + (d / "p.csv").string());
    EXPECT_NE(r.status, 0) << method;
    EXPECT_TRUE(OneLine(r.err)) << r.err;
    EXPECT_NE(r.err.find("no depth camera"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("--method sog"), std::string::npos) << r.err;
  }
  const auto sog = RunHandtrack("track " + d.string() + " --method sog --backend cpu --out " + (d / "p.csv").string());
  EXPECT_EQ(sog.status, 0) << sog.err;
  EXPECT_EQ(ReadPosesCsv((d / "p.csv").string()).size(), 6u);
}

// --stream jsonl: one JSON object per frame on stdout, the summary on stderr.
TEST_F(TrackCli, StreamsOneJsonObjectPerFrame) {
  const fs::path out = TempDir("track_stream");
  const auto r = RunHandtrack("track " + dataset_->string() + " --stream jsonl --backend cpu --out " +
                              (out / "p.csv").string() + Model(*dataset_));
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("tracked 6 frames"), std::string::npos) << r.err;
  const std::vector<PoseRecord> rows = ReadPosesCsv((out / "p.csv").string());
  std::istringstream lines(r.out);
  int n = 0;
  for (std::string line; std::getline(lines, line); ++n) {
    ASSERT_LT(n, 6) << line;
    const nlohmann::json j = nlohmann::json::parse(line);
    EXPECT_EQ(j["frame"], rows[n].frame);
    EXPECT_TRUE(j["time"].is_number());
    ASSERT_EQ(j["params"].size(), static_cast<size_t>(kNumParams));
    EXPECT_DOUBLE_EQ(j["params"]["tx"].get<double>(), rows[n].pose[kTx]);
    EXPECT_DOUBLE_EQ(j["sites"]["palm_centre"][2].get<double>(), rows[n].sites.position[kPalmCentre].z());
    EXPECT_EQ(j["winner"], rows[n].winner);
  }
  EXPECT_EQ(n, 6);
}

// --init rest: no ground truth needed; the SoG tracker puts the rest pose on the palm that depth
// shows, the hybrid tracker takes its first pose from the discriminative estimator.
TEST_F(TrackCli, InitRestStartsFromDepth) {
  const fs::path out = TempDir("track_rest");
  for (const char* method : {"sog", "hybrid"}) {
    const auto r = RunHandtrack("track " + dataset_->string() + " --init rest --method " + method +
                                " --backend cpu --out " + (out / "p.csv").string() + Model(*dataset_));
    ASSERT_EQ(r.status, 0) << method << ": " << r.err;
    const auto e = RunHandtrack("eval --gt " + (*dataset_ / "annotations/Pos3D.txt").string() + " --poses " +
                                (out / "p.csv").string() + " --json " + (out / "e.json").string());
    ASSERT_EQ(e.status, 0) << e.err;
    std::ifstream ej(out / "e.json");
    // Measured about 20 mm for both on these first frames of flexex1 (an open hand).
    EXPECT_LT(nlohmann::json::parse(ej)["mean_error_mm"].get<double>(), 30.0) << method;
  }
}

// handtrack report on one short sequence: the table, the JSON and the Figure-6 plot.
TEST(ReportCli, WritesTheTableTheJsonAndThePlot) {
  const fs::path out = TempDir("report") / "r";
  const auto r = RunHandtrack("report --out " + out.string() + " --frames 3 --sequences fingerwave");
  ASSERT_EQ(r.status, 0) << r.err;
  const std::string md = testing::Slurp(out / "report.md");
  EXPECT_NE(md.find("| sequence | sog | sog+gpimage | hybrid |"), std::string::npos) << md;
  EXPECT_NE(md.find("| fingerwave |"), std::string::npos) << md;
  EXPECT_NE(md.find("fps"), std::string::npos) << md;
  std::ifstream in(out / "report.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  for (const char* m : {"sog", "sog+gpimage", "hybrid"}) {
    const double e = j["sequences"]["fingerwave"][m]["mean_error_mm"].get<double>();
    EXPECT_GT(e, 0.0) << m;
    EXPECT_LT(e, 40.0) << m;
    EXPECT_GT(j["sequences"]["fingerwave"][m]["fps"].get<double>(), 0.0) << m;
  }
  EXPECT_FALSE(cv::imread((out / "fingerwave_errors.png").string()).empty());
  const auto bad = RunHandtrack("report --out " + out.string() + " --sequences nosuch");
  EXPECT_NE(bad.status, 0);
  EXPECT_TRUE(OneLine(bad.err)) << bad.err;
}

}  // namespace
}  // namespace handtrack
