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
#include <numbers>

#include "generative/camera_threads.h"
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

// The geometry of one pair: S = σi² + σj², μi - μj and D².
struct PairGeometry {
  double si2 = 0, sj2 = 0, s = 0, ex = 0, ey = 0, d2 = 0;
};

// False when exp(-D²/S) is 0 in double: such a pair changes no result.
bool Within(const ImageGaussian& g, const ProjectedModelGaussian& mg, PairGeometry* p) {
  p->si2 = double(g.sigma) * g.sigma;
  p->sj2 = mg.sigma * mg.sigma;
  p->s = p->si2 + p->sj2;
  p->ex = g.x - mg.x;
  p->ey = g.y - mg.y;
  p->d2 = p->ex * p->ex + p->ey * p->ey;
  return p->d2 / p->s <= kExpUnderflow;
}

// factor · w_j G_ij (Eq. 4 with d = factor) and its derivatives for model Gaussian j.
PairTerm Term(const PairGeometry& p, const ProjectedModelGaussian& mg, size_t j, double factor) {
  const double e = factor * mg.weight * 2.0 * std::numbers::pi * p.si2 * p.sj2 / p.s * std::exp(-p.d2 / p.s);
  const double sigma_factor = 2.0 / mg.sigma - 2.0 * mg.sigma / p.s + 2.0 * mg.sigma * p.d2 / (p.s * p.s);
  return {j, e, e * 2.0 * p.ex / p.s, e * 2.0 * p.ey / p.s, e * sigma_factor};
}

void AddGradient(const PairTerm& t, std::vector<Gradient2D>* gradient) {
  (*gradient)[t.j].dx += t.dx;
  (*gradient)[t.j].dy += t.dy;
  (*gradient)[t.j].dsigma += t.dsigma;
}

// -w_b Σ_b Σ_j w_j G_bj over the camera's background leaves, and its gradient.
void AddBackgroundTerm(const CameraSoG& camera, double background_weight, CameraResult* r) {
  PairGeometry p;
  for (const ImageGaussian& g : camera.image->background) {
    for (size_t j = 0; j < camera.model.size(); ++j) {
      const ProjectedModelGaussian& mg = camera.model[j];
      if (!mg.Contributes() || !Within(g, mg, &p)) continue;
      const PairTerm t = Term(p, mg, j, -background_weight);
      r->e_sim += t.energy;
      AddGradient(t, &r->gradient);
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
  PairGeometry p;
  for (const ImageGaussian& g : camera.image->gaussians) {
    const double e_ii = std::numbers::pi * (double(g.sigma) * g.sigma);
    r.e_self += e_ii;
    const double clamp = ClampColourFactor(g, camera.model, options) * e_ii;
    terms.clear();
    double sum = 0;
    for (size_t j = 0; j < m; ++j) {
      const ProjectedModelGaussian& mg = camera.model[j];
      if (!mg.Contributes() || !Within(g, mg, &p)) continue;  // the cheap geometric test first
      const double d = ColourSimilarity(g.h, g.s, g.v, mg.h, mg.s, mg.v, options);
      if (d == 0) continue;
      terms.push_back(Term(p, mg, j, d));
      sum += terms.back().energy;
    }
    if (sum < clamp) {  // not clamped: the pairs' derivatives flow to their model Gaussians
      r.e_sim += sum;
      for (const PairTerm& t : terms) AddGradient(t, &r.gradient);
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

  void Evaluate(const std::vector<CameraSoG>& cameras, SimilarityResult* out) override {
    std::vector<CameraResult> per_camera(cameras.size());
    sog_internal::ForEachCamera(cameras, kPairsPerThread,
                                [&](size_t c) { per_camera[c] = EvaluateCamera(cameras[c], options_); });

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
