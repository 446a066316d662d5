// The CPU reference of the HOG scorer (hog.h): per level, the gradient votes of every pixel, then
// each block's 2x2-cell histogram (Gaussian x tent weights), L2-Hys, then the window scores.
// Blocks without a vote are left zero, which is what computing them gives.
// The summation orders here are the ones the shaders use (hog_cells.comp, hog_normalise.comp,
// hog_svm.comp), except within a block's sum for a window (WindowScores), so the two agree to
// float rounding.
#include <algorithm>
#include <bit>
#include <cstdint>
#include <Eigen/Core>
#include <cmath>
#include <opencv2/objdetect.hpp>

#include "discriminative/hog.h"
#include "handtrack/error.h"

namespace handtrack {

void CheckHogParams(const HogParams& p, const std::string& where) {
  auto fail = [&](const std::string& what) { throw Error(where + ": " + what); };
  if (p.cell_size < 2 || p.cell_size > 16) fail("cell_size must be in [2, 16]");
  if (p.block_size != 2 * p.cell_size) fail("block_size must be 2 x cell_size (2x2 cells)");
  if (p.block_stride != p.cell_size) fail("block_stride must equal cell_size");
  if (p.bins < 2 || p.bins > 16) fail("bins must be in [2, 16]");
  if (p.window_size < p.block_size || p.window_size % p.cell_size != 0 || p.window_size > 256) {
    fail("window_size must be a multiple of cell_size, >= block_size and <= 256");
  }
  if (!(p.l2hys_threshold > 0.0f) || !std::isfinite(p.l2hys_threshold)) {
    fail("l2hys_threshold must be > 0");
  }
}

cv::HOGDescriptor MakeOpenCvHogDescriptor(const HogParams& p) {
  CheckHogParams(p, "HOG parameters");
  return cv::HOGDescriptor(cv::Size(p.window_size, p.window_size), cv::Size(p.block_size, p.block_size),
                           cv::Size(p.block_stride, p.block_stride), cv::Size(p.cell_size, p.cell_size),
                           p.bins, /*derivAperture=*/1, /*winSigma=*/-1, cv::HOGDescriptor::L2Hys,
                           p.l2hys_threshold, /*gammaCorrection=*/false,
                           cv::HOGDescriptor::DEFAULT_NLEVELS, p.signed_gradient);
}

float FastAtanDegrees(float y, float x) {
  // cv::fastAtan2 (modules/core/src/mathfuncs_core.simd.hpp): a 7th-order odd polynomial of
  // min/max on [0, 1], folded into the octants.
  constexpr float kP1 = 0.9997878412794807f * 57.29577951308232f;
  constexpr float kP3 = -0.3258083974640975f * 57.29577951308232f;
  constexpr float kP5 = 0.1555786518463281f * 57.29577951308232f;
  constexpr float kP7 = -0.04432655554792128f * 57.29577951308232f;
  constexpr float kEps = 2.2204460492503131e-16f;  // (float)DBL_EPSILON, as OpenCV
  // Written without branches (the same arithmetic as OpenCV's) so that loops over pixels vectorise.
  const float ax = std::fabs(x), ay = std::fabs(y);
  const float c = std::min(ax, ay) / (std::max(ax, ay) + kEps), c2 = c * c;
  float a = (((kP7 * c2 + kP5) * c2 + kP3) * c2 + kP1) * c;
  a = ax >= ay ? a : 90.f - a;
  a = x < 0 ? 180.f - a : a;
  a = y < 0 ? 360.f - a : a;
  return a;
}

std::vector<float> BlockPixelWeights(const HogParams& p) {
  CheckHogParams(p, "HOG parameters");
  const int b = p.block_size, nc = p.CellsPerBlock();
  // Gaussian: OpenCV's HOGCache::init, d = i - b/2 (not centred on the half pixel).
  const float sigma = p.WinSigma(), scale = 1.f / (sigma * sigma * 2);
  std::vector<float> d2(b);
  for (int i = 0; i < b; ++i) {
    d2[i] = i - b * 0.5f;
    d2[i] *= d2[i];
  }
  // Tent weight of position i for cell c: the bilinear weights of HOGCache::init, which are
  // 1 - |(i + 0.5) / cell - 0.5 - c| for the cells of the block and are not renormalised at the
  // block border.
  auto tent = [&](int i, int c) {
    float pos = (i + 0.5f) / p.cell_size - 0.5f;
    const int i0 = static_cast<int>(std::floor(pos));
    pos -= i0;
    if (c == i0) return 1.f - pos;
    if (c == i0 + 1) return pos;
    return 0.f;
  };
  std::vector<float> w(static_cast<size_t>(b) * b * nc * nc);
  for (int i = 0; i < b; ++i) {
    for (int j = 0; j < b; ++j) {
      const float g = std::exp(-(d2[i] + d2[j]) * scale);
      for (int cx = 0; cx < nc; ++cx) {
        for (int cy = 0; cy < nc; ++cy) {
          w[(static_cast<size_t>(i) * b + j) * nc * nc + cx * nc + cy] = g * (tent(j, cx) * tent(i, cy));
        }
      }
    }
  }
  return w;
}

std::vector<float> WindowDescriptor(const HogLevelResult& level, const HogParams& p, int wx, int wy) {
  const int nb = p.BlocksPerWindow(), len = p.BlockLength();
  std::vector<float> d(static_cast<size_t>(p.DescriptorLength()));
  for (int bx = 0; bx < nb; ++bx) {
    for (int by = 0; by < nb; ++by) {
      const float* src =
          &level.blocks[(static_cast<size_t>(wy + by) * level.blocks_x + (wx + bx)) * len];
      std::copy(src, src + len, d.begin() + static_cast<size_t>(bx * nb + by) * len);
    }
  }
  return d;
}

namespace hog_internal {

void CheckLevels(const std::vector<cv::Mat>& levels, const LinearSvm& svm, const HogParams& params,
                 const char* who) {
  for (size_t k = 0; k < levels.size(); ++k) {
    if (levels[k].type() != CV_32FC1 && !levels[k].empty()) {
      throw Error(std::string(who) + ": pyramid level " + std::to_string(k) + " is not CV_32FC1");
    }
  }
  if (svm.weights.size() != static_cast<size_t>(params.DescriptorLength())) {
    throw Error(std::string(who) + ": SVM has " + std::to_string(svm.weights.size()) +
                " weights, the HOG descriptor " + std::to_string(params.DescriptorLength()));
  }
}

}  // namespace hog_internal

namespace {

// std::floor for |x| < 2^31, written so that a loop of it vectorises with SSE2 (std::floor
// needs SSE4.1's roundps, and the loop around it stays scalar otherwise).
inline float FloorExact(float x) {
  const float t = static_cast<float>(static_cast<int>(x));  // toward zero
  return x < t ? t - 1.f : t;
}

int ReflectIndex(int i, int n) {  // BORDER_REFLECT_101 for one step outside [0, n)
  if (i < 0) return std::min(-i, n - 1);
  if (i >= n) return std::max(2 * n - 2 - i, 0);
  return i;
}

class CpuHogScorer final : public HogScorer {
 public:
  explicit CpuHogScorer(const HogParams& params)
      : p_((CheckHogParams(params, "HOG parameters"), params)), weights_(BlockPixelWeights(params)) {}

