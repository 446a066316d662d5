// The Vulkan side of the SoG similarity (shaders/sog_similarity.comp): packs every camera's image
// and model Gaussians into one input buffer, runs the shader's two passes (per-block partial sums,
// then per-camera sums in a fixed order) and reads back one row per camera:
//   [E_sim of the camera, E_self of the camera, (dx, dy, dσ) of each model Gaussian].
// Buffers grow and are kept between calls; the command buffer is re-recorded only when the number
// of blocks, cameras or model Gaussians changes. The colour clamp's D_i (sog_energy.h) comes from
// the host with each image Gaussian, computed once per image and model colours; a camera's
// background leaves follow its image Gaussians, each flagged with -w_b.
#include <algorithm>
#include <cmath>
#include <cstring>

#include "generative/colour_table.h"
#include "generative/sog_energy.h"
#include "generative/sog_similarity_packing.h"
#include "gpu/buffer.h"
#include "gpu/context.h"
#include "gpu/kernel.h"
#include "handtrack/error.h"
#include "handtrack/shaders/sog_similarity_spv.h"

namespace handtrack {
namespace {

// One workgroup per block of image Gaussians (pass 0), so its size is the block size.
constexpr uint32_t kWorkgroupSize = sog_internal::kBlockSize;

// Must match the push-constant block of sog_similarity.comp.
struct Push {
  uint32_t pass = 0;
  uint32_t num_blocks = 0;
  uint32_t num_cameras = 0;
  uint32_t model_count = 0;
  uint32_t groups_x = 1;
  uint32_t image_offset = 0;  // in 16-byte words
  uint32_t model_offset = 0;
  float inv_colour_radius = 0;
  float hue_weight = 0;
};

struct Word {
  uint32_t v[4];
};

Word Uints(uint32_t a, uint32_t b = 0, uint32_t c = 0, uint32_t d = 0) {
  return Word{{a, b, c, d}};
}

Word Floats(double a, double b, double c, double d) {
  const float f[4] = {static_cast<float>(a), static_cast<float>(b), static_cast<float>(c),
                      static_cast<float>(d)};
  Word w;
  std::memcpy(w.v, f, sizeof(f));
  return w;
}

// Image Gaussians, then (with the background term) background leaves.
size_t ImageCount(const CameraSoG& camera, const SimilarityOptions& options) {
  if (camera.image == nullptr) return 0;
  return camera.image->gaussians.size() + (options.background_weight != 0 ? camera.image->background.size() : 0);
}

// A 1D count of workgroups as a 2D grid within the device's limits.
void Grid(uint32_t groups, const VkPhysicalDeviceLimits& limits, uint32_t* x, uint32_t* y) {
  *x = std::max<uint32_t>(1, std::min(groups, limits.maxComputeWorkGroupCount[0]));
  *y = (groups + *x - 1) / *x;
  if (*y > limits.maxComputeWorkGroupCount[1]) {
    throw Error("SoG similarity: " + std::to_string(groups) +
                " workgroups exceed this device's grid");
  }
}

class VulkanSimilarityEvaluator final : public SimilarityEvaluator {
 public:
  VulkanSimilarityEvaluator(gpu::Context& context, const SimilarityOptions& options)
      : context_(context),
        options_(options),
        kernel_(context, gpu::KernelSpec{"sog_similarity",
                                         handtrack::shaders::sog_similarity_spv,
                                         3,
                                         sizeof(Push),
                                         {kWorkgroupSize}}),
        sequence_(context, 2) {
    if (!(options.colour_radius > 0)) throw Error("SoG similarity: colour_radius must be > 0");
    WarmUp();
  }

  void Evaluate(const std::vector<CameraSoG>& cameras, SimilarityResult* out) override {
    Pack(cameras);
    out->e_sim = 0;
    out->e_self = 0;
    out->gradient.resize(cameras.size());
    for (size_t c = 0; c < cameras.size(); ++c)
      out->gradient[c].assign(cameras[c].model.size(), {});
    if (cameras.empty()) return;
    Prepare();
    input_->Upload(words_.data(), words_.size() * sizeof(Word));
    sequence_.Run();
    const size_t stride = RowStride();
    rows_.resize(cameras.size() * stride);
    result_->Download(rows_.data(), rows_.size() * sizeof(float));
    for (size_t c = 0; c < cameras.size(); ++c) {
      sog_internal::AddCameraRow(rows_.data() + c * stride, c, cameras[c].model.size(), out);
    }
  }

