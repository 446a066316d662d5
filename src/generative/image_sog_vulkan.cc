// The Vulkan quadtree builder: the algorithm of image_sog_cpu.cc in four shaders, recorded once
// per image size into one command buffer (BuildFromBgr puts hsv_from_bgr.comp in front):
//   quadtree_reduce.comp       per level, finest first: sums per square + homogeneity flag
//   quadtree_mark.comp         per square of the pyramid: leaf? kept (background)? + local scan
//   quadtree_scan_blocks.comp  one workgroup: exclusive scan of the per-workgroup counts
//   quadtree_emit.comp         each kept leaf writes its Gaussian at its rank
// Ranks come from an integer prefix sum over the pyramid array (coarsest level first, raster
// order within a level), so the output order equals the CPU reference's, without sorting.
#include <algorithm>
#include <cstring>
#include <string>

#include "generative/hsv_image.h"
#include "generative/image_sog.h"
#include "generative/image_sog_internal.h"
#include "gpu/buffer.h"
#include "gpu/context.h"
#include "gpu/kernel.h"
#include "gpu/sequence.h"
#include "handtrack/error.h"
#include "handtrack/shaders/hsv_from_bgr_spv.h"
#include "handtrack/shaders/quadtree_emit_spv.h"
#include "handtrack/shaders/quadtree_mark_spv.h"
#include "handtrack/shaders/quadtree_reduce_spv.h"
#include "handtrack/shaders/quadtree_scan_blocks_spv.h"

namespace handtrack {
namespace {

using quadtree::FloatParams;
using quadtree::Geometry;

constexpr uint32_t kReduceWorkgroup = 64;
constexpr uint32_t kHsvWorkgroup = 64;

// Push constants: the layouts of the shaders' Push blocks.
struct ReducePush {
  uint32_t width, height, level, side, grid_w, grid_h, offset, child_grid_w, child_grid_h,
      child_offset, use_background;
  float spread2, hue_r2_min;
};
struct MarkPush {
  uint32_t total, level_count, width, height, use_background;
  float hue_weight, background2;
};
struct ScanPush {
  uint32_t block_count;
};
struct EmitPush {
  uint32_t total, level_count, width, height;
  float sigma_per_size;
};

// Workgroup size of the scans: at most 256 and what the device allows.
uint32_t ScanWorkgroup(const gpu::Context& ctx) {
  const auto& limits = ctx.properties().limits;
  return std::min({256u, limits.maxComputeWorkGroupSize[0], limits.maxComputeWorkGroupInvocations});
}

class VulkanQuadtreeBuilder final : public QuadtreeBuilder {
 public:
  VulkanQuadtreeBuilder(gpu::Context& context, const QuadtreeOptions& options)
      : ctx_(context),
        options_((quadtree::CheckOptions(options), options)),
        params_(options),
        levels_(Geometry(1, 1, options).levels),
        scan_workgroup_(ScanWorkgroup(context)),
        reduce_(context, {"quadtree_reduce", shaders::quadtree_reduce_spv, 4, sizeof(ReducePush),
                          {kReduceWorkgroup}}),
        mark_(context, {"quadtree_mark", shaders::quadtree_mark_spv, 7, sizeof(MarkPush),
                        {scan_workgroup_}}),
        scan_(context, {"quadtree_scan_blocks", shaders::quadtree_scan_blocks_spv, 2,
                        sizeof(ScanPush), {scan_workgroup_}}),
        emit_(context, {"quadtree_emit", shaders::quadtree_emit_spv, 6, sizeof(EmitPush),
                        {scan_workgroup_}}),
        hsv_(context, {"hsv_from_bgr", shaders::hsv_from_bgr_spv, 2, sizeof(uint32_t), {kHsvWorkgroup}}),
        sequence_(context, static_cast<uint32_t>(levels_) + 4) {
    // Warm-up: lavapipe compiles each pipeline at its first dispatch (100+ ms); pay it here, with
    // the background path on, not in the first tracked frame.
    cv::Mat tiny(2, 2, CV_32FC3, cv::Scalar(0.5, 0.5, 0.5)), bg(2, 2, CV_32FC3, cv::Scalar(0, 0, 0));
    ImageSoG out;
    Build(tiny, bg, &out);
    BuildFromBgr(cv::Mat(2, 2, CV_8UC3, cv::Scalar(10, 20, 30)), bg, &out);
  }

  void Build(const cv::Mat& hsv, const cv::Mat& background_hsv, ImageSoG* out) override {
    quadtree::CheckImages(hsv, background_hsv, "quadtree (Vulkan)");
    const bool use_bg = quadtree::UsesBackground(background_hsv, options_);
    Prepare(hsv.cols, hsv.rows, use_bg, /*from_bgr=*/false);
    Upload(hsv, input_.get());
    if (use_bg) Upload(background_hsv, background_.get());
    Run(hsv.cols, hsv.rows, out);
  }

