// The Vulkan HOG scorer: the algorithm of hog_cpu.cc in three shaders over all pyramid levels at
// once, recorded into one command buffer per set of level sizes:
//   hog_cells.comp      one invocation per block: gradients + Gaussian x tent votes (36 bins)
//   hog_normalise.comp  one invocation per block: L2-Hys in place
//   hog_svm.comp        one invocation per window: bias + w . descriptor
// The levels are concatenated in one upload; blocks and windows are numbered level by level.
#include <algorithm>
#include <cstring>
#include <string>

#include "discriminative/hog.h"
#include "gpu/buffer.h"
#include "gpu/context.h"
#include "gpu/kernel.h"
#include "gpu/sequence.h"
#include "handtrack/error.h"
#include "handtrack/shaders/hog_cells_spv.h"
#include "handtrack/shaders/hog_normalise_spv.h"
#include "handtrack/shaders/hog_svm_spv.h"

namespace handtrack {
namespace {

constexpr uint32_t kWorkgroup = 64;
constexpr uint32_t kLevelWords = 10;

struct CellsPush {
  uint32_t level_count, total_blocks, groups_x, cell_size, bins;
  float bins_per_radian;
};
struct NormalisePush {
  uint32_t total_blocks, groups_x, block_length;
  float threshold;
};
struct SvmPush {
  uint32_t level_count, total_windows, groups_x, block_length, blocks_per_window;
};

// One level's place in the concatenated buffers.
struct LevelLayout {
  uint32_t width = 0, height = 0, image_offset = 0, blocks_x = 0, blocks_y = 0, first_block = 0,
           windows_x = 0, windows_y = 0, first_window = 0;
};

class VulkanHogScorer final : public HogScorer {
 public:
  VulkanHogScorer(gpu::Context& context, const HogParams& params)
      : ctx_(context),
        p_((CheckHogParams(params, "HOG parameters"), params)),
        cells_(context, {"hog_cells", shaders::hog_cells_spv, 4, sizeof(CellsPush), {kWorkgroup}}),
        normalise_(context, {"hog_normalise", shaders::hog_normalise_spv, 1, sizeof(NormalisePush),
                             {kWorkgroup}}),
        svm_(context, {"hog_svm", shaders::hog_svm_spv, 4, sizeof(SvmPush), {kWorkgroup}}),
        sequence_(context, 3) {
    const std::vector<float> w = BlockPixelWeights(p_);
    weights_ = std::make_unique<gpu::Buffer>(ctx_, w.size() * sizeof(float), gpu::BufferUse::kUpload);
    weights_->Upload(w.data(), w.size() * sizeof(float));
    // Warm-up: lavapipe compiles each pipeline at its first dispatch; pay it here, not in the
    // first tracked frame.
    LinearSvm svm;
    svm.weights.assign(static_cast<size_t>(p_.DescriptorLength()), 0.f);
    std::vector<HogLevelResult> out;
    Score({cv::Mat(p_.window_size, p_.window_size, CV_32FC1, cv::Scalar(0))}, svm, &out);
  }

  void Score(const std::vector<cv::Mat>& levels, const LinearSvm& svm,
             std::vector<HogLevelResult>* out) override {
    hog_internal::CheckLevels(levels, svm, p_, "HOG (Vulkan)");
    const std::vector<LevelLayout> layout = Layout(levels);
    out->assign(levels.size(), HogLevelResult());
    for (size_t k = 0; k < levels.size(); ++k) {
      (*out)[k].blocks_x = static_cast<int>(layout[k].blocks_x);
      (*out)[k].blocks_y = static_cast<int>(layout[k].blocks_y);
    }
    if (total_blocks_ == 0) return;
    Prepare(layout);
    UploadLevels(levels, layout);
    std::vector<float> svm_words(svm.weights);
    svm_words.push_back(svm.bias);
    svm_buffer_->Upload(svm_words.data(), svm_words.size() * sizeof(float));
    sequence_.Run();
    const size_t len = static_cast<size_t>(p_.BlockLength());
    for (size_t k = 0; k < levels.size(); ++k) {
      const LevelLayout& l = layout[k];
      HogLevelResult& r = (*out)[k];
      r.blocks.resize(static_cast<size_t>(l.blocks_x) * l.blocks_y * len);
      if (!r.blocks.empty()) {
        hist_->Download(r.blocks.data(), r.blocks.size() * sizeof(float), l.first_block * len * sizeof(float));
      }
      if (l.windows_x > 0 && l.windows_y > 0) {
        r.scores.create(static_cast<int>(l.windows_y), static_cast<int>(l.windows_x), CV_32FC1);
        scores_->Download(r.scores.data, static_cast<size_t>(l.windows_x) * l.windows_y * sizeof(float),
                          l.first_window * sizeof(float));
      }
    }
  }

