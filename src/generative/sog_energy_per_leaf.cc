// The per-leaf CPU path of the SoG similarity, which the hand-model fit uses (hand_model_fit.cc,
// FitTrackerConfig, says why): the same E_sim and gradient as the double reference
// (sog_energy_cpu.cc, which documents the equations), in single precision with the model
// Gaussians in structure-of-arrays form, so that the inner loop over model Gaussians vectorises
// (GCC maps expf to glibc's libmvec under -ffast-math, set for this file only; see
// src/generative/CMakeLists.txt). Tested against the reference like the Vulkan shader (1e-4).
// It rounds differently from the shader; the tracker's CPU path (sog_energy_simd.cc) does not.
//
// What makes it fast, per image Gaussian i:
// - the colour term d(c_i, c_j) depends on j only through j's colour, and the model has a few
//   distinct colours: d is computed once per distinct colour, not once per pair;
// - w_j 2π σj² is folded into one amplitude per model Gaussian, so a pair costs one division, one
//   expf and a handful of multiply-adds;
// - the pairs' terms are kept in small arrays and only added to the gradient when i is not
//   clamped (Eq. 3), as in the reference;
// - the colour clamp's D_i (sog_energy.h) is the largest entry of i's row of that table;
// - a background leaf is a pair term whose colour factor is -w_b for every model Gaussian, never
//   clamped.
// Sums run in a fixed order (image Gaussians in quadtree order, cameras in rig order), so the
// result is reproducible run to run.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <numbers>

#include "generative/camera_threads.h"
#include "generative/colour_table.h"
#include "generative/sog_energy.h"
#include "handtrack/error.h"