  void BuildFromBgr(const cv::Mat& bgr, const cv::Mat& background_hsv, ImageSoG* out) override {
    CheckBgrImage(bgr, "quadtree (Vulkan)");
    quadtree::CheckBackground(background_hsv, bgr.size(), "quadtree (Vulkan)");
    const bool use_bg = quadtree::UsesBackground(background_hsv, options_);
    Prepare(bgr.cols, bgr.rows, use_bg, /*from_bgr=*/true);
    UploadBgr(bgr);
    if (use_bg) Upload(background_hsv, background_.get());
    Run(bgr.cols, bgr.rows, out);
  }

  Backend backend() const override { return Backend::kVulkan; }

 private:
  // Runs the recorded commands and reads the leaves back.
  void Run(int width, int height, ImageSoG* out) {
    sequence_.Run();
    uint32_t count = 0;
    count_->Download(&count, sizeof(count));
    out->width = width;
    out->height = height;
    out->gaussians.resize(count);
    static_assert(sizeof(ImageGaussian) == 6 * sizeof(float), "ImageGaussian must be 6 packed floats");
    if (count > 0) gaussians_->Download(out->gaussians.data(), count * sizeof(ImageGaussian));
  }

  // Buffers for one image size, and the recorded commands for it, background on/off and the
  // input (HSV uploaded, or BGR converted on the device).
  void Prepare(int width, int height, bool use_bg, bool from_bgr) {
    if (width == width_ && height == height_) {
      if (use_bg != use_bg_ || from_bgr != from_bgr_) {
        Record(Geometry(width, height, options_), use_bg, from_bgr);
        use_bg_ = use_bg;
        from_bgr_ = from_bgr;
      }
      return;
    }
    width_ = height_ = 0;  // until fully rebuilt
    const Geometry g(width, height, options_);
    const auto& limits = ctx_.properties().limits;
    const size_t pixels = static_cast<size_t>(width) * height;
    const size_t total = static_cast<size_t>(g.total);
    const size_t largest = std::max(pixels * 3, total * quadtree::kStatCount) * sizeof(float);
    if (largest > limits.maxStorageBufferRange) {
      throw Error("quadtree (Vulkan): a " + std::to_string(width) + "x" + std::to_string(height) +
                  " image needs a buffer of " + std::to_string(largest) +
                  " bytes, more than this device's maxStorageBufferRange (" +
                  std::to_string(limits.maxStorageBufferRange) + ")");
    }
    const size_t blocks = (total + scan_workgroup_ - 1) / scan_workgroup_;
    using gpu::Buffer;
    using gpu::BufferUse;
    auto make = [&](size_t bytes, BufferUse use) { return std::make_unique<Buffer>(ctx_, bytes, use); };
    input_ = make(pixels * 3 * sizeof(float), BufferUse::kUpload);
    bgr_ = make((pixels * 3 + 3) / 4 * 4, BufferUse::kUpload);  // read as whole uints
    background_ = make(pixels * 3 * sizeof(float), BufferUse::kUpload);
    stats_ = make(total * quadtree::kStatCount * sizeof(float), BufferUse::kDevice);
    homogeneous_ = make(total * sizeof(uint32_t), BufferUse::kDevice);
    levels_table_ = make(static_cast<size_t>(g.levels) * 4 * sizeof(uint32_t), BufferUse::kUpload);
    colour_ = make(total * 3 * sizeof(float), BufferUse::kDevice);
    keep_ = make(total * sizeof(uint32_t), BufferUse::kDevice);
    local_offset_ = make(total * sizeof(uint32_t), BufferUse::kDevice);
    block_sums_ = make(blocks * sizeof(uint32_t), BufferUse::kDevice);
    count_ = make(sizeof(uint32_t), BufferUse::kDownload);
    // Leaves are disjoint, so there are at most as many as finest squares.
    gaussians_ = make(static_cast<size_t>(g.grid_w[0]) * g.grid_h[0] * sizeof(ImageGaussian),
                      BufferUse::kDownload);

    std::vector<uint32_t> table;
    for (int l = 0; l < g.levels; ++l) {
      table.insert(table.end(), {static_cast<uint32_t>(g.grid_w[l]), static_cast<uint32_t>(g.grid_h[l]),
                                 static_cast<uint32_t>(g.offset[l]), static_cast<uint32_t>(g.side(l))});
    }
    levels_table_->Upload(table.data(), table.size() * sizeof(uint32_t));

    hsv_.Bind({bgr_.get(), input_.get()});
    reduce_.Bind({input_.get(), background_.get(), stats_.get(), homogeneous_.get()});
    mark_.Bind({stats_.get(), homogeneous_.get(), levels_table_.get(), colour_.get(), keep_.get(),
                local_offset_.get(), block_sums_.get()});
    scan_.Bind({block_sums_.get(), count_.get()});
    emit_.Bind({levels_table_.get(), colour_.get(), keep_.get(), local_offset_.get(),
                block_sums_.get(), gaussians_.get()});
    Record(g, use_bg, from_bgr);
    width_ = width;
    height_ = height;
    use_bg_ = use_bg;
    from_bgr_ = from_bgr;
  }

