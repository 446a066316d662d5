// The image SoG by quadtree clustering (Sridhar et al., ICCV 2013, Sec. 4; Stoll et al., ICCV
// 2011, Sec. 3.1): the CPU reference and fallback of shaders/quadtree_*.comp.
//
// ALGORITHM. The image is tiled by root squares of side root_size in raster order, the last
// row and column clipped to the image (a square stands for its intersection with the image, so
// a clipped square is a rectangle). A square is a LEAF when it is homogeneous, or when its side
// (the nominal power of two) is min_size; otherwise it splits into its four children (those that
// intersect the image). Homogeneous = over its pixels the standard deviations of s and v and
// the circular spread of h are all below max_hsv_spread. The circular spread of hue is that of
// the wrapped normal distribution, sqrt(-2 ln R) / (2π), with R the mean resultant length of the
// unit vectors (cos 2πh, sin 2πh). Each leaf becomes one Gaussian: mean = centre of the clipped
// square in OpenCV pixel coordinates ((x0 + x1 - 1) / 2), sigma = sigma_per_size times the
// larger side of the clipped square, colour = mean (s, v) and circular mean hue. With a
// background image, a leaf whose colour is within background_threshold (HSV distance of
// sog_energy.h) of the background's mean colour over the same square is dropped from the
// image's Gaussians and kept, with its mean and sigma, among its background leaves.
//
// HOW, so that the GPU gets bit-identical decisions. The recursion above is computed bottom-up
// like the shaders do: per-square sums (image_sog_internal.h: Stat) for the min_size squares by
// adding their pixels in raster order, then each coarser square as ((c00 + c10) + (c01 + c11))
// of its children (missing children count 0). A top-down recursion makes a square a leaf when it
// is homogeneous, whatever its children are; so leaf(q) = (homogeneous(q) or side(q) = min_size)
// and no strict ancestor of q is homogeneous, which every square can decide on its own.
// Every decision uses only +, -, * and comparisons (IEEE correctly rounded in C++ and in Vulkan,
// contraction into FMA disabled on both sides: -ffp-contract=off here, `precise` in GLSL):
//   var(s) < t²          <=>  n Σs² - (Σs)² < n² t²                    (no division, no sqrt)
//   sqrt(-2 ln R)/(2π) < t  <=>  R² > exp(-(2πt)²)  <=>  (Σcos)² + (Σsin)² > n² exp(-(2πt)²)
// and cos/sin/atan2 are polynomials written out below (GLSL's built-ins are not exact). The
// one division-like step, 1/x for the means, is exact on lavapipe (LLVM fdiv) and within 2.5 ulp
// on other Vulkan devices, so there a background decision could flip on an exact tie.
//
// ORDER of the output: coarsest level first, each level in raster order of its grid (the order
// in which the pyramid array is stored, so the GPU gets it from a prefix sum, without sorting).
//
// SPEED (bench/image_sog_bench.cc): the per-pixel loops are vectorised (AVX2 clones), and the
// background's sums are cached per background image (content-checked), since a camera's
// background is static.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>

#include "generative/hsv_image.h"
#include "generative/image_sog.h"
#include "generative/image_sog_internal.h"
#include "handtrack/error.h"

