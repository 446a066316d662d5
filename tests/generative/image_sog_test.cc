#include "generative/image_sog.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <cstdio>
#include <random>

#include "generative/hsv_image.h"
#include "generative/sog_energy.h"
#include "gpu/vulkan_test_env.h"
#include "handtrack/error.h"
#include "model/kinematics.h"
#include "model/model_io.h"
#include "render/renderer.h"
#include "rig/rig.h"

namespace handtrack {
namespace {

cv::Mat Uniform(int w, int h, float hue, float s, float v) {
  return cv::Mat(h, w, CV_32FC3, cv::Scalar(hue, s, v));
}

cv::Mat RandomBlocksForCache(int w, int h, std::mt19937& rng) {
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  cv::Mat hsv(h, w, CV_32FC3, cv::Scalar(u(rng) * 0.999, u(rng), u(rng)));
  for (int k = 0; k < 12; ++k) {
    const int bw = 1 + static_cast<int>(u(rng) * (w / 2)), bh = 1 + static_cast<int>(u(rng) * (h / 2));
    hsv(cv::Rect(static_cast<int>(u(rng) * (w - bw)), static_cast<int>(u(rng) * (h - bh)), bw, bh))
        .setTo(cv::Scalar(u(rng) * 0.999, u(rng), u(rng)));
  }
  return hsv;
}

ImageSoG BuildCpu(const cv::Mat& hsv, const cv::Mat& bg = cv::Mat(), QuadtreeOptions o = QuadtreeOptions()) {
  ImageSoG out;
  MakeCpuQuadtreeBuilder(o)->Build(hsv, bg, &out);
  return out;
}

TEST(CpuQuadtree, UniformImageGivesOneLeafPerRootSquare) {
  QuadtreeOptions o;
  o.root_size = 64;
  const ImageSoG sog = BuildCpu(Uniform(160, 100, 0.3f, 0.5f, 0.7f), cv::Mat(), o);
  // 3 x 2 roots, the last column 32 wide, the last row 36 high.
  ASSERT_EQ(sog.gaussians.size(), 6u);
  EXPECT_EQ(sog.width, 160);
  const ImageGaussian& first = sog.gaussians[0];
  EXPECT_FLOAT_EQ(first.x, 31.5f);
  EXPECT_FLOAT_EQ(first.y, 31.5f);
  EXPECT_FLOAT_EQ(first.sigma, 32.0f);
  EXPECT_NEAR(first.h, 0.3, 1e-6);
  EXPECT_NEAR(first.s, 0.5, 1e-6);
  EXPECT_NEAR(first.v, 0.7, 1e-6);
  const ImageGaussian& last = sog.gaussians[5];  // x in [128, 160), y in [64, 100)
  EXPECT_FLOAT_EQ(last.x, 143.5f);
  EXPECT_FLOAT_EQ(last.y, 81.5f);
  EXPECT_FLOAT_EQ(last.sigma, 18.0f);  // 0.5 * the larger clipped side (36)
}

TEST(CpuQuadtree, CheckerboardOfEightPixelSquaresGivesEightPixelLeaves) {
  cv::Mat hsv(64, 64, CV_32FC3);
  for (int y = 0; y < 64; ++y)
    for (int x = 0; x < 64; ++x)
      hsv.at<cv::Vec3f>(y, x) = ((x / 8 + y / 8) % 2) ? cv::Vec3f(0.6f, 0.9f, 0.2f) : cv::Vec3f(0.1f, 0.3f, 0.9f);
  QuadtreeOptions o;
  o.root_size = 64;
  const ImageSoG sog = BuildCpu(hsv, cv::Mat(), o);
  ASSERT_EQ(sog.gaussians.size(), 64u);
  for (const ImageGaussian& g : sog.gaussians) {
    EXPECT_FLOAT_EQ(g.sigma, 4.0f);
    const int cx = static_cast<int>(g.x) / 8, cy = static_cast<int>(g.y) / 8;
    EXPECT_NEAR(g.v, ((cx + cy) % 2) ? 0.2 : 0.9, 1e-6);
  }
  // Raster order within the level.
  EXPECT_FLOAT_EQ(sog.gaussians[1].x, 11.5f);
  EXPECT_FLOAT_EQ(sog.gaussians[8].y, 11.5f);
}

TEST(CpuQuadtree, SpreadThresholdIsAStandardDeviation) {
  // Half the pixels at v = 0.5 - d, half at 0.5 + d: std. dev. d, against max_hsv_spread 0.06.
  for (const auto& [d, leaves] : {std::pair{0.05f, 1u}, std::pair{0.07f, 16u}}) {
    cv::Mat hsv = Uniform(16, 16, 0.3f, 0.5f, 0.5f - d);
    for (int y = 0; y < 16; ++y)
      for (int x = 0; x < 16; x += 2) hsv.at<cv::Vec3f>(y, x)[2] = 0.5f + d;
    QuadtreeOptions o;
    o.root_size = 16;
    o.min_size = 4;
    EXPECT_EQ(BuildCpu(hsv, cv::Mat(), o).gaussians.size(), leaves) << d;
  }
  // The same for hue: a wrapped spread of 0.05 turns is below 0.06, one of 0.07 is not.
  for (const auto& [d, leaves] : {std::pair{0.05f, 1u}, std::pair{0.07f, 16u}}) {
    cv::Mat hsv = Uniform(16, 16, 1.0f - d, 0.5f, 0.5f);
    for (int y = 0; y < 16; ++y)
      for (int x = 0; x < 16; x += 2) hsv.at<cv::Vec3f>(y, x)[0] = d;
    QuadtreeOptions o;
    o.root_size = 16;
    o.min_size = 4;
    EXPECT_EQ(BuildCpu(hsv, cv::Mat(), o).gaussians.size(), leaves) << d;
  }
}

TEST(CpuQuadtree, HueAcrossZeroIsHomogeneous) {
  cv::Mat hsv(32, 32, CV_32FC3);
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 32; ++x) hsv.at<cv::Vec3f>(y, x) = cv::Vec3f((x + y) % 2 ? 0.995f : 0.005f, 0.8f, 0.8f);
  QuadtreeOptions o;
  o.root_size = 32;
  const ImageSoG sog = BuildCpu(hsv, cv::Mat(), o);
  ASSERT_EQ(sog.gaussians.size(), 1u);
  const double h = sog.gaussians[0].h;
  EXPECT_LT(std::min(h, 1.0 - h), 1e-5);  // the circular mean is 0, not 0.5
}

TEST(CpuQuadtree, BackgroundEqualToImageGivesNoLeaves) {
  std::mt19937 rng(5);
  cv::Mat hsv(48, 80, CV_32FC3);
  cv::randu(hsv, 0.0, 0.999);
  EXPECT_GT(BuildCpu(hsv).gaussians.size(), 0u);
  EXPECT_EQ(BuildCpu(hsv, hsv).gaussians.size(), 0u);
}

// The three quadrants that match the background become background leaves, in the output's order,
// with their squares' means and sigmas; without a background image there are none.
TEST(CpuQuadtree, BackgroundDifferingInOneQuadrantLeavesOnlyThere) {
  QuadtreeOptions o;
  o.root_size = 64;
  const cv::Mat bg = Uniform(64, 64, 0.2f, 0.5f, 0.5f);
  cv::Mat hsv = bg.clone();
  hsv(cv::Rect(32, 32, 32, 32)).setTo(cv::Scalar(0.7, 0.9, 0.9));
  const ImageSoG sog = BuildCpu(hsv, bg, o);
  ASSERT_EQ(sog.gaussians.size(), 1u);
  EXPECT_FLOAT_EQ(sog.gaussians[0].x, 47.5f);
  EXPECT_FLOAT_EQ(sog.gaussians[0].y, 47.5f);
  EXPECT_FLOAT_EQ(sog.gaussians[0].sigma, 16.0f);
  ASSERT_EQ(sog.background.size(), 3u);
  const float expected[3][2] = {{15.5f, 15.5f}, {47.5f, 15.5f}, {15.5f, 47.5f}};
  for (int k = 0; k < 3; ++k) {
    EXPECT_FLOAT_EQ(sog.background[k].x, expected[k][0]);
    EXPECT_FLOAT_EQ(sog.background[k].y, expected[k][1]);
    EXPECT_FLOAT_EQ(sog.background[k].sigma, 16.0f);
    EXPECT_EQ(sog.background[k].h + sog.background[k].s + sog.background[k].v, 0.0f);
  }
  EXPECT_TRUE(BuildCpu(hsv, cv::Mat(), o).background.empty());
  EXPECT_EQ(BuildCpu(hsv, hsv, o).background.size(), BuildCpu(hsv, cv::Mat(), o).gaussians.size());
}

// A background leaf is kept when its square is within reach of some image Gaussian's square
// (per axis), whatever the count of either; reach < 0 keeps all.
TEST(KeepBackgroundNearForeground, KeepsTheLeavesWithinReach) {
  ImageSoG sog;
  sog.gaussians = {ImageGaussian{100, 100, 2, 0.1f, 0.5f, 0.5f}};  // the square [98, 102)
  // Squares of side 4 whose gap to it along x is 0, 10, 10.5 and 40 px; one diagonal.
  for (const float x : {104.0f, 114.0f, 114.5f, 144.0f}) sog.background.push_back(ImageGaussian{x, 100, 2, 0, 0, 0});
  sog.background.push_back(ImageGaussian{114, 114, 2, 0, 0, 0});
  ImageSoG all = sog;
  KeepBackgroundNearForeground(-1, &all);
  EXPECT_EQ(all.background.size(), 5u);
  KeepBackgroundNearForeground(10, &sog);
  ASSERT_EQ(sog.background.size(), 3u);
  EXPECT_EQ(sog.background[0].x, 104.0f);
  EXPECT_EQ(sog.background[1].x, 114.0f);
  EXPECT_EQ(sog.background[2].y, 114.0f);  // 10 px off along both axes: within reach of both
  ImageSoG empty_hand;
  empty_hand.background = all.background;
  KeepBackgroundNearForeground(1000, &empty_hand);  // nothing of the hand: nothing to be near
  EXPECT_TRUE(empty_hand.background.empty());
}

TEST(CpuQuadtree, FloatBackgroundTestAgreesWithHsvDistance) {
  // A leaf just inside and just outside background_threshold of its background.
  QuadtreeOptions o;
  o.root_size = 8;
  const cv::Mat bg = Uniform(8, 8, 0.99f, 0.5f, 0.5f);
  for (double dh : {0.015, 0.025}) {  // hue distance * 2 = 0.03 / 0.05 vs 0.04
    o.background_threshold = 0.04;
    const float h = static_cast<float>(std::fmod(0.99 + dh, 1.0));
    const ImageSoG sog = BuildCpu(Uniform(8, 8, h, 0.5f, 0.5f), bg, o);
    const bool kept = HsvDistance(h, 0.5, 0.5, 0.99, 0.5, 0.5, o.hue_weight) >= o.background_threshold;
    EXPECT_EQ(sog.gaussians.size(), kept ? 1u : 0u) << dh;
  }
}

TEST(CpuQuadtree, HueRoundTripsThroughTheCircularMean) {
  // One pixel per leaf: the polynomial cos/sin and atan2 must give the hue back.
  cv::Mat hsv(1, 4096, CV_32FC3);
  std::mt19937 rng(9);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  for (int x = 0; x < hsv.cols; ++x) hsv.at<cv::Vec3f>(0, x) = cv::Vec3f(x < 8 ? x / 8.0f : u(rng), 0.5f, 0.5f);
  QuadtreeOptions o;
  o.root_size = 1;
  o.min_size = 1;
  const ImageSoG sog = BuildCpu(hsv, cv::Mat(), o);
  ASSERT_EQ(sog.gaussians.size(), 4096u);
  for (int x = 0; x < hsv.cols; ++x) {
    const double d = std::fabs(double(sog.gaussians[x].h) - hsv.at<cv::Vec3f>(0, x)[0]);
    ASSERT_LE(std::min(d, 1.0 - d), 2e-7) << x;
    ASSERT_GE(sog.gaussians[x].h, 0.0f);
    ASSERT_LT(sog.gaussians[x].h, 1.0f);
  }
}

TEST(CpuQuadtree, CachedBackgroundSumsNeverGoStale) {
  // The CPU builder caches the sums of each background it has seen; a background changed in
  // place, or one of many cycled through, must still give what a fresh builder gives.
  std::mt19937 rng(21);
  auto cached = MakeCpuQuadtreeBuilder(QuadtreeOptions());
  cv::Mat image = RandomBlocksForCache(96, 64, rng);
  std::vector<cv::Mat> backgrounds;
  for (int k = 0; k < 10; ++k) backgrounds.push_back(RandomBlocksForCache(96, 64, rng));
  backgrounds.push_back(image.clone());
  for (int round = 0; round < 3; ++round) {
    for (cv::Mat& bg : backgrounds) {
      ImageSoG a, b;
      cached->Build(image, bg, &a);
      MakeCpuQuadtreeBuilder(QuadtreeOptions())->Build(image, bg, &b);
      ASSERT_EQ(a.gaussians.size(), b.gaussians.size());
      // memcmp of no bytes still needs valid pointers: compare only when there are leaves.
      EXPECT_TRUE(a.gaussians.empty() ||
                  std::memcmp(a.gaussians.data(), b.gaussians.data(), a.gaussians.size() * sizeof(ImageGaussian)) == 0);
      bg.at<cv::Vec3f>(round, 5 * round) = cv::Vec3f(0.5f, 0.5f, 0.5f);  // in place, same buffer
    }
  }
}

TEST(CpuQuadtree, OneByOneImage) {
  const ImageSoG sog = BuildCpu(Uniform(1, 1, 0.1f, 0.2f, 0.3f));
  ASSERT_EQ(sog.gaussians.size(), 1u);
  EXPECT_EQ(sog.gaussians[0].x, 0.0f);
  EXPECT_FLOAT_EQ(sog.gaussians[0].sigma, 0.5f);
}

TEST(CpuQuadtree, RejectsBadInputAndOptions) {
  auto cpu = MakeCpuQuadtreeBuilder(QuadtreeOptions());
  ImageSoG out;
  EXPECT_THROW(cpu->Build(cv::Mat(), cv::Mat(), &out), Error);
  EXPECT_THROW(cpu->Build(cv::Mat(4, 4, CV_8UC3), cv::Mat(), &out), Error);
  EXPECT_THROW(cpu->Build(Uniform(4, 4, 0, 0, 0), Uniform(5, 4, 0, 0, 0), &out), Error);
  EXPECT_THROW(cpu->BuildFromBgr(Uniform(4, 4, 0, 0, 0), cv::Mat(), &out), Error);  // not BGR8
  EXPECT_THROW(cpu->BuildFromBgr(cv::Mat(4, 4, CV_8UC3), Uniform(5, 4, 0, 0, 0), &out), Error);
  QuadtreeOptions o;
  o.root_size = 100;
  EXPECT_THROW(MakeCpuQuadtreeBuilder(o), Error);
  o = QuadtreeOptions();
  o.min_size = 512;
  EXPECT_THROW(MakeCpuQuadtreeBuilder(o), Error);
  o = QuadtreeOptions();
  o.min_size = 3;
  EXPECT_THROW(MakeCpuQuadtreeBuilder(o), Error);
}

// ---- CPU vs Vulkan ----

// Random rectangles of random colours at random scales over a random base, plus noise.
cv::Mat RandomBlocks(int w, int h, std::mt19937& rng) {
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  cv::Mat hsv(h, w, CV_32FC3, cv::Scalar(u(rng) * 0.999, u(rng), u(rng)));
  const int count = 1 + static_cast<int>(u(rng) * 40);
  for (int k = 0; k < count; ++k) {
    const int bw = 1 + static_cast<int>(u(rng) * w / 2), bh = 1 + static_cast<int>(u(rng) * h / 2);
    const int x = static_cast<int>(u(rng) * (w - bw + 1)), y = static_cast<int>(u(rng) * (h - bh + 1));
    hsv(cv::Rect(std::min(x, w - bw), std::min(y, h - bh), bw, bh))
        .setTo(cv::Scalar(u(rng) * 0.999, u(rng), u(rng)));
  }
  return hsv;
}

// Random BGR blocks over a random base, with noise on top: images with leaves of every size.
cv::Mat RandomBgr(int w, int h, std::mt19937& rng) {
  std::uniform_int_distribution<int> byte(0, 255);
  cv::Mat bgr(h, w, CV_8UC3, cv::Scalar(byte(rng), byte(rng), byte(rng)));
  const int count = 1 + byte(rng) % 30;
  for (int k = 0; k < count; ++k) {
    const int bw = 1 + byte(rng) * w / 512, bh = 1 + byte(rng) * h / 512;
    const int x = byte(rng) * (w - bw) / 255, y = byte(rng) * (h - bh) / 255;
    bgr(cv::Rect(x, y, bw, bh)).setTo(cv::Scalar(byte(rng), byte(rng), byte(rng)));
  }
  cv::Mat noise(h, w, CV_8UC3);
  cv::randu(noise, 0, 4);
  return bgr + noise;
}

cv::Mat Gradient(int w, int h) {
  cv::Mat hsv(h, w, CV_32FC3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      hsv.at<cv::Vec3f>(y, x) = cv::Vec3f(std::fmod(x / 97.0f, 1.0f), y / std::max(1.0f, h - 1.0f), 0.5f);
  return hsv;
}

int not_bit_identical = 0;  // comparisons that agreed within the tolerances only

void ExpectSame(const ImageSoG& a, const ImageSoG& b, const std::string& what) {
  ASSERT_EQ(a.gaussians.size(), b.gaussians.size()) << what;
  EXPECT_EQ(a.width, b.width);
  EXPECT_EQ(a.height, b.height);
  for (size_t k = 0; k < a.gaussians.size(); ++k) {
    const ImageGaussian &p = a.gaussians[k], &q = b.gaussians[k];
    ASSERT_NEAR(p.x, q.x, 1e-4) << what << " #" << k;
    ASSERT_NEAR(p.y, q.y, 1e-4) << what << " #" << k;
    ASSERT_NEAR(p.sigma, q.sigma, 1e-4) << what << " #" << k;
    const double dh = std::fabs(double(p.h) - q.h);
    ASSERT_LE(std::min(dh, 1.0 - dh), 1e-5) << what << " #" << k;
    ASSERT_NEAR(p.s, q.s, 1e-5) << what << " #" << k;
    ASSERT_NEAR(p.v, q.v, 1e-5) << what << " #" << k;
  }
  // The background leaves: the same squares in the same order (positions are exact integers and
  // halves, sigmas a product of them), colours 0.
  ASSERT_EQ(a.background.size(), b.background.size()) << what << " (background leaves)";
  for (size_t k = 0; k < a.background.size(); ++k) {
    const ImageGaussian &p = a.background[k], &q = b.background[k];
    ASSERT_EQ(p.x, q.x) << what << " background #" << k;
    ASSERT_EQ(p.y, q.y) << what << " background #" << k;
    ASSERT_EQ(p.sigma, q.sigma) << what << " background #" << k;
    ASSERT_GT(q.sigma, 0.0f) << what << " background #" << k;
    ASSERT_EQ(q.h + q.s + q.v, 0.0f) << what << " background #" << k;
  }
  // Stronger than the acceptance, and what the shared float arithmetic is for: on lavapipe
  // (exact division) the two are bit-identical.
  const bool identical = a.gaussians.empty() || std::memcmp(a.gaussians.data(), b.gaussians.data(),
                                     a.gaussians.size() * sizeof(ImageGaussian)) == 0;
  if (!identical) ++not_bit_identical;
}

class VulkanQuadtreeTest : public testing::VulkanTest {};

void CompareCpuAndGpu(gpu::Context& ctx, int rounds) {
  const std::vector<cv::Size> sizes = {{320, 240}, {640, 480}, {317, 239}, {1, 1}, {33, 65}, {2, 1}, {257, 3}};
  std::vector<QuadtreeOptions> options(3);
  options[1].root_size = 32;
  options[1].min_size = 1;
  options[2].root_size = 16;
  options[2].min_size = 4;
  options[2].max_hsv_spread = 0.2;
  std::mt19937 rng(17);
  int leaves = 0;
  for (const QuadtreeOptions& o : options) {
    auto cpu = MakeCpuQuadtreeBuilder(o);
    auto gpu = MakeVulkanQuadtreeBuilder(ctx, o);
    for (int round = 0; round < rounds; ++round) {
      for (const cv::Size& s : sizes) {
        std::vector<std::pair<std::string, cv::Mat>> images = {
            {"uniform", Uniform(s.width, s.height, 0.4f, 0.3f, 0.2f)},
            {"blocks", RandomBlocks(s.width, s.height, rng)},
            {"gradient", Gradient(s.width, s.height)}};
        cv::Mat noise(s, CV_32FC3);
        cv::randu(noise, 0.0, 0.999);
        images.push_back({"noise", noise});
        for (const auto& [name, image] : images) {
          for (int b = 0; b < 3; ++b) {
            cv::Mat bg = b == 0 ? cv::Mat() : b == 1 ? image : RandomBlocks(s.width, s.height, rng);
            ImageSoG x, y;
            cpu->Build(image, bg, &x);
            gpu->Build(image, bg, &y);
            if (b == 1) {
              EXPECT_EQ(x.gaussians.size(), 0u);
            }
            leaves += static_cast<int>(x.gaussians.size());
            ExpectSame(x, y, name + " " + std::to_string(s.width) + "x" + std::to_string(s.height) +
                                 " bg " + std::to_string(b) + " root " + std::to_string(o.root_size));
          }
        }
      }
    }
  }
  EXPECT_GT(leaves, 100000);
  std::printf("CPU vs Vulkan: %d leaves compared, %d image pairs not bit-identical\n", leaves,
              not_bit_identical);
}

TEST_F(VulkanQuadtreeTest, MatchesCpu) {
  HANDTRACK_VULKAN_CONTEXT(ctx, false);
  CompareCpuAndGpu(*ctx, 2);
}

TEST_F(VulkanQuadtreeTest, MatchesCpuThroughStagingBuffers) {
  HANDTRACK_VULKAN_CONTEXT(ctx, true);
  CompareCpuAndGpu(*ctx, 1);
}

TEST_F(VulkanQuadtreeTest, MatchesCpuOnARenderedHand) {
  HANDTRACK_VULKAN_CONTEXT(ctx, false);
  // The default rig's five cameras over their static backgrounds, as the tracker sees them.
  const HandModel model = DefaultHandModel();
  const Renderer renderer(model, DefaultRig(), RenderOptions(), 3);
  const RenderedFrame frame = renderer.Render(PalmTowardDepthCamera(model), 0);
  CpuHsvConverter hsv;
  auto cpu = MakeCpuQuadtreeBuilder(QuadtreeOptions());
  auto gpu = MakeVulkanQuadtreeBuilder(*ctx, QuadtreeOptions());
  int cameras = 0;
  for (size_t c = 0; c < frame.rgb.size(); ++c) {
    if (frame.rgb[c].empty()) continue;  // the depth camera
    cv::Mat image, background;
    hsv.Convert(frame.rgb[c], &image);
    hsv.Convert(renderer.Background(static_cast<int>(c)), &background);
    ImageSoG x, y, z;
    cpu->Build(image, background, &x);
    gpu->Build(image, background, &y);
    gpu->BuildFromBgr(frame.rgb[c], background, &z);  // the tracker's call: HSV on the device
    EXPECT_GT(x.gaussians.size(), 100u);
    EXPECT_GT(x.background.size(), 100u);
    ExpectSame(x, y, "camera " + std::to_string(c));
    ExpectSame(x, z, "camera " + std::to_string(c) + " from BGR");
    ++cameras;
  }
  EXPECT_EQ(cameras, 5);
}

TEST_F(VulkanQuadtreeTest, NonContinuousViews) {
  HANDTRACK_VULKAN_CONTEXT(ctx, false);
  std::mt19937 rng(3);
  const cv::Mat big = RandomBlocks(200, 150, rng), big_bg = RandomBlocks(200, 150, rng);
  const cv::Mat view = big(cv::Rect(7, 9, 101, 77)), bg = big_bg(cv::Rect(7, 9, 101, 77));
  ImageSoG x, y;
  MakeCpuQuadtreeBuilder(QuadtreeOptions())->Build(view, bg, &x);
  MakeVulkanQuadtreeBuilder(*ctx, QuadtreeOptions())->Build(view, bg, &y);
  ExpectSame(x, y, "view");
  // A BGR view, packed before its upload.
  const cv::Mat big_bgr = RandomBgr(200, 150, rng), bgr_view = big_bgr(cv::Rect(7, 9, 101, 77));
  ASSERT_FALSE(bgr_view.isContinuous());
  MakeCpuQuadtreeBuilder(QuadtreeOptions())->BuildFromBgr(bgr_view, bg, &x);
  MakeVulkanQuadtreeBuilder(*ctx, QuadtreeOptions())->BuildFromBgr(bgr_view, bg, &y);
  ExpectSame(x, y, "BGR view");
}

// BuildFromBgr: the device's HSV conversion feeding the quadtree in one submission gives the
// CPU reference's leaves (HSV on the CPU, then the CPU quadtree), and bit for bit what the two
// Vulkan steps give (VulkanHsvConverter, download, Build). Calls of Build and BuildFromBgr
// alternate on one builder, so its re-recording between the two inputs is exercised too.
TEST_F(VulkanQuadtreeTest, FromBgrMatchesCpuAndTheTwoVulkanSteps) {
  HANDTRACK_VULKAN_CONTEXT(ctx, false);
  std::mt19937 rng(29);
  QuadtreeOptions small;
  small.root_size = 32;
  small.min_size = 1;
  VulkanHsvConverter hsv(*ctx);
  int compared = 0;
  for (const QuadtreeOptions& o : {QuadtreeOptions(), small}) {
    auto cpu = MakeCpuQuadtreeBuilder(o);
    auto gpu = MakeVulkanQuadtreeBuilder(*ctx, o);
    for (const cv::Size& size : std::vector<cv::Size>{{320, 240}, {317, 239}, {1, 1}, {33, 65}, {2, 1}}) {
      for (int b = 0; b < 2; ++b) {
        const cv::Mat bgr = RandomBgr(size.width, size.height, rng);
        cv::Mat background;
        if (b == 1) hsv.Convert(RandomBgr(size.width, size.height, rng), &background);
        const std::string what = std::to_string(size.width) + "x" + std::to_string(size.height) + " bg " +
                                 std::to_string(b) + " root " + std::to_string(o.root_size);
        ImageSoG reference, fused, two_steps;
        cpu->BuildFromBgr(bgr, background, &reference);
        gpu->BuildFromBgr(bgr, background, &fused);
        ExpectSame(reference, fused, what);
        cv::Mat image;
        hsv.Convert(bgr, &image);
        gpu->Build(image, background, &two_steps);
        ASSERT_EQ(two_steps.gaussians.size(), fused.gaussians.size()) << what;
        EXPECT_TRUE(fused.gaussians.empty() ||
                    std::memcmp(fused.gaussians.data(), two_steps.gaussians.data(),
                                fused.gaussians.size() * sizeof(ImageGaussian)) == 0)
            << what;
        compared += static_cast<int>(reference.gaussians.size());
      }
    }
  }
  EXPECT_GT(compared, 10000);
}

// Several cameras in one submission: images of different sizes, with and without a background,
// more than one batch's worth (eight), each equal to the CPU reference; single-image calls after
// a batch (the recording changes back) still agree.
TEST_F(VulkanQuadtreeTest, ABatchOfCamerasMatchesCpuImageForImage) {
  HANDTRACK_VULKAN_CONTEXT(ctx, false);
  std::mt19937 rng(41);
  CpuHsvConverter hsv;
  auto cpu = MakeCpuQuadtreeBuilder(QuadtreeOptions());
  auto gpu = MakeVulkanQuadtreeBuilder(*ctx, QuadtreeOptions());
  const std::vector<cv::Size> sizes = {{320, 240}, {317, 239}, {33, 65}, {1, 1}, {320, 240},
                                       {64, 64},   {2, 1},     {257, 3}, {320, 240}, {100, 80}};
  std::vector<cv::Mat> bgr, backgrounds(sizes.size());
  for (size_t k = 0; k < sizes.size(); ++k) {
    bgr.push_back(RandomBgr(sizes[k].width, sizes[k].height, rng));
    if (k % 3 != 1) hsv.Convert(RandomBgr(sizes[k].width, sizes[k].height, rng), &backgrounds[k]);
  }
  for (int round = 0; round < 2; ++round) {
    std::vector<ImageSoG> x(sizes.size()), y(sizes.size());
    std::vector<QuadtreeImage> batch;
    for (size_t k = 0; k < sizes.size(); ++k) {
      cpu->BuildFromBgr(bgr[k], backgrounds[k], &x[k]);
      batch.push_back({&bgr[k], &backgrounds[k], &y[k]});
    }
    gpu->BuildFromBgr(batch);
    for (size_t k = 0; k < sizes.size(); ++k) ExpectSame(x[k], y[k], "batch image " + std::to_string(k));
    ImageSoG single;
    gpu->BuildFromBgr(bgr[2], backgrounds[2], &single);
    ExpectSame(x[2], single, "single image after a batch");
  }
}

TEST_F(VulkanQuadtreeTest, BackgroundSumsNeverGoStale) {
  // The Vulkan builder sums a background once and reuses the sums while each image of a call
  // comes with the same background pixels as last time: a background cycled through single
  // calls, changed in place, or moved to another place in a batch must still give the CPU's leaves.
  HANDTRACK_VULKAN_CONTEXT(ctx, false);
  std::mt19937 rng(23);
  auto gpu = MakeVulkanQuadtreeBuilder(*ctx, QuadtreeOptions());
  const cv::Mat image = RandomBlocksForCache(96, 64, rng);
  std::vector<cv::Mat> backgrounds;
  for (int k = 0; k < 4; ++k) backgrounds.push_back(RandomBlocksForCache(96, 64, rng));
  backgrounds.push_back(image.clone());
  for (int round = 0; round < 3; ++round) {
    for (size_t k = 0; k < backgrounds.size(); ++k) {
      cv::Mat& bg = backgrounds[k];
      ImageSoG a, b;
      for (int again = 0; again < 2; ++again) {  // the second call reuses the sums
        gpu->Build(image, bg, &a);
        MakeCpuQuadtreeBuilder(QuadtreeOptions())->Build(image, bg, &b);
        ExpectSame(b, a, "round " + std::to_string(round) + " background " + std::to_string(k));
      }
      bg.at<cv::Vec3f>(round, 5 * round) = cv::Vec3f(0.5f, 0.5f, 0.5f);  // in place, same buffer
    }
    // A batch whose backgrounds rotate by one place each round.
    std::vector<ImageSoG> x(backgrounds.size()), y(backgrounds.size());
    std::vector<QuadtreeImage> batch;
    cv::Mat image_bgr(64, 96, CV_8UC3);
    cv::randu(image_bgr, 0, 256);
    for (size_t k = 0; k < backgrounds.size(); ++k) {
      const cv::Mat& bg = backgrounds[(k + round) % backgrounds.size()];
      MakeCpuQuadtreeBuilder(QuadtreeOptions())->BuildFromBgr(image_bgr, bg, &x[k]);
      batch.push_back({&image_bgr, &bg, &y[k]});
    }
    gpu->BuildFromBgr(batch);
    for (size_t k = 0; k < x.size(); ++k) ExpectSame(x[k], y[k], "batch place " + std::to_string(k));
  }
}

TEST_F(VulkanQuadtreeTest, RejectsBadInputAndOptions) {
  HANDTRACK_VULKAN_CONTEXT(ctx, false);
  auto gpu = MakeVulkanQuadtreeBuilder(*ctx, QuadtreeOptions());
  ImageSoG out;
  EXPECT_THROW(gpu->Build(cv::Mat(4, 4, CV_8UC3), cv::Mat(), &out), Error);
  EXPECT_THROW(gpu->Build(Uniform(4, 4, 0, 0, 0), cv::Mat(4, 4, CV_8UC3), &out), Error);
  EXPECT_THROW(gpu->BuildFromBgr(Uniform(4, 4, 0, 0, 0), cv::Mat(), &out), Error);  // not BGR8
  EXPECT_THROW(gpu->BuildFromBgr(cv::Mat(), cv::Mat(), &out), Error);
  EXPECT_THROW(gpu->BuildFromBgr(cv::Mat(4, 4, CV_8UC3), Uniform(5, 4, 0, 0, 0), &out), Error);  // size
  const cv::Mat good(4, 4, CV_8UC3, cv::Scalar(1, 2, 3)), none, wrong = Uniform(4, 4, 0, 0, 0);
  ImageSoG a, b;
  EXPECT_THROW(gpu->BuildFromBgr({{&good, &none, &a}, {&wrong, &none, &b}}), Error);  // one bad image
  QuadtreeOptions o;
  o.root_size = 48;
  EXPECT_THROW(MakeVulkanQuadtreeBuilder(*ctx, o), Error);
  o = QuadtreeOptions();
  o.min_size = 512;
  EXPECT_THROW(MakeVulkanQuadtreeBuilder(*ctx, o), Error);
}

}  // namespace
}  // namespace handtrack