  Backend backend() const override { return Backend::kVulkan; }

 private:
  std::vector<LevelLayout> Layout(const std::vector<cv::Mat>& levels) {
    std::vector<LevelLayout> layout(levels.size());
    uint32_t image = 0, blocks = 0, windows = 0;
    const int nb = p_.BlocksPerWindow();
    for (size_t k = 0; k < levels.size(); ++k) {
      LevelLayout& l = layout[k];
      const cv::Mat& m = levels[k];
      if (m.cols >= p_.block_size && m.rows >= p_.block_size) {
        l.width = static_cast<uint32_t>(m.cols);
        l.height = static_cast<uint32_t>(m.rows);
        l.blocks_x = static_cast<uint32_t>((m.cols - p_.block_size) / p_.block_stride + 1);
        l.blocks_y = static_cast<uint32_t>((m.rows - p_.block_size) / p_.block_stride + 1);
        if (l.blocks_x >= static_cast<uint32_t>(nb) && l.blocks_y >= static_cast<uint32_t>(nb)) {
          l.windows_x = l.blocks_x - nb + 1;
          l.windows_y = l.blocks_y - nb + 1;
        }
      }
      l.image_offset = image;
      l.first_block = blocks;
      l.first_window = windows;
      image += l.width * l.height;
      blocks += l.blocks_x * l.blocks_y;
      windows += l.windows_x * l.windows_y;
    }
    total_pixels_ = image;
    total_blocks_ = blocks;
    total_windows_ = windows;
    return layout;
  }

