// The Vulkan quadtree builder: the algorithm of image_sog_cpu.cc in four shaders, recorded once
// per image size into one command buffer (BuildFromBgr puts hsv_from_bgr.comp in front):
//   quadtree_reduce.comp       per level, finest first: sums per square + homogeneity flag (and
//                              the background's sums, in dispatches of their own recorded only
//                              while an image's background differs from the one last summed)
//   quadtree_mark.comp         per square of the pyramid: leaf? kept (background)? + local scan
//   quadtree_scan_blocks.comp  one workgroup: exclusive scan of the per-workgroup counts
//   quadtree_emit.comp         each leaf writes its Gaussian at its rank (a background leaf
//                              with a negative sigma, for ImageSoG::background)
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
      child_offset, pass;  // pass 0: the image's sums, 1: the background's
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

// Images per submission: each has its own buffers and its own descriptor set of every kernel.
constexpr uint32_t kMaxBatch = 8;

class VulkanQuadtreeBuilder final : public QuadtreeBuilder {
 public:
  VulkanQuadtreeBuilder(gpu::Context& context, const QuadtreeOptions& options)
      : ctx_(context),
        options_((quadtree::CheckOptions(options), options)),
        params_(options),
        levels_(Geometry(1, 1, options).levels),
        scan_workgroup_(ScanWorkgroup(context)),
        reduce_(context, {"quadtree_reduce", shaders::quadtree_reduce_spv, 4, sizeof(ReducePush),
                          {kReduceWorkgroup}, kMaxBatch}),
        mark_(context, {"quadtree_mark", shaders::quadtree_mark_spv, 7, sizeof(MarkPush),
                        {scan_workgroup_}, kMaxBatch}),
        scan_(context, {"quadtree_scan_blocks", shaders::quadtree_scan_blocks_spv, 2,
                        sizeof(ScanPush), {scan_workgroup_}, kMaxBatch}),
        emit_(context, {"quadtree_emit", shaders::quadtree_emit_spv, 6, sizeof(EmitPush),
                        {scan_workgroup_}, kMaxBatch}),
        hsv_(context, {"hsv_from_bgr", shaders::hsv_from_bgr_spv, 2, sizeof(uint32_t), {kHsvWorkgroup},
                       kMaxBatch}),
        slots_(kMaxBatch),
        sequence_(context, kMaxBatch * (2 * static_cast<uint32_t>(levels_) + 4)) {
    // Warm-up: lavapipe compiles each pipeline at its first dispatch (100+ ms); pay it here, with
    // the background path on, not in the first tracked frame.
    cv::Mat tiny(2, 2, CV_32FC3, cv::Scalar(0.5, 0.5, 0.5)), bg(2, 2, CV_32FC3, cv::Scalar(0, 0, 0));
    ImageSoG out;
    Build(tiny, bg, &out);
    BuildFromBgr(cv::Mat(2, 2, CV_8UC3, cv::Scalar(10, 20, 30)), bg, &out);
  }

  void Build(const cv::Mat& hsv, const cv::Mat& background_hsv, ImageSoG* out) override {
    quadtree::CheckImages(hsv, background_hsv, "quadtree (Vulkan)");
    Job job{&hsv, &background_hsv, out, /*from_bgr=*/false};
    RunBatch(&job, 1);
  }

  void BuildFromBgr(const cv::Mat& bgr, const cv::Mat& background_hsv, ImageSoG* out) override {
    const QuadtreeImage image{&bgr, &background_hsv, out};
    BuildFromBgr(std::vector<QuadtreeImage>{image});
  }

  void BuildFromBgr(const std::vector<QuadtreeImage>& images) override {
    std::vector<Job> jobs;
    for (const QuadtreeImage& image : images) {
      CheckBgrImage(*image.bgr, "quadtree (Vulkan)");
      quadtree::CheckBackground(*image.background_hsv, image.bgr->size(), "quadtree (Vulkan)");
      jobs.push_back({image.bgr, image.background_hsv, image.out, /*from_bgr=*/true});
    }
    for (size_t first = 0; first < jobs.size(); first += kMaxBatch) {
      RunBatch(jobs.data() + first, std::min<size_t>(kMaxBatch, jobs.size() - first));
    }
  }