namespace handtrack {
namespace quadtree {

namespace {

bool PowerOfTwo(int x) { return x > 0 && (x & (x - 1)) == 0; }

int CeilDiv(int a, int b) { return (a + b - 1) / b; }

}  // namespace

Geometry::Geometry(int w, int h, const QuadtreeOptions& options)
    : width(w), height(h), min_size(options.min_size), levels(1) {
  while ((min_size << (levels - 1)) < options.root_size) ++levels;
  grid_w.resize(levels);
  grid_h.resize(levels);
  offset.resize(levels);
  for (int level = top(); level >= 0; --level) {
    grid_w[level] = CeilDiv(width, side(level));
    grid_h[level] = CeilDiv(height, side(level));
    offset[level] = total;
    total += grid_w[level] * grid_h[level];
  }
}

FloatParams::FloatParams(const QuadtreeOptions& o)
    : spread2(static_cast<float>(o.max_hsv_spread * o.max_hsv_spread)),
      hue_r2_min(static_cast<float>(
          std::exp(-(2 * M_PI * o.max_hsv_spread) * (2 * M_PI * o.max_hsv_spread)))),
      hue_weight(static_cast<float>(o.hue_weight)),
      background2(static_cast<float>(o.background_threshold * o.background_threshold)),
      sigma_per_size(static_cast<float>(o.sigma_per_size)) {}

void CheckOptions(const QuadtreeOptions& o) {
  if (!PowerOfTwo(o.root_size) || !PowerOfTwo(o.min_size) || o.min_size > o.root_size) {
    throw Error("quadtree: root_size (" + std::to_string(o.root_size) + ") and min_size (" +
                std::to_string(o.min_size) + ") must be powers of two with min_size <= root_size");
  }
  if (o.root_size > 4096) throw Error("quadtree: root_size above 4096");
  if (!(o.max_hsv_spread >= 0)) throw Error("quadtree: max_hsv_spread must be >= 0");
  if (!(o.sigma_per_size > 0)) throw Error("quadtree: sigma_per_size must be > 0");
  if (!(o.hue_weight >= 0)) throw Error("quadtree: hue_weight must be >= 0");
}

void CheckImages(const cv::Mat& hsv, const cv::Mat& background, const char* who) {
  if (hsv.empty()) throw Error(std::string(who) + ": empty HSV image");
  if (hsv.type() != CV_32FC3) {
    throw Error(std::string(who) + ": expected a CV_32FC3 HSV image, got type " +
                std::to_string(hsv.type()));
  }
  CheckBackground(background, hsv.size(), who);
}

void CheckBackground(const cv::Mat& background, cv::Size size, const char* who) {
  if (background.empty()) return;
  if (background.type() != CV_32FC3 || background.size() != size) {
    throw Error(std::string(who) + ": the background must be a CV_32FC3 HSV image of the image's size");
  }
}

bool UsesBackground(const cv::Mat& background, const QuadtreeOptions& options) {
  return !background.empty() && options.background_threshold > 0;
}

}  // namespace quadtree

namespace {

using quadtree::FloatParams;
using quadtree::Geometry;

// cos(2πh) and sin(2πh) from add/mul only, mirrored by HueVector in quadtree_reduce.comp. The turn
// is split into quarters exactly (h * 4, floor); within a quarter the Taylor series of the angle
// a in [0, π/2) to a^11 (sin) and a^12 (cos) is accurate to 1e-7. Over one image row, written
// without branches so that GCC vectorises it (an AVX2 clone is picked at run time; AVX2 does not
// bring FMA, and -ffp-contract=off forbids it anyway).
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
__attribute__((target_clones("avx2", "default")))
#endif
void HueVectors(const float* hsv, int n, float* c, float* s) {
  for (int x = 0; x < n; ++x) {
    const float t = hsv[3 * x] * 4.0f;
    const float q = std::floor(t);
    const float a = (t - q) * 1.57079637f;
    const float z = a * a;
    const float sn = a * (1.0f + z * (-0.166666672f + z * (0.00833333377f + z * (-0.000198412701f +
                     z * (2.75573188e-06f + z * -2.50521079e-08f)))));
    const float cs = 1.0f + z * (-0.5f + z * (0.0416666679f + z * (-0.00138888892f +
                     z * (2.48015876e-05f + z * (-2.755732e-07f + z * 2.08767559e-09f)))));
    const int quarter = static_cast<int>(q) & 3;
    const float c01 = quarter == 0 ? cs : -sn, c23 = quarter == 2 ? -cs : sn;
    const float s01 = quarter == 0 ? sn : cs, s23 = quarter == 2 ? -sn : -cs;
    c[x] = quarter < 2 ? c01 : c23;
    s[x] = quarter < 2 ? s01 : s23;
  }
}

// acc[i] += row[i*m], then += row[i*m + 1], ...: each square's pixels of this row, in order.
// min_size 2 (the default) gets its own loop, which GCC vectorises with even/odd shuffles.
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
__attribute__((target_clones("avx2", "default")))
#endif
void AccumulateRow(const float* row, int w, int m, float* acc) {
  const int full = w / m;
  if (m == 2) {
    for (int i = 0; i < full; ++i) acc[i] = (acc[i] + row[2 * i]) + row[2 * i + 1];
  } else {
    for (int dx = 0; dx < m; ++dx) {
      for (int i = 0; i < full; ++i) acc[i] += row[i * m + dx];
    }
  }
  for (int x = full * m; x < w; ++x) acc[full] += row[x];  // the clipped last square
}

// atan(r) / (2π) for r in [0, 1], in turns: for r > tan(π/8) through atan(r) = π/4 + atan(t),
// t = (r - 1) / (r + 1), so the Taylor series runs on |t| <= 0.4143 (to t^15: 2e-8 turns).
float AtanTurns01(float r) {
  float offset = 0.0f;
  if (r > 0.414213568f) {
    r = (r - 1.0f) * (1.0f / (r + 1.0f));
    offset = 0.125f;
  }
  const float z = r * r;
  const float p = r * (1.0f + z * (-0.333333343f + z * (0.200000003f + z * (-0.142857149f +
                  z * (0.111111112f + z * (-0.0909090936f + z * (0.0769230798f + z * -0.0666666701f)))))));
  return offset + p * 0.159154937f;
}

// The circular mean hue atan2(sy, sx) / (2π) in [0, 1); 0 when the resultant is zero.
float MeanHue(float sx, float sy) {
  const float ax = std::fabs(sx), ay = std::fabs(sy);
  const float mx = std::max(ax, ay), mn = std::min(ax, ay);
  if (mx == 0.0f) return 0.0f;
  float a = AtanTurns01(mn * (1.0f / mx));
  if (ay > ax) a = 0.25f - a;
  if (sx < 0.0f) a = 0.5f - a;
  if (sy < 0.0f) a = -a;
  if (a < 0.0f) a += 1.0f;
  if (a >= 1.0f) a -= 1.0f;
  return a;
}

// Pixel count of square (i, j) of `level`, clipped to the image.
void SquareRect(const Geometry& g, int level, int i, int j, int* x0, int* y0, int* x1, int* y1) {
  const int side = g.side(level);
  *x0 = i * side;
  *y0 = j * side;
  *x1 = std::min(*x0 + side, g.width);
  *y1 = std::min(*y0 + side, g.height);
}

float PixelCount(const Geometry& g, int level, int i, int j) {
  int x0, y0, x1, y1;
  SquareRect(g, level, i, j, &x0, &y0, &x1, &y1);
  return static_cast<float>((x1 - x0) * (y1 - y0));
}

// The homogeneity test of the header comment, from the sums of one square of n pixels.
bool Homogeneous(const float* q, float n, const FloatParams& p) {
  const float n2 = n * n;
  const bool hue = q[quadtree::kSumCosHue] * q[quadtree::kSumCosHue] +
                       q[quadtree::kSumSinHue] * q[quadtree::kSumSinHue] >
                   p.hue_r2_min * n2;
  const bool sat = n * q[quadtree::kSumS2] - q[quadtree::kSumS] * q[quadtree::kSumS] < p.spread2 * n2;
  const bool val = n * q[quadtree::kSumV2] - q[quadtree::kSumV] * q[quadtree::kSumV] < p.spread2 * n2;
  return hue && sat && val;
}

// Mean colour (h, s, v) of the sums starting at `first` (kSumCosHue or kBgSumCosHue).
void MeanColour(const float* q, int first, float n, float* hsv) {
  const float inv_n = 1.0f / n;
  hsv[0] = MeanHue(q[first], q[first + 1]);
  hsv[1] = q[first + 2] * inv_n;
  hsv[2] = q[first + 3] * inv_n;
}

// HsvDistance(a, b, hue_weight)² < background_threshold², in float (sog_energy.h has the double
// version; the same formula, evaluated as the shader does).
bool MatchesBackground(const float* a, const float* b, const FloatParams& p) {
  float dh = a[0] - b[0];
  if (dh > 0.5f) dh -= 1.0f;
  if (dh < -0.5f) dh += 1.0f;
  const float x = p.hue_weight * dh, y = a[1] - b[1], z = a[2] - b[2];
  return x * x + y * y + z * z < p.background2;
}

class CpuQuadtreeBuilder final : public QuadtreeBuilder {
  struct BackgroundEntry {
    cv::Mat image;            // a copy of the background (CV_32FC3)
    std::vector<float> sums;  // its kBgSum* values per finest square, 4 each
    uint64_t last_use = 0;
  };
  static constexpr size_t kBackgroundCacheSize = 8;