  // Buffers and recorded commands for one set of level sizes (reused while the sizes repeat).
  void Prepare(const std::vector<LevelLayout>& layout) {
    std::vector<uint32_t> table;
    for (const LevelLayout& l : layout) {
      table.insert(table.end(), {l.width, l.height, l.image_offset, l.blocks_x, l.blocks_y,
                                 l.first_block, l.windows_x, l.windows_y, l.first_window, 0u});
    }
    if (table == table_ && sequence_.recorded()) return;
    table_.clear();
    const size_t len = static_cast<size_t>(p_.BlockLength());
    const size_t hist_bytes = static_cast<size_t>(total_blocks_) * len * sizeof(float);
    const auto& limits = ctx_.properties().limits;
    if (hist_bytes > limits.maxStorageBufferRange ||
        static_cast<size_t>(total_pixels_) * sizeof(float) > limits.maxStorageBufferRange) {
      throw Error("HOG (Vulkan): the pyramid needs a buffer larger than this device's "
                  "maxStorageBufferRange (" + std::to_string(limits.maxStorageBufferRange) + " bytes)");
    }
    using gpu::Buffer;
    using gpu::BufferUse;
    auto make = [&](size_t bytes, BufferUse use) {
      return std::make_unique<Buffer>(ctx_, std::max<size_t>(bytes, 4), use);
    };
    levels_ = make(table.size() * sizeof(uint32_t), BufferUse::kUpload);
    image_ = make(static_cast<size_t>(total_pixels_) * sizeof(float), BufferUse::kUpload);
    hist_ = make(hist_bytes, BufferUse::kDownload);
    svm_buffer_ = make((static_cast<size_t>(p_.DescriptorLength()) + 1) * sizeof(float), BufferUse::kUpload);
    scores_ = make(static_cast<size_t>(total_windows_) * sizeof(float), BufferUse::kDownload);
    levels_->Upload(table.data(), table.size() * sizeof(uint32_t));
    cells_.Bind({levels_.get(), image_.get(), weights_.get(), hist_.get()});
    normalise_.Bind({hist_.get()});
    svm_.Bind({levels_.get(), hist_.get(), svm_buffer_.get(), scores_.get()});

    const uint32_t level_count = static_cast<uint32_t>(layout.size());
    sequence_.Begin();
    uint32_t gx = GroupsX(total_blocks_);
    const CellsPush cells{level_count, total_blocks_, gx, static_cast<uint32_t>(p_.cell_size),
                          static_cast<uint32_t>(p_.bins), p_.BinsPerRadian()};
    Dispatch(cells_, total_blocks_, gx, &cells, sizeof(cells));
    sequence_.Barrier();
    const NormalisePush norm{total_blocks_, gx, static_cast<uint32_t>(len), p_.l2hys_threshold};
    Dispatch(normalise_, total_blocks_, gx, &norm, sizeof(norm));
    if (total_windows_ > 0) {
      sequence_.Barrier();
      gx = GroupsX(total_windows_);
      const SvmPush svm{level_count, total_windows_, gx, static_cast<uint32_t>(len),
                        static_cast<uint32_t>(p_.BlocksPerWindow())};
      Dispatch(svm_, total_windows_, gx, &svm, sizeof(svm));
    }
    sequence_.End();
    table_ = table;
  }

  // Workgroups per row of the 2D dispatch grid (maxComputeWorkGroupCount[0] may be 65535); the
  // shaders linearise the grid row-major.
  uint32_t GroupsX(uint32_t items) const {
    const uint32_t groups = (items + kWorkgroup - 1) / kWorkgroup;
    return std::max(1u, std::min(groups, ctx_.properties().limits.maxComputeWorkGroupCount[0]));
  }

  void Dispatch(const gpu::Kernel& kernel, uint32_t items, uint32_t gx, const void* push, uint32_t bytes) {
    const uint32_t groups = (items + kWorkgroup - 1) / kWorkgroup;
    const uint32_t gy = (groups + gx - 1) / gx;
    if (gy > ctx_.properties().limits.maxComputeWorkGroupCount[1]) {
      throw Error("HOG (Vulkan): pyramid too large for this device's workgroup count limits");
    }
    sequence_.Dispatch(kernel, gx, std::max(gy, 1u), 1, push, bytes);
  }

  void UploadLevels(const std::vector<cv::Mat>& levels, const std::vector<LevelLayout>& layout) {
    packed_.resize(total_pixels_);
    for (size_t k = 0; k < levels.size(); ++k) {
      const LevelLayout& l = layout[k];
      for (uint32_t y = 0; y < l.height; ++y) {
        std::memcpy(&packed_[l.image_offset + static_cast<size_t>(y) * l.width],
                    levels[k].ptr<float>(static_cast<int>(y)), l.width * sizeof(float));
      }
    }
    image_->Upload(packed_.data(), packed_.size() * sizeof(float));
  }

  gpu::Context& ctx_;
  HogParams p_;
  gpu::Kernel cells_, normalise_, svm_;
  gpu::Sequence sequence_;
  std::unique_ptr<gpu::Buffer> weights_, levels_, image_, hist_, svm_buffer_, scores_;
  std::vector<uint32_t> table_;
  uint32_t total_pixels_ = 0, total_blocks_ = 0, total_windows_ = 0;
  std::vector<float> packed_;
};

}  // namespace

std::unique_ptr<HogScorer> MakeVulkanHogScorer(gpu::Context& context, const HogParams& params) {
  return std::make_unique<VulkanHogScorer>(context, params);
}

}  // namespace handtrack
