#pragma once

#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "gpu/backend.h"
#include "gpu/sequence.h"

namespace handtrack {

namespace gpu {
class Context;
}

// Converts an 8-bit BGR camera image to HSV floats for the SoG colour similarity (the paper's
// Section 4 compares colours in HSV; Stoll et al. 2011, Sec. 3.2). Output CV_32FC3: hue in [0, 1)
// as a fraction of a turn (so hue distances are circular: 0.99 and 0.01 are 0.02 apart),
// saturation and value in [0, 1]. Grey pixels get hue 0 and saturation 0.
class HsvConverter {
 public:
  virtual ~HsvConverter() = default;
  // Throws handtrack::Error when `bgr` is not a non-empty CV_8UC3 image.
  virtual void Convert(const cv::Mat& bgr, cv::Mat* hsv) = 0;
  virtual Backend backend() const = 0;
};

// The CPU reference and fallback: the same float operations as shaders/hsv_from_bgr.comp.
class CpuHsvConverter final : public HsvConverter {
 public:
  void Convert(const cv::Mat& bgr, cv::Mat* hsv) override;
  Backend backend() const override { return Backend::kCpu; }

 private:
  std::vector<float> scratch_;  // one row, planar
};

// The shader hsv_from_bgr.comp. Buffers and the recorded command buffer are kept between calls
// and rebuilt only when the image size changes. The pipeline is warmed up (one dispatch) in the
// constructor, so the first real frame does not pay for the driver's shader compilation.
class VulkanHsvConverter final : public HsvConverter {
 public:
  explicit VulkanHsvConverter(gpu::Context& context);
  ~VulkanHsvConverter() override;
  void Convert(const cv::Mat& bgr, cv::Mat* hsv) override;
  Backend backend() const override { return Backend::kVulkan; }
  // GPU time of the last conversion's dispatch (empty without timestamp support).
  std::vector<gpu::KernelTiming> LastTimings() const;

 private:
  struct Resources;
  void Prepare(int pixel_count);

  gpu::Context& context_;
  std::unique_ptr<Resources> res_;
};

// Checks the input of every HsvConverter.
void CheckBgrImage(const cv::Mat& bgr, const char* who);

}  // namespace handtrack
