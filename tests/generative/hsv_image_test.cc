#include "generative/hsv_image.h"

#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>
#include <random>

#include "gpu/vulkan_test_env.h"
#include "handtrack/error.h"

namespace handtrack {
namespace {

// Hue lives on a circle of circumference 1.
double HueDistance(double a, double b) {
  const double d = std::fabs(a - b);
  return std::min(d, 1.0 - d);
}

struct Diff {
  double hue = 0, sat = 0, val = 0;
};

Diff MaxDifference(const cv::Mat& a, const cv::Mat& b) {
  Diff d;
  for (int y = 0; y < a.rows; ++y) {
    for (int x = 0; x < a.cols; ++x) {
      const cv::Vec3f p = a.at<cv::Vec3f>(y, x), q = b.at<cv::Vec3f>(y, x);
      d.hue = std::max(d.hue, HueDistance(p[0], q[0]));
      d.sat = std::max(d.sat, std::fabs(double(p[1]) - q[1]));
      d.val = std::max(d.val, std::fabs(double(p[2]) - q[2]));
    }
  }
  return d;
}

cv::Vec3f CpuHsv(uint8_t b, uint8_t g, uint8_t r) {
  cv::Mat bgr(1, 1, CV_8UC3, cv::Scalar(b, g, r)), hsv;
  CpuHsvConverter().Convert(bgr, &hsv);
  return hsv.at<cv::Vec3f>(0, 0);
}

TEST(CpuHsv, PrimaryAndGreyColours) {
  const auto red = CpuHsv(0, 0, 255), green = CpuHsv(0, 255, 0), blue = CpuHsv(255, 0, 0);
  EXPECT_FLOAT_EQ(red[0], 0.0f);
  EXPECT_FLOAT_EQ(green[0], 1.0f / 3.0f);
  EXPECT_FLOAT_EQ(blue[0], 2.0f / 3.0f);
  for (const auto& c : {red, green, blue}) {
    EXPECT_FLOAT_EQ(c[1], 1.0f);
    EXPECT_FLOAT_EQ(c[2], 1.0f);
  }
  const auto grey = CpuHsv(128, 128, 128);
  EXPECT_EQ(grey[0], 0.0f);
  EXPECT_EQ(grey[1], 0.0f);
  EXPECT_FLOAT_EQ(grey[2], 128.0f / 255.0f);
  const auto black = CpuHsv(0, 0, 0);
  EXPECT_EQ(black[1], 0.0f);
  EXPECT_EQ(black[2], 0.0f);
}

TEST(CpuHsv, HueWrapsJustBelowOne) {
  // Red with a touch of blue sits just below a full turn, not at a negative hue.
  const auto c = CpuHsv(1, 0, 255);
  EXPECT_GT(c[0], 0.999f);
  EXPECT_LT(c[0], 1.0f);
  EXPECT_LT(HueDistance(c[0], CpuHsv(0, 1, 255)[0]), 0.0014);
}

TEST(CpuHsv, AgreesWithOpenCv) {
  // Peer check: OpenCV's float BGR->HSV_FULL gives hue in degrees [0, 360).
  std::mt19937 rng(3);
  cv::Mat bgr(97, 131, CV_8UC3);
  cv::randu(bgr, 0, 256);
  cv::Mat ours, theirs, bgr_f;
  CpuHsvConverter().Convert(bgr, &ours);
  bgr.convertTo(bgr_f, CV_32FC3, 1.0 / 255.0);
  cv::cvtColor(bgr_f, theirs, cv::COLOR_BGR2HSV_FULL);
  std::vector<cv::Mat> ch;
  cv::split(theirs, ch);
  ch[0] /= 360.0f;
  cv::merge(ch, theirs);
  const Diff d = MaxDifference(ours, theirs);
  EXPECT_LT(d.hue, 1e-5);
  EXPECT_LT(d.sat, 1e-5);
  EXPECT_LT(d.val, 1e-6);
}

TEST(CpuHsv, RejectsBadImages) {
  cv::Mat out;
  CpuHsvConverter cpu;
  EXPECT_THROW(cpu.Convert(cv::Mat(), &out), Error);
  EXPECT_THROW(cpu.Convert(cv::Mat(4, 4, CV_8UC1), &out), Error);
  EXPECT_THROW(cpu.Convert(cv::Mat(4, 4, CV_16UC3), &out), Error);
}

class VulkanHsvTest : public testing::VulkanTest {};

// ncnn-style regression: the shader against the CPU reference over many random images and sizes.
void CompareOverRandomImages(gpu::Context& ctx) {
  VulkanHsvConverter gpu_hsv(ctx);
  CpuHsvConverter cpu_hsv;
  std::mt19937 rng(11);
  const std::vector<cv::Size> sizes = {{1, 1},     {3, 7},     {5, 1},     {1, 9},   {17, 13},
                                       {64, 64},   {317, 239}, {320, 240}, {333, 1}, {641, 479},
                                       {640, 480}, {1, 1}};
  for (int round = 0; round < 3; ++round) {
    for (const cv::Size& s : sizes) {
      cv::Mat bgr(s, CV_8UC3);
      cv::randu(bgr, 0, 256);
      cv::Mat a, b;
      cpu_hsv.Convert(bgr, &a);
      gpu_hsv.Convert(bgr, &b);
      ASSERT_EQ(b.size(), s);
      const Diff d = MaxDifference(a, b);
      EXPECT_LE(d.hue, 1e-6) << s;
      EXPECT_LE(d.sat, 1e-6) << s;
      EXPECT_LE(d.val, 1e-6) << s;
    }
  }
  // A non-continuous view into a larger image, into a non-continuous output view.
  cv::Mat big(100, 120, CV_8UC3);
  cv::randu(big, 0, 256);
  cv::Mat roi = big(cv::Rect(7, 9, 51, 33));
  cv::Mat a, out_big(100, 120, CV_32FC3, cv::Scalar(-1, -1, -1));
  cv::Mat b = out_big(cv::Rect(3, 4, 51, 33));
  cpu_hsv.Convert(roi, &a);
  gpu_hsv.Convert(roi, &b);
  const Diff d = MaxDifference(a, b);
  EXPECT_LE(d.hue, 1e-6);
  EXPECT_EQ(out_big.at<cv::Vec3f>(0, 0)[0], -1.0f) << "wrote outside the output view";
}

TEST_F(VulkanHsvTest, MatchesCpuOnRandomImages) {
  HANDTRACK_VULKAN_CONTEXT(ctx, false);
  CompareOverRandomImages(*ctx);
}

TEST_F(VulkanHsvTest, MatchesCpuThroughStagingBuffers) {
  HANDTRACK_VULKAN_CONTEXT(ctx, true);
  CompareOverRandomImages(*ctx);
}

TEST_F(VulkanHsvTest, MatchesCpuOnEveryColour) {
  HANDTRACK_VULKAN_CONTEXT(ctx, false);
  // All 2^24 colours, one per pixel, in four slabs of 1024 x 4096 (4M pixels: more workgroups than
  // maxComputeWorkGroupCount[0] on many devices, so the 2D dispatch is exercised).
  VulkanHsvConverter gpu_hsv(*ctx);
  CpuHsvConverter cpu_hsv;
  for (uint32_t slab = 0; slab < 4; ++slab) {
    cv::Mat bgr(1024, 4096, CV_8UC3);
    for (int y = 0; y < bgr.rows; ++y) {
      for (int x = 0; x < bgr.cols; ++x) {
        const uint32_t c = (slab * 1024u + static_cast<uint32_t>(y)) * 4096u + static_cast<uint32_t>(x);
        bgr.at<cv::Vec3b>(y, x) = cv::Vec3b(c & 0xff, (c >> 8) & 0xff, (c >> 16) & 0xff);
      }
    }
    cv::Mat a, b;
    cpu_hsv.Convert(bgr, &a);
    gpu_hsv.Convert(bgr, &b);
    const Diff d = MaxDifference(a, b);
    EXPECT_LE(d.hue, 1e-6) << "slab " << slab;
    EXPECT_LE(d.sat, 1e-6) << "slab " << slab;
    EXPECT_LE(d.val, 1e-6) << "slab " << slab;
  }
}

TEST_F(VulkanHsvTest, ImageBeyondTheStorageBufferLimitIsAClearError) {
  HANDTRACK_VULKAN_CONTEXT(ctx, false);
  const auto limit = ctx->properties().limits.maxStorageBufferRange;
  const int side = static_cast<int>(std::ceil(std::sqrt(limit / 12.0))) + 1;
  if (static_cast<double>(side) * side * 3 > 1.5e9) GTEST_SKIP() << "device limit too large to test";
  cv::Mat huge(side, side, CV_8UC3, cv::Scalar(1, 2, 3)), out;
  VulkanHsvConverter gpu_hsv(*ctx);
  try {
    gpu_hsv.Convert(huge, &out);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("maxStorageBufferRange"), std::string::npos) << e.what();
  }
  // The converter still works after the refusal.
  cv::Mat small(2, 2, CV_8UC3, cv::Scalar(0, 0, 255));
  gpu_hsv.Convert(small, &out);
  EXPECT_FLOAT_EQ(out.at<cv::Vec3f>(1, 1)[1], 1.0f);
}

TEST_F(VulkanHsvTest, RejectsBadImages) {
  HANDTRACK_VULKAN_CONTEXT(ctx, false);
  VulkanHsvConverter gpu_hsv(*ctx);
  cv::Mat out;
  EXPECT_THROW(gpu_hsv.Convert(cv::Mat(), &out), Error);
  EXPECT_THROW(gpu_hsv.Convert(cv::Mat(4, 4, CV_8UC4), &out), Error);
}

}  // namespace
}  // namespace handtrack
