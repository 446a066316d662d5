#pragma once

// The single-precision inputs of the SoG similarity as shaders/sog_similarity.comp reads them,
// shared by its Vulkan host (sog_energy_vulkan.cc) and the CPU path that computes the same sums
// in the same order (sog_energy_simd.cc): both start from the same floats. Not a public header.
#include <cmath>
#include <cstdint>
#include <numbers>
#include <utility>
#include <vector>

#include "generative/image_sog.h"
#include "generative/sog_energy.h"

namespace handtrack::sog_internal {

// Image Gaussians per block: the shader's workgroup size, and the unit of its first reduction,
// so the CPU path's too (another size sums in another order). 48 since the shader kept every
// pair's gradient terms in shared memory, of which lavapipe's 32 KiB then held the tracker's 45
// model Gaussians; it no longer does.
inline constexpr uint32_t kBlockSize = 48;

// A double as a float plus the float nearest to what that float misses.
inline std::pair<float, float> HiLo(double x) {
  const float hi = static_cast<float>(x);
  return {hi, static_cast<float>(x - hi)};
}

// A model Gaussian in one camera: the mean and colour as hi + lo pairs (so that μi - μj and
// c_i - c_j are accurate to the last bit of the difference), σ, and a = w 2π σ² formed in double
// (E_ij = a d σi²/S exp(-D²/S)); a = 0 for one that contributes nothing.
struct PackedModelGaussian {
  float x_hi = 0, y_hi = 0, x_lo = 0, y_lo = 0;
  float sigma = 1, a = 0;
  float h_hi = 0, s_hi = 0, v_hi = 0, h_lo = 0, s_lo = 0, v_lo = 0;
};

inline PackedModelGaussian Pack(const ProjectedModelGaussian& m) {
  PackedModelGaussian p;
  if (!m.Contributes()) return p;
  std::tie(p.x_hi, p.x_lo) = HiLo(m.x);
  std::tie(p.y_hi, p.y_lo) = HiLo(m.y);
  std::tie(p.h_hi, p.h_lo) = HiLo(m.h);
  std::tie(p.s_hi, p.s_lo) = HiLo(m.s);
  std::tie(p.v_hi, p.v_lo) = HiLo(m.v);
  p.sigma = static_cast<float>(m.sigma);
  p.a = static_cast<float>(m.weight * 2.0 * std::numbers::pi * m.sigma * m.sigma);
  return p;
}

// An image Gaussian or background leaf: mean, σ², colour, D_i (the colour clamp's factor) and b
// (0, or -w_b for a background leaf, whose colour is then unused).
struct PackedImageGaussian {
  float x = 0, y = 0, sigma2 = 0, h = 0, s = 0, v = 0, clamp_factor = 0, background = 0;
};

inline PackedImageGaussian PackLeaf(const ImageGaussian& g, float clamp_factor) {
  return {static_cast<float>(g.x), static_cast<float>(g.y), static_cast<float>(double(g.sigma) * g.sigma),
          static_cast<float>(g.h), static_cast<float>(g.s), static_cast<float>(g.v), clamp_factor, 0.0f};
}

inline PackedImageGaussian PackBackgroundLeaf(const ImageGaussian& g, double background_weight) {
  return {static_cast<float>(g.x), static_cast<float>(g.y), static_cast<float>(double(g.sigma) * g.sigma),
          0, 0, 0, 0, static_cast<float>(-background_weight)};
}

// What the shader's pass 1 leaves per camera: [E_sim, E_self, (dx, dy, dσ) per model Gaussian].
// Adds camera c's row to out's sums (in double, cameras in order) and sets its gradient.
inline void AddCameraRow(const float* row, size_t c, size_t models, SimilarityResult* out) {
  out->e_sim += row[0];
  out->e_self += row[1];
  std::vector<Gradient2D>& gradient = out->gradient[c];
  gradient.resize(models);
  for (size_t j = 0; j < models; ++j) gradient[j] = Gradient2D{row[2 + 3 * j], row[3 + 3 * j], row[4 + 3 * j]};
}

}  // namespace handtrack::sog_internal
