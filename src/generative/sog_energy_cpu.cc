// The CPU reference of the SoG similarity E_sim and its gradient (Sridhar et al., ICCV 2013,
// Eq. 3-4; Stoll et al., ICCV 2011), in double precision. The Vulkan shader
// (shaders/sog_similarity.comp) is tested against it.
//
// Per camera and image Gaussian i:
//   E_ij = d(c_i, c_j) 2π σi²σj²/S exp(-D²/S),  S = σi² + σj²,  D² = |μi - μj|²      (Eq. 4)
//   contribution_i = min(Σ_j w_j E_ij, D_i E_ii),  E_ii = π σi²                      (Eq. 3)
// with D_i = max_j d(c_i, c_j) under SimilarityOptions::colour_clamp, else 1 (sog_energy.h).
// When Σ_j w_j E_ij < D_i E_ii the derivatives of w_j E_ij flow to model Gaussian j:
//   dE_ij/dμj = E_ij 2(μi - μj)/S
//   dE_ij/dσj = E_ij (2/σj - 2σj/S + 2σj D²/S²)
// otherwise (clamped, equality included) image Gaussian i passes no gradient at all. The colour
// term d does not depend on geometry. A background leaf b adds -w_b w_j G_bj (E_bj with d = 1,
// never clamped) and its derivatives. Invisible model Gaussians, and those with σ <= 0 or w = 0,
// contribute nothing and get a zero gradient. A camera without an image SoG (image == nullptr)
// counts as one without image Gaussians.
#include <cmath>
#include <future>
#include <numbers>

#include "generative/sog_energy.h"
#include "handtrack/error.h"

namespace handtrack {
namespace {

// exp(-x) is exactly 0 in double beyond this: skipping such pairs changes no
// result.
constexpr double kExpUnderflow = 746.0;
// Below this many Gaussian pairs a second thread costs more than it saves.
constexpr size_t kPairsPerThread = 40000;

struct CameraResult {
  double e_sim = 0, e_self = 0;
  std::vector<Gradient2D> gradient;
};

// What one pair contributes when image Gaussian i is not clamped: w_j E_ij and
// its derivatives.
struct PairTerm {
  size_t j = 0;
  double energy = 0;  // w_j E_ij
  double dx = 0, dy = 0, dsigma = 0;
};

bool Contributes(const ProjectedModelGaussian& m) {
  return m.visible && m.sigma > 0 && m.weight != 0;
}

// -w_b Σ_b Σ_j w_j G_bj over the camera's background leaves, and its gradient.
void AddBackgroundTerm(const CameraSoG& camera, double background_weight, CameraResult* r) {
  for (const ImageGaussian& g : camera.image->background) {
    const double si2 = double(g.sigma) * g.sigma;
    for (size_t j = 0; j < camera.model.size(); ++j) {
      const ProjectedModelGaussian& mg = camera.model[j];
      if (!Contributes(mg)) continue;
      const double sj2 = mg.sigma * mg.sigma;
      const double s = si2 + sj2;
      const double ex = g.x - mg.x, ey = g.y - mg.y;
      const double d2 = ex * ex + ey * ey;
      if (d2 / s > kExpUnderflow) continue;
      const double e = -background_weight * mg.weight * 2.0 * std::numbers::pi * si2 * sj2 / s * std::exp(-d2 / s);
      r->e_sim += e;
      r->gradient[j].dx += e * 2.0 * ex / s;
      r->gradient[j].dy += e * 2.0 * ey / s;
      r->gradient[j].dsigma += e * (2.0 / mg.sigma - 2.0 * mg.sigma / s + 2.0 * mg.sigma * d2 / (s * s));
    }
  }
}

// Eq. 3 for one camera, with the gradient of every model Gaussian.
CameraResult EvaluateCamera(const CameraSoG& camera, const SimilarityOptions& options) {
  CameraResult r;
  const size_t m = camera.model.size();
  r.gradient.assign(m, Gradient2D{});
  if (camera.image == nullptr) return r;
  std::vector<PairTerm> terms;
  terms.reserve(m);
  for (const ImageGaussian& g : camera.image->gaussians) {
    const double si2 = double(g.sigma) * g.sigma;
    const double e_ii = std::numbers::pi * si2;
    r.e_self += e_ii;
    const double clamp = ClampColourFactor(g, camera.model, options) * e_ii;
    terms.clear();
    double sum = 0;
    for (size_t j = 0; j < m; ++j) {
      const ProjectedModelGaussian& mg = camera.model[j];
      if (!Contributes(mg)) continue;
      const double sj2 = mg.sigma * mg.sigma;
      const double s = si2 + sj2;
      const double ex = g.x - mg.x, ey = g.y - mg.y;  // μi - μj
      const double d2 = ex * ex + ey * ey;
      if (d2 / s > kExpUnderflow) continue;  // cheap geometric test before the colour one
      const double d = ColourSimilarity(g.h, g.s, g.v, mg.h, mg.s, mg.v, options);
      if (d == 0) continue;
      const double e = mg.weight * d * 2.0 * std::numbers::pi * si2 * sj2 / s * std::exp(-d2 / s);
      sum += e;
      const double sigma_factor =
          2.0 / mg.sigma - 2.0 * mg.sigma / s + 2.0 * mg.sigma * d2 / (s * s);
      terms.push_back({j, e, e * 2.0 * ex / s, e * 2.0 * ey / s, e * sigma_factor});
    }
    if (sum < clamp) {  // not clamped: the pairs' derivatives flow to their model
                        // Gaussians
      r.e_sim += sum;
      for (const PairTerm& t : terms) {
        r.gradient[t.j].dx += t.dx;
        r.gradient[t.j].dy += t.dy;
        r.gradient[t.j].dsigma += t.dsigma;
      }
    } else {
      r.e_sim += clamp;
    }
  }
  if (options.background_weight != 0) AddBackgroundTerm(camera, options.background_weight, &r);
  return r;
}

class CpuSimilarityEvaluator final : public SimilarityEvaluator {
 public:
  explicit CpuSimilarityEvaluator(const SimilarityOptions& options) : options_(options) {
    if (!(options.colour_radius > 0)) throw Error("SoG similarity: colour_radius must be > 0");
  }

