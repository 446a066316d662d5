// The tracker's CPU path of the SoG similarity: exactly what shaders/sog_similarity.comp computes
// (its header documents the equations and the two reductions), with the same IEEE single-precision
// operations in the same order: the same packed inputs (sog_similarity_packing.h), the same
// per-pair formulas (no fused multiply-add, reciprocals, the same exp(-x)), Σ_j w_j E_ij per
// image Gaussian in model order, each block's gradient terms summed in invocation order over the
// unclamped image Gaussians, and the blocks of a camera summed in block order with Kahan
// compensation. Where the device's shader arithmetic is IEEE (lavapipe's is), the CPU and Vulkan
// backends therefore give the same bits, and the tracker the same poses: the tracker's decisions
// (step lengths, restarts, the finger search) turn float rounding differences into different
// trajectories, several mm apart on the fist sequences.
//
// This file is compiled without -ffast-math and with -ffp-contract=off (src/generative/
// CMakeLists.txt): no fusing or reassociation. Each block's 48 image Gaussians are the lanes of
// loops that GCC vectorises. What the shader recomputes and this path does not, without changing
// a bit: the colour factors, kept while a frame's colours stay, and the pairs of leaves that no
// model colour matches (BlockRow).
#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>

#include "generative/camera_threads.h"
#include "generative/colour_table.h"
#include "generative/sog_energy.h"
#include "generative/sog_similarity_packing.h"
#include "handtrack/error.h"