namespace handtrack {
namespace {

// Below this many pairs a second thread costs more than it saves (std::async starts a thread).
constexpr size_t kPairsPerThread = 100000;

// The projected model Gaussians of one camera, padded with zero-amplitude entries.
struct ModelArrays {
  // Means in double: μi - μj is formed in double and only then rounded, so a pair a few pixels
  // apart keeps float's relative precision (in float, a mean of ~200 px carries 1e-5 px of
  // rounding, 2e-6 relative at 5 px; the shader splits its means into hi + lo floats instead).
  std::vector<double> x, y;
  std::vector<float> s2, amplitude, inv_sigma, sigma;
  std::vector<int> colour;  // index into the camera's distinct colours
  size_t count = 0;         // real (unpadded) entries
};

// Per camera work space, reused across calls.
struct CameraWork {
  std::vector<DistinctColour> colours;  // of the camera's model Gaussians
  ModelArrays model;
  ColourTable colour_d;  // d(c_i, c_u) per image Gaussian i and distinct model colour u
  std::vector<float> d, e, inv_s, ex, ey;
  std::vector<float> background_d;  // -w_b for every model Gaussian
  std::vector<double> gx, gy, gs;
  double e_sim = 0, e_self = 0;
};

void FillModel(const std::vector<ProjectedModelGaussian>& model, const std::vector<DistinctColour>& colours,
               ModelArrays* out) {
  const size_t n = model.size();
  const size_t padded = (n + 7) / 8 * 8;
  out->count = n;
  out->x.assign(padded, 0.0);
  out->y.assign(padded, 0.0);
  for (auto* v : {&out->s2, &out->amplitude, &out->inv_sigma, &out->sigma}) v->assign(padded, 0.0f);
  out->colour.assign(padded, 0);
  for (size_t j = 0; j < padded; ++j) {
    out->s2[j] = out->sigma[j] = out->inv_sigma[j] = 1.0f;  // harmless for the padding
  }
  for (size_t j = 0; j < n; ++j) {
    const ProjectedModelGaussian& m = model[j];
    const DistinctColour c{m.h, m.s, m.v};
    size_t u = 0;
    while (u < colours.size() && !(colours[u] == c)) ++u;
    out->colour[j] = static_cast<int>(u);
    if (!m.Contributes()) continue;  // amplitude 0: no energy, no gradient
    out->x[j] = m.x;
    out->y[j] = m.y;
    out->sigma[j] = static_cast<float>(m.sigma);
    out->inv_sigma[j] = static_cast<float>(1.0 / m.sigma);
    out->s2[j] = static_cast<float>(m.sigma * m.sigma);
    out->amplitude[j] = static_cast<float>(m.weight * 2.0 * std::numbers::pi * m.sigma * m.sigma);
  }
}

// The pair terms w_j E_ij of one image Gaussian (x, y, σ²) against every model Gaussian, with
// what the gradient needs; returns Σ_j w_j E_ij. `d` is d(c_i, c_j) per model Gaussian.
// Built for AVX2 (8 floats a vector, libmvec's AVX2 expf) and for the x86-64 baseline; the loader
// picks one by the CPU.
#define HANDTRACK_SIMD_CLONES __attribute__((target_clones("avx2", "default")))

HANDTRACK_SIMD_CLONES float PairTerms(double xi, double yi, float si2, const ModelArrays& m, const float* __restrict d,
                float* __restrict e, float* __restrict inv_s_out, float* __restrict ex,
                float* __restrict ey) {
  const double* __restrict mx = m.x.data();
  const double* __restrict my = m.y.data();
  const float* __restrict ms2 = m.s2.data();
  const float* __restrict amp = m.amplitude.data();
  const size_t n = m.x.size();
  float sum = 0.0f;
  for (size_t j = 0; j < n; ++j) {
    const float inv_s = 1.0f / (si2 + ms2[j]);
    const float dx = static_cast<float>(xi - mx[j]), dy = static_cast<float>(yi - my[j]);
    // exp(-80) ~ 2e-35 is no different from 0 beside the other terms, and keeping the argument
    // above the float underflow keeps libmvec on its vector path (its scalar fallback for
    // underflow costs more than the whole pair).
    const float exponent = std::max(-(dx * dx + dy * dy) * inv_s, -80.0f);
    const float term = amp[j] * d[j] * si2 * inv_s * std::exp(exponent);
    e[j] = term;
    inv_s_out[j] = inv_s;
    ex[j] = dx;
    ey[j] = dy;
    sum += term;
  }
  return sum;
}

// Adds an unclamped image Gaussian's pair derivatives (sog_energy_cpu.cc) to the gradient:
//   dE_ij/dμj = 2 E_ij (μi - μj) / S,
//   dE_ij/dσj = E_ij (2/σj - 2σj/S + 2σj D²/S²) = 2 E_ij (σi² + σj² D²/S) / (S σj),
// the last form a sum of positive terms: no cancellation in single precision.
HANDTRACK_SIMD_CLONES void AddPairGradients(float si2, const ModelArrays& m, const float* __restrict e,
                      const float* __restrict inv_s, const float* __restrict ex,
                      const float* __restrict ey, double* __restrict gx, double* __restrict gy,
                      double* __restrict gs) {
  const float* __restrict s2 = m.s2.data();
  const float* __restrict inv_sigma = m.inv_sigma.data();
  const size_t n = m.x.size();
  for (size_t j = 0; j < n; ++j) {
    const float two_e_inv = 2.0f * e[j] * inv_s[j];
    const float q = (ex[j] * ex[j] + ey[j] * ey[j]) * inv_s[j];
    gx[j] += two_e_inv * ex[j];
    gy[j] += two_e_inv * ey[j];
    gs[j] += two_e_inv * (si2 + s2[j] * q) * inv_sigma[j];
  }
}

// Eq. 3 of one camera; the caller has filled w->colours and w->model.
void EvaluateCamera(const ImageSoG* image, const SimilarityOptions& options, CameraWork* w) {
  const ModelArrays& m = w->model;
  const size_t n = m.x.size();
  w->e_sim = w->e_self = 0;
  w->gx.assign(n, 0.0);
  w->gy.assign(n, 0.0);
  w->gs.assign(n, 0.0);
  if (image == nullptr) return;
  for (auto* v : {&w->d, &w->e, &w->inv_s, &w->ex, &w->ey}) v->assign(n, 0.0f);
  w->colour_d.Update(*image, w->colours, options);
  for (size_t i = 0; i < image->gaussians.size(); ++i) {
    const ImageGaussian& g = image->gaussians[i];
    const double e_ii = std::numbers::pi * double(g.sigma) * g.sigma;
    w->e_self += e_ii;
    const float* colour_d = w->colour_d.Row(i);
    const float best_d = w->colour_d.RowMax(i);  // d >= 0, so 0 when no colour matches
    if (best_d == 0.0f || m.count == 0) continue;  // nothing matches this leaf: it adds nothing
    const double clamp = options.colour_clamp ? double(best_d) * e_ii : e_ii;
    for (size_t j = 0; j < n; ++j) w->d[j] = colour_d[m.colour[j]];
    const float sum = PairTerms(g.x, g.y, g.sigma * g.sigma, m, w->d.data(), w->e.data(),
                                w->inv_s.data(), w->ex.data(), w->ey.data());
    if (!(double(sum) < clamp)) {  // clamped: D_i E_ii, and no gradient from this leaf
      w->e_sim += clamp;
      continue;
    }
    w->e_sim += sum;
    AddPairGradients(g.sigma * g.sigma, m, w->e.data(), w->inv_s.data(), w->ex.data(), w->ey.data(), w->gx.data(),
                     w->gy.data(), w->gs.data());
  }
  if (options.background_weight == 0 || m.count == 0) return;
  w->background_d.assign(n, static_cast<float>(-options.background_weight));
  for (const ImageGaussian& g : image->background) {
    const float si2 = g.sigma * g.sigma;
    w->e_sim += PairTerms(g.x, g.y, si2, m, w->background_d.data(), w->e.data(), w->inv_s.data(), w->ex.data(),
                          w->ey.data());
    AddPairGradients(si2, m, w->e.data(), w->inv_s.data(), w->ex.data(), w->ey.data(), w->gx.data(), w->gy.data(),
                     w->gs.data());
  }
}

class PerLeafSimilarityEvaluator final : public SimilarityEvaluator {
 public:
  explicit PerLeafSimilarityEvaluator(const SimilarityOptions& options) : options_(options) {
    if (!(options.colour_radius > 0)) throw Error("SoG similarity: colour_radius must be > 0");
  }

