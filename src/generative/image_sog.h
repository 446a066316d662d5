#pragma once

#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "gpu/backend.h"

namespace handtrack {

namespace gpu {
class Context;
}

// One 2D Gaussian of an image SoG: a quadtree leaf of nearly uniform colour (Stoll et al.,
// ICCV 2011, Sec. 3.1; the paper's Section 4). Pixel coordinates follow OpenCV: the centre of
// pixel (x, y) is at (x, y).
struct ImageGaussian {
  float x = 0, y = 0;     // mean, pixels: the centre of the leaf square
  float sigma = 0;        // pixels: QuadtreeOptions::sigma_per_size times the leaf's side
  float h = 0, s = 0, v = 0;  // mean colour of the leaf, HSV as hsv_image.h (h in [0,1), circular)
};

// The image SoG of one camera image.
struct ImageSoG {
  int width = 0, height = 0;
  std::vector<ImageGaussian> gaussians;  // in a deterministic order (see QuadtreeBuilder)
  // The leaves dropped because they match the static background, in the same order; only their
  // mean and sigma are meaningful (colours 0). They tell the energy where the hand is not
  // (SimilarityOptions::background_weight). Empty without a background image.
  std::vector<ImageGaussian> background;
};

// Keeps only the background leaves whose square lies within `reach_px` of some leaf in
// `gaussians` (the hand and whatever else is not background): only those can meet a model
// Gaussian that strays off the hand during one frame's optimisation, and the far ones would cost
// as much to evaluate as the hand's. Depends on the image alone, so every start pose of a frame
// sees the same energy. reach_px < 0 keeps all.
void KeepBackgroundNearForeground(double reach_px, ImageSoG* sog);


// Thresholds of the quadtree clustering; read from config/tracker.yaml (section image_sog).
struct QuadtreeOptions {
  int root_size = 256;        // side of the root squares, pixels (a power of two); the image is
                              // tiled by root squares, the last row/column clipped to the image
  int min_size = 4;           // leaves are never smaller than this (a power of two); 4, not 2:
                              // a quarter of the leaves at the edges, same tracking accuracy
  double max_hsv_spread = 0.06;  // a square is a leaf when the std. dev. of each of h (circular),
                                 // s and v over its pixels is below this (or it has min_size)
  double sigma_per_size = 0.5;   // leaf sigma = sigma_per_size * side
  // Background removal: a leaf whose mean colour is within background_threshold (the same HSV
  // distance as the colour similarity, see sog_energy.h) of the mean colour of the background
  // image over the same square is moved from the Gaussians to ImageSoG::background. <= 0
  // disables background removal (no background leaves then).
  double background_threshold = 0.08;
  // Weight of the hue difference in that HSV distance (SimilarityOptions::hue_weight).
  double hue_weight = 2.0;
};

// Builds image SoGs by quadtree clustering of an HSV image (CV_32FC3 from HsvConverter), dropping
// the leaves that match the camera's static background (CV_32FC3 HSV of the background image, or
// empty for none). CPU reference and Vulkan implementation behind one interface; both produce the
// same leaves in the same order: the largest leaves (root squares) first, then each finer level,
// each level in raster order of its square grid (see image_sog_cpu.cc for the algorithm).
// Build throws handtrack::Error when `hsv` is not a non-empty CV_32FC3 image or `background_hsv`
// is neither empty nor CV_32FC3 of the same size; the factories throw on invalid options
// (root_size or min_size not a power of two, min_size > root_size, max_hsv_spread < 0,
// sigma_per_size <= 0, hue_weight < 0).
// One camera's input to QuadtreeBuilder::BuildFromBgr: its BGR image, its background (HSV or
// empty) and where its SoG goes.
struct QuadtreeImage {
  const cv::Mat* bgr;
  const cv::Mat* background_hsv;
  ImageSoG* out;
};

class QuadtreeBuilder {
 public:
  virtual ~QuadtreeBuilder() = default;
  virtual void Build(const cv::Mat& hsv, const cv::Mat& background_hsv, ImageSoG* out) = 0;
  // The same from the camera's 8-bit BGR image: HsvConverter's conversion, then Build. The CPU
  // builder converts with CpuHsvConverter; the Vulkan one runs hsv_from_bgr.comp in the same
  // submission as the quadtree, so the HSV image never crosses to the host (on lavapipe that
  // saves a submit and two copies of it per camera). Throws as CheckBgrImage and Build do.
  virtual void BuildFromBgr(const cv::Mat& bgr, const cv::Mat& background_hsv, ImageSoG* out) = 0;
  // Several cameras' images at once: each as the call above. The Vulkan builder records them into
  // one submission (up to eight at a time) with shared barriers; on lavapipe a submission and its
  // per-level dispatches cost about 1.1 ms whatever the image size, paid once per frame this way.
  virtual void BuildFromBgr(const std::vector<QuadtreeImage>& images) {
    for (const QuadtreeImage& image : images) BuildFromBgr(*image.bgr, *image.background_hsv, image.out);
  }
  virtual Backend backend() const = 0;
};

std::unique_ptr<QuadtreeBuilder> MakeCpuQuadtreeBuilder(const QuadtreeOptions& options);
std::unique_ptr<QuadtreeBuilder> MakeVulkanQuadtreeBuilder(gpu::Context& context,
                                                           const QuadtreeOptions& options);

}  // namespace handtrack