namespace handtrack {
namespace {

using sog_internal::kBlockSize;
using sog_internal::PackedImageGaussian;
using sog_internal::PackedModelGaussian;

// Below this many pairs a second thread costs more than it saves (std::async starts a thread).
constexpr size_t kPairsPerThread = 100000;
constexpr float kPi = 3.14159265358979f;  // the shader's kPi

#define HANDTRACK_SIMD_CLONES __attribute__((target_clones("arch=x86-64-v3", "default")))

// One block's image Gaussians as lanes (structure of arrays); lanes past `count` are zero.
struct Block {
  alignas(32) float x[kBlockSize], y[kBlockSize], s2[kBlockSize], h[kBlockSize], s[kBlockSize],
      v[kBlockSize], clamp_factor[kBlockSize], background[kBlockSize];
  uint32_t count = 0;
};

// The colour scale of the shader's ColourSimilarity: (hue_weight / radius, 1 / radius, 1 / radius).
struct ColourScale {
  float hue, sv;
};

// exp(-x), the shader's ExpNeg, for x in [0, 87].
inline float ExpNeg(float x) {
  const float n = std::nearbyint(x * 1.44269504f);
  const float r = (x - n * 0.693145751953125f) - n * 1.42860677e-6f;
  float p = 1.0f / 5040.0f;
  p = p * -r + 1.0f / 720.0f;
  p = p * -r + 1.0f / 120.0f;
  p = p * -r + 1.0f / 24.0f;
  p = p * -r + 1.0f / 6.0f;
  p = p * -r + 0.5f;
  p = p * -r + 1.0f;
  p = p * -r + 1.0f;
  return p * std::bit_cast<float>(static_cast<uint32_t>(127 - static_cast<int>(n)) << 23);
}

// The shader's ColourSimilarity of lane colour (h, s, v) against model Gaussian m.
inline float ColourSimilarity(float h, float s, float v, const PackedModelGaussian& m, ColourScale scale) {
  float dh = (h - m.h_hi) - m.h_lo;
  float ds = (s - m.s_hi) - m.s_lo;
  float dv = (v - m.v_hi) - m.v_lo;
  dh -= std::nearbyint(dh);
  dh *= scale.hue;
  ds *= scale.sv;
  dv *= scale.sv;
  float one_minus_r2 = 1.0f - dv * dv;
  one_minus_r2 = one_minus_r2 - ds * ds;
  one_minus_r2 = one_minus_r2 - dh * dh;
  const float r = std::sqrt((dh * dh + ds * ds) + dv * dv);
  const float u = one_minus_r2 * (1.0f / (1.0f + r));
  const float u2 = u * u;
  const float d = (u2 * u2) * (4.0f * r + 1.0f);
  return one_minus_r2 <= 0.0f ? 0.0f : d;
}

// The colour factor of the shader's PairEnergy for the first `lanes` lanes and model Gaussian m:
// -w_b for a background leaf, else ColourSimilarity. It depends on colours only, which stay the
// same through a frame's evaluations, so it is kept (CameraWork::colour_d).
HANDTRACK_SIMD_CLONES void ColourTerms(const Block& b, uint32_t lanes, const PackedModelGaussian& m,
                                       ColourScale scale, float* __restrict colour_d) {
  for (uint32_t u = 0; u < lanes; ++u) {
    const float colour = ColourSimilarity(b.h[u], b.s[u], b.v[u], m, scale);
    colour_d[u] = b.background[u] != 0.0f ? b.background[u] : colour;
  }
}

// The shader's PairEnergy of the first `lanes` lanes against model Gaussian m, given its colour
// factors: w_j E_ij into energy[u], its derivatives with respect to (x_j, y_j, σj) into gx, gy,
// gs; 0 where the shader returns 0.
HANDTRACK_SIMD_CLONES void PairTerms(const Block& b, uint32_t lanes, const PackedModelGaussian& m,
                                     const float* __restrict colour_d, float* __restrict energy,
                                     float* __restrict gx, float* __restrict gy, float* __restrict gs) {
  const float sigma = m.sigma;
  const float sj2 = sigma * sigma;
  const float inv_sigma = 1.0f / sigma;
  for (uint32_t u = 0; u < lanes; ++u) {
    const float ex = (b.x[u] - m.x_hi) - m.x_lo;
    const float ey = (b.y[u] - m.y_hi) - m.y_lo;
    const float d2 = ex * ex + ey * ey;
    const float si2 = b.s2[u];
    const float s = si2 + sj2;
    const float inv_s = 1.0f / s;
    const float s_error = (si2 - s) + sj2;
    const float x0 = d2 * inv_s;
    const float x = x0 + ((d2 - x0 * s) - x0 * s_error) * inv_s;
    const bool near = !(x > 87.0f);  // as the shader's test (a NaN passes it)
    const float d = colour_d[u];
    // ExpNeg only within its range, also for the pairs dropped below (a NaN x must not reach its
    // conversion to int).
    const float e = ((m.a * d) * (si2 * inv_s)) * ExpNeg(x <= 87.0f ? x : 0.0f);
    const float sigma_factor = ((2.0f * (si2 + sj2 * x)) * inv_s) * inv_sigma;
    const bool live = near && d != 0.0f;
    energy[u] = live ? e : 0.0f;
    gx[u] = live ? e * ((2.0f * ex) * inv_s) : 0.0f;
    gy[u] = live ? e * ((2.0f * ey) * inv_s) : 0.0f;
    gs[u] = live ? e * sigma_factor : 0.0f;
  }
}

// Per camera work space, reused across calls.
struct CameraWork {
  std::vector<PackedImageGaussian> leaves;  // image Gaussians, then background leaves
  std::vector<PackedModelGaussian> model;
  std::vector<DistinctColour> colours;
  ColourTable table;
  std::vector<float> rows;                  // per block: [E_sim, E_self, (dx, dy, dσ) per model Gaussian]
  std::vector<float> result;                // the camera's row (pass 1)
  std::vector<float> energy, gx, gy, gs;    // [j * kBlockSize + u] of the block in hand
  Block live;                               // its lanes whose pairs count (BlockRow)
  // The colour factors per block, model Gaussian and live lane ([(k M + j) kBlockSize + u]), and
  // the colours they were computed for (model colours, leaf colours with D_i and b, the scale).
  std::vector<float> colour_d, colour_key, last_colour_key;
  std::vector<float> acc_x, acc_y, acc_s;   // per model Gaussian (ReduceFlowing)
};

// Per model Gaussian j, the gradient terms of the flowing lanes summed in lane order, as the
// shader sums them, into out[3j .. 3j+2]. The model Gaussians' sums are independent, so the loop
// over them runs inside (vectorised), on accumulators of the work space.
HANDTRACK_SIMD_CLONES void ReduceFlowing(CameraWork& w, uint32_t lanes, const bool* flows, size_t models,
                                         float* out) {
  float* __restrict ax = w.acc_x.data();
  float* __restrict ay = w.acc_y.data();
  float* __restrict as = w.acc_s.data();
  std::fill_n(ax, models, 0.0f);
  std::fill_n(ay, models, 0.0f);
  std::fill_n(as, models, 0.0f);
  const float* __restrict gx = w.gx.data();
  const float* __restrict gy = w.gy.data();
  const float* __restrict gs = w.gs.data();
  for (uint32_t u = 0; u < lanes; ++u) {
    if (!flows[u]) continue;
    for (size_t j = 0; j < models; ++j) {
      ax[j] += gx[j * kBlockSize + u];
      ay[j] += gy[j * kBlockSize + u];
      as[j] += gs[j * kBlockSize + u];
    }
  }
  for (size_t j = 0; j < models; ++j) {
    out[3 * j] = ax[j];
    out[3 * j + 1] = ay[j];
    out[3 * j + 2] = as[j];
  }
}

// Pass 0 of the shader for one block: its row of partial sums. With `skip_unmatched` (every
// model Gaussian's amplitude is >= 0, so every pair term of a leaf is), a leaf whose D_i is 0 (no
// model colour matches it) is clamped at D_i E_ii = 0 whatever its pairs give: it adds E_ii to
// E_self, +0 to E_sim and no gradient, so its pairs are not evaluated. The other lanes keep their
// order, and the sums are the shader's bit for bit (adding +0 changes no sum).
void BlockRow(const Block& b, const CameraWork& w, ColourScale scale, bool skip_unmatched, bool new_colours,
              float* colour_d, CameraWork* scratch, float* row) {
  float e_self = 0.0f;
  for (uint32_t u = 0; u < kBlockSize; ++u) {
    const float e_ii = b.background[u] != 0.0f ? 0.0f : kPi * b.s2[u];
    e_self += u < b.count ? e_ii : 0.0f;
  }
  Block& live = scratch->live;
  live.count = 0;
  for (uint32_t u = 0; u < b.count; ++u) {
    if (skip_unmatched && b.background[u] == 0.0f && b.clamp_factor[u] == 0.0f) continue;
    const uint32_t k = live.count++;
    live.x[k] = b.x[u];
    live.y[k] = b.y[u];
    live.s2[k] = b.s2[u];
    live.h[k] = b.h[u];
    live.s[k] = b.s[u];
    live.v[k] = b.v[u];
    live.clamp_factor[k] = b.clamp_factor[u];
    live.background[k] = b.background[u];
  }
  const uint32_t n = live.count;
  const size_t models = w.model.size();
  std::array<float, kBlockSize> sum{};
  for (size_t j = 0; j < models; ++j) {
    float* e = &scratch->energy[j * kBlockSize];
    if (w.model[j].a == 0.0f) {  // the shader returns 0 for every lane: no energy, no gradient
      std::fill_n(e, n, 0.0f);
      std::fill_n(&scratch->gx[j * kBlockSize], n, 0.0f);
      std::fill_n(&scratch->gy[j * kBlockSize], n, 0.0f);
      std::fill_n(&scratch->gs[j * kBlockSize], n, 0.0f);
    } else {
      float* d = colour_d + j * kBlockSize;
      if (new_colours) ColourTerms(live, n, w.model[j], scale, d);
      PairTerms(live, n, w.model[j], d, e, &scratch->gx[j * kBlockSize], &scratch->gy[j * kBlockSize],
                &scratch->gs[j * kBlockSize]);
    }
    for (uint32_t u = 0; u < n; ++u) sum[u] += e[u];
  }
  std::array<bool, kBlockSize> flows{};
  float e_sim = 0.0f;
  for (uint32_t u = 0; u < n; ++u) {
    const bool background = live.background[u] != 0.0f;
    const float clamp = live.clamp_factor[u] * (background ? 0.0f : kPi * live.s2[u]);
    // Equality counts as clamped: min() takes D_i E_ii and no gradient flows.
    flows[u] = background || sum[u] < clamp;
    e_sim += flows[u] ? sum[u] : clamp;
  }
  row[0] = e_sim;
  row[1] = e_self;
  ReduceFlowing(*scratch, n, flows.data(), models, row + 2);
}

void EvaluateCamera(const CameraSoG& camera, const SimilarityOptions& options, CameraWork* w) {
  w->model.clear();
  for (const ProjectedModelGaussian& m : camera.model) w->model.push_back(sog_internal::Pack(m));
  w->leaves.clear();
  if (camera.image != nullptr) {
    if (options.colour_clamp) {
      w->colours.clear();
      AddDistinctColours(camera.model, &w->colours);
      w->table.Update(*camera.image, w->colours, options);
    }
    const std::vector<ImageGaussian>& leaves = camera.image->gaussians;
    for (size_t i = 0; i < leaves.size(); ++i) {
      w->leaves.push_back(sog_internal::PackLeaf(leaves[i], options.colour_clamp ? w->table.RowMax(i) : 1.0f));
    }
    if (options.background_weight != 0) {
      for (const ImageGaussian& g : camera.image->background) {
        w->leaves.push_back(sog_internal::PackBackgroundLeaf(g, options.background_weight));
      }
    }
  }
  const size_t stride = 2 + 3 * w->model.size();
  const size_t blocks = (w->leaves.size() + kBlockSize - 1) / kBlockSize;
  w->rows.assign(blocks * stride, 0.0f);
  for (auto* v : {&w->energy, &w->gx, &w->gy, &w->gs}) v->resize(w->model.size() * kBlockSize);
  for (auto* v : {&w->acc_x, &w->acc_y, &w->acc_s}) v->resize(w->model.size());
  const float inv_radius = static_cast<float>(1.0 / options.colour_radius);
  const ColourScale scale{static_cast<float>(options.hue_weight) * inv_radius, inv_radius};
  w->colour_key.assign({scale.hue, scale.sv});
  for (const PackedModelGaussian& m : w->model) {
    w->colour_key.insert(w->colour_key.end(), {m.a == 0.0f ? 0.0f : 1.0f, m.h_hi, m.h_lo, m.s_hi, m.s_lo, m.v_hi, m.v_lo});
  }
  for (const PackedImageGaussian& g : w->leaves) {
    w->colour_key.insert(w->colour_key.end(), {g.h, g.s, g.v, g.clamp_factor, g.background});
  }
  const bool new_colours = w->colour_key != w->last_colour_key;
  if (new_colours) {
    std::swap(w->colour_key, w->last_colour_key);
    w->colour_d.resize(blocks * w->model.size() * kBlockSize);
  }
  const bool skip_unmatched =
      std::all_of(w->model.begin(), w->model.end(), [](const PackedModelGaussian& m) { return m.a >= 0.0f; });
  Block b;
  for (size_t k = 0; k < blocks; ++k) {
    const size_t first = k * kBlockSize;
    b.count = static_cast<uint32_t>(std::min<size_t>(kBlockSize, w->leaves.size() - first));
    for (uint32_t u = 0; u < kBlockSize; ++u) {
      const PackedImageGaussian g = u < b.count ? w->leaves[first + u] : PackedImageGaussian{};
      b.x[u] = g.x;
      b.y[u] = g.y;
      b.s2[u] = g.sigma2;
      b.h[u] = g.h;
      b.s[u] = g.s;
      b.v[u] = g.v;
      b.clamp_factor[u] = g.clamp_factor;
      b.background[u] = g.background;
    }
    // data() + offset, not &colour_d[offset]: without model Gaussians the offset is 0, colour_d
    // may be empty (BlockRow then reads none of it), and indexing an empty vector is undefined.
    BlockRow(b, *w, scale, skip_unmatched, new_colours, w->colour_d.data() + k * w->model.size() * kBlockSize, w,
             &w->rows[k * stride]);
  }
  // Pass 1: the camera's blocks in block order, Kahan-compensated.
  w->result.assign(stride, 0.0f);
  for (size_t slot = 0; slot < stride; ++slot) {
    float sum = 0.0f, compensation = 0.0f;
    for (size_t k = 0; k < blocks; ++k) {
      const float y = w->rows[k * stride + slot] - compensation;
      const float next = sum + y;
      compensation = (next - sum) - y;
      sum = next;
    }
    w->result[slot] = sum;
  }
}

class SimdSimilarityEvaluator final : public SimilarityEvaluator {
 public:
  explicit SimdSimilarityEvaluator(const SimilarityOptions& options) : options_(options) {
    if (!(options.colour_radius > 0)) throw Error("SoG similarity: colour_radius must be > 0");
  }

  void Evaluate(const std::vector<CameraSoG>& cameras, SimilarityResult* out) override {
    work_.resize(cameras.size());
    sog_internal::ForEachCamera(cameras, kPairsPerThread,
                                [&](size_t c) { EvaluateCamera(cameras[c], options_, &work_[c]); });
    out->e_sim = out->e_self = 0;
    out->gradient.resize(cameras.size());
    for (size_t c = 0; c < cameras.size(); ++c) {
      sog_internal::AddCameraRow(work_[c].result.data(), c, cameras[c].model.size(), out);
    }
  }

  Backend backend() const override { return Backend::kCpu; }

 private:
  SimilarityOptions options_;
  std::vector<CameraWork> work_;
};

}  // namespace

std::unique_ptr<SimilarityEvaluator> MakeSimdSimilarityEvaluator(const SimilarityOptions& options) {
  return std::make_unique<SimdSimilarityEvaluator>(options);
}

}  // namespace handtrack