  void Record(const Geometry& g, bool use_bg, bool from_bgr) {
    const uint32_t blocks = static_cast<uint32_t>((g.total + scan_workgroup_ - 1) / scan_workgroup_);
    const uint32_t w = static_cast<uint32_t>(g.width), h = static_cast<uint32_t>(g.height);
    sequence_.Begin();
    if (from_bgr) {
      const uint32_t pixels = w * h;
      const uint32_t quads = (pixels + 3) / 4;  // four pixels per invocation
      Dispatch(hsv_, (quads + kHsvWorkgroup - 1) / kHsvWorkgroup, &pixels, sizeof(pixels));
      sequence_.Barrier();
    }
    for (int l = 0; l < g.levels; ++l) {
      const int child = std::max(l - 1, 0);
      const ReducePush push{w, h, static_cast<uint32_t>(l), static_cast<uint32_t>(g.side(l)),
                            static_cast<uint32_t>(g.grid_w[l]), static_cast<uint32_t>(g.grid_h[l]),
                            static_cast<uint32_t>(g.offset[l]), static_cast<uint32_t>(g.grid_w[child]),
                            static_cast<uint32_t>(g.grid_h[child]), static_cast<uint32_t>(g.offset[child]),
                            use_bg ? 1u : 0u, params_.spread2, params_.hue_r2_min};
      const uint32_t squares = static_cast<uint32_t>(g.grid_w[l] * g.grid_h[l]);
      Dispatch(reduce_, (squares + kReduceWorkgroup - 1) / kReduceWorkgroup, &push, sizeof(push));
      sequence_.Barrier();
    }
    const uint32_t total = static_cast<uint32_t>(g.total), level_count = static_cast<uint32_t>(g.levels);
    const MarkPush mark{total, level_count, w, h, use_bg ? 1u : 0u, params_.hue_weight, params_.background2};
    Dispatch(mark_, blocks, &mark, sizeof(mark));
    sequence_.Barrier();
    const ScanPush scan{blocks};
    sequence_.Dispatch(scan_, 1, 1, 1, &scan, sizeof(scan));
    sequence_.Barrier();
    const EmitPush emit{total, level_count, w, h, params_.sigma_per_size};
    Dispatch(emit_, blocks, &emit, sizeof(emit));
    sequence_.End();
  }

  // `groups` workgroups as a 2D grid (maxComputeWorkGroupCount[0] may be as low as 65535); the
  // shaders linearise the grid row-major.
  void Dispatch(const gpu::Kernel& kernel, uint32_t groups, const void* push, uint32_t bytes) {
    const auto& limits = ctx_.properties().limits;
    const uint32_t gx = std::max(1u, std::min(groups, limits.maxComputeWorkGroupCount[0]));
    const uint32_t gy = (groups + gx - 1) / gx;
    if (gy > limits.maxComputeWorkGroupCount[1]) {
      throw Error("quadtree (Vulkan): image too large for this device's workgroup count limits");
    }
    sequence_.Dispatch(kernel, gx, std::max(gy, 1u), 1, push, bytes);
  }

  // Uploads a BGR image, packing it first when it is a view into a larger image.
  void UploadBgr(const cv::Mat& bgr) {
    const size_t row_bytes = static_cast<size_t>(bgr.cols) * 3;
    if (bgr.isContinuous()) {
      bgr_->Upload(bgr.data, row_bytes * bgr.rows);
      return;
    }
    packed_.resize(row_bytes * bgr.rows);
    for (int y = 0; y < bgr.rows; ++y) std::memcpy(packed_.data() + y * row_bytes, bgr.ptr(y), row_bytes);
    bgr_->Upload(packed_.data(), packed_.size());
  }

  // Uploads an HSV image, packing it first when it is a view into a larger image.
  void Upload(const cv::Mat& image, gpu::Buffer* buffer) {
    const size_t row_bytes = static_cast<size_t>(image.cols) * 3 * sizeof(float);
    if (image.isContinuous()) {
      buffer->Upload(image.data, row_bytes * image.rows);
      return;
    }
    packed_.resize(row_bytes * image.rows);
    for (int y = 0; y < image.rows; ++y) std::memcpy(packed_.data() + y * row_bytes, image.ptr(y), row_bytes);
    buffer->Upload(packed_.data(), packed_.size());
  }

  gpu::Context& ctx_;
  QuadtreeOptions options_;
  FloatParams params_;
  int levels_;
  uint32_t scan_workgroup_;
  gpu::Kernel reduce_, mark_, scan_, emit_, hsv_;
  gpu::Sequence sequence_;
  std::unique_ptr<gpu::Buffer> bgr_, input_, background_, stats_, homogeneous_, levels_table_, colour_,
      keep_, local_offset_, block_sums_, count_, gaussians_;
  int width_ = 0, height_ = 0;
  bool use_bg_ = false, from_bgr_ = false;
  std::vector<uint8_t> packed_;
};

}  // namespace

std::unique_ptr<QuadtreeBuilder> MakeVulkanQuadtreeBuilder(gpu::Context& context,
                                                           const QuadtreeOptions& options) {
  return std::make_unique<VulkanQuadtreeBuilder>(context, options);
}

}  // namespace handtrack