  // Cameras are independent; with enough work the second half of them runs on a
  // second thread. The per-camera results are summed in camera order either
  // way, so the result does not depend on the split.
  void Evaluate(const std::vector<CameraSoG>& cameras, SimilarityResult* out) override {
    std::vector<CameraResult> per_camera(cameras.size());
    size_t pairs = 0;
    for (const CameraSoG& c : cameras)
      pairs += c.model.size() * (c.image ? c.image->gaussians.size() + c.image->background.size() : 0);
    const size_t split = pairs >= 2 * kPairsPerThread ? cameras.size() / 2 : 0;
    auto run = [&](size_t begin, size_t end) {
      for (size_t c = begin; c < end; ++c) per_camera[c] = EvaluateCamera(cameras[c], options_);
    };
    std::future<void> second;
    if (split > 0) second = std::async(std::launch::async, run, split, cameras.size());
    run(0, split > 0 ? split : cameras.size());
    if (second.valid()) second.get();

    out->e_sim = 0;
    out->e_self = 0;
    out->gradient.resize(cameras.size());
    for (size_t c = 0; c < cameras.size(); ++c) {
      out->e_sim += per_camera[c].e_sim;
      out->e_self += per_camera[c].e_self;
      out->gradient[c] = std::move(per_camera[c].gradient);
    }
  }

  Backend backend() const override { return Backend::kCpu; }

 private:
  SimilarityOptions options_;
};

}  // namespace

std::unique_ptr<SimilarityEvaluator> MakeCpuSimilarityEvaluator(const SimilarityOptions& options) {
  return std::make_unique<CpuSimilarityEvaluator>(options);
}

}  // namespace handtrack