  Backend backend() const override { return Backend::kVulkan; }
  std::vector<gpu::KernelTiming> LastTimings() const override { return sequence_.Timings(); }

 private:
  size_t RowStride() const { return 2 + 3 * static_cast<size_t>(push_.model_count); }

  // The first dispatch compiles the shader (lavapipe: 100-350 ms cold): pay it
  // here, not in the first tracked frame.
  void WarmUp() {
    ImageSoG image;
    image.gaussians.push_back(ImageGaussian{10, 10, 2, 0.1f, 0.5f, 0.5f});
    std::vector<CameraSoG> cameras(1);
    cameras[0].image = &image;
    cameras[0].model.push_back(ProjectedModelGaussian{11, 10, 2, 0.1, 0.5, 0.5, 1, true});
    SimilarityResult result;
    Evaluate(cameras, &result);
  }

  // Fills words_ (the shader's input layout) and push_ from the cameras.
  void Pack(const std::vector<CameraSoG>& cameras) {
    size_t model_count = 0, images = 0;
    uint32_t blocks = 0;
    for (const CameraSoG& c : cameras) {
      model_count = std::max(model_count, c.model.size());
      images += ImageCount(c, options_);
      blocks += static_cast<uint32_t>((ImageCount(c, options_) + kWorkgroupSize - 1) / kWorkgroupSize);
    }
    push_.num_blocks = blocks;
    push_.num_cameras = static_cast<uint32_t>(cameras.size());
    push_.model_count = static_cast<uint32_t>(model_count);
    // Models before images: the offsets then depend only on what the recorded
    // commands depend on.
    push_.model_offset = blocks + push_.num_cameras;
    push_.image_offset =
        static_cast<uint32_t>(push_.model_offset + 3 * cameras.size() * model_count);
    push_.inv_colour_radius = static_cast<float>(1.0 / options_.colour_radius);
    push_.hue_weight = static_cast<float>(options_.hue_weight);

    words_.clear();
    words_.reserve(push_.image_offset + 2 * images);
    uint32_t first_image = 0;
    for (uint32_t c = 0; c < cameras.size(); ++c) {  // blocks
      const uint32_t n = static_cast<uint32_t>(ImageCount(cameras[c], options_));
      for (uint32_t start = 0; start < n; start += kWorkgroupSize) {
        words_.push_back(Uints(c, first_image + start, std::min(kWorkgroupSize, n - start)));
      }
      first_image += n;
    }
    uint32_t first_block = 0;
    for (const CameraSoG& c : cameras) {  // cameras
      const uint32_t n =
          static_cast<uint32_t>((ImageCount(c, options_) + kWorkgroupSize - 1) / kWorkgroupSize);
      words_.push_back(Uints(first_block, n));
      first_block += n;
    }
    for (const CameraSoG& c : cameras) {  // model Gaussians, padded to model_count with w = 0
      for (size_t j = 0; j < model_count; ++j) {
        const sog_internal::PackedModelGaussian p =
            j < c.model.size() ? sog_internal::Pack(c.model[j]) : sog_internal::PackedModelGaussian{};
        words_.push_back(Floats(p.x_hi, p.y_hi, p.x_lo, p.y_lo));
        words_.push_back(Floats(p.sigma, p.a, p.h_hi, p.s_hi));
        words_.push_back(Floats(p.v_hi, p.h_lo, p.s_lo, p.v_lo));
      }
    }
    colour_tables_.resize(cameras.size());
    for (size_t c = 0; c < cameras.size(); ++c) {  // image Gaussians
      if (cameras[c].image == nullptr) continue;
      ColourTable& table = colour_tables_[c];
      if (options_.colour_clamp) {
        colours_.clear();
        AddDistinctColours(cameras[c].model, &colours_);
        table.Update(*cameras[c].image, colours_, options_);
      }
      const std::vector<ImageGaussian>& leaves = cameras[c].image->gaussians;
      for (size_t i = 0; i < leaves.size(); ++i) {
        const ImageGaussian& g = leaves[i];
        // D_i: the best colour similarity the camera's model offers the leaf (1: the paper's clamp).
        const float factor = options_.colour_clamp ? table.RowMax(i) : 1.0f;
        PushLeaf(sog_internal::PackLeaf(g, factor));
      }
      if (options_.background_weight == 0) continue;
      for (const ImageGaussian& g : cameras[c].image->background) {
        PushLeaf(sog_internal::PackBackgroundLeaf(g, options_.background_weight));
      }
    }
  }