  void Evaluate(const std::vector<CameraSoG>& cameras, SimilarityResult* out) override {
    work_.resize(cameras.size());
    sog_internal::ForEachCamera(cameras, kPairsPerThread, [&](size_t c) {
      CameraWork& w = work_[c];
      w.colours.clear();
      AddDistinctColours(cameras[c].model, &w.colours);
      FillModel(cameras[c].model, w.colours, &w.model);
      EvaluateCamera(cameras[c].image, options_, &w);
    });

    out->e_sim = out->e_self = 0;
    out->gradient.resize(cameras.size());
    for (size_t c = 0; c < cameras.size(); ++c) {
      const CameraWork& w = work_[c];
      out->e_sim += w.e_sim;
      out->e_self += w.e_self;
      std::vector<Gradient2D>& g = out->gradient[c];
      g.assign(cameras[c].model.size(), Gradient2D{});
      if (w.gx.empty()) continue;
      for (size_t j = 0; j < g.size(); ++j) g[j] = {w.gx[j], w.gy[j], w.gs[j]};
    }
  }

  Backend backend() const override { return Backend::kCpu; }

 private:
  SimilarityOptions options_;
  std::vector<CameraWork> work_;
};

}  // namespace

std::unique_ptr<SimilarityEvaluator> MakePerLeafSimilarityEvaluator(const SimilarityOptions& options) {
  return std::make_unique<PerLeafSimilarityEvaluator>(options);
}

}  // namespace handtrack
