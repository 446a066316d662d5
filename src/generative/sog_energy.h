#pragma once

#include <memory>
#include <vector>

#include "generative/image_sog.h"
#include "gpu/backend.h"
#include "gpu/sequence.h"

namespace handtrack {

namespace gpu {
class Context;
}

// A model Gaussian after projection into one camera by Ψ (rig/camera.h: ProjectGaussian), with
// its colour (HSV, as hsv_image.h) and weight w_j.
struct ProjectedModelGaussian {
  double x = 0, y = 0, sigma = 0;  // pixels
  double h = 0, s = 0, v = 0;
  double weight = 1;
  bool visible = true;             // false: behind the camera; contributes nothing

  // Whether it adds anything to E_sim: visible, with a size and a weight.
  bool Contributes() const { return visible && sigma > 0 && weight != 0; }
};

// What one camera contributes: its image SoG and the projected model Gaussians (same count and
// order in every camera: the model's Gaussians).
struct CameraSoG {
  const ImageSoG* image = nullptr;
  std::vector<ProjectedModelGaussian> model;
};

// Options of the similarity; from config/tracker.yaml (section energy).
struct SimilarityOptions {
  // Colour similarity d(c_i, c_j) = Wendland phi_{3,1}(r) = (1 - r)^4 (4 r + 1) for r < 1, else 0,
  // with r = |c_i - c_j|_hsv / colour_radius and the HSV distance
  //   |c_i - c_j|_hsv^2 = (hue_weight * circ(h_i - h_j))^2 + (s_i - s_j)^2 + (v_i - v_j)^2,
  // circ(x) the circular difference in [-0.5, 0.5].
  double colour_radius = 1.0;  // wide: the rendered skin's value channel varies with shading
                               // (0.45-1.0 of the albedo); 0.35 biased the pose toward lit skin
  double hue_weight = 2.0;
  // The clamp of Eq. 3 for image Gaussian i: false, E_ii (the paper's, after Stoll et al.); true,
  // E_ii · max_j d(c_i, c_j) over the camera's model Gaussians, the most of leaf i that any model
  // colour can explain. A leaf whose colour no model Gaussian matches well (one on the silhouette,
  // part skin and part background) then saturates with the coverage a leaf of skin colour needs.
  // Under the paper's clamp such leaves stay unsaturated and pull the model to cover them more:
  // toward the cameras (a nearer hand projects larger) and along the forearm, several mm even
  // from the true pose on the synthetic sequences. The clamp depends on colours only, never on Θ.
  bool colour_clamp = true;
  // Weight w_b of the background term: E_sim becomes Σ_i min(Σ_j w_j E_ij, D_i E_ii) - w_b E_bg,
  // E_bg = Σ_b Σ_j w_j G_bj over the image's background leaves b (ImageSoG::background), G_bj the
  // overlap of Eq. 4 without its colour term. The paper has no such term (0 restores it): there a
  // model Gaussian over the static background costs nothing, because the background's leaves are
  // dropped, so model parts that the image cannot place (fingers curled over the palm, whose
  // leaves the palm's Gaussians already saturate) drift off the hand freely. Heavier weights
  // lose the fingers after a fist (the weight and its gains: docs/decisions.md, "A background
  // term").
  double background_weight = 0.25;
  // The CPU backend's evaluator: false, the vectorised single-precision path (the shader's
  // arithmetic: within 1e-4 of the reference, equal to the shader on lavapipe, several times
  // faster); true, the double-precision reference (finite-difference checks, and whoever wants
  // the exact sums).
  bool double_precision = false;
  // Without double_precision: true, the tracker's CPU path above; false, the per-leaf float path
  // (sog_energy_per_leaf.cc, the CPU path before it took the shader's arithmetic), which the
  // hand-model fit keeps: which basin a fit ends in depends on the rounding of its energy
  // (hand_model_fit.cc, FitTrackerConfig).
  bool shader_arithmetic = true;
};

// Per camera, per model Gaussian: dE_sim/d(x, y, sigma) of its projected 2D Gaussian.
struct Gradient2D {
  double dx = 0, dy = 0, dsigma = 0;
};

struct SimilarityResult {
  // E_sim = Σ_cameras [Σ_i min(Σ_j w_j E_ij, D_i E_ii) - w_b Σ_b Σ_j w_j G_bj]  (Sridhar et al.
  // 2013, Eq. 3; Stoll et al. 2011) with E_ij = d(c_i, c_j) G_ij,
  // G_ij = 2π σi²σj²/(σi²+σj²) exp(-|μi-μj|²/(σi²+σj²))  (Eq. 4), E_ii = π σi² (an image
  // Gaussian's overlap with itself), D_i = max_j d(c_i, c_j) with SimilarityOptions::colour_clamp,
  // else 1 (the paper), and b the background leaves, weighted by w_b =
  // SimilarityOptions::background_weight (0: the paper).
  double e_sim = 0;
  // Σ_cameras Σ_i E_ii over the image Gaussians (not the background leaves): the normaliser
  // (Stoll et al.): e_sim / e_self is at most 1 and comparable across frames and cameras.
  double e_self = 0;
  std::vector<std::vector<Gradient2D>> gradient;  // [camera][model gaussian], of e_sim (unnormalised)
};

// Evaluates E_sim and its gradient with respect to every projected model Gaussian. The CPU
// reference computes in double; the Vulkan shader with deterministic (fixed-order) reductions.
class SimilarityEvaluator {
 public:
  virtual ~SimilarityEvaluator() = default;
  virtual void Evaluate(const std::vector<CameraSoG>& cameras, SimilarityResult* out) = 0;
  virtual Backend backend() const = 0;
  // GPU time of each dispatch of the last Evaluate (Vulkan; empty for the CPU reference or where
  // the device has no timestamps).
  virtual std::vector<gpu::KernelTiming> LastTimings() const { return {}; }
};

// The double-precision reference (sog_energy_cpu.cc): what every other path is tested against.
std::unique_ptr<SimilarityEvaluator> MakeCpuSimilarityEvaluator(const SimilarityOptions& options);
// The tracker's CPU path (sog_energy_simd.cc): single precision, vectorised, the shader's float
// operations in the shader's order: within 1e-4 of the reference, and the Vulkan evaluator's bits
// wherever the device's shader arithmetic is IEEE (lavapipe).
std::unique_ptr<SimilarityEvaluator> MakeSimdSimilarityEvaluator(const SimilarityOptions& options);
// The per-leaf float path (sog_energy_per_leaf.cc): within 1e-4 of the reference, rounded its own
// way. SimilarityOptions::shader_arithmetic says who uses it.
std::unique_ptr<SimilarityEvaluator> MakePerLeafSimilarityEvaluator(const SimilarityOptions& options);
std::unique_ptr<SimilarityEvaluator> MakeVulkanSimilarityEvaluator(gpu::Context& context,
                                                                   const SimilarityOptions& options);

// d(c_i, c_j) above, shared by the quadtree's background test and the energy.
double ColourSimilarity(double h1, double s1, double v1, double h2, double s2, double v2,
                        const SimilarityOptions& options);
// D_i of SimilarityResult for one image Gaussian and the camera's model Gaussians: 1 without
// options.colour_clamp; else the best colour similarity among them (0 when there are none).
double ClampColourFactor(const ImageGaussian& g, const std::vector<ProjectedModelGaussian>& model,
                         const SimilarityOptions& options);
double HsvDistance(double h1, double s1, double v1, double h2, double s2, double v2,
                   double hue_weight);

}  // namespace handtrack
