#pragma once

// Histograms of oriented gradients (Dalal and Triggs, CVPR 2005) and sliding-window linear-SVM
// scores over several pyramid levels: the feature stage of the fingertip detector (Sridhar et al.,
// ICCV 2013, Section 5.3: "HOG features ... 32x32 windows ... linear SVM").
//
// The features are defined exactly as OpenCV's cv::HOGDescriptor computes them with the same
// parameters (MakeOpenCvHogDescriptor), so that OpenCV is a peer check of this implementation
// and a baseline in bench/hog_bench.cc:
//   gradient     centred [-1, 0, 1] differences, the image border reflected (BORDER_REFLECT_101);
//                magnitude sqrt(dx^2 + dy^2); orientation from OpenCV's polynomial atan
//                (cv::fastAtan2, reproduced in FastAtanDegrees), unsigned (0..180 degrees) or
//                signed (0..360, HogParams::signed_gradient; OpenCV's signedGradient)
//   binning      each pixel votes into the two nearest of `bins` orientation bins (linear in angle)
//   block        2x2 cells; a pixel votes into the cells of its block with bilinear (tent) weights
//                centred on the cells, times a Gaussian of sigma = block_size / 4 centred on the
//                block (OpenCV's default winSigma): together the "trilinear interpolation" of
//                Dalal and Triggs. Histograms are therefore per block, not shared between blocks.
//   normalise    L2-Hys: v / (|v|_2 + 0.1 n), clipped at l2hys_threshold, then v / (|v|_2 + 1e-3)
//                (n = block length; OpenCV's epsilons)
//   descriptor   the window's blocks in column-major order (x outer, y inner), each block's cells
//                column-major too, then the bins: OpenCV's layout, so SVM weights apply to both.
// The defaults are Dalal and Triggs' (8x8 cells, 16x16 blocks with stride 8, 9 unsigned bins),
// their best setting for a 64x128 person; a detector model file names the parameters it was
// trained with.

#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "gpu/backend.h"

namespace cv {
class HOGDescriptor;
}

namespace handtrack {

namespace gpu {
class Context;
}

// HOG parameters. The implementation supports blocks of 2x2 cells with a block stride of one cell
// (the window stride of the sliding window is one cell too); CheckHogParams enforces it.
struct HogParams {
  int window_size = 32;          // square detection window, pixels (the paper: 32x32)
  int cell_size = 8;             // square cells, pixels
  int block_size = 16;           // square blocks, pixels: 2x2 cells
  int block_stride = 8;          // pixels between blocks = between windows; = cell_size
  int bins = 9;                  // unsigned orientation bins over 0..180 degrees (<= 16)
  float l2hys_threshold = 0.2f;  // L2-Hys clipping (Dalal and Triggs; OpenCV's default)
  // Orientation over 0..360 degrees instead of 0..180: tells an edge whose bright side is on the
  // left from one whose bright side is on the right (Dalal and Triggs found it no help for
  // people, whose clothes may be lighter or darker than the background).
  bool signed_gradient = false;

  int CellsPerBlock() const { return block_size / cell_size; }                       // per side
  int BlockLength() const { return CellsPerBlock() * CellsPerBlock() * bins; }       // 36
  // The supported layout (blocks of 2x2 cells, a stride of one cell) for cells of `cell_size`
  // pixels; the window and the L2-Hys threshold keep their defaults.
  static HogParams WithCells(int cell_size, int bins, bool signed_gradient) {
    HogParams p;
    p.cell_size = p.block_stride = cell_size;
    p.block_size = 2 * cell_size;
    p.bins = bins;
    p.signed_gradient = signed_gradient;
    return p;
  }

  int BlocksPerWindow() const { return (window_size - block_size) / block_stride + 1; }  // per side
  int DescriptorLength() const { return BlocksPerWindow() * BlocksPerWindow() * BlockLength(); }
  float WinSigma() const { return block_size * 0.25f; }  // OpenCV: (block w + block h) / 8
  // Bins per radian of the gradient's angle in [0, 2 pi): bins / pi folds the signed angle onto
  // 0..180 degrees when the bin index wraps (OpenCV's computeGradient).
  float BinsPerRadian() const { return static_cast<float>(bins / (signed_gradient ? 2 * kPi : kPi)); }
  static constexpr double kPi = 3.14159265358979323846;
};

// Throws handtrack::Error("<where>: ...") for parameters outside what is supported.
void CheckHogParams(const HogParams& params, const std::string& where);

// cv::HOGDescriptor with the same parameters (unsigned gradients, L2-Hys, no gamma correction).
cv::HOGDescriptor MakeOpenCvHogDescriptor(const HogParams& params);

// OpenCV's polynomial atan2 in degrees, [0, 360) (cv::fastAtan2; error < 0.01 degrees). The CPU
// reference and the shader use the same formula so that both bin exactly like OpenCV.
float FastAtanDegrees(float y, float x);

// The Gaussian-times-tent weight of pixel (i, j) of a block (row i, column j) for each of its
// cells, in OpenCV's order (cell x outer, cell y inner): block_size^2 x cells_per_block^2 floats.
// Computed once on the host and shared by the CPU reference and the shader.
std::vector<float> BlockPixelWeights(const HogParams& params);

// A linear SVM on the window descriptor: score = weights . descriptor + bias; weights in the
// descriptor layout above (DescriptorLength() floats).
struct LinearSvm {
  std::vector<float> weights;
  float bias = 0.0f;
};

// The HOG of one pyramid level and its SVM score map.
struct HogLevelResult {
  int blocks_x = 0, blocks_y = 0;   // block grid: (cols - block_size) / block_stride + 1, or 0
  std::vector<float> blocks;        // normalised block histograms, ((by * blocks_x) + bx) * BlockLength()
  // CV_32FC1, (blocks_y - BlocksPerWindow() + 1) x (blocks_x - ...): the score of the window whose
  // top-left pixel is (x, y) * block_stride; empty when the level is smaller than a window.
  cv::Mat scores;
};

// The window descriptor (DescriptorLength() floats, OpenCV's layout) of window (wx, wy) of a level.
std::vector<float> WindowDescriptor(const HogLevelResult& level, const HogParams& params, int wx,
                                    int wy);

// Computes HOG block histograms and SVM score maps for every level of a pyramid. Levels are
// CV_32FC1 images of any size (intensities; the detector uses 8-bit levels stored as float).
// CPU reference and Vulkan implementation behind one interface; deterministic (fixed summation
// order), and the Vulkan one agrees with the CPU one to float rounding (tests: 1e-4).
// Score throws handtrack::Error when a level is not CV_32FC1 or the SVM has the wrong length.
class HogScorer {
 public:
  virtual ~HogScorer() = default;
  virtual void Score(const std::vector<cv::Mat>& levels, const LinearSvm& svm,
                     std::vector<HogLevelResult>* out) = 0;
  virtual Backend backend() const = 0;
};

std::unique_ptr<HogScorer> MakeCpuHogScorer(const HogParams& params);
std::unique_ptr<HogScorer> MakeVulkanHogScorer(gpu::Context& context, const HogParams& params);

namespace hog_internal {
// Shared by the CPU scorer and the detector's training: the argument checks of Score.
void CheckLevels(const std::vector<cv::Mat>& levels, const LinearSvm& svm, const HogParams& params,
                 const char* who);
}  // namespace hog_internal

}  // namespace handtrack