  void Score(const std::vector<cv::Mat>& levels, const LinearSvm& svm,
             std::vector<HogLevelResult>* out) override {
    hog_internal::CheckLevels(levels, svm, p_, "HOG (CPU)");
    out->resize(levels.size());
    for (size_t k = 0; k < levels.size(); ++k) ScoreLevel(levels[k], svm, &(*out)[k]);
  }

  Backend backend() const override { return Backend::kCpu; }

 private:
  using Matrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic>;

  // Per pixel: the two bins and their magnitude-weighted votes (OpenCV's computeGradient). A row
  // at a time: its differences, then magnitudes and angles, then bins, each loop free of
  // branches and border tests so that it vectorises.
  void Gradients(const cv::Mat& img) {
    const int w = img.cols, h = img.rows;
    votes_.resize(static_cast<size_t>(w) * h * 2);
    bins_.resize(static_cast<size_t>(w) * h * 2);
    dx_.resize(static_cast<size_t>(w));
    dy_.resize(static_cast<size_t>(w));
    lower_bin_.resize(static_cast<size_t>(w));
    const float angle_scale = p_.BinsPerRadian();
    const float deg_to_rad = static_cast<float>(CV_PI / 180);
    const int bins = p_.bins;
    for (int y = 0; y < h; ++y) {
      const float* row = img.ptr<float>(y);
      const float* prev = img.ptr<float>(ReflectIndex(y - 1, h));
      const float* next = img.ptr<float>(ReflectIndex(y + 1, h));
      float* dx = dx_.data();
      float* dy = dy_.data();
      float* lower_bin = lower_bin_.data();
      for (int x = 1; x + 1 < w; ++x) dx[x] = row[x + 1] - row[x - 1];
      for (int x : {0, w - 1}) dx[x] = row[ReflectIndex(x + 1, w)] - row[ReflectIndex(x - 1, w)];
      for (int x = 0; x < w; ++x) dy[x] = next[x] - prev[x];
      float* votes = &votes_[static_cast<size_t>(y) * w * 2];
      uint8_t* bin = &bins_[static_cast<size_t>(y) * w * 2];
      for (int x = 0; x < w; ++x) {
        const float mag = std::sqrt(dx[x] * dx[x] + dy[x] * dy[x]);
        float angle = FastAtanDegrees(dy[x], dx[x]) * deg_to_rad * angle_scale - 0.5f;
        const float hf = FloorExact(angle);
        angle -= hf;
        votes[2 * x] = mag * (1.f - angle);
        votes[2 * x + 1] = mag * angle;
        lower_bin[x] = hf;
      }
      for (int x = 0; x < w; ++x) {
        int hidx = static_cast<int>(lower_bin[x]);
        hidx += hidx < 0 ? bins : 0;
        hidx -= hidx >= bins ? bins : 0;
        bin[2 * x] = static_cast<uint8_t>(hidx);
        bin[2 * x + 1] = static_cast<uint8_t>(hidx + 1 < bins ? hidx + 1 : 0);
      }
    }
  }

