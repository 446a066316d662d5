// handtrack synth and view as a user meets them: datasets written, refused, replayed, looked at.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "app/cli_util.h"
#include "handtrack/error.h"
#include "io/dataset.h"
#include "io/pos3d.h"
#include "io/poses_csv.h"
#include "model/kinematics.h"
#include "model/model_io.h"
#include "synth/hand_shape.h"
#include "test_data.h"

namespace handtrack {
namespace {

namespace fs = std::filesystem;
using testing::OneLine;
using testing::RunHandtrack;
using testing::TempDir;

TEST(SynthCli, WritesAReadableDatasetWithGroundTruth) {
  const fs::path out = TempDir("synth_ok") / "seq";
  const auto r = RunHandtrack("synth --motion flexex1 --frames 4 --cameras 2 --seed 3 --out " + out.string());
  ASSERT_EQ(r.status, 0) << r.err;
  DatasetReader reader;
  reader.Open(out.string());
  EXPECT_EQ(reader.frame_count(), 4);
  EXPECT_EQ(reader.rig().RgbCameraIndices().size(), 2u);
  ASSERT_TRUE(reader.has_depth());
  const FrameSet f = reader.ReadFrame(3);
  ASSERT_EQ(f.rgb.size(), 2u);
  EXPECT_EQ(f.rgb[0].size(), cv::Size(320, 240));
  EXPECT_EQ(f.depth.type(), CV_16UC1);
  EXPECT_GT(cv::countNonZero(f.depth), 1000);
  EXPECT_EQ(reader.ReadPos3DAnnotations().size(), 4u);
  EXPECT_EQ(reader.ReadPoseAnnotations().size(), 4u);
  ASSERT_TRUE(reader.hand_model_path().has_value());
  EXPECT_NO_THROW(LoadHandModel(*reader.hand_model_path()));
  EXPECT_TRUE(fs::exists(out / "background" / "rgb0.png"));
  // Scoring the ground truth against itself is exact.
  const auto e = RunHandtrack("eval --gt " + (out / "annotations/Pos3D.txt").string() + " --poses " +
                              (out / "annotations/pose.csv").string());
  EXPECT_NE(e.status, 0) << "pose.csv has no sites: eval must refuse it, not score zeros";
}

TEST(SynthCli, IsDeterministicForASeed) {
  const fs::path a = TempDir("synth_det") / "a", b = TempDir("synth_det2") / "b";
  ASSERT_EQ(RunHandtrack("synth --motion random --frames 2 --cameras 1 --seed 9 --out " + a.string()).status, 0);
  ASSERT_EQ(RunHandtrack("synth --motion random --frames 2 --cameras 1 --seed 9 --out " + b.string()).status, 0);
  for (const char* file : {"rgb/rgb0/000001.png", "depth/000001.png", "annotations/Pos3D.txt"}) {
    EXPECT_EQ(testing::Slurp(a / file), testing::Slurp(b / file)) << file;
  }
}

TEST(SynthCli, HandScaleIsInTheWrittenModel) {
  const fs::path out = TempDir("synth_scale") / "seq";
  ASSERT_EQ(RunHandtrack("synth --motion abdadd --frames 1 --cameras 1 --hand-scale 1.1 --out " + out.string()).status, 0);
  const HandModel rendered = LoadHandModel((out / "hand_model.yaml").string());
  const HandModel base = DefaultHandModel();
  const int b = base.FindBone("middle_proximal");
  EXPECT_NEAR(rendered.bones[b].length / base.bones[b].length, 1.1, 1e-6);
}

// --hand-shape varies each finger and the palm width on top of --hand-scale; the dataset's
// hand_model.yaml is the hand that was rendered, and its ground truth is that hand's.
TEST(SynthCli, HandShapeIsInTheWrittenModelAndItsGroundTruth) {
  const fs::path out = TempDir("synth_shape") / "seq";
  ASSERT_EQ(RunHandtrack("synth --motion calibration --frames 8 --cameras 1 --hand-scale 0.92 --hand-shape 3 --out " +
                         out.string()).status, 0);
  const HandModel rendered = LoadHandModel((out / "hand_model.yaml").string());
  const HandModel base = DefaultHandModel();
  const HandProportions shape = RandomHandShape(3, 0.92);
  for (int f = 0; f < kNumFingers; ++f) {
    const int tip = base.tip_bone[f];
    EXPECT_NEAR(rendered.bones[tip].length / base.bones[tip].length, 0.92 * shape.finger_scale[f], 1e-6) << f;
  }
  EXPECT_NEAR(rendered.palm_half_extents.x() / base.palm_half_extents.x(), 0.92 * shape.palm_width_scale, 1e-6);
  DatasetReader reader;
  reader.Open(out.string());
  const auto poses = reader.ReadPoseAnnotations();
  const auto sites = reader.ReadPos3DAnnotations();
  ASSERT_EQ(poses.size(), 8u);
  HandKinematics hand(rendered);
  hand.Update(poses[7].pose);
  for (int s = 0; s < kNumSites; ++s) EXPECT_LE((hand.Sites()[s] - sites[7].position[s]).norm(), 1e-3) << s;
  const auto bad = RunHandtrack("synth --motion abdadd --frames 1 --hand-shape -2 --out " + (out.parent_path() / "b").string());
  EXPECT_NE(bad.status, 0);
}

// A Dexter 1 replay with --hand-scale renders the base model resized by F, not the hand the
// replay fitted to the trajectory: every bone is the default model's times the scale, and the
// motion is the replay's (the same joint angles as the unscaled replay).
TEST(SynthCli, HandScaleOnAReplayResizesTheBaseModel) {
  HANDTRACK_SKIP_WITHOUT_DATA(data);
  const std::string gt = data + "/dexter1/fingerwave.Pos3D.txt";
  const fs::path dir = TempDir("synth_replay_scale");
  ASSERT_EQ(RunHandtrack("synth --motion dexter1:" + gt + " --frames 20 --cameras 1 --out " + (dir / "a").string()).status, 0);
  ASSERT_EQ(RunHandtrack("synth --motion dexter1:" + gt + " --frames 20 --cameras 1 --hand-scale 0.85 --out " +
                         (dir / "b").string()).status, 0);
  const HandModel base = DefaultHandModel();
  const HandModel person = LoadHandModel((dir / "a" / "hand_model.yaml").string());
  const HandModel resized = LoadHandModel((dir / "b" / "hand_model.yaml").string());
  ASSERT_EQ(resized.bones.size(), base.bones.size());
  for (size_t b = 0; b < base.bones.size(); ++b) {
    EXPECT_NEAR(resized.bones[b].length, 0.85 * base.bones[b].length, 1e-6) << base.bones[b].name;
  }
  EXPECT_LE((resized.palm_centre - 0.85 * base.palm_centre).norm(), 1e-6);
  // The replay's person differs from the default (Dexter 1's subject), so the two hands differ.
  double largest = 0;
  for (size_t b = 0; b < base.bones.size(); ++b) {
    largest = std::max(largest, std::abs(person.bones[b].length / base.bones[b].length - 1.0));
  }
  EXPECT_GT(largest, 0.02);
  const std::vector<FramePose> pa = ReadPoseAnnotations((dir / "a" / "annotations" / "pose.csv").string());
  const std::vector<FramePose> pb = ReadPoseAnnotations((dir / "b" / "annotations" / "pose.csv").string());
  ASSERT_EQ(pa.size(), pb.size());
  for (size_t f = 0; f < pa.size(); ++f) {
    EXPECT_LE((pa[f].pose.tail<kNumParams - kNumGlobalParams>() - pb[f].pose.tail<kNumParams - kNumGlobalParams>())
                  .cwiseAbs()
                  .maxCoeff(),
              1e-9)
        << "frame " << f;
  }
}

TEST(SynthCli, RefusesANonEmptyDirectoryUnlessForcedAndKeepsForeignFiles) {
  const fs::path out = TempDir("synth_force");
  std::ofstream(out / "notes.txt") << "mine";
  const auto refused = RunHandtrack("synth --motion pinch --frames 1 --cameras 1 --out " + out.string());
  EXPECT_EQ(refused.status, 1);
  EXPECT_TRUE(OneLine(refused.err)) << refused.err;
  EXPECT_NE(refused.err.find(out.string()), std::string::npos) << refused.err;
  const auto forced = RunHandtrack("synth --motion pinch --frames 1 --cameras 1 --force --out " + out.string());
  ASSERT_EQ(forced.status, 0) << forced.err;
  EXPECT_EQ(testing::Slurp(out / "notes.txt"), "mine");
  EXPECT_TRUE(fs::exists(out / "frames.csv"));
}

// --frames 0 once rendered the default 150 frames: a count is at least 1.
TEST(SynthCli, FramesBelowOneAreRefused) {
  const fs::path dir = TempDir("synth_frames0");
  for (const char* n : {"0", "-3"}) {
    const auto r = RunHandtrack("synth --motion pinch --frames " + std::string(n) + " --out " + (dir / "a").string());
    EXPECT_EQ(r.status, 1) << n;
    EXPECT_TRUE(OneLine(r.err)) << r.err;
    EXPECT_NE(r.err.find("--frames: must be at least 1 (got " + std::string(n) + ")"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(dir / "a")) << "nothing is written on bad input";
  }
  const auto replay = RunHandtrack("synth --motion dexter1:/nonexistent/Pos3D.txt --frames 0 --out " + (dir / "b").string());
  EXPECT_EQ(replay.status, 1);
  EXPECT_NE(replay.err.find("--frames: must be at least 1"), std::string::npos) << replay.err;
}

// Every file in `dir` (recursively) whose name has ".tmp." in it: a writer's temporary left behind.
std::vector<std::string> Temporaries(const fs::path& dir) {
  std::vector<std::string> out;
  for (const auto& entry : fs::recursive_directory_iterator(dir)) {
    if (entry.path().filename().string().find(".tmp.") != std::string::npos) out.push_back(entry.path().string());
  }
  return out;
}

// Under a file size limit (ulimit -f, 512-byte blocks in sh) that the images exceed, the write
// fails instead of SIGXFSZ killing the command: one line naming the file, how many frames were
// written, no temporary, no truncated image, and no frames.csv, so the directory does not read as
// a dataset.
TEST(SynthCli, AFileSizeLimitIsAWriteErrorThatSaysHowFarItGot) {
  const fs::path out = TempDir("synth_fsize") / "seq";
  const auto r = RunHandtrack("synth --motion pinch --frames 3 --cameras 1 --out " + out.string(), "ulimit -f 40;");
  EXPECT_EQ(r.status, 1) << r.err;
  EXPECT_TRUE(OneLine(r.err)) << r.err;
  EXPECT_EQ(r.err.rfind("handtrack: error: ", 0), 0u) << r.err;
  EXPECT_NE(r.err.find("File too large"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("0 of 3 frames written, " + out.string() + " is incomplete (no frames.csv)"), std::string::npos)
      << r.err;
  EXPECT_FALSE(fs::exists(out / "frames.csv"));
  EXPECT_EQ(Temporaries(out), std::vector<std::string>());
  for (const auto& entry : fs::recursive_directory_iterator(out)) {
    if (entry.path().extension() == ".png") {
      EXPECT_FALSE(cv::imread(entry.path().string(), cv::IMREAD_UNCHANGED).empty()) << "a truncated " << entry.path();
    }
  }
  DatasetReader reader;
  EXPECT_THROW(reader.Open(out.string()), Error);
}

TEST(SynthCli, BadInputIsOneLineNamingIt) {
  const fs::path dir = TempDir("synth_bad");
  const auto unknown = RunHandtrack("synth --motion moonwalk --out " + (dir / "a").string());
  EXPECT_EQ(unknown.status, 1);
  EXPECT_TRUE(OneLine(unknown.err)) << unknown.err;
  EXPECT_NE(unknown.err.find("moonwalk"), std::string::npos) << unknown.err;
  EXPECT_FALSE(fs::exists(dir / "a")) << "nothing is written on bad input";

  const auto missing = RunHandtrack("synth --motion dexter1:/nonexistent/Pos3D.txt --out " + (dir / "b").string());
  EXPECT_EQ(missing.status, 1);
  EXPECT_NE(missing.err.find("/nonexistent/Pos3D.txt"), std::string::npos) << missing.err;

  std::ofstream(dir / "bad.txt") << "1, 2, 3\n4, 5\n";
  const auto malformed = RunHandtrack("synth --motion dexter1:" + (dir / "bad.txt").string() + " --out " +
                                      (dir / "c").string());
  EXPECT_EQ(malformed.status, 1);
  EXPECT_TRUE(OneLine(malformed.err)) << malformed.err;
  EXPECT_NE(malformed.err.find("bad.txt:2"), std::string::npos) << malformed.err;

  const auto cams = RunHandtrack("synth --motion pinch --cameras 9 --out " + (dir / "d").string());
  EXPECT_EQ(cams.status, 1);
  EXPECT_NE(cams.err.find("--cameras"), std::string::npos) << cams.err;
}

TEST(SynthCli, ReplayResidualIsWhatEvalMeasuresAgainstTheRealAnnotation) {
  HANDTRACK_SKIP_WITHOUT_DATA(data);
  const std::string gt = data + "/dexter1/pinch.Pos3D.txt";
  const fs::path out = TempDir("synth_replay") / "seq";
  const auto r = RunHandtrack("synth --motion dexter1:" + gt + " --frames 40 --cameras 1 --out " + out.string());
  ASSERT_EQ(r.status, 0) << r.err;
  const size_t at = r.out.find("mean residual ");
  ASSERT_NE(at, std::string::npos) << r.out;
  const double residual = std::stod(r.out.substr(at + 14));
  EXPECT_LT(residual, 3.0);
  const fs::path report = out.parent_path() / "eval.json";
  const auto e = RunHandtrack("eval --gt " + gt + " --poses " + (out / "annotations/Pos3D.txt").string() +
                              " --json " + report.string());
  ASSERT_EQ(e.status, 0) << e.err;
  EXPECT_NE(e.err.find("40"), std::string::npos) << "a warning that only 40 frames were scored: " << e.err;
  const std::string json = testing::Slurp(report);
  const size_t k = json.find("\"mean_point_error_mm\"");
  ASSERT_NE(k, std::string::npos) << json;
  const double measured = std::stod(json.substr(json.find(':', k) + 1));
  EXPECT_NEAR(measured, residual, 0.01);
}

TEST(ViewCli, WritesOneMosaicPerFrameAndAVideo) {
  const fs::path dir = TempDir("view");
  ASSERT_EQ(RunHandtrack("synth --motion fingerwave --frames 3 --out " + (dir / "seq").string()).status, 0);
  const auto r = RunHandtrack("view " + (dir / "seq").string() + " --out " + (dir / "mosaic").string() +
                              " --video " + (dir / "view.avi").string());
  ASSERT_EQ(r.status, 0) << r.err;
  for (int f = 0; f < 3; ++f) {
    const cv::Mat m = cv::imread((dir / "mosaic" / FrameFileName(f)).string());
    ASSERT_FALSE(m.empty()) << f;
    EXPECT_EQ(m.size(), cv::Size(3 * 320, 2 * 240)) << "five RGB views and the depth, three to a row";
    // The ground-truth skeleton is drawn in green in some view.
    std::vector<cv::Mat> ch;
    cv::split(m, ch);
    EXPECT_GT(cv::countNonZero((ch[1] > 200) & (ch[0] < 80) & (ch[2] < 80)), 50) << f;
  }
  EXPECT_GT(fs::file_size(dir / "view.avi"), 1000u);
  const auto missing = RunHandtrack("view /nonexistent/dataset --out " + (dir / "x").string());
  EXPECT_EQ(missing.status, 1);
  EXPECT_TRUE(OneLine(missing.err)) << missing.err;
}

// --out under a regular file: one line naming the path, status 1 (it was an internal error).
TEST(ViewCli, OutUnderARegularFileIsOneLineError) {
  const fs::path dir = TempDir("view_out_file");
  ASSERT_EQ(RunHandtrack("synth --motion pinch --frames 1 --cameras 1 --out " + (dir / "seq").string()).status, 0);
  std::ofstream(dir / "file.txt") << "not a folder";
  for (const fs::path& out : {dir / "file.txt" / "mosaics", dir / "file.txt"}) {
    const auto r = RunHandtrack("view " + (dir / "seq").string() + " --out " + out.string());
    EXPECT_EQ(r.status, 1) << r.err;
    EXPECT_TRUE(OneLine(r.err)) << r.err;
    EXPECT_NE(r.err.find(out.string() + ": "), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("--out"), std::string::npos) << r.err;
  }
  EXPECT_EQ(testing::Slurp(dir / "file.txt"), "not a folder");
}

// --video in a missing folder: one line that says so, before OpenCV's back-ends are asked (they
// printed ten lines of their own and blamed the file name).
TEST(ViewCli, VideoInAMissingFolderIsOneLineError) {
  const fs::path dir = TempDir("view_video_folder");
  ASSERT_EQ(RunHandtrack("synth --motion pinch --frames 1 --cameras 1 --out " + (dir / "seq").string()).status, 0);
  const fs::path video = dir / "missing" / "view.avi";
  const auto r = RunHandtrack("view " + (dir / "seq").string() + " --out " + (dir / "m").string() + " --video " +
                              video.string());
  EXPECT_EQ(r.status, 1) << r.err;
  EXPECT_TRUE(OneLine(r.err)) << r.err;
  EXPECT_EQ(r.err.rfind("handtrack: error: " + video.string() + ": the folder " + (dir / "missing").string() +
                        " does not exist (--video)", 0), 0u) << r.err;
}

// A mosaic that cannot be written stops the run with how many were: each one on disk is whole,
// and the video, written only at the end, is not there at all.
TEST(ViewCli, AFailedMosaicSaysHowManyWereWrittenAndLeavesNoVideo) {
  const fs::path dir = TempDir("view_fail");
  ASSERT_EQ(RunHandtrack("synth --motion pinch --frames 3 --cameras 1 --out " + (dir / "seq").string()).status, 0);
  fs::create_directories(dir / "m" / FrameFileName(2));  // a folder where the third mosaic goes
  const auto r = RunHandtrack("view " + (dir / "seq").string() + " --out " + (dir / "m").string() + " --video " +
                              (dir / "view.avi").string());
  EXPECT_EQ(r.status, 1) << r.err;
  EXPECT_TRUE(OneLine(r.err)) << r.err;
  EXPECT_NE(r.err.find((dir / "m" / FrameFileName(2)).string()), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("; 2 of 3 mosaics written to " + (dir / "m").string() + ", no video (incomplete)"),
            std::string::npos)
      << r.err;
  for (int f = 0; f < 2; ++f) EXPECT_FALSE(cv::imread((dir / "m" / FrameFileName(f)).string()).empty()) << f;
  EXPECT_FALSE(fs::exists(dir / "view.avi"));
  EXPECT_EQ(Temporaries(dir), std::vector<std::string>());
}

}  // namespace
}  // namespace handtrack