 public:
  explicit CpuQuadtreeBuilder(const QuadtreeOptions& options) : options_(options), params_(options) {
    quadtree::CheckOptions(options);
  }

  void Build(const cv::Mat& hsv, const cv::Mat& background_hsv, ImageSoG* out) override {
    quadtree::CheckImages(hsv, background_hsv, "quadtree (CPU)");
    const Geometry g(hsv.cols, hsv.rows, options_);
    const bool use_bg = quadtree::UsesBackground(background_hsv, options_);
    stats_.assign(static_cast<size_t>(g.total) * quadtree::kStatCount, 0.0f);
    homogeneous_.assign(g.total, 0);
    SumFinest(g, hsv, quadtree::kSumCosHue);
    if (use_bg) SumBackground(g, background_hsv);
    for (int level = 0; level <= g.top(); ++level) {
      if (level > 0) MergeLevel(g, level);
      MarkHomogeneous(g, level);
    }
    out->width = g.width;
    out->height = g.height;
    out->gaussians.clear();
    out->background.clear();
    for (int level = g.top(); level >= 0; --level) EmitLevel(g, level, use_bg, out);
  }

  using QuadtreeBuilder::BuildFromBgr;
  void BuildFromBgr(const cv::Mat& bgr, const cv::Mat& background_hsv, ImageSoG* out) override {
    hsv_.Convert(bgr, &hsv_image_);
    Build(hsv_image_, background_hsv, out);
  }

