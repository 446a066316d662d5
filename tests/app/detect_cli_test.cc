// handtrack detect: bad inputs give one-line errors; an all-zero depth image gives an empty result
// and exit 0; the real Kinect frame (../shared/data/nyu) gets a palm frame near its annotated palm.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "cli_util.h"
#include "discriminative/fingertip_detector.h"
#include "test_data.h"

namespace handtrack {
namespace {

using testing::OneLine;
using testing::RunHandtrack;
using testing::Slurp;
using testing::TempDir;

// A detector that finds nothing (all weights zero, threshold above the bias): the CLI tests of the
// rest of the stage do not depend on a trained model.
std::string NullDetector(const std::filesystem::path& dir) {
  DetectorModel m;
  m.svm.weights.assign(m.hog.DescriptorLength(), 0.0f);
  m.svm.bias = 0.0f;
  m.threshold = 1.0f;
  m.trained_with = "none (test)";
  const std::string path = (dir / "null_detector.yaml").string();
  SaveDetectorModel(m, path);
  return path;
}

const char kIntrinsics[] = " --fx 300 --fy 300 --cx 159.5 --cy 119.5";

TEST(DetectCliTest, MissingPngIsOneLineError) {
  const auto dir = TempDir("detect_missing");
  const auto r = RunHandtrack("detect --depth " + (dir / "nope.png").string() + kIntrinsics +
                              " --out " + (dir / "d.csv").string() + " --detector " + NullDetector(dir));
  EXPECT_EQ(r.status, 1);
  EXPECT_TRUE(OneLine(r.err)) << r.err;
  EXPECT_NE(r.err.find("nope.png"), std::string::npos) << r.err;
}

TEST(DetectCliTest, EightBitPngIsRefused) {
  const auto dir = TempDir("detect_8bit");
  const std::string png = (dir / "depth8.png").string();
  cv::imwrite(png, cv::Mat(240, 320, CV_8UC1, cv::Scalar(100)));
  const auto r = RunHandtrack("detect --depth " + png + kIntrinsics + " --out " +
                              (dir / "d.csv").string() + " --detector " + NullDetector(dir));
  EXPECT_EQ(r.status, 1);
  EXPECT_TRUE(OneLine(r.err)) << r.err;
  EXPECT_NE(r.err.find("16-bit"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("8-bit"), std::string::npos) << r.err;
}

TEST(DetectCliTest, BadIntrinsicsAreRefused) {
  const auto dir = TempDir("detect_intr");
  const std::string png = (dir / "depth.png").string();
  cv::imwrite(png, cv::Mat(240, 320, CV_16UC1, cv::Scalar(0)));
  for (const std::string flags : {" --fx 0 --fy 300 --cx 1 --cy 1", " --fx 300 --fy -2 --cx 1 --cy 1",
                                  " --fx 300 --fy 300 --cx 1", " --fx 300 --fy 300 --cx 1 --cy 1 --depth-scale 0"}) {
    const auto r = RunHandtrack("detect --depth " + png + flags + " --out " +
                                (dir / "d.csv").string() + " --detector " + NullDetector(dir));
    EXPECT_EQ(r.status, 1) << flags;
    EXPECT_TRUE(OneLine(r.err)) << flags << ": " << r.err;
  }
}

TEST(DetectCliTest, AllZeroDepthGivesAnEmptyResult) {
  const auto dir = TempDir("detect_zero");
  const std::string png = (dir / "depth.png").string();
  cv::imwrite(png, cv::Mat(240, 320, CV_16UC1, cv::Scalar(0)));
  const std::string out = (dir / "d.csv").string();
  const auto r = RunHandtrack("detect --depth " + png + kIntrinsics + " --out " + out +
                                  " --detector " + NullDetector(dir),
                              "HANDTRACK_CACHE_DIR=" + (dir / "cache").string());
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.err, "");  // no hand is no error, and not worth a warning
  EXPECT_EQ(Slurp(out), "frame,u,v,x_mm,y_mm,z_mm,score,finger\n");
  const std::string palm = Slurp(dir / "d.palm.csv");
  EXPECT_NE(palm.find("\n0,0,"), std::string::npos) << palm;
}

// Every file under `dir` whose name has ".tmp." in it: a writer's temporary left behind.
std::vector<std::string> Temporaries(const std::filesystem::path& dir) {
  std::vector<std::string> out;
  for (const auto& entry : std::filesystem::recursive_directory_iterator(dir)) {
    if (entry.path().filename().string().find(".tmp.") != std::string::npos) out.push_back(entry.path().string());
  }
  return out;
}

// A frame that fails half way through a dataset leaves neither output half written: a D.csv from
// an earlier run is as it was, and no D.palm.csv or temporary appears.
TEST(DetectCliTest, AFailureMidwayLeavesBothFilesAsTheyWere) {
  const auto dir = TempDir("detect_midway");
  const std::filesystem::path seq = dir / "seq";
  ASSERT_EQ(RunHandtrack("synth --motion pinch --frames 3 --cameras 1 --out " + seq.string()).status, 0);
  const std::filesystem::path broken = seq / "depth" / "000002.png";
  const std::string png = Slurp(broken);
  std::ofstream(broken, std::ios::binary | std::ios::trunc) << png.substr(0, png.size() / 2);
  const std::string out = (dir / "d.csv").string();
  std::ofstream(out) << "previous run\n";
  const auto r = RunHandtrack("detect " + seq.string() + " --out " + out + " --detector " + NullDetector(dir),
                              "HANDTRACK_CACHE_DIR=" + (dir / "cache").string());
  EXPECT_EQ(r.status, 1) << r.err;
  EXPECT_TRUE(OneLine(r.err)) << r.err;
  EXPECT_NE(r.err.find(broken.string()), std::string::npos) << r.err;
  EXPECT_EQ(Slurp(out), "previous run\n");
  EXPECT_FALSE(std::filesystem::exists(dir / "d.palm.csv"));
  EXPECT_EQ(Temporaries(dir), std::vector<std::string>());
}

// Both files go through temporaries of their own: one path for both is refused up front.
TEST(DetectCliTest, PalmOutThatIsTheOutFileIsRefused) {
  const auto dir = TempDir("detect_same_out");
  const std::string png = (dir / "depth.png").string();
  cv::imwrite(png, cv::Mat(240, 320, CV_16UC1, cv::Scalar(0)));
  const std::string out = (dir / "d.csv").string();
  const auto r = RunHandtrack("detect --depth " + png + kIntrinsics + " --out " + out + " --palm-out " +
                              (dir / "." / "d.csv").string() + " --detector " + NullDetector(dir));
  EXPECT_EQ(r.status, 1) << r.err;
  EXPECT_TRUE(OneLine(r.err)) << r.err;
  EXPECT_NE(r.err.find("--palm-out: "), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(out));
}

// Under a file size limit (ulimit -f, 512-byte blocks in sh) smaller than the output, the write
// fails instead of SIGXFSZ killing the command half way: one line naming the file and the
// reason, status 1, and no temporary or output left.
TEST(DetectCliTest, AFileSizeLimitIsAWriteErrorAndLeavesNoTemporary) {
  const auto dir = TempDir("detect_fsize");
  const std::filesystem::path seq = dir / "seq";
  ASSERT_EQ(RunHandtrack("synth --motion pinch --frames 12 --cameras 1 --out " + seq.string()).status, 0);
  const std::string out = (dir / "d.csv").string();
  const std::string cache = "HANDTRACK_CACHE_DIR=" + (dir / "cache").string();
  // Unlimited first: the outputs' size, and the finger databases' cache (its write would fail
  // under the limit too, with a warning of its own).
  const auto unlimited = RunHandtrack("detect " + seq.string() + " --out " + out, cache);
  ASSERT_EQ(unlimited.status, 0) << unlimited.err;
  ASSERT_GT(std::filesystem::file_size(dir / "d.palm.csv"), 1024u) << "the limit must be below the output";
  std::filesystem::remove(out);
  std::filesystem::remove(dir / "d.palm.csv");
  const auto r = RunHandtrack("detect " + seq.string() + " --out " + out, "ulimit -f 1; " + cache);
  EXPECT_EQ(r.status, 1) << r.err;
  EXPECT_TRUE(OneLine(r.err)) << r.err;
  EXPECT_EQ(r.err.rfind("handtrack: error: " + (dir / "d").string(), 0), 0u) << r.err;
  EXPECT_NE(r.err.find("File too large"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(out));
  EXPECT_FALSE(std::filesystem::exists(dir / "d.palm.csv"));
  EXPECT_EQ(Temporaries(dir), std::vector<std::string>());
}

// README: "any 16-bit depth image of any size". A 3200x2400 camera (fx 2806 px) sees the palm
// ~290 px across at 390 mm, wider than the 254 px that binary morphology once took. The image is
// a rendered 320x240 depth frame scaled by 12.5 (nearest) and cropped to 3200x2400, so that the
// geometry is the rendered camera's: fx = 12.5 x 224.5.
TEST(DetectCliTest, DepthImageOf3200x2400FindsTheHand) {
  const auto dir = TempDir("detect_large");
  const std::filesystem::path seq = dir / "seq";
  ASSERT_EQ(RunHandtrack("synth --motion pinch --frames 1 --cameras 1 --no-noise --out " + seq.string()).status, 0);
  const cv::Mat small = cv::imread((seq / "depth" / "000000.png").string(), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(small.size(), cv::Size(320, 240));
  constexpr double kScale = 12.5;
  constexpr int kCropX = 400, kCropY = 300;  // (4000 - 3200) / 2, (3000 - 2400) / 2
  cv::Mat large(2400, 3200, CV_16UC1);
  for (int v = 0; v < large.rows; ++v) {
    const uint16_t* from = small.ptr<uint16_t>(static_cast<int>((v + kCropY + 0.5) / kScale));
    uint16_t* to = large.ptr<uint16_t>(v);
    for (int u = 0; u < large.cols; ++u) to[u] = from[static_cast<int>((u + kCropX + 0.5) / kScale)];
  }
  const std::string png = (dir / "large.png").string();
  ASSERT_TRUE(cv::imwrite(png, large));
  // The principal point (160, 120) of the rendered camera, its pixel centres scaled and cropped.
  const double fx = kScale * 224.5, cx = kScale * 160.5 - 0.5 - kCropX, cy = kScale * 120.5 - 0.5 - kCropY;
  const std::string out = (dir / "d.csv").string();
  const auto r = RunHandtrack("detect --depth " + png + " --fx " + std::to_string(fx) + " --fy " + std::to_string(fx) +
                                  " --cx " + std::to_string(cx) + " --cy " + std::to_string(cy) + " --out " + out +
                                  " --detector " + NullDetector(dir),
                              "HANDTRACK_CACHE_DIR=" + (dir / "cache").string());
  ASSERT_EQ(r.status, 0) << r.err;
  const std::string palm = Slurp(dir / "d.palm.csv");
  EXPECT_NE(palm.find("\n0,1,"), std::string::npos) << "a palm frame in frame 0: " << palm;
}

// NYU test frame 1 (640x480 Kinect, hand at about 750 mm; the depth is encoded in G and B of an
// 8-bit RGB PNG, so it is re-encoded as the 16-bit PNG the command reads). The palm centre must
// land within 30 mm of the annotated palm joint (which lies inside the hand, behind the skin).
// The two are not the same point: NYU's palm joint lies 81 mm from its wrist joint, toward the
// knuckles, where the default model's palm centre lies 46 mm from the wrist. Measured: 23.2 mm
// apart, 21 mm of it along the hand toward the wrist (14.4 mm when the centre came from the palm
// points alone, which the fingers pull toward the knuckles).
TEST(DetectCliTest, NyuKinectFramePalmCentre) {
  HANDTRACK_SKIP_WITHOUT_DATA(data);
  const std::filesystem::path nyu = std::filesystem::path(data) / "nyu";
  if (!std::filesystem::exists(nyu / "depth_1_0000001.png")) GTEST_SKIP() << "no nyu frame";
  const cv::Mat rgb = cv::imread((nyu / "depth_1_0000001.png").string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(rgb.empty());
  cv::Mat depth(rgb.size(), CV_16UC1);
  for (int v = 0; v < rgb.rows; ++v) {
    for (int u = 0; u < rgb.cols; ++u) {
      const cv::Vec3b bgr = rgb.at<cv::Vec3b>(v, u);
      depth.at<uint16_t>(v, u) = static_cast<uint16_t>((bgr[1] << 8) | bgr[0]);
    }
  }
  const auto dir = TempDir("detect_nyu");
  const std::string png = (dir / "nyu16.png").string();
  cv::imwrite(png, depth);
  const std::string out = (dir / "d.csv").string();
  const auto r = RunHandtrack("detect --depth " + png +
                                  " --fx 588.03 --fy 587.07 --cx 320 --cy 240 --out " + out +
                                  " --detector " + NullDetector(dir),
                              "HANDTRACK_CACHE_DIR=" + (dir / "cache").string());
  ASSERT_EQ(r.status, 0) << r.err;
  // The annotated palm (joint 14) from the uvd file, into the depth camera's frame (y down).
  std::ifstream uvd(nyu / "nyu_test_frame1_gt_uvd.txt");
  std::vector<double> v;
  for (double x; uvd >> x;) v.push_back(x);
  ASSERT_EQ(v.size(), 42u);
  const double u = v[13 * 3], vv = v[13 * 3 + 1], d = v[13 * 3 + 2];
  const Eigen::Vector3d palm_gt((u - 320) * d / 588.03, (vv - 240) * d / 587.07, d);
  std::istringstream rows(Slurp(dir / "d.palm.csv"));
  std::string header, row;
  std::getline(rows, header);
  std::getline(rows, row);
  std::vector<double> cols;
  std::stringstream ss(row);
  for (std::string c; std::getline(ss, c, ',');) cols.push_back(c.empty() ? NAN : std::stod(c));
  ASSERT_GE(cols.size(), 5u);
  ASSERT_EQ(cols[1], 1) << row;
  const Eigen::Vector3d palm(cols[2], cols[3], cols[4]);
  std::printf("NYU palm centre (%.1f, %.1f, %.1f) mm, annotated (%.1f, %.1f, %.1f): %.1f mm apart\n",
              palm.x(), palm.y(), palm.z(), palm_gt.x(), palm_gt.y(), palm_gt.z(), (palm - palm_gt).norm());
  EXPECT_LT((palm - palm_gt).norm(), 30.0);
}

}  // namespace
}  // namespace handtrack