  // cell_has_votes_[cy * cells_x + cx]: whether a pixel of the cell votes (a non-zero gradient).
  void MarkCellsWithVotes(int width, int cells_x, int cells_y) {
    const int c = p_.cell_size;
    cell_has_votes_.assign(static_cast<size_t>(cells_x) * cells_y, 0);
    for (int cy = 0; cy < cells_y; ++cy) {
      for (int y = cy * c; y < (cy + 1) * c; ++y) {
        const float* v = &votes_[static_cast<size_t>(y) * width * 2];
        for (int cx = 0; cx < cells_x; ++cx) {
          // The votes' bits, or-ed: integer arithmetic vectorises where a float compare does not
          // (a vote is never -0: the magnitude and both weights are >= 0).
          uint32_t any = 0;
          for (int x = 2 * cx * c; x < 2 * (cx + 1) * c; ++x) any |= std::bit_cast<uint32_t>(v[x]);
          cell_has_votes_[static_cast<size_t>(cy) * cells_x + cx] |= any != 0;
        }
      }
    }
  }

  // The four cells' votes for a bin are one 4-float vector (CheckHogParams: 2x2 cells), so that
  // a pixel's vote is two vector additions instead of eight scalar ones; each cell's bin still
  // sums its votes in pixel order, as the shader does.
  void BlockHistogram(int width, int x0, int y0, float* hist) {
    const int b = p_.block_size, bins = p_.bins;
    using Cells = Eigen::Array4f;
    cell_votes_.assign(static_cast<size_t>(bins), Cells::Zero());  // [bin](cell)
    for (int i = 0; i < b; ++i) {
      const size_t row = (static_cast<size_t>(y0 + i) * width + x0) * 2;
      for (int j = 0; j < b; ++j) {
        const size_t o = row + 2 * j;
        const Eigen::Map<const Cells> w(&weights_[(static_cast<size_t>(i) * b + j) * 4]);
        cell_votes_[bins_[o]] += votes_[o] * w;
        cell_votes_[bins_[o + 1]] += votes_[o + 1] * w;
      }
    }
    for (int c = 0; c < 4; ++c) {
      for (int k = 0; k < bins; ++k) hist[c * bins + k] = cell_votes_[k][c];
    }
  }

  // OpenCV's normalizeBlockHistogram (L2-Hys), summed in index order.
  void Normalise(float* hist) const {
    const int n = p_.BlockLength();
    float sum = 0.f;
    for (int i = 0; i < n; ++i) sum += hist[i] * hist[i];
    float scale = 1.f / (std::sqrt(sum) + n * 0.1f);
    sum = 0.f;
    for (int i = 0; i < n; ++i) {
      hist[i] = std::min(hist[i] * scale, p_.l2hys_threshold);
      sum += hist[i] * hist[i];
    }
    scale = 1.f / (std::sqrt(sum) + 1e-3f);
    for (int i = 0; i < n; ++i) hist[i] *= scale;
  }