  Backend backend() const override { return Backend::kCpu; }

 private:
  CpuHsvConverter hsv_;
  cv::Mat hsv_image_;
  // Level 0: every min_size square sums its pixels in raster order (the shader's order). Per
  // image row, the per-pixel terms are computed into planar arrays and added into planar
  // accumulators of the current row of squares (both vectorisable), which are stored into the
  // square sums once that row of squares is complete. `first` is kSumCosHue for the image (with
  // second moments), kBgSumCosHue for the background (first moments only).
  void SumFinest(const Geometry& g, const cv::Mat& hsv, int first) {
    const int channels = first == quadtree::kSumCosHue ? 6 : 4;
    const int w = g.width, gw = g.grid_w[0], m = g.min_size;
    row_.resize(6 * static_cast<size_t>(w));
    acc_.resize(6 * static_cast<size_t>(gw));
    for (int y = 0; y < g.height; ++y) {
      const float* p = hsv.ptr<float>(y);
      float* r = row_.data();  // planar: cos, sin, s, v, s², v²
      HueVectors(p, w, r, r + w);
      for (int x = 0; x < w; ++x) {
        const float s = p[3 * x + 1], v = p[3 * x + 2];
        r[2 * w + x] = s;
        r[3 * w + x] = v;
        r[4 * w + x] = s * s;
        r[5 * w + x] = v * v;
      }
      if (y % m == 0) std::fill(acc_.begin(), acc_.end(), 0.0f);
      for (int k = 0; k < channels; ++k) AccumulateRow(r + k * w, w, m, acc_.data() + k * gw);
      if (y % m == m - 1 || y == g.height - 1) {
        float* q = Stats(g.Index(0, 0, y / m));
        for (int i = 0; i < gw; ++i, q += quadtree::kStatCount) {
          for (int k = 0; k < channels; ++k) q[first + k] = acc_[k * gw + i];
        }
      }
    }
  }

  // The background's sums of the finest squares. A camera's background is static, so they are
  // cached per background image (the last kBackgroundCacheSize distinct ones, e.g. one per
  // camera of the rig); an entry is used only when its stored copy equals the given image
  // byte for byte (a memcmp costs a few percent of recomputing), so a changed background is
  // never served stale.
  void SumBackground(const Geometry& g, const cv::Mat& background) {
    BackgroundEntry* entry = FindBackground(background);
    const int finest = g.grid_w[0] * g.grid_h[0];
    float* level0 = Stats(g.Index(0, 0, 0));
    if (entry == nullptr) {
      SumFinest(g, background, quadtree::kBgSumCosHue);
      if (background_cache_.size() < kBackgroundCacheSize) background_cache_.emplace_back();
      entry = &*std::min_element(background_cache_.begin(), background_cache_.end(),
                                 [](const auto& a, const auto& b) { return a.last_use < b.last_use; });
      background.copyTo(entry->image);
      entry->sums.resize(4 * static_cast<size_t>(finest));
      for (int k = 0; k < finest; ++k) {
        std::copy_n(level0 + k * quadtree::kStatCount + quadtree::kBgSumCosHue, 4, &entry->sums[4 * k]);
      }
    } else {
      for (int k = 0; k < finest; ++k) {
        std::copy_n(&entry->sums[4 * k], 4, level0 + k * quadtree::kStatCount + quadtree::kBgSumCosHue);
      }
    }
    entry->last_use = ++use_counter_;
  }