  Backend backend() const override { return Backend::kVulkan; }

 private:
  // One image of a submission: its input (HSV, or BGR converted on the device) and background.
  struct Job {
    const cv::Mat* image;
    const cv::Mat* background_hsv;
    ImageSoG* out;
    bool from_bgr;
  };
  // One image's buffers, bound to descriptor set `index` of every kernel.
  struct Slot {
    int width = 0, height = 0;
    std::unique_ptr<gpu::Buffer> bgr, input, background, stats, homogeneous, levels_table, colour, keep,
        local_offset, block_sums, count, gaussians;
    // The background image whose sums `stats` holds (empty: none). A camera's background is
    // static, so its sums are computed once, not every frame.
    cv::Mat background_summed;
  };
  // What the recorded command buffer does, per image: size, background on/off, input kind, and
  // whether it sums the background.
  struct Recorded {
    int width, height;
    bool use_bg, from_bgr;
    bool sum_bg;  // the background pass too: the background is not the one summed last
    bool operator==(const Recorded&) const = default;
  };

  // Uploads the images, runs one submission for all of them and reads their leaves back.
  void RunBatch(const Job* jobs, size_t n) {
    std::vector<Recorded> wanted;
    for (size_t k = 0; k < n; ++k) {
      const cv::Mat& image = *jobs[k].image;
      Prepare(static_cast<uint32_t>(k), image.cols, image.rows);
      const bool use_bg = quadtree::UsesBackground(*jobs[k].background_hsv, options_);
      const bool sum_bg = use_bg && !SameImage(*jobs[k].background_hsv, slots_[k].background_summed);
      wanted.push_back({image.cols, image.rows, use_bg, jobs[k].from_bgr, sum_bg});
    }
    if (wanted != recorded_) Record(wanted);
    for (size_t k = 0; k < n; ++k) {
      Slot& slot = slots_[k];
      Upload(*jobs[k].image, jobs[k].from_bgr ? slot.bgr.get() : slot.input.get());
      if (wanted[k].sum_bg) {
        slot.background_summed.release();  // until the submission has run
        Upload(*jobs[k].background_hsv, slot.background.get());
      }
    }
    sequence_.Run();
    for (size_t k = 0; k < n; ++k) {
      if (wanted[k].sum_bg) slots_[k].background_summed = jobs[k].background_hsv->clone();
    }
    for (size_t k = 0; k < n; ++k) {
      Slot& slot = slots_[k];
      uint32_t count = 0;
      slot.count->Download(&count, sizeof(count));
      ImageSoG* out = jobs[k].out;
      out->width = slot.width;
      out->height = slot.height;
      leaves_.resize(count);
      static_assert(sizeof(ImageGaussian) == 6 * sizeof(float), "ImageGaussian must be 6 packed floats");
      if (count > 0) slot.gaussians->Download(leaves_.data(), count * sizeof(ImageGaussian));
      // quadtree_emit.comp marks background leaves by a negative sigma.
      out->gaussians.clear();
      out->background.clear();
      for (ImageGaussian g : leaves_) {
        if (g.sigma < 0) {
          g.sigma = -g.sigma;
          out->background.push_back(g);
        } else {
          out->gaussians.push_back(g);
        }
      }
    }
  }

  // Whether `b` holds the same pixels as `a` (a byte comparison: a caller may refill its
  // background Mat in place, so its address says nothing).
  static bool SameImage(const cv::Mat& a, const cv::Mat& b) {
    if (a.size() != b.size() || a.type() != b.type() || a.empty()) return false;
    const size_t row_bytes = static_cast<size_t>(a.cols) * a.elemSize();
    for (int y = 0; y < a.rows; ++y) {
      if (std::memcmp(a.ptr(y), b.ptr(y), row_bytes) != 0) return false;
    }
    return true;
  }

