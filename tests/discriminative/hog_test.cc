#include "discriminative/hog.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <opencv2/objdetect.hpp>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "gpu/vulkan_test_env.h"
#include "handtrack/error.h"

namespace handtrack {
namespace {

// 8-bit test images with what a preprocessed depth image has: flat regions, smooth slopes, sharp
// silhouettes (ellipses, rectangles at random angles) and noise; without noise (`far_plane`), the
// background is the exact far plane (255) around the shapes, whose blocks have no gradient.
cv::Mat RandomImage(int w, int h, std::mt19937& rng, bool far_plane = false) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  cv::Mat img(h, w, CV_8UC1, cv::Scalar(255));
  for (int k = 0; k < 6; ++k) {
    const cv::Point c(static_cast<int>(u(rng) * w), static_cast<int>(u(rng) * h));
    const cv::Size axes(2 + static_cast<int>(u(rng) * w / 3), 2 + static_cast<int>(u(rng) * h / 3));
    cv::ellipse(img, c, axes, u(rng) * 180, 0, 360, cv::Scalar(static_cast<int>(u(rng) * 200)), cv::FILLED);
  }
  if (!far_plane) {
    cv::Mat noise(h, w, CV_8UC1);
    cv::randu(noise, 0, 12);
    img -= noise;
  }
  cv::GaussianBlur(img, img, cv::Size(3, 3), 0.7);
  return img;
}

cv::Mat ToFloat(const cv::Mat& img) {
  cv::Mat f;
  img.convertTo(f, CV_32F);
  return f;
}

// The parameter sets every HOG test runs over: Dalal and Triggs' defaults, the fingertip
// detector's (4x4 cells, 12 signed bins), and others that vary the cell size, the bin count, the
// sign and the window.
struct NamedHogParams {
  std::string name;
  HogParams params;
};
std::vector<NamedHogParams> ParameterSets() {
  auto make = [](int cell, int bins, bool signed_gradient, int window) {
    HogParams p = HogParams::WithCells(cell, bins, signed_gradient);
    p.window_size = window;
    return p;
  };
  return {{"cells 8, 9 unsigned bins", HogParams()},
          {"cells 4, 12 signed bins", make(4, 12, true, 32)},
          {"cells 4, 9 unsigned bins", make(4, 9, false, 32)},
          {"cells 8, 16 signed bins", make(8, 16, true, 32)},
          {"cells 6, 7 signed bins, 36x36 windows", make(6, 7, true, 36)},
          {"cells 2, 4 signed bins", make(2, 4, true, 32)}};
}

LinearSvm RandomSvm(const HogParams& p, std::mt19937& rng) {
  std::normal_distribution<float> n(0.f, 0.3f);
  LinearSvm svm;
  for (int i = 0; i < p.DescriptorLength(); ++i) svm.weights.push_back(n(rng));
  svm.bias = -0.7f;
  return svm;
}

double MaxAbsDiff(const std::vector<float>& a, const std::vector<float>& b) {
  EXPECT_EQ(a.size(), b.size());
  double m = 0;
  for (size_t i = 0; i < std::min(a.size(), b.size()); ++i) m = std::max(m, std::fabs(double(a[i]) - b[i]));
  return m;
}

// Peer check: on identical windows, the project's features equal cv::HOGDescriptor's with the
// same parameters (Gaussian block weighting and trilinear interpolation included) to 1e-4.
void ExpectFeaturesEqualOpenCv(const HogParams& p) {
  cv::HOGDescriptor cv_hog = MakeOpenCvHogDescriptor(p);
  ASSERT_EQ(static_cast<int>(cv_hog.getDescriptorSize()), p.DescriptorLength());
  auto scorer = MakeCpuHogScorer(p);
  std::mt19937 rng(5);
  double worst = 0, energy = 0;
  int windows = 0, zero_blocks = 0;
  for (const cv::Size size : {cv::Size(32, 32), cv::Size(57, 41), cv::Size(96, 80), cv::Size(160, 120)}) {
    if (size.width < p.window_size || size.height < p.window_size) continue;
    for (int rep = 0; rep < 4; ++rep) {
      const cv::Mat img = RandomImage(size.width, size.height, rng, /*far_plane=*/rep == 3);
      std::vector<HogLevelResult> out;
      LinearSvm svm = RandomSvm(p, rng);
      scorer->Score({ToFloat(img)}, svm, &out);
      for (size_t b = 0; b < out[0].blocks.size(); b += p.BlockLength()) {
        zero_blocks += std::all_of(out[0].blocks.begin() + b, out[0].blocks.begin() + b + p.BlockLength(),
                                   [](float v) { return v == 0.f; });
      }
      const cv::Mat& scores = out[0].scores;
      std::vector<cv::Point> locations;
      for (int y = 0; y < scores.rows; ++y)
        for (int x = 0; x < scores.cols; ++x) locations.emplace_back(x * p.block_stride, y * p.block_stride);
      std::vector<float> theirs;
      cv_hog.compute(img, theirs, cv::Size(p.block_stride, p.block_stride), cv::Size(0, 0), locations);
      ASSERT_EQ(theirs.size(), locations.size() * p.DescriptorLength());
      for (size_t k = 0; k < locations.size(); ++k) {
        const std::vector<float> mine = WindowDescriptor(out[0], p, static_cast<int>(k) % scores.cols,
                                                         static_cast<int>(k) / scores.cols);
        const std::vector<float> ref(theirs.begin() + k * p.DescriptorLength(),
                                     theirs.begin() + (k + 1) * p.DescriptorLength());
        worst = std::max(worst, MaxAbsDiff(mine, ref));
        for (float v : ref) energy += v * v;
        ++windows;
      }
    }
  }
  std::printf("peer check: max |ours - cv::HOGDescriptor| = %.3g over %d windows\n", worst, windows);
  EXPECT_LE(worst, 1e-4) << "over " << windows << " windows";
  EXPECT_GT(energy / windows, 1.0);  // the windows have real structure (each block has norm ~1)
  EXPECT_GT(zero_blocks, 0);         // and some lie on the far plane, without a gradient
}

TEST(HogPeerCheck, FeaturesEqualOpenCvHogDescriptor) {
  for (const NamedHogParams& set : ParameterSets()) {
    SCOPED_TRACE(set.name);
    ExpectFeaturesEqualOpenCv(set.params);
  }
}

// A vertical step: every gradient is horizontal (0 degrees), which lies half-way between the
// centres of the last and the first bin (bins are centred at 10, 30, ... 170 degrees).
TEST(Hog, VerticalStepVotesHalfIntoFirstAndLastBin) {
  const HogParams p;
  cv::Mat img(32, 32, CV_32FC1, cv::Scalar(0));
  img(cv::Rect(12, 0, 20, 32)).setTo(100.f);
  std::vector<HogLevelResult> out;
  LinearSvm svm;
  svm.weights.assign(p.DescriptorLength(), 0.f);
  MakeCpuHogScorer(p)->Score({img}, svm, &out);
  ASSERT_EQ(out[0].blocks_x, 3);
  const float* block = &out[0].blocks[0];  // block (0, 0): x 0..15, the edge at x = 11.5
  for (int c = 0; c < 4; ++c) {
    for (int b = 1; b < p.bins - 1; ++b) EXPECT_EQ(block[c * p.bins + b], 0.f) << c << " " << b;
    EXPECT_NEAR(block[c * p.bins + 0], block[c * p.bins + p.bins - 1], 1e-6);
  }
  EXPECT_GT(block[2 * p.bins], block[0]);  // cell x = 1 (x 8..15) holds the edge
  EXPECT_NEAR(out[0].scores.at<float>(0, 0), 0.f, 0.f);
}

// Signed orientation: a step up from left to right points at 0 degrees, a step down at 180. With
// 12 signed bins (centred at 15, 45, ... 345 degrees) the first votes half into bins 11 and 0,
// the second half into bins 5 and 6, with the same magnitudes; unsigned, both fold onto 0.
TEST(Hog, SignedGradientTellsAStepUpFromAStepDown) {
  HogParams p;
  p.bins = 12;
  p.signed_gradient = true;
  auto first_block = [](const HogParams& params, float left, float right) {
    cv::Mat img(32, 32, CV_32FC1, cv::Scalar(left));
    img(cv::Rect(12, 0, 20, 32)).setTo(right);
    std::vector<HogLevelResult> out;
    LinearSvm svm;
    svm.weights.assign(params.DescriptorLength(), 0.f);
    MakeCpuHogScorer(params)->Score({img}, svm, &out);
    return std::vector<float>(out[0].blocks.begin(), out[0].blocks.begin() + params.BlockLength());
  };
  const std::vector<float> up = first_block(p, 0.f, 100.f), down = first_block(p, 100.f, 0.f);
  for (int c = 0; c < 4; ++c) {
    for (int b = 0; b < p.bins; ++b) {
      const bool voted_up = b == 0 || b == 11, voted_down = b == 5 || b == 6;
      if (!voted_up) {
        EXPECT_EQ(up[c * p.bins + b], 0.f) << c << " " << b;
      }
      if (!voted_down) {
        EXPECT_EQ(down[c * p.bins + b], 0.f) << c << " " << b;
      }
      // The step down is the step up turned by half a turn: bins shifted by 6.
      EXPECT_NEAR(down[c * p.bins + (b + 6) % 12], up[c * p.bins + b], 1e-6) << c << " " << b;
    }
  }
  EXPECT_GT(up[2 * p.bins], 0.1f);
  p.signed_gradient = false;
  EXPECT_EQ(first_block(p, 0.f, 100.f), first_block(p, 100.f, 0.f));
}

// Score maps against each window's descriptor dotted with the weights in double, on levels a few
// windows wide and on ones whose rows are longer than the scorer's tiles of 16 windows.
TEST(Hog, SvmScoreIsTheDotProductWithTheWindowDescriptor) {
  std::mt19937 rng(11);
  for (const NamedHogParams& set : ParameterSets()) {
    SCOPED_TRACE(set.name);
    const HogParams& p = set.params;
    for (const cv::Size size : {cv::Size(75, 61), cv::Size(157, 47)}) {
      const cv::Mat img = ToFloat(RandomImage(size.width, size.height, rng));
      const LinearSvm svm = RandomSvm(p, rng);
      std::vector<HogLevelResult> out;
      MakeCpuHogScorer(p)->Score({img}, svm, &out);
      ASSERT_EQ(out[0].scores.cols, (size.width - p.window_size) / p.block_stride + 1);
      ASSERT_EQ(out[0].scores.rows, (size.height - p.window_size) / p.block_stride + 1);
      for (int y = 0; y < out[0].scores.rows; ++y) {
        for (int x = 0; x < out[0].scores.cols; ++x) {
          const std::vector<float> d = WindowDescriptor(out[0], p, x, y);
          double s = svm.bias;
          for (size_t i = 0; i < d.size(); ++i) s += double(d[i]) * svm.weights[i];
          ASSERT_NEAR(out[0].scores.at<float>(y, x), s, 1e-4) << x << " " << y;
        }
      }
    }
  }
}

TEST(Hog, SmallLevelsGiveNoWindowsAndNoError) {
  const HogParams p;
  std::vector<HogLevelResult> out;
  LinearSvm svm;
  svm.weights.assign(p.DescriptorLength(), 1.f);
  MakeCpuHogScorer(p)->Score({cv::Mat(), cv::Mat(5, 3, CV_32FC1, cv::Scalar(1)), cv::Mat(20, 31, CV_32FC1, cv::Scalar(1))},
                             svm, &out);
  ASSERT_EQ(out.size(), 3u);
  EXPECT_EQ(out[0].blocks_x, 0);
  EXPECT_EQ(out[1].blocks_x, 0);
  EXPECT_EQ(out[2].blocks_x, 2);
  EXPECT_EQ(out[2].blocks_y, 1);
  EXPECT_TRUE(out[2].scores.empty());
}

TEST(Hog, RejectsBadInputs) {
  const HogParams p;
  LinearSvm svm;
  svm.weights.assign(10, 0.f);
  std::vector<HogLevelResult> out;
  EXPECT_THROW(MakeCpuHogScorer(p)->Score({cv::Mat(32, 32, CV_32FC1)}, svm, &out), Error);
  svm.weights.assign(p.DescriptorLength(), 0.f);
  EXPECT_THROW(MakeCpuHogScorer(p)->Score({cv::Mat(32, 32, CV_8UC1)}, svm, &out), Error);
  HogParams bad = p;
  bad.block_size = 24;
  EXPECT_THROW(MakeCpuHogScorer(bad), Error);
}

class VulkanHogTest : public testing::VulkanTest {};

// CPU-vs-GPU regression: features and score maps within 1e-4 of the CPU reference over many
// images, sizes (tiny ones, ones without a window, ones of many workgroups) and pyramid levels.
void CompareCpuAndGpu(gpu::Context& ctx, const HogParams& p, int repeats) {
  auto cpu = MakeCpuHogScorer(p);
  auto gpu = MakeVulkanHogScorer(ctx, p);
  std::mt19937 rng(17);
  const std::vector<std::vector<cv::Size>> pyramids = {
      {cv::Size(32, 32)},
      {cv::Size(15, 40), cv::Size(16, 16), cv::Size(33, 31)},
      {cv::Size(320, 240), cv::Size(269, 202), cv::Size(381, 286)},
      {cv::Size(47, 129), cv::Size(2, 2), cv::Size(100, 37), cv::Size(211, 173), cv::Size(64, 64)},
  };
  double worst_blocks = 0, worst_scores = 0;
  for (int rep = 0; rep < repeats; ++rep) {
    for (const auto& sizes : pyramids) {
      std::vector<cv::Mat> levels;
      // Every second level on the exact far plane: blocks the CPU skips, the shaders do not.
      for (const cv::Size& s : sizes) {
        levels.push_back(ToFloat(RandomImage(s.width, s.height, rng, /*far_plane=*/levels.size() % 2 == 1)));
      }
      const LinearSvm svm = RandomSvm(p, rng);
      std::vector<HogLevelResult> a, b;
      cpu->Score(levels, svm, &a);
      gpu->Score(levels, svm, &b);
      ASSERT_EQ(a.size(), b.size());
      for (size_t k = 0; k < a.size(); ++k) {
        ASSERT_EQ(a[k].blocks_x, b[k].blocks_x);
        ASSERT_EQ(a[k].blocks_y, b[k].blocks_y);
        worst_blocks = std::max(worst_blocks, MaxAbsDiff(a[k].blocks, b[k].blocks));
        ASSERT_EQ(a[k].scores.size(), b[k].scores.size());
        if (!a[k].scores.empty()) worst_scores = std::max(worst_scores, cv::norm(a[k].scores, b[k].scores, cv::NORM_INF));
      }
    }
  }
  std::printf("CPU vs Vulkan: max feature diff %.3g, max score diff %.3g\n", worst_blocks, worst_scores);
  EXPECT_LE(worst_blocks, 1e-4);
  EXPECT_LE(worst_scores, 1e-4);
}

TEST_F(VulkanHogTest, MatchesCpu) {
  HANDTRACK_VULKAN_CONTEXT(ctx, false);
  for (const NamedHogParams& set : ParameterSets()) {
    SCOPED_TRACE(set.name);
    CompareCpuAndGpu(*ctx, set.params, set.name == ParameterSets()[0].name ? 2 : 1);
  }
}

TEST_F(VulkanHogTest, MatchesCpuThroughStagingBuffers) {
  HANDTRACK_VULKAN_CONTEXT(ctx, true);
  CompareCpuAndGpu(*ctx, ParameterSets()[1].params, 1);
}

TEST_F(VulkanHogTest, IsDeterministic) {
  HANDTRACK_VULKAN_CONTEXT(ctx, false);
  const HogParams p;
  auto gpu = MakeVulkanHogScorer(*ctx, p);
  std::mt19937 rng(23);
  const std::vector<cv::Mat> levels = {ToFloat(RandomImage(150, 110, rng)), ToFloat(RandomImage(90, 70, rng))};
  const LinearSvm svm = RandomSvm(p, rng);
  std::vector<HogLevelResult> a, b;
  gpu->Score(levels, svm, &a);
  gpu->Score({ToFloat(RandomImage(40, 40, rng))}, svm, &b);  // other sizes in between
  gpu->Score(levels, svm, &b);
  for (size_t k = 0; k < levels.size(); ++k) {
    EXPECT_EQ(a[k].blocks, b[k].blocks);
    EXPECT_EQ(cv::norm(a[k].scores, b[k].scores, cv::NORM_INF), 0.0);
  }
}

}  // namespace
}  // namespace handtrack