  BackgroundEntry* FindBackground(const cv::Mat& background) {
    const size_t row_bytes = static_cast<size_t>(background.cols) * background.elemSize();
    for (BackgroundEntry& e : background_cache_) {
      if (e.image.size() != background.size()) continue;
      bool equal = true;
      for (int y = 0; y < background.rows && equal; ++y) {
        equal = std::memcmp(e.image.ptr(y), background.ptr(y), row_bytes) == 0;
      }
      if (equal) return &e;
    }
    return nullptr;
  }

  // A coarser square sums its (up to four) children as ((c00 + c10) + (c01 + c11)).
  void MergeLevel(const Geometry& g, int level) {
    const int cw = g.grid_w[level - 1], ch = g.grid_h[level - 1];
    for (int j = 0; j < g.grid_h[level]; ++j) {
      for (int i = 0; i < g.grid_w[level]; ++i) {
        const float* child[4] = {nullptr, nullptr, nullptr, nullptr};
        for (int k = 0; k < 4; ++k) {
          const int ci = 2 * i + (k & 1), cj = 2 * j + (k >> 1);
          if (ci < cw && cj < ch) child[k] = Stats(g.Index(level - 1, ci, cj));
        }
        float* q = Stats(g.Index(level, i, j));
        for (int s = 0; s < quadtree::kStatCount; ++s) {
          const float a = child[0] ? child[0][s] : 0.0f, b = child[1] ? child[1][s] : 0.0f;
          const float c = child[2] ? child[2][s] : 0.0f, d = child[3] ? child[3][s] : 0.0f;
          q[s] = (a + b) + (c + d);
        }
      }
    }
  }

  void MarkHomogeneous(const Geometry& g, int level) {
    for (int j = 0; j < g.grid_h[level]; ++j) {
      for (int i = 0; i < g.grid_w[level]; ++i) {
        const int idx = g.Index(level, i, j);
        homogeneous_[idx] = Homogeneous(Stats(idx), PixelCount(g, level, i, j), params_);
      }
    }
  }

  // leaf(q) = (homogeneous(q) or level 0) and no strict ancestor homogeneous.
  bool IsLeaf(const Geometry& g, int level, int i, int j) const {
    if (level > 0 && !homogeneous_[g.Index(level, i, j)]) return false;
    for (int l = level + 1; l <= g.top(); ++l) {
      i >>= 1;
      j >>= 1;
      if (homogeneous_[g.Index(l, i, j)]) return false;
    }
    return true;
  }

  void EmitLevel(const Geometry& g, int level, bool use_bg, ImageSoG* out) const {
    for (int j = 0; j < g.grid_h[level]; ++j) {
      for (int i = 0; i < g.grid_w[level]; ++i) {
        if (!IsLeaf(g, level, i, j)) continue;
        const float* q = &stats_[static_cast<size_t>(g.Index(level, i, j)) * quadtree::kStatCount];
        const float n = PixelCount(g, level, i, j);
        float colour[3];
        MeanColour(q, quadtree::kSumCosHue, n, colour);
        bool background = false;
        if (use_bg) {
          float bg[3];
          MeanColour(q, quadtree::kBgSumCosHue, n, bg);
          background = MatchesBackground(colour, bg, params_);
        }
        int x0, y0, x1, y1;
        SquareRect(g, level, i, j, &x0, &y0, &x1, &y1);
        ImageGaussian gauss;
        gauss.x = static_cast<float>(x0 + x1 - 1) * 0.5f;
        gauss.y = static_cast<float>(y0 + y1 - 1) * 0.5f;
        gauss.sigma = params_.sigma_per_size * static_cast<float>(std::max(x1 - x0, y1 - y0));
        if (background) {
          out->background.push_back(gauss);  // where the hand is not: position and size only
          continue;
        }
        gauss.h = colour[0];
        gauss.s = colour[1];
        gauss.v = colour[2];
        out->gaussians.push_back(gauss);
      }
    }
  }

  float* Stats(int idx) { return &stats_[static_cast<size_t>(idx) * quadtree::kStatCount]; }

  QuadtreeOptions options_;
  FloatParams params_;
  std::vector<float> stats_;          // kStatCount per square, Geometry's order
  std::vector<uint8_t> homogeneous_;  // per square
  std::vector<float> row_;            // per-pixel terms of one row, planar
  std::vector<float> acc_;            // sums of one row of finest squares, planar
  std::vector<BackgroundEntry> background_cache_;
  uint64_t use_counter_ = 0;
};

}  // namespace

std::unique_ptr<QuadtreeBuilder> MakeCpuQuadtreeBuilder(const QuadtreeOptions& options) {
  return std::make_unique<CpuQuadtreeBuilder>(options);
}

}  // namespace handtrack