  // Slot `index`'s buffers for an image size (kept while the size stays), bound to descriptor set
  // `index` of every kernel. A new size invalidates the recording.
  void Prepare(uint32_t index, int width, int height) {
    Slot& slot = slots_[index];
    if (width == slot.width && height == slot.height) return;
    slot.width = slot.height = 0;  // until fully rebuilt
    slot.background_summed.release();
    recorded_.clear();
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
    slot.input = make(pixels * 3 * sizeof(float), BufferUse::kUpload);
    slot.bgr = make((pixels * 3 + 3) / 4 * 4, BufferUse::kUpload);  // read as whole uints
    slot.background = make(pixels * 3 * sizeof(float), BufferUse::kUpload);
    slot.stats = make(total * quadtree::kStatCount * sizeof(float), BufferUse::kDevice);
    slot.homogeneous = make(total * sizeof(uint32_t), BufferUse::kDevice);
    slot.levels_table = make(static_cast<size_t>(g.levels) * 4 * sizeof(uint32_t), BufferUse::kUpload);
    slot.colour = make(total * 3 * sizeof(float), BufferUse::kDevice);
    slot.keep = make(total * sizeof(uint32_t), BufferUse::kDevice);
    slot.local_offset = make(total * sizeof(uint32_t), BufferUse::kDevice);
    slot.block_sums = make(blocks * sizeof(uint32_t), BufferUse::kDevice);
    slot.count = make(sizeof(uint32_t), BufferUse::kDownload);
    // Leaves are disjoint, so there are at most as many as finest squares.
    slot.gaussians = make(static_cast<size_t>(g.grid_w[0]) * g.grid_h[0] * sizeof(ImageGaussian),
                          BufferUse::kDownload);

    std::vector<uint32_t> table;
    for (int l = 0; l < g.levels; ++l) {
      table.insert(table.end(), {static_cast<uint32_t>(g.grid_w[l]), static_cast<uint32_t>(g.grid_h[l]),
                                 static_cast<uint32_t>(g.offset[l]), static_cast<uint32_t>(g.side(l))});
    }
    slot.levels_table->Upload(table.data(), table.size() * sizeof(uint32_t));

    hsv_.Bind(index, {slot.bgr.get(), slot.input.get()});
    reduce_.Bind(index, {slot.input.get(), slot.background.get(), slot.stats.get(), slot.homogeneous.get()});
    mark_.Bind(index, {slot.stats.get(), slot.homogeneous.get(), slot.levels_table.get(), slot.colour.get(),
                       slot.keep.get(), slot.local_offset.get(), slot.block_sums.get()});
    scan_.Bind(index, {slot.block_sums.get(), slot.count.get()});
    emit_.Bind(index, {slot.levels_table.get(), slot.colour.get(), slot.keep.get(), slot.local_offset.get(),
                       slot.block_sums.get(), slot.gaussians.get()});
    slot.width = width;
    slot.height = height;
  }

  ReducePush ReduceParams(const Geometry& q, int l, uint32_t pass) const {
    const int child = std::max(l - 1, 0);
    return ReducePush{static_cast<uint32_t>(q.width), static_cast<uint32_t>(q.height), static_cast<uint32_t>(l),
                      static_cast<uint32_t>(q.side(l)), static_cast<uint32_t>(q.grid_w[l]),
                      static_cast<uint32_t>(q.grid_h[l]), static_cast<uint32_t>(q.offset[l]),
                      static_cast<uint32_t>(q.grid_w[child]), static_cast<uint32_t>(q.grid_h[child]),
                      static_cast<uint32_t>(q.offset[child]), pass, params_.spread2, params_.hue_r2_min};
  }

