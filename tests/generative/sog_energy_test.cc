// The SoG similarity E_sim and its gradient (Sridhar et al. 2013, Eq. 3-4): hand-computed cases,
// the CPU reference against finite differences of an independent naive double implementation,
// and the Vulkan shader against the CPU reference over many random scenes.
//
// Relative errors used here:
//   energy:   |E_test - E_ref| / max(|E_ref|, 1e-12)
//   gradient: per camera, per model Gaussian and component,
//             |g_test - g_ref| / max(|g_ref|, 1e-3 * max over the camera's components of |g_ref|,
//                                    1e-8 * E_self of the camera / 1 pixel)
//             A component that nearly cancels is measured against the camera's scale, and a camera
//             whose whole gradient is below 1e-8 E_self per pixel (e.g. its only model Gaussian
//             touches image Gaussians only far out in the tails, where float exp arguments carry
//             a relative error of x * 1e-7) against that: no optimiser step could see it.
// Scenes are moved away from the clamp min(Σ_j w_j E_ij, E_ii) first (MoveAwayFromClamp): at the
// clamp the gradient jumps, and float and double may fall on different sides.
#include "generative/sog_energy.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numbers>
#include <random>

#include "gpu/vulkan_test_env.h"

namespace handtrack {
namespace {

constexpr double kPi = std::numbers::pi;

// A narrow colour support, so that the colour cutoff (d = 0) is exercised; the comparisons also
// run with the configured defaults.
SimilarityOptions NarrowColours() {
  SimilarityOptions o;
  o.colour_radius = 0.35;
  o.hue_weight = 2.0;
  return o;
}

// Image SoGs and the cameras that point at them (the pointers stay valid:
// `images` never grows after the cameras are made).
struct Scene {
  std::vector<ImageSoG> images;
  std::vector<CameraSoG> cameras;
};

struct Colour {
  double h, s, v;
};

// Colours drawn near a few palette colours, so that many pairs have a colour
// similarity > 0.
Colour NearPalette(std::mt19937& rng, const std::vector<Colour>& palette) {
  std::uniform_int_distribution<size_t> pick(0, palette.size() - 1);
  std::normal_distribution<double> noise(0.0, 0.05);
  const Colour p = palette[pick(rng)];
  auto clamp01 = [](double x) { return std::clamp(x, 0.0, 1.0); };
  double h = p.h + noise(rng);
  h -= std::floor(h);
  return {h, clamp01(p.s + noise(rng)), clamp01(p.v + noise(rng))};
}

// With `background_per_camera` > 0, that many background leaves (ImageSoG::background) per
// camera right of x = 200 and the image Gaussians left of it: as a quadtree's, the two kinds never
// cover the same pixels, and the model Gaussians near x = 200 sit on the silhouette.
Scene RandomScene(std::mt19937& rng, int cameras, int images_per_camera, int models, int background_per_camera = 0) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<Colour> palette;
  for (int k = 0; k < 4; ++k) palette.push_back({u(rng), 0.3 + 0.6 * u(rng), 0.3 + 0.6 * u(rng)});
  Scene scene;
  scene.images.resize(cameras);
  for (int c = 0; c < cameras; ++c) {
    ImageSoG& image = scene.images[c];
    image.width = 320;
    image.height = 240;
    // Cameras differ in their counts (some by a block or more), but never go
    // below 0.
    const int n = images_per_camera == 0 ? 0 : std::max(0, images_per_camera + (c % 3) * 37 - 37);
    for (int i = 0; i < n; ++i) {
      const Colour col = NearPalette(rng, palette);
      const double x = background_per_camera > 0 ? 40 + 160 * u(rng) : 40 + 240 * u(rng);
      image.gaussians.push_back(ImageGaussian{float(x), float(30 + 180 * u(rng)),
                                              float(1 + 7 * u(rng)), float(col.h), float(col.s),
                                              float(col.v)});
    }
    for (int b = 0; b < background_per_camera; ++b) {
      image.background.push_back(ImageGaussian{float(200 + 100 * u(rng)), float(30 + 180 * u(rng)),
                                               float(1 + 7 * u(rng)), 0, 0, 0});
    }
  }
  for (int c = 0; c < cameras; ++c) {
    CameraSoG camera;
    camera.image = &scene.images[c];
    for (int j = 0; j < models; ++j) {
      const Colour col = NearPalette(rng, palette);
      camera.model.push_back(ProjectedModelGaussian{60 + 200 * u(rng), 50 + 140 * u(rng),
                                                    3 + 12 * u(rng), col.h, col.s, col.v,
                                                    0.5 + u(rng), u(rng) > 0.1});
    }
    scene.cameras.push_back(std::move(camera));
  }
  return scene;
}

// An independent, naive double evaluation of one camera's Eq. 3 (no skipping of
// any pair), with for each image Gaussian whether it is clamped and how close
// it is to the clamp, relative. The clamp is D_i E_ii, D_i the best colour similarity of the
// camera's model Gaussians under options.colour_clamp, else 1. Background leaves add
// -w_b Σ_j w_j G_bj, never clamped.
struct NaiveCamera {
  double e_sim = 0;
  std::vector<bool> clamped;
  double min_margin = INFINITY;
};

NaiveCamera NaiveCameraEnergy(const CameraSoG& camera, const SimilarityOptions& options) {
  NaiveCamera r;
  for (const ImageGaussian& g : camera.image->gaussians) {
    const double si2 = double(g.sigma) * g.sigma;
    double best_d = 0;
    for (const ProjectedModelGaussian& m : camera.model) {
      best_d = std::max(best_d, ColourSimilarity(g.h, g.s, g.v, m.h, m.s, m.v, options));
    }
    const double e_ii = kPi * si2 * (options.colour_clamp ? best_d : 1.0);
    double sum = 0;
    for (const ProjectedModelGaussian& m : camera.model) {
      if (!m.visible) continue;
      const double s = si2 + m.sigma * m.sigma;
      const double d2 = (g.x - m.x) * (g.x - m.x) + (g.y - m.y) * (g.y - m.y);
      const double d = ColourSimilarity(g.h, g.s, g.v, m.h, m.s, m.v, options);
      sum += m.weight * d * 2 * kPi * si2 * m.sigma * m.sigma / s * std::exp(-d2 / s);
    }
    r.e_sim += std::min(sum, e_ii);
    r.clamped.push_back(!(sum < e_ii));
    if (e_ii > 0) r.min_margin = std::min(r.min_margin, std::fabs(sum - e_ii) / e_ii);
  }
  for (const ImageGaussian& b : camera.image->background) {
    const double si2 = double(b.sigma) * b.sigma;
    for (const ProjectedModelGaussian& m : camera.model) {
      if (!m.visible) continue;
      const double s = si2 + m.sigma * m.sigma;
      const double d2 = (b.x - m.x) * (b.x - m.x) + (b.y - m.y) * (b.y - m.y);
      r.e_sim -= options.background_weight * m.weight * 2 * kPi * si2 * m.sigma * m.sigma / s * std::exp(-d2 / s);
    }
  }
  return r;
}

// Grows the image Gaussians that sit within `margin` (relative) of their clamp
// until none does, so that float rounding or a finite-difference step cannot
// move one across it.
void MoveAwayFromClamp(Scene* scene, const SimilarityOptions& options, double margin) {
  for (CameraSoG& camera : scene->cameras) {
    ImageSoG& image = scene->images[&camera - scene->cameras.data()];
    for (int round = 0; round < 50 && NaiveCameraEnergy(camera, options).min_margin < margin;
         ++round) {
      for (ImageGaussian& g : image.gaussians) {
        CameraSoG one{nullptr, camera.model};
        ImageSoG single;
        single.gaussians = {g};
        one.image = &single;
        if (NaiveCameraEnergy(one, options).min_margin < margin) g.sigma *= 1.05f;
      }
    }
  }
}

struct ErrorStats {
  std::vector<double> errors;
  double Max() const {
    return errors.empty() ? 0 : *std::max_element(errors.begin(), errors.end());
  }
  double Median() {
    if (errors.empty()) return 0;
    std::nth_element(errors.begin(), errors.begin() + errors.size() / 2, errors.end());
    return errors[errors.size() / 2];
  }
};

double Component(const Gradient2D& g, int k) { return k == 0 ? g.dx : (k == 1 ? g.dy : g.dsigma); }

// The gradient measure of the header comment, for every component of one
// camera.
void AddGradientErrors(const std::vector<Gradient2D>& test, const std::vector<Gradient2D>& ref,
                       double absolute_floor, ErrorStats* stats) {
  double scale = 0;
  for (const Gradient2D& g : ref) {
    for (int k = 0; k < 3; ++k) scale = std::max(scale, std::fabs(Component(g, k)));
  }
  for (size_t j = 0; j < ref.size(); ++j) {
    for (int k = 0; k < 3; ++k) {
      const double r = Component(ref[j], k), t = Component(test[j], k);
      const double floor = std::max({1e-3 * scale, absolute_floor, 1e-300});
      stats->errors.push_back(std::fabs(t - r) / std::max(std::fabs(r), floor));
    }
  }
}

double SelfEnergy(const ImageSoG& image) {
  double e = 0;
  for (const ImageGaussian& g : image.gaussians) e += kPi * double(g.sigma) * g.sigma;
  return e;
}

double RelativeEnergyError(double test, double ref) {
  return std::fabs(test - ref) / std::max(std::fabs(ref), 1e-12);
}

// One image Gaussian and one model Gaussian with equal means and sigmas: E_ij =
// d π σ².
struct PairCase {
  ImageSoG image;
  std::vector<CameraSoG> cameras;
};

PairCase EqualMeansAndSigmas(double sigma, double weight, double model_hue) {
  PairCase p;
  p.image.gaussians = {ImageGaussian{100, 80, float(sigma), 0.2f, 0.6f, 0.7f}};
  p.cameras.resize(1);
  p.cameras[0].image = &p.image;
  p.cameras[0].model = {ProjectedModelGaussian{100, 80, sigma, model_hue, 0.6, 0.7, weight, true}};
  return p;
}

TEST(CpuSimilarity, EqualMeansAndSigmasByHand) {
  const SimilarityOptions options = NarrowColours();
  auto cpu = MakeCpuSimilarityEvaluator(options);
  const double sigma = 3.0;
  for (const double hue : {0.2, 0.23}) {  // d = 1, and d < 1
    PairCase p = EqualMeansAndSigmas(sigma, 0.5, hue);
    const double d = ColourSimilarity(0.2f, 0.6f, 0.7f, hue, 0.6, 0.7, options);
    SimilarityResult r;
    cpu->Evaluate(p.cameras, &r);
    const double e = 0.5 * d * kPi * sigma * sigma;  // w d π σ² < E_ii = π σ²: not clamped
    EXPECT_NEAR(r.e_sim, e, 1e-12);
    EXPECT_NEAR(r.e_self, kPi * sigma * sigma, 1e-12);
    ASSERT_EQ(r.gradient.size(), 1u);
    ASSERT_EQ(r.gradient[0].size(), 1u);
    EXPECT_EQ(r.gradient[0][0].dx, 0.0);
    EXPECT_EQ(r.gradient[0][0].dy, 0.0);
    // dE/dσj = E (2/σ - 2σ/(2σ²) + 0) = E / σ.
    EXPECT_NEAR(r.gradient[0][0].dsigma, e / sigma, 1e-12);
  }
}

TEST(CpuSimilarity, TwoIdenticalModelGaussiansAreClamped) {
  PairCase p = EqualMeansAndSigmas(2.5, 1.0, 0.2);
  p.cameras[0].model.push_back(p.cameras[0].model[0]);  // Σ_j w_j E_ij = 2 π σ² > E_ii
  SimilarityResult r;
  MakeCpuSimilarityEvaluator({})->Evaluate(p.cameras, &r);
  EXPECT_NEAR(r.e_sim, kPi * 2.5 * 2.5, 1e-12);
  for (const Gradient2D& g : r.gradient[0]) {
    EXPECT_EQ(g.dx, 0.0);
    EXPECT_EQ(g.dy, 0.0);
    EXPECT_EQ(g.dsigma, 0.0);
  }
}

TEST(CpuSimilarity, VeryDifferentColourContributesNothing) {
  const SimilarityOptions options = NarrowColours();
  PairCase p = EqualMeansAndSigmas(3.0, 1.0, 0.7);  // half a turn of hue away
  p.cameras[0].model[0].s = 0.0;                    // and grey
  ASSERT_EQ(ColourSimilarity(0.2f, 0.6f, 0.7f, 0.7, 0.0, 0.7, options), 0.0);
  SimilarityResult r;
  auto cpu = MakeCpuSimilarityEvaluator(options);
  cpu->Evaluate(p.cameras, &r);
  EXPECT_EQ(r.e_sim, 0.0);
  EXPECT_EQ(r.gradient[0][0].dsigma, 0.0);

  // Added to a random scene, such a Gaussian changes nothing and gets a zero
  // gradient.
  std::mt19937 rng(11);
  Scene scene = RandomScene(rng, 2, 300, 10);
  SimilarityResult before, after;
  cpu->Evaluate(scene.cameras, &before);
  for (CameraSoG& c : scene.cameras) {
    ProjectedModelGaussian far = c.model[0];
    far.h = far.h + 0.5 - std::floor(far.h + 0.5);  // half a turn of hue: HSV distance ~1
    far.s = far.s > 0.5 ? 0.0 : 1.0;                // and the other end of saturation
    c.model.push_back(far);
  }
  cpu->Evaluate(scene.cameras, &after);
  EXPECT_EQ(after.e_sim, before.e_sim);
  for (size_t c = 0; c < scene.cameras.size(); ++c) {
    const Gradient2D& g = after.gradient[c].back();
    EXPECT_EQ(g.dx, 0.0);
    EXPECT_EQ(g.dy, 0.0);
    EXPECT_EQ(g.dsigma, 0.0);
  }
}

TEST(CpuSimilarity, EmptyCamerasAndInvisibleGaussians) {
  auto cpu = MakeCpuSimilarityEvaluator({});
  SimilarityResult r;
  cpu->Evaluate({}, &r);
  EXPECT_EQ(r.e_sim, 0.0);
  EXPECT_TRUE(r.gradient.empty());

  std::mt19937 rng(5);
  Scene scene = RandomScene(rng, 3, 200, 8);
  scene.images[1].gaussians.clear();  // a camera without image Gaussians
  scene.cameras[2].model.clear();     // and one without model Gaussians
  scene.cameras[0].model[3].visible = false;
  scene.cameras[0].model[3].x = NAN;  // an invisible Gaussian's projection is not even looked at
  cpu->Evaluate(scene.cameras, &r);
  ASSERT_EQ(r.gradient.size(), 3u);
  EXPECT_EQ(r.gradient[1].size(), 8u);
  EXPECT_TRUE(r.gradient[2].empty());
  EXPECT_EQ(r.gradient[0][3].dx, 0.0);
  EXPECT_EQ(r.gradient[0][3].dsigma, 0.0);
  for (const Gradient2D& g : r.gradient[1]) EXPECT_EQ(g.dx, 0.0);
  // Only camera 0 contributes; its energy equals the naive one without the
  // invisible Gaussian.
  CameraSoG without = scene.cameras[0];
  without.model.erase(without.model.begin() + 3);
  EXPECT_NEAR(r.e_sim, NaiveCameraEnergy(without, {}).e_sim, 1e-9 * r.e_sim);
  EXPECT_GT(r.e_sim, 0.0);
}

// One background leaf on one model Gaussian, equal means and sigmas: G = π σ², so E_sim =
// -w_b w π σ² and dE/dσj = E / σ, as for an image Gaussian; E_self counts no background leaf.
// With w_b = 0 the leaf changes nothing (the paper's energy).
void ExpectBackgroundByHand(SimilarityEvaluator* eval, double tolerance) {
  PairCase p = EqualMeansAndSigmas(3.0, 0.5, 0.2);
  p.image.background = p.image.gaussians;
  p.image.gaussians.clear();
  SimilarityResult r;
  eval->Evaluate(p.cameras, &r);
  const double e = -SimilarityOptions().background_weight * 0.5 * kPi * 9.0;
  EXPECT_NEAR(r.e_sim, e, tolerance * std::fabs(e));
  EXPECT_EQ(r.e_self, 0.0);
  EXPECT_NEAR(r.gradient[0][0].dsigma, e / 3.0, tolerance * std::fabs(e));
  EXPECT_NEAR(r.gradient[0][0].dx, 0.0, 1e-12);
  // Moved 2 px right of the leaf, the model Gaussian is pushed further right (dE/dx > 0).
  p.cameras[0].model[0].x += 2;
  eval->Evaluate(p.cameras, &r);
  EXPECT_GT(r.gradient[0][0].dx, 0.0);
  EXPECT_LT(r.e_sim, 0.0);
}

TEST(CpuSimilarity, BackgroundLeafByHand) {
  ASSERT_GT(SimilarityOptions().background_weight, 0.0);
  ExpectBackgroundByHand(MakeCpuSimilarityEvaluator({}).get(), 1e-12);
  ExpectBackgroundByHand(MakeSimdSimilarityEvaluator({}).get(), 1e-5);
  SimilarityOptions paper;
  paper.background_weight = 0;
  std::mt19937 rng(3);
  Scene with = RandomScene(rng, 2, 300, 12, 100);
  SimilarityResult a, b;
  MakeCpuSimilarityEvaluator(paper)->Evaluate(with.cameras, &a);
  for (ImageSoG& image : with.images) image.background.clear();
  MakeCpuSimilarityEvaluator(paper)->Evaluate(with.cameras, &b);
  EXPECT_EQ(a.e_sim, b.e_sim);
  EXPECT_EQ(a.gradient[1][5].dx, b.gradient[1][5].dx);
}

// NarrowColours() with the paper's clamp E_ii instead of the colour clamp.
SimilarityOptions PaperClamp(SimilarityOptions o = NarrowColours()) {
  o.colour_clamp = false;
  return o;
}

class CpuSimilarityClamps : public ::testing::TestWithParam<bool> {};

TEST_P(CpuSimilarityClamps, GradientMatchesFiniteDifferences) {
  SimilarityOptions options = NarrowColours();
  options.colour_clamp = GetParam();
  auto cpu = MakeCpuSimilarityEvaluator(options);
  std::mt19937 rng(2013);
  ErrorStats fd, energy;
  int skipped = 0;
  constexpr double kStep = 1e-4;  // pixels, for x, y and sigma alike
  for (int s = 0; s < 12; ++s) {
    Scene scene = RandomScene(rng, 1 + s % 3, 150 + 20 * s, 12, 10 * (s % 4));
    MoveAwayFromClamp(&scene, options, 1e-3);
    SimilarityResult r;
    cpu->Evaluate(scene.cameras, &r);
    double naive_total = 0;
    for (size_t c = 0; c < scene.cameras.size(); ++c) {
      CameraSoG& camera = scene.cameras[c];
      const NaiveCamera base = NaiveCameraEnergy(camera, options);
      naive_total += base.e_sim;
      std::vector<Gradient2D> numeric(camera.model.size());
      for (size_t j = 0; j < camera.model.size(); ++j) {
        for (double* value : {&camera.model[j].x, &camera.model[j].y, &camera.model[j].sigma}) {
          const double saved = *value;
          *value = saved + kStep;
          const NaiveCamera plus = NaiveCameraEnergy(camera, options);
          *value = saved - kStep;
          const NaiveCamera minus = NaiveCameraEnergy(camera, options);
          *value = saved;
          if (plus.clamped != base.clamped || minus.clamped != base.clamped) ++skipped;
          const double derivative = (plus.e_sim - minus.e_sim) / (2 * kStep);
          if (value == &camera.model[j].x) numeric[j].dx = derivative;
          if (value == &camera.model[j].y) numeric[j].dy = derivative;
          if (value == &camera.model[j].sigma) numeric[j].dsigma = derivative;
        }
      }
      AddGradientErrors(r.gradient[c], numeric, 0.0, &fd);
    }
    energy.errors.push_back(RelativeEnergyError(r.e_sim, naive_total));
  }
  std::cout << "CPU vs finite differences: " << fd.errors.size() << " components, median "
            << fd.Median() << ", max " << fd.Max() << "; energy vs naive max " << energy.Max()
            << "; clamp crossings " << skipped << "\n";
  EXPECT_EQ(skipped, 0);
  EXPECT_LE(fd.Median(), 1e-6);
  EXPECT_LE(fd.Max(), 1e-4);
  EXPECT_LE(energy.Max(), 1e-12);
}
INSTANTIATE_TEST_SUITE_P(ColourAndPaper, CpuSimilarityClamps, ::testing::Bool(),
                         [](const ::testing::TestParamInfo<bool>& info) {
                           return info.param ? "ColourClamp" : "PaperClamp";
                         });

// One image Gaussian and one model Gaussian on it whose colour matches to d < 1: the sum w d E_ii
// is clamped at d E_ii under the colour clamp (no gradient), and only at E_ii under the paper's.
TEST(CpuSimilarity, ColourClampIsTheBestColourSimilarityTimesEii) {
  const double sigma = 3.0, weight = 1.5;
  PairCase p = EqualMeansAndSigmas(sigma, weight, 0.26);
  const double d = ColourSimilarity(0.2f, 0.6f, 0.7f, 0.26, 0.6, 0.7, NarrowColours());
  ASSERT_GT(d, 0.0);
  ASSERT_LT(weight * d, 1.0);  // below E_ii: the paper's clamp does not bind
  SimilarityResult colour, paper;
  MakeCpuSimilarityEvaluator(NarrowColours())->Evaluate(p.cameras, &colour);
  MakeCpuSimilarityEvaluator(PaperClamp())->Evaluate(p.cameras, &paper);
  EXPECT_NEAR(colour.e_sim, d * kPi * sigma * sigma, 1e-12);
  EXPECT_EQ(colour.gradient[0][0].dsigma, 0.0);
  EXPECT_NEAR(paper.e_sim, weight * d * kPi * sigma * sigma, 1e-12);
  EXPECT_GT(paper.gradient[0][0].dsigma, 0.0);
  EXPECT_NEAR(colour.e_self, paper.e_self, 1e-12);  // the normaliser is Σ E_ii either way
  // A second model Gaussian far away whose colour matches exactly raises D_i to 1: the clamp
  // depends on the model's colours, not on where the Gaussians are.
  p.cameras[0].model.push_back(ProjectedModelGaussian{300, 200, sigma, 0.2, 0.6, 0.7, 1.0, true});
  MakeCpuSimilarityEvaluator(NarrowColours())->Evaluate(p.cameras, &colour);
  EXPECT_NEAR(colour.e_sim, weight * d * kPi * sigma * sigma, 1e-9);
  SimilarityResult simd;
  MakeSimdSimilarityEvaluator(NarrowColours())->Evaluate(p.cameras, &simd);
  EXPECT_NEAR(simd.e_sim, colour.e_sim, 1e-5 * colour.e_sim);
}

TEST(CpuSimilarity, RealisticSceneStaysBelowSelfEnergy) {
  std::mt19937 rng(7);
  Scene scene = RandomScene(rng, 5, 2000, 30);
  auto cpu = MakeCpuSimilarityEvaluator({});
  SimilarityResult r;
  cpu->Evaluate(scene.cameras, &r);
  EXPECT_GT(r.e_sim, 0.0);
  EXPECT_LE(r.e_sim, r.e_self);
}

class VulkanSimilarityTest : public testing::VulkanTest {};

// `test` (Vulkan, or the vectorised CPU path) vs the double reference, three rounds over cameras
// 1..8, image counts around one block and far beyond, 0, 1, 30 and 100 model Gaussians (10%
// invisible; 100 is more model Gaussians than the shader's workgroup has invocations, so that
// each sums the gradients of two), with one
// evaluator for all (buffers grow, commands re-record).
// The scenes of CompareOverRandomScenes, each passed to `use`; returns their count.
template <typename Use>
int ForEachRandomScene(std::mt19937& rng, const Use& use) {
  int scenes = 0;
  for (int round = 0; round < 3; ++round) {
    for (const int images : {0, 1, 63, 64, 65, 1000, 5000}) {
      for (const int models : {0, 1, 30, 100}) {
        const int cameras = 1 + scenes % 8;
        ++scenes;
        // Background leaves: none, or a third as many as image Gaussians (in every round, one
        // camera's worth beyond a block).
        Scene scene = RandomScene(rng, cameras, images, models, round == 0 ? 0 : images / 3);
        use(scene);
      }
    }
  }
  return scenes;
}

void CompareOverRandomScenes(SimilarityEvaluator* test, const SimilarityOptions& options) {
  auto cpu = MakeCpuSimilarityEvaluator(options);
  SimilarityEvaluator* gpu_eval = test;
  std::mt19937 rng(42);
  ErrorStats energy, self, gradient;
  const int scenes = ForEachRandomScene(rng, [&](Scene& scene) {
    MoveAwayFromClamp(&scene, options, 1e-4);
    SimilarityResult ref, got;
    cpu->Evaluate(scene.cameras, &ref);
    gpu_eval->Evaluate(scene.cameras, &got);
    ASSERT_EQ(got.gradient.size(), ref.gradient.size());
    if (ref.e_sim == 0) {
      EXPECT_EQ(got.e_sim, 0.0) << scene.images[0].gaussians.size() << " image, "
                                << scene.cameras[0].model.size() << " model Gaussians";
    } else {
      energy.errors.push_back(RelativeEnergyError(got.e_sim, ref.e_sim));
    }
    if (ref.e_self > 0) self.errors.push_back(RelativeEnergyError(got.e_self, ref.e_self));
    for (size_t c = 0; c < ref.gradient.size(); ++c) {
      ASSERT_EQ(got.gradient[c].size(), ref.gradient[c].size());
      AddGradientErrors(got.gradient[c], ref.gradient[c], 1e-8 * SelfEnergy(*scene.cameras[c].image), &gradient);
    }
  });
  std::cout << "colour radius " << options.colour_radius << ": "
            << (test->backend() == Backend::kVulkan ? "Vulkan" : "vectorised CPU")
            << " vs the double reference over " << scenes
            << " scenes: energy max " << energy.Max() << " median " << energy.Median()
            << "; e_self max " << self.Max() << "; gradient (" << gradient.errors.size()
            << " components) max " << gradient.Max() << " median " << gradient.Median() << "\n";
  EXPECT_LE(energy.Max(), 1e-4);
  EXPECT_LE(self.Max(), 1e-4);
  EXPECT_LE(gradient.Max(), 1e-4);
}

void CompareOverRandomScenes(gpu::Context& ctx, const SimilarityOptions& options) {
  auto gpu_eval = MakeVulkanSimilarityEvaluator(ctx, options);
  EXPECT_EQ(gpu_eval->backend(), Backend::kVulkan);
  CompareOverRandomScenes(gpu_eval.get(), options);
}

TEST_F(VulkanSimilarityTest, MatchesCpuOnRandomScenes) {
  HANDTRACK_VULKAN_CONTEXT(ctx, false);
  CompareOverRandomScenes(*ctx, NarrowColours());
  CompareOverRandomScenes(*ctx, SimilarityOptions{});
  CompareOverRandomScenes(*ctx, PaperClamp());
}

TEST_F(VulkanSimilarityTest, MatchesCpuThroughStagingBuffers) {
  HANDTRACK_VULKAN_CONTEXT(ctx, true);
  CompareOverRandomScenes(*ctx, NarrowColours());
}

// The tracker's vectorised CPU path against the double reference, like the shader; and the
// per-leaf float path that the hand-model fit uses.
TEST(SimdSimilarity, MatchesTheReferenceOnRandomScenes) {
  for (const SimilarityOptions& options : {NarrowColours(), SimilarityOptions{}, PaperClamp()}) {
    auto simd = MakeSimdSimilarityEvaluator(options);
    EXPECT_EQ(simd->backend(), Backend::kCpu);
    CompareOverRandomScenes(simd.get(), options);
  }
}

TEST(PerLeafSimilarity, MatchesTheReferenceOnRandomScenes) {
  for (const SimilarityOptions& options : {NarrowColours(), SimilarityOptions{}, PaperClamp()}) {
    auto per_leaf = MakePerLeafSimilarityEvaluator(options);
    EXPECT_EQ(per_leaf->backend(), Backend::kCpu);
    CompareOverRandomScenes(per_leaf.get(), options);
  }
}

// The tracker's CPU path performs the shader's float operations in the shader's order
// (sog_energy_simd.cc). Where the device's shader arithmetic is IEEE, as lavapipe's is, both give
// the same bits, so that the cpu and vulkan backends track alike (float rounding differences
// otherwise grow into different trajectories); on other devices only the bound above holds. The
// scenes of CompareOverRandomScenes (one block, many, 100 model Gaussians: more than a workgroup's
// invocations) plus the tracker's size: five cameras of 300 leaves, 165 background leaves, 45 model
// Gaussians.
TEST_F(VulkanSimilarityTest, CpuPathEqualsTheShaderBitForBitOnLavapipe) {
  HANDTRACK_VULKAN_CONTEXT(ctx, false);
  if (ctx->info().type != "cpu") GTEST_SKIP() << "bit-exact agreement is only expected on lavapipe";
  for (const SimilarityOptions& options : {NarrowColours(), SimilarityOptions{}, PaperClamp()}) {
    auto gpu_eval = MakeVulkanSimilarityEvaluator(*ctx, options);
    auto cpu = MakeSimdSimilarityEvaluator(options);
    std::mt19937 rng(42);
    int scenes = 0, values = 0, different = 0;
    auto compare = [&](const Scene& scene) {
      SimilarityResult a, b;
      gpu_eval->Evaluate(scene.cameras, &a);
      cpu->Evaluate(scene.cameras, &b);
      ASSERT_EQ(a.gradient.size(), b.gradient.size());
      values += 2;
      different += (a.e_sim != b.e_sim) + (a.e_self != b.e_self);
      for (size_t c = 0; c < a.gradient.size(); ++c) {
        ASSERT_EQ(a.gradient[c].size(), b.gradient[c].size());
        for (size_t j = 0; j < a.gradient[c].size(); ++j) {
          const Gradient2D& p = a.gradient[c][j];
          const Gradient2D& q = b.gradient[c][j];
          values += 3;
          different += (p.dx != q.dx) + (p.dy != q.dy) + (p.dsigma != q.dsigma);
        }
      }
    };
    scenes += ForEachRandomScene(rng, compare);
    for (int k = 0; k < 10; ++k, ++scenes) compare(RandomScene(rng, 5, 300, 45, 165));
    std::printf("colour radius %.2f: %d of %d values differ over %d scenes\n", options.colour_radius,
                different, values, scenes);
    EXPECT_EQ(different, 0);
  }
}

// The colour table is cached per camera while the colours stay the same: a scene whose leaves
// change colour (same count, same positions) must not reuse the old table.
TEST(SimdSimilarity, ColourCacheFollowsTheImage) {
  std::mt19937 rng(5);
  Scene scene = RandomScene(rng, 3, 200, 30);
  const SimilarityOptions options = NarrowColours();
  auto simd = MakeSimdSimilarityEvaluator(options);
  auto reference = MakeCpuSimilarityEvaluator(options);
  SimilarityResult first, ref;
  simd->Evaluate(scene.cameras, &first);
  for (ImageSoG& image : scene.images) {
    for (ImageGaussian& g : image.gaussians) g.h = std::fmod(g.h + 0.37f, 1.0f);
  }
  MoveAwayFromClamp(&scene, options, 1e-4);
  SimilarityResult second;
  simd->Evaluate(scene.cameras, &second);
  reference->Evaluate(scene.cameras, &ref);
  ASSERT_GT(ref.e_sim, 0.0);
  EXPECT_NE(second.e_sim, first.e_sim);
  EXPECT_LE(RelativeEnergyError(second.e_sim, ref.e_sim), 1e-4);
}

TEST_F(VulkanSimilarityTest, HandComputedCases) {
  HANDTRACK_VULKAN_CONTEXT(ctx, false);
  auto gpu_eval = MakeVulkanSimilarityEvaluator(*ctx, {});
  PairCase p = EqualMeansAndSigmas(3.0, 0.5, 0.2);
  SimilarityResult r;
  gpu_eval->Evaluate(p.cameras, &r);
  const double e = 0.5 * kPi * 9.0;
  EXPECT_NEAR(r.e_sim, e, 1e-5 * e);
  EXPECT_NEAR(r.gradient[0][0].dsigma, e / 3.0, 1e-5 * e);
  EXPECT_EQ(r.gradient[0][0].dx, 0.0);

  p.cameras[0].model = {p.cameras[0].model[0], p.cameras[0].model[0]};
  p.cameras[0].model[0].weight = p.cameras[0].model[1].weight = 1.0;
  gpu_eval->Evaluate(p.cameras, &r);
  EXPECT_NEAR(r.e_sim, kPi * 9.0, 1e-5 * kPi * 9.0);
  EXPECT_EQ(r.gradient[0][1].dsigma, 0.0);

  gpu_eval->Evaluate({}, &r);
  EXPECT_EQ(r.e_sim, 0.0);
  EXPECT_TRUE(r.gradient.empty());

  // The colour clamp: w d E_ii above d E_ii is clamped there; the paper's clamp lets it through.
  PairCase q = EqualMeansAndSigmas(3.0, 1.5, 0.26);
  const double d = ColourSimilarity(0.2f, 0.6f, 0.7f, 0.26, 0.6, 0.7, NarrowColours());
  ASSERT_LT(1.5 * d, 1.0);
  MakeVulkanSimilarityEvaluator(*ctx, NarrowColours())->Evaluate(q.cameras, &r);
  EXPECT_NEAR(r.e_sim, d * kPi * 9.0, 1e-5 * kPi * 9.0);
  EXPECT_EQ(r.gradient[0][0].dsigma, 0.0);
  MakeVulkanSimilarityEvaluator(*ctx, PaperClamp())->Evaluate(q.cameras, &r);
  EXPECT_NEAR(r.e_sim, 1.5 * d * kPi * 9.0, 1e-5 * kPi * 9.0);
  EXPECT_GT(r.gradient[0][0].dsigma, 0.0);
}

TEST_F(VulkanSimilarityTest, BackgroundLeafByHand) {
  HANDTRACK_VULKAN_CONTEXT(ctx, false);
  ExpectBackgroundByHand(MakeVulkanSimilarityEvaluator(*ctx, {}).get(), 1e-5);
}

TEST_F(VulkanSimilarityTest, IsDeterministic) {
  HANDTRACK_VULKAN_CONTEXT(ctx, false);
  auto gpu_eval = MakeVulkanSimilarityEvaluator(*ctx, {});
  std::mt19937 rng(9);
  Scene big = RandomScene(rng, 5, 2000, 30), small = RandomScene(rng, 2, 100, 30);
  SimilarityResult first, other, second;
  gpu_eval->Evaluate(big.cameras, &first);
  gpu_eval->Evaluate(small.cameras,
                     &other);  // re-records for other sizes, then back
  gpu_eval->Evaluate(big.cameras, &second);
  EXPECT_EQ(std::memcmp(&first.e_sim, &second.e_sim, sizeof(double)), 0);
  EXPECT_EQ(std::memcmp(&first.e_self, &second.e_self, sizeof(double)), 0);
  for (size_t c = 0; c < first.gradient.size(); ++c) {
    EXPECT_EQ(std::memcmp(first.gradient[c].data(), second.gradient[c].data(),
                          first.gradient[c].size() * sizeof(Gradient2D)),
              0)
        << "camera " << c;
  }
  EXPECT_FALSE(ctx->has_timestamps() && gpu_eval->LastTimings().size() != 2);
}

}  // namespace
}  // namespace handtrack