  void PushLeaf(const sog_internal::PackedImageGaussian& g) {
    words_.push_back(Floats(g.x, g.y, g.sigma2, g.h));
    words_.push_back(Floats(g.s, g.v, g.clamp_factor, g.background));
  }

  // Grows a buffer to hold `bytes` (at least 16: Vulkan has no empty buffers);
  // true if replaced.
  bool Reserve(std::unique_ptr<gpu::Buffer>& buffer, size_t bytes, gpu::BufferUse use) {
    bytes = std::max<size_t>(bytes, 16);
    if (bytes > context_.properties().limits.maxStorageBufferRange) {
      throw Error("SoG similarity: " + std::to_string(bytes) +
                  " bytes exceed this device's maxStorageBufferRange; split "
                  "the cameras");
    }
    if (buffer && buffer->size() >= bytes) return false;
    buffer = std::make_unique<gpu::Buffer>(context_,
                                           std::max(bytes, buffer ? 2 * buffer->size() : 0), use);
    return true;
  }

  // Buffers large enough for this call, and the two dispatches recorded for its
  // sizes.
  void Prepare() {
    const size_t stride = RowStride();
    bool rebind = Reserve(input_, words_.size() * sizeof(Word), gpu::BufferUse::kUpload);
    rebind |=
        Reserve(partials_, push_.num_blocks * stride * sizeof(float), gpu::BufferUse::kDevice);
    rebind |=
        Reserve(result_, push_.num_cameras * stride * sizeof(float), gpu::BufferUse::kDownload);
    if (rebind) kernel_.Bind({input_.get(), partials_.get(), result_.get()});
    if (!rebind && sequence_.recorded() && recorded_.num_blocks == push_.num_blocks &&
        recorded_.num_cameras == push_.num_cameras && recorded_.model_count == push_.model_count) {
      return;
    }
    const auto& limits = context_.properties().limits;
    Push pass0 = push_, pass1 = push_;
    uint32_t gy0 = 0, gy1 = 0;
    Grid(push_.num_blocks, limits, &pass0.groups_x, &gy0);
    const uint32_t outputs = static_cast<uint32_t>(push_.num_cameras * stride);
    Grid((outputs + kWorkgroupSize - 1) / kWorkgroupSize, limits, &pass1.groups_x, &gy1);
    pass1.pass = 1;
    sequence_.Begin();
    sequence_.Dispatch(kernel_, push_.num_blocks == 0 ? 0 : pass0.groups_x, gy0, 1, &pass0,
                       sizeof(Push));
    sequence_.Barrier();
    sequence_.Dispatch(kernel_, pass1.groups_x, gy1, 1, &pass1, sizeof(Push));
    sequence_.End();
    recorded_ = push_;
  }

  gpu::Context& context_;
  SimilarityOptions options_;
  gpu::Kernel kernel_;
  gpu::Sequence sequence_;
  std::unique_ptr<gpu::Buffer> input_, partials_, result_;
  std::vector<Word> words_;
  std::vector<float> rows_;
  std::vector<ColourTable> colour_tables_;  // per camera, for the colour clamp's D_i
  std::vector<DistinctColour> colours_;     // scratch: one camera's model colours
  Push push_, recorded_;
};

}  // namespace

std::unique_ptr<SimilarityEvaluator> MakeVulkanSimilarityEvaluator(
    gpu::Context& context, const SimilarityOptions& options) {
  return std::make_unique<VulkanSimilarityEvaluator>(context, options);
}

}  // namespace handtrack
