#pragma once

// Shared by the CPU reference (image_sog_cpu.cc) and the Vulkan builder (image_sog_vulkan.cc):
// the layout of the quadtree pyramid and the float constants of its tests. Not a public header.

#include <opencv2/core.hpp>
#include <vector>

#include "generative/image_sog.h"

namespace handtrack::quadtree {

// Per-square sums, in this order (kStatCount floats per square). The background sums are zero
// when there is no background image.
enum Stat {
  kSumCosHue = 0,  // Σ cos(2π h)
  kSumSinHue,      // Σ sin(2π h)
  kSumS,           // Σ s
  kSumV,           // Σ v
  kSumS2,          // Σ s²
  kSumV2,          // Σ v²
  kBgSumCosHue,    // the same four first moments of the background image
  kBgSumSinHue,
  kBgSumS,
  kBgSumV,
  kStatCount
};

// The pyramid of squares over one image. Level 0 holds the finest squares (side min_size), level
// `top()` the root squares (side root_size); level l has side min_size << l and a grid of
// ceil(width / side) x ceil(height / side) squares, the last row and column clipped to the image.
// The children of square (i, j) at level l are (2i + a, 2j + b) at level l - 1 (those inside the
// image). All levels are stored in one array, COARSEST FIRST, each level in raster order: that is
// also the order of the output Gaussians.
struct Geometry {
  Geometry(int width, int height, const QuadtreeOptions& options);

  int width, height, min_size;
  int levels;  // top() + 1
  std::vector<int> grid_w, grid_h, offset;  // per level
  int total = 0;                            // squares over all levels

  int top() const { return levels - 1; }
  int side(int level) const { return min_size << level; }
  int Index(int level, int i, int j) const { return offset[level] + j * grid_w[level] + i; }
};

// The options turned into the float constants that both implementations use verbatim (so that
// every decision is made from identical float operations; see image_sog_cpu.cc).
struct FloatParams {
  explicit FloatParams(const QuadtreeOptions& options);
  float spread2;         // max_hsv_spread²: bound on the variance of s and v
  float hue_r2_min;      // exp(-(2π max_hsv_spread)²): lower bound on the squared mean resultant length
  float hue_weight;      // of the HSV distance (sog_energy.h)
  float background2;     // background_threshold²
  float sigma_per_size;
};

// Throws handtrack::Error unless root_size and min_size are powers of two with
// min_size <= root_size, max_hsv_spread >= 0, sigma_per_size > 0 and hue_weight >= 0.
void CheckOptions(const QuadtreeOptions& options);
// Throws handtrack::Error unless `hsv` is a non-empty CV_32FC3 image and `background` is empty
// or CV_32FC3 of the same size.
void CheckImages(const cv::Mat& hsv, const cv::Mat& background, const char* who);
// The background alone: empty, or CV_32FC3 of `size`.
void CheckBackground(const cv::Mat& background, cv::Size size, const char* who);
bool UsesBackground(const cv::Mat& background, const QuadtreeOptions& options);

}  // namespace handtrack::quadtree