  void ScoreLevel(const cv::Mat& img, const LinearSvm& svm, HogLevelResult* r) {
    const int len = p_.BlockLength(), nb = p_.BlocksPerWindow();
    r->blocks_x = img.cols >= p_.block_size ? (img.cols - p_.block_size) / p_.block_stride + 1 : 0;
    r->blocks_y = img.rows >= p_.block_size ? (img.rows - p_.block_size) / p_.block_stride + 1 : 0;
    if (r->blocks_x == 0 || r->blocks_y == 0) r->blocks_x = r->blocks_y = 0;
    r->blocks.assign(static_cast<size_t>(r->blocks_x) * r->blocks_y * len, 0.f);
    r->scores = cv::Mat();
    if (r->blocks_x == 0) return;
    Gradients(img);
    // Block (bx, by) covers cells bx..bx+1, by..by+1 (2x2 cells, a stride of one cell).
    const int cells_x = r->blocks_x + 1;
    MarkCellsWithVotes(img.cols, cells_x, r->blocks_y + 1);
    voting_blocks_.clear();
    for (int by = 0; by < r->blocks_y; ++by) {
      for (int bx = 0; bx < r->blocks_x; ++bx) {
        // A block whose four cells have no vote stays zero (its histogram is zero, and L2-Hys
        // keeps zero): the far plane around the hand and between the fingers. Skipping them
        // took hog_bench's CPU reference from 4.8 to 2.9 ms.
        const uint8_t* c0 = &cell_has_votes_[static_cast<size_t>(by) * cells_x + bx];
        if (!(c0[0] | c0[1] | c0[cells_x] | c0[cells_x + 1])) continue;
        voting_blocks_.push_back(by * r->blocks_x + bx);
        float* hist = &r->blocks[(static_cast<size_t>(by) * r->blocks_x + bx) * len];
        BlockHistogram(img.cols, bx * p_.block_stride, by * p_.block_stride, hist);
        Normalise(hist);
      }
    }
    const int wx = r->blocks_x - nb + 1, wy = r->blocks_y - nb + 1;
    if (wx <= 0 || wy <= 0) return;
    r->scores.create(wy, wx, CV_32FC1);
    WindowScores(*r, svm, &r->scores);
  }

  // Every window's bias + w . d, as the shader adds it (hog_svm.comp): the window's blocks in
  // descriptor order, each block's products summed over its bins, then added to the score.
  // Each block's nine sums (one per position it can take in a window) come first, as one matrix
  // product of the SVM's per-position weights with the blocks that have a vote; a window then
  // adds its nine. Each sum is computed once instead of once per window. Eigen's product may
  // order a sum's products otherwise than the shader: scores differ from the shader's by float
  // rounding (up to 1e-6 on the test images).
  void WindowScores(const HogLevelResult& r, const LinearSvm& svm, cv::Mat* scores) {
    const int len = p_.BlockLength(), nb = p_.BlocksPerWindow(), positions = nb * nb;
    const int bxs = r.blocks_x;
    // Only the blocks with a vote: the others are zero, and so are their sums.
    const Eigen::Index n = static_cast<Eigen::Index>(voting_blocks_.size());
    voting_.resize(len, n);
    for (Eigen::Index k = 0; k < n; ++k) {
      voting_.col(k) = Eigen::Map<const Eigen::VectorXf>(&r.blocks[static_cast<size_t>(voting_blocks_[k]) * len], len);
    }
    const Eigen::Map<const Matrix> weights(svm.weights.data(), len, positions);
    // (block, position); a block without a vote has zero sums.
    block_sums_.setZero(static_cast<Eigen::Index>(r.blocks.size() / len), positions);
    voting_sums_.noalias() = voting_.transpose() * weights;
    for (Eigen::Index k = 0; k < n; ++k) block_sums_.row(voting_blocks_[k]) = voting_sums_.row(k);
    // A row of windows at a time, so that the additions run along it (a block position's sums
    // of consecutive blocks are consecutive); each window still adds its nine in order.
    for (int y = 0; y < scores->rows; ++y) {
      Eigen::Map<Eigen::ArrayXf> out(scores->ptr<float>(y), scores->cols);
      out.setConstant(svm.bias);
      for (int bx = 0; bx < nb; ++bx) {
        for (int by = 0; by < nb; ++by) {
          const Eigen::Index first = static_cast<Eigen::Index>(y + by) * bxs + bx;
          out += block_sums_.col(bx * nb + by).segment(first, out.size()).array();
        }
      }
    }
  }

  HogParams p_;
  std::vector<float> weights_;
  std::vector<float> votes_;
  std::vector<uint8_t> bins_;
  std::vector<float> dx_, dy_, lower_bin_;  // one row's differences and unwrapped bins (Gradients)
  std::vector<int> voting_blocks_;        // blocks with a vote, in index order (ScoreLevel)
  Matrix voting_, voting_sums_, block_sums_;  // WindowScores
  std::vector<uint8_t> cell_has_votes_;
  std::vector<Eigen::Array4f> cell_votes_;  // BlockHistogram
};

}  // namespace

std::unique_ptr<HogScorer> MakeCpuHogScorer(const HogParams& params) {
  return std::make_unique<CpuHogScorer>(params);
}

}  // namespace handtrack