  // Every image's chain in one command buffer, stage by stage: the dispatches of one stage for
  // all images, then one barrier, so that the images share the barriers as well as the submit.
  void Record(const std::vector<Recorded>& images) {
    std::vector<Geometry> g;
    for (const Recorded& r : images) g.emplace_back(r.width, r.height, options_);
    auto blocks = [&](size_t k) { return static_cast<uint32_t>((g[k].total + scan_workgroup_ - 1) / scan_workgroup_); };
    const uint32_t n = static_cast<uint32_t>(images.size());
    sequence_.Begin();
    bool any_bgr = false;
    for (uint32_t k = 0; k < n; ++k) {
      if (!images[k].from_bgr) continue;
      const uint32_t pixels = static_cast<uint32_t>(images[k].width) * static_cast<uint32_t>(images[k].height);
      const uint32_t quads = (pixels + 3) / 4;  // four pixels per invocation
      Dispatch(hsv_, k, (quads + kHsvWorkgroup - 1) / kHsvWorkgroup, &pixels, sizeof(pixels));
      any_bgr = true;
    }
    if (any_bgr) sequence_.Barrier();
    for (int l = 0; l < levels_; ++l) {
      for (uint32_t k = 0; k < n; ++k) {
        const Geometry& q = g[k];
        const ReducePush push = ReduceParams(q, l, /*pass=*/0);
        const uint32_t squares = static_cast<uint32_t>(q.grid_w[l] * q.grid_h[l]);
        const uint32_t groups = (squares + kReduceWorkgroup - 1) / kReduceWorkgroup;
        Dispatch(reduce_, k, groups, &push, sizeof(push));
        if (images[k].sum_bg) {  // the same squares' background sums: other slots of `stats`
          const ReducePush background = ReduceParams(q, l, /*pass=*/1);
          Dispatch(reduce_, k, groups, &background, sizeof(background));
        }
      }
      sequence_.Barrier();
    }
    for (uint32_t k = 0; k < n; ++k) {
      const MarkPush mark{static_cast<uint32_t>(g[k].total), static_cast<uint32_t>(g[k].levels),
                          static_cast<uint32_t>(g[k].width), static_cast<uint32_t>(g[k].height),
                          images[k].use_bg ? 1u : 0u, params_.hue_weight, params_.background2};
      Dispatch(mark_, k, blocks(k), &mark, sizeof(mark));
    }
    sequence_.Barrier();
    for (uint32_t k = 0; k < n; ++k) {
      const ScanPush scan{blocks(k)};
      sequence_.Dispatch(scan_, 1, 1, 1, &scan, sizeof(scan), k);
    }
    sequence_.Barrier();
    for (uint32_t k = 0; k < n; ++k) {
      const EmitPush emit{static_cast<uint32_t>(g[k].total), static_cast<uint32_t>(g[k].levels),
                          static_cast<uint32_t>(g[k].width), static_cast<uint32_t>(g[k].height),
                          params_.sigma_per_size};
      Dispatch(emit_, k, blocks(k), &emit, sizeof(emit));
    }
    sequence_.End();
    recorded_ = images;
  }

  // `groups` workgroups as a 2D grid (maxComputeWorkGroupCount[0] may be as low as 65535); the
  // shaders linearise the grid row-major.
  void Dispatch(const gpu::Kernel& kernel, uint32_t set, uint32_t groups, const void* push, uint32_t bytes) {
    const auto& limits = ctx_.properties().limits;
    const uint32_t gx = std::max(1u, std::min(groups, limits.maxComputeWorkGroupCount[0]));
    const uint32_t gy = (groups + gx - 1) / gx;
    if (gy > limits.maxComputeWorkGroupCount[1]) {
      throw Error("quadtree (Vulkan): image too large for this device's workgroup count limits");
    }
    sequence_.Dispatch(kernel, gx, std::max(gy, 1u), 1, push, bytes, set);
  }

  // Uploads an image (BGR bytes or HSV floats), packing it first when it is a view into a larger
  // image.
  void Upload(const cv::Mat& image, gpu::Buffer* buffer) {
    const size_t row_bytes = static_cast<size_t>(image.cols) * image.elemSize();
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
  std::vector<ImageGaussian> leaves_;  // scratch: one image's leaves as emitted
  std::vector<Slot> slots_;
  gpu::Sequence sequence_;
  std::vector<Recorded> recorded_;  // empty: nothing valid recorded
  std::vector<uint8_t> packed_;
};

}  // namespace

std::unique_ptr<QuadtreeBuilder> MakeVulkanQuadtreeBuilder(gpu::Context& context,
                                                           const QuadtreeOptions& options) {
  return std::make_unique<VulkanQuadtreeBuilder>(context, options);
}

}  // namespace handtrack
