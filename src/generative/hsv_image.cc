#include "generative/hsv_image.h"

#include <algorithm>
#include <cstring>

#include "gpu/buffer.h"
#include "gpu/context.h"
#include "gpu/kernel.h"
#include "handtrack/error.h"
#include "handtrack/shaders/hsv_from_bgr_spv.h"

namespace handtrack {
namespace {

constexpr uint32_t kWorkgroupSize = 64;

// One row, with the same arithmetic as hsv_from_bgr.comp, written without branches over planar
// float arrays so that the compiler vectorises it (about 4x the speed of the per-pixel form), with
// an AVX2 clone picked at run time where the processor has it.
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
__attribute__((target_clones("avx2", "default")))
#endif
void RowToHsv(const uint8_t* bgr, int n, float* out, std::vector<float>& scratch) {
  scratch.resize(3 * static_cast<size_t>(n));
  float* b = scratch.data();
  float* g = b + n;
  float* r = g + n;
  for (int x = 0; x < n; ++x) {
    b[x] = static_cast<float>(bgr[3 * x]) / 255.0f;
    g[x] = static_cast<float>(bgr[3 * x + 1]) / 255.0f;
    r[x] = static_cast<float>(bgr[3 * x + 2]) / 255.0f;
  }
  for (int x = 0; x < n; ++x) {
    const float maxc = std::max(r[x], std::max(g[x], b[x]));
    const float minc = std::min(r[x], std::min(g[x], b[x]));
    const float delta = maxc - minc;
    const float safe_delta = delta > 0.0f ? delta : 1.0f;
    const float h_r = (g[x] - b[x]) / safe_delta;
    const float h_g = (b[x] - r[x]) / safe_delta + 2.0f;
    const float h_b = (r[x] - g[x]) / safe_delta + 4.0f;
    float h = (maxc == r[x] ? h_r : (maxc == g[x] ? h_g : h_b)) / 6.0f;
    h = h < 0.0f ? h + 1.0f : h;
    h = h >= 1.0f ? h - 1.0f : h;
    out[3 * x] = delta > 0.0f ? h : 0.0f;
    out[3 * x + 1] = maxc > 0.0f ? delta / (maxc > 0.0f ? maxc : 1.0f) : 0.0f;
    out[3 * x + 2] = maxc;
  }
}

}  // namespace

void CheckBgrImage(const cv::Mat& bgr, const char* who) {
  if (bgr.empty()) throw Error(std::string(who) + ": empty image");
  if (bgr.type() != CV_8UC3) {
    throw Error(std::string(who) + ": expected an 8-bit 3-channel (BGR) image, got type " +
                std::to_string(bgr.type()) + " with " + std::to_string(bgr.channels()) + " channels");
  }
}

void CpuHsvConverter::Convert(const cv::Mat& bgr, cv::Mat* hsv) {
  CheckBgrImage(bgr, "HSV conversion");
  hsv->create(bgr.size(), CV_32FC3);
  for (int y = 0; y < bgr.rows; ++y) RowToHsv(bgr.ptr<uint8_t>(y), bgr.cols, hsv->ptr<float>(y), scratch_);
}

struct VulkanHsvConverter::Resources {
  explicit Resources(gpu::Context& ctx)
      : kernel(ctx, gpu::KernelSpec{"hsv_from_bgr", handtrack::shaders::hsv_from_bgr_spv, 2,
                                    sizeof(uint32_t), {kWorkgroupSize}}),
        sequence(ctx, 1) {}
  gpu::Kernel kernel;
  gpu::Sequence sequence;
  std::unique_ptr<gpu::Buffer> input;
  std::unique_ptr<gpu::Buffer> output;
  int pixel_count = 0;
  std::vector<uint8_t> packed;  // continuous copy of a non-continuous input
};

VulkanHsvConverter::VulkanHsvConverter(gpu::Context& context)
    : context_(context), res_(std::make_unique<Resources>(context)) {
  cv::Mat warm(1, 1, CV_8UC3, cv::Scalar(10, 20, 30));
  cv::Mat out;
  Convert(warm, &out);
}

VulkanHsvConverter::~VulkanHsvConverter() = default;

void VulkanHsvConverter::Prepare(int pixel_count) {
  if (pixel_count == res_->pixel_count) return;
  const size_t out_bytes = static_cast<size_t>(pixel_count) * 3 * sizeof(float);
  const auto& limits = context_.properties().limits;
  if (out_bytes > limits.maxStorageBufferRange) {
    throw Error("HSV conversion: an image of " + std::to_string(pixel_count) + " pixels needs " +
                std::to_string(out_bytes) + " bytes, more than this device's maxStorageBufferRange (" +
                std::to_string(limits.maxStorageBufferRange) + "); convert it in parts");
  }
  // The input is read as whole uints: round its byte size up to a multiple of four.
  const size_t in_bytes = (static_cast<size_t>(pixel_count) * 3 + 3) / 4 * 4;
  res_->input = std::make_unique<gpu::Buffer>(context_, in_bytes, gpu::BufferUse::kUpload);
  res_->output = std::make_unique<gpu::Buffer>(context_, out_bytes, gpu::BufferUse::kDownload);
  res_->kernel.Bind({res_->input.get(), res_->output.get()});
  const uint32_t count = static_cast<uint32_t>(pixel_count);
  const uint32_t quads = (count + 3) / 4;  // hsv_from_bgr.comp converts four pixels per invocation
  const uint32_t groups = (quads + kWorkgroupSize - 1) / kWorkgroupSize;
  const uint32_t groups_x = std::min(groups, limits.maxComputeWorkGroupCount[0]);
  const uint32_t groups_y = (groups + groups_x - 1) / groups_x;
  res_->sequence.Begin();
  res_->sequence.Dispatch(res_->kernel, groups_x, groups_y, 1, &count, sizeof(count));
  res_->sequence.End();
  res_->pixel_count = pixel_count;
}

void VulkanHsvConverter::Convert(const cv::Mat& bgr, cv::Mat* hsv) {
  CheckBgrImage(bgr, "HSV conversion");
  const int pixels = bgr.rows * bgr.cols;
  Prepare(pixels);
  const size_t bytes = static_cast<size_t>(pixels) * 3;
  if (bgr.isContinuous()) {
    res_->input->Upload(bgr.data, bytes);
  } else {
    res_->packed.resize(bytes);
    for (int y = 0; y < bgr.rows; ++y) {
      std::memcpy(res_->packed.data() + static_cast<size_t>(y) * bgr.cols * 3, bgr.ptr(y), bgr.cols * 3);
    }
    res_->input->Upload(res_->packed.data(), bytes);
  }
  res_->sequence.Run();
  hsv->create(bgr.size(), CV_32FC3);
  if (hsv->isContinuous()) {
    res_->output->Download(hsv->data, bytes * sizeof(float));
  } else {  // a view into a larger image: download, then copy row by row
    cv::Mat dense(bgr.size(), CV_32FC3);
    res_->output->Download(dense.data, bytes * sizeof(float));
    dense.copyTo(*hsv);
  }
}

std::vector<gpu::KernelTiming> VulkanHsvConverter::LastTimings() const { return res_->sequence.Timings(); }

}  // namespace handtrack
