// The detector's second stage (candidate_ranker.h): what its features see of a tip and of a point
// along the finger, that boosting learns a rule and is deterministic, and that a model's trees
// decide which candidates FingertipDetector::Select keeps and in which order.
#include "discriminative/candidate_ranker.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <utility>
#include <vector>

#include "discriminative/fingertip_detector.h"

namespace handtrack {
namespace {

// A 320x240 depth camera at the world origin, 300 px focal length.
Camera TestCamera() { return PinholeDepthCamera("test_depth", 320, 240, 300, 300, 160, 120); }

// A flat hand at 400 mm (0.75 px per mm): an 80x80 px palm centred on (160, 160) and one finger,
// 16 px wide, from the palm's top edge (y = 120) up to y = 40.
struct FlatHand {
  cv::Mat depth = cv::Mat(240, 320, CV_32FC1, cv::Scalar(0));
  cv::Mat mask = cv::Mat(240, 320, CV_8UC1, cv::Scalar(0));
  FlatHand() {
    const cv::Rect palm(120, 120, 80, 80), finger(152, 40, 16, 80);
    for (const cv::Rect& r : {palm, finger}) {
      depth(r).setTo(400.0f);
      mask(r).setTo(255);
    }
  }
};

// n training samples: `draw` fills a sample's features and returns its target.
template <typename Target, typename Draw>
std::pair<std::vector<RankerFeatures>, std::vector<Target>> Samples(size_t n, Draw draw) {
  std::vector<RankerFeatures> x(n);
  std::vector<Target> y(n);
  for (size_t i = 0; i < n; ++i) y[i] = draw(&x[i]);
  return {x, y};
}

FingertipCandidate At(const Camera& camera, double u, double v, double z_mm, float svm_score = 0.5f) {
  FingertipCandidate c;
  c.pixel = cv::Point2f(static_cast<float>(u), static_cast<float>(v));
  c.position_mm = camera.Unproject(Eigen::Vector2d(u, v), z_mm);
  c.svm_score = c.score = svm_score;
  c.scale = 1.0f;
  return c;
}

TEST(CandidateFeatures, TellTheFingersEndFromItsMiddle) {
  const Camera camera = TestCamera();
  const FlatHand hand;
  const Eigen::Vector3d palm_centre = camera.Unproject(Eigen::Vector2d(160, 160), 400.0);
  // Candidates' positions are fingertip sites, 8 mm behind the surface they were found on.
  const FingertipCandidate tip = At(camera, 159.5, 40, 408, 0.7f), middle = At(camera, 159.5, 80, 408, 0.9f);
  const RankerFeatures t = CandidateFeatures(hand.depth, hand.mask, camera, tip, palm_centre, 8.0, 3);
  const RankerFeatures m = CandidateFeatures(hand.depth, hand.mask, camera, middle, palm_centre, 8.0, 1);
  EXPECT_FLOAT_EQ(t[kSvmScore], 0.7f);
  EXPECT_FLOAT_EQ(t[kSvmRank], 3.0f);
  EXPECT_NEAR(t[kPalmDistance], (tip.position_mm - palm_centre).norm(), 1e-3);
  // An 8 mm disc (6 px) in the middle of a 16 px finger is all hand, and all of it near the
  // candidate's surface; at the finger's end half of it is.
  EXPECT_FLOAT_EQ(m[kHand8], 1.0f);
  EXPECT_FLOAT_EQ(m[kNear8], 1.0f);
  EXPECT_NEAR(t[kHand8], 0.5f, 0.1f);
  // The hand goes on beyond the middle, away from the palm, and not beyond the end.
  EXPECT_FLOAT_EQ(m[kBeyond12], 1.0f);
  EXPECT_FLOAT_EQ(t[kBeyond12], 0.0f);
  EXPECT_FLOAT_EQ(t[kBeyond24], 0.0f);
  EXPECT_LT(t[kHand22], m[kHand22]);
  // A flat hand: no relief.
  EXPECT_FLOAT_EQ(t[kRelief], 0.0f);
  // A finger 30 mm in front of the palm: seen from its base, the ring around it is 30 mm behind.
  cv::Mat raised = hand.depth.clone();
  raised(cv::Rect(152, 40, 16, 80)).setTo(370.0f);
  const FingertipCandidate base = At(camera, 159.5, 112, 378);
  EXPECT_NEAR(CandidateFeatures(raised, hand.mask, camera, base, palm_centre, 8.0, 0)[kRelief], 30.0f, 1e-3);
}

// The rays measure how far the hand goes on, in whole pixels converted at the candidate's depth
// (its fingertip site, 408 mm: 300 / 408 px per mm).
TEST(CandidateFeatures, RaysEndWhereTheHandOrItsSurfaceEnds) {
  const Camera camera = TestCamera();
  const FlatHand hand;
  const Eigen::Vector3d palm_centre = camera.Unproject(Eigen::Vector2d(160, 160), 400.0);
  const RankerFeatures t = CandidateFeatures(hand.depth, hand.mask, camera, At(camera, 159.5, 40, 408), palm_centre, 8.0, 0);
  const RankerFeatures m = CandidateFeatures(hand.depth, hand.mask, camera, At(camera, 159.5, 80, 408), palm_centre, 8.0, 0);
  const double px_per_mm = 300.0 / 408.0;
  const float reach = static_cast<float>(std::floor(kRayReachMm * px_per_mm) / px_per_mm);  // 29 px
  // At the finger's end nothing lies beyond it; toward the palm the finger and the palm go on past
  // the rays' reach. In its middle the finger goes on both ways.
  EXPECT_FLOAT_EQ(t[kRayOutward], 0.0f);
  EXPECT_FLOAT_EQ(t[kRayInward], reach);
  EXPECT_FLOAT_EQ(m[kRayOutward], reach);
  EXPECT_FLOAT_EQ(m[kRayInward], reach);
  // Sideways from the middle of the 16 px finger (x 152-167) it ends after 8 px either way.
  EXPECT_NEAR(m[kRaySideways], 8 / px_per_mm, 1e-3);
  for (int k = 1; k < kNumSortedRays; ++k) EXPECT_LE(m[kRaySorted + k - 1], m[kRaySorted + k]) << k;
  EXPECT_FLOAT_EQ(t[kRaySorted], 0.0f);
  EXPECT_FLOAT_EQ(m[kRaySorted + kNumSortedRays - 1], reach);
  // A finger 30 mm in front of the palm: from its base (y = 112, site at 378 mm) the ray toward the
  // palm stops at the depth jump at y = 120, after 7 px.
  cv::Mat raised = hand.depth.clone();
  raised(cv::Rect(152, 40, 16, 80)).setTo(370.0f);
  const RankerFeatures b = CandidateFeatures(raised, hand.mask, camera, At(camera, 159.5, 112, 378), palm_centre, 8.0, 0);
  EXPECT_NEAR(b[kRayInward], 7 / (300.0 / 378.0), 1e-3);
}

// The polar depths: the surface turned to the palm's direction (angle 0 away from it).
TEST(CandidateFeatures, PolarDepthsAreTheReliefAroundTheCandidate) {
  const Camera camera = TestCamera();
  const FlatHand hand;
  const Eigen::Vector3d palm_centre = camera.Unproject(Eigen::Vector2d(160, 160), 400.0);
  auto polar = [](const RankerFeatures& f, int radius, int angle) {
    return f[kPolarDepth + radius * kNumPolarAngles + angle];
  };
  const RankerFeatures t = CandidateFeatures(hand.depth, hand.mask, camera, At(camera, 159.5, 40, 408), palm_centre, 8.0, 0);
  const int toward = kNumPolarAngles / 2;
  for (int r = 0; r < kNumPolarRadii; ++r) {
    EXPECT_FLOAT_EQ(polar(t, r, 0), kPolarNotHand) << r;  // beyond the end: off the hand
    EXPECT_FLOAT_EQ(polar(t, r, toward), 0.0f) << r;      // along the flat finger
  }
  // From the raised finger's base, 15 mm and more toward the palm lie on the palm, 30 mm behind.
  cv::Mat raised = hand.depth.clone();
  raised(cv::Rect(152, 40, 16, 80)).setTo(370.0f);
  const RankerFeatures b = CandidateFeatures(raised, hand.mask, camera, At(camera, 159.5, 112, 378), palm_centre, 8.0, 0);
  EXPECT_FLOAT_EQ(polar(b, 0, toward), 0.0f);   // 5 mm: still the finger
  EXPECT_FLOAT_EQ(polar(b, 2, toward), 30.0f);  // 15 mm: the palm
  // ...and depths are clipped to +-40 mm.
  raised(cv::Rect(120, 120, 80, 80)).setTo(470.0f);
  const RankerFeatures c = CandidateFeatures(raised, hand.mask, camera, At(camera, 159.5, 112, 378), palm_centre, 8.0, 0);
  EXPECT_FLOAT_EQ(polar(c, 2, toward), 40.0f);
}

// A candidate given from elsewhere, behind the camera or at its centre, still gets finite features.
TEST(CandidateFeatures, ACandidateNotInFrontOfTheCameraIsFinite) {
  const Camera camera = TestCamera();
  const FlatHand hand;
  const Eigen::Vector3d palm_centre = camera.Unproject(Eigen::Vector2d(160, 160), 400.0);
  for (const double z : {0.0, -50.0}) {
    FingertipCandidate c = At(camera, 159.5, 80, 408);
    c.position_mm.z() = z;
    for (float v : CandidateFeatures(hand.depth, hand.mask, camera, c, palm_centre, 8.0, 0)) EXPECT_TRUE(std::isfinite(v)) << z;
  }
}

// Samples whose label is an AND of two features (a tip: little hand around it, far from the palm):
// depth-two trees can learn it exactly, and training twice gives the same trees.
TEST(CandidateRanker, LearnsATwoFeatureRuleDeterministically) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> share(0, 1), distance(30, 160), noise(-1, 1);
  auto sample = [&](RankerFeatures* x) {
    for (float& v : *x) v = noise(rng);
    (*x)[kHand14] = share(rng);
    (*x)[kPalmDistance] = distance(rng);
    return static_cast<uint8_t>((*x)[kHand14] < 0.5f && (*x)[kPalmDistance] > 70.0f);
  };
  const auto [x, y] = Samples<uint8_t>(3000, sample);
  RankerTrainingOptions options;
  options.rounds = 60;
  const CandidateRanker a = TrainCandidateRanker(x, y, options), b = TrainCandidateRanker(x, y, options);
  ASSERT_EQ(a.trees.size(), 60u);
  for (size_t t = 0; t < a.trees.size(); ++t) {
    EXPECT_EQ(a.trees[t].feature, b.trees[t].feature);
    EXPECT_EQ(a.trees[t].threshold, b.trees[t].threshold);
    EXPECT_EQ(a.trees[t].leaf, b.trees[t].leaf);
  }
  int right = 0;
  const int n = 2000;
  for (int i = 0; i < n; ++i) {
    RankerFeatures s;
    const uint8_t label = sample(&s);
    right += (a.Score(s) > 0) == (label == 1) ? 1 : 0;
  }
  EXPECT_GE(right, 0.97 * n) << right << " of " << n;
  // The first split is on one of the rule's two features.
  EXPECT_TRUE(a.trees[0].feature == kHand14 || a.trees[0].feature == kPalmDistance) << a.trees[0].feature;
  // Scoring many at once (tree by tree) gives each one's Score exactly, as the regressor's
  // Offsets give its Offset.
  std::vector<RankerFeatures> many(37);
  for (RankerFeatures& s : many) sample(&s);
  const std::vector<float> scores = a.Scores(many);
  TipDepthRegressor regressor;
  regressor.trees = a.trees;
  regressor.bias = 3.5f;
  const std::vector<float> offsets = regressor.Offsets(many);
  ASSERT_EQ(scores.size(), many.size());
  ASSERT_EQ(offsets.size(), many.size());
  for (size_t k = 0; k < many.size(); ++k) {
    EXPECT_EQ(scores[k], a.Score(many[k])) << k;
    EXPECT_EQ(offsets[k], regressor.Offset(many[k])) << k;
  }
  EXPECT_TRUE(a.Scores({}).empty());
}

// A score is the bias plus one leaf per tree, chosen by the tree's two splits.
TEST(CandidateRanker, ScoreIsTheBiasPlusTheLeaves) {
  const RankerTree t{.feature = kPalmDistance, .threshold = 60, .child_feature = {kHand8, kBeyond12},
                     .child_threshold = {0.5f, 0.5f}, .leaf = {1, 2, 3, 4}};
  CandidateRanker r;
  r.bias = 0.25f;
  r.trees = {t, t};
  RankerFeatures x{};
  x[kPalmDistance] = 80;
  x[kBeyond12] = 0.2f;  // right, then left: leaf 3
  EXPECT_FLOAT_EQ(r.Score(x), 0.25f + 2 * 3);
  x[kPalmDistance] = 40;
  x[kHand8] = 0.9f;  // left, then right: leaf 2
  EXPECT_FLOAT_EQ(r.Score(x), 0.25f + 2 * 2);
}

// The tip depth regressor learns a site depth that depends on the candidate's neighbourhood
// (here: 8 mm behind the surface far from the palm, 16 mm near it), deterministically.
TEST(TipDepthRegressor, LearnsADepthThatDependsOnTheNeighbourhood) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> distance(20, 160), noise(-1, 1);
  auto sample = [&](RankerFeatures* x) {
    for (float& v : *x) v = noise(rng);
    (*x)[kPalmDistance] = distance(rng);
    return ((*x)[kPalmDistance] > 60.0f ? 8.0f : 16.0f) + 0.5f * noise(rng);
  };
  const auto [x, y] = Samples<float>(2000, sample);
  RankerTrainingOptions options;
  options.rounds = 100;
  const TipDepthRegressor a = TrainTipDepthRegressor(x, y, options), b = TrainTipDepthRegressor(x, y, options);
  ASSERT_EQ(a.trees.size(), 100u);
  EXPECT_EQ(a.bias, b.bias);
  for (size_t t = 0; t < a.trees.size(); ++t) EXPECT_EQ(a.trees[t].leaf, b.trees[t].leaf);
  EXPECT_EQ(a.trees[0].feature, kPalmDistance);
  double abs_error = 0;
  const int n = 1000;
  for (int i = 0; i < n; ++i) {
    RankerFeatures s;
    const float truth = sample(&s);
    abs_error += std::abs(a.Offset(s) - truth);
  }
  // The noise alone gives 0.25 mm.
  EXPECT_LT(abs_error / n, 0.4);
}

// Select moves each candidate along its pixel's ray to the regressed depth behind the surface.
TEST(FingertipDetectorSelect, PlacesCandidatesAtTheRegressedTipDepth) {
  const Camera camera = TestCamera();
  const FlatHand hand;
  const Eigen::Vector3d palm_centre = camera.Unproject(Eigen::Vector2d(160, 160), 400.0);
  // Detect placed it 8 mm behind the finger's surface at 400 mm, 135 mm from the palm centre.
  const FingertipCandidate c = At(camera, 159.5, 60, 408);
  DetectorModel model = DefaultDetectorModel();
  model.tip_depth_offset_mm = 8.0;
  model.ranker = CandidateRanker();
  model.tip_depth.bias = 15.0f;
  model.tip_depth.trees = {RankerTree{.feature = kPalmDistance, .threshold = 60, .child_feature = {kHand8, kHand8},
                                      .child_threshold = {0.5f, 0.5f}, .leaf = {0, 0, 3, 3}}};  // beyond 60 mm: +3
  const auto kept = FingertipDetector(model, DetectorOptions(), Backend::kCpu, nullptr)
                        .Select({c}, hand.depth, hand.mask, camera, palm_centre, PalmDistanceOptions());
  ASSERT_EQ(kept.size(), 1u);
  EXPECT_NEAR(kept[0].position_mm.z(), 418.0, 1e-9);
  Eigen::Vector2d pixel;
  ASSERT_TRUE(camera.Project(kept[0].position_mm, &pixel));
  EXPECT_NEAR(pixel.x(), 159.5, 1e-9);
  EXPECT_NEAR(pixel.y(), 60.0, 1e-9);
  EXPECT_FLOAT_EQ(kept[0].score, c.svm_score);  // no ranker: the SVM score still ranks
}

// With trees in the model, Select keeps what they score above their threshold, best first, within
// the palm filter's range; without, the SVM score ranks.
TEST(FingertipDetectorSelect, TheTreesDecideWhatIsKept) {
  const Camera camera = TestCamera();
  const FlatHand hand;
  const Eigen::Vector3d palm_centre = camera.Unproject(Eigen::Vector2d(160, 160), 400.0);
  const std::vector<FingertipCandidate> candidates = {
      At(camera, 159.5, 80, 408, 0.9f),   // along the finger, 80 px (107 mm) from the palm centre
      At(camera, 159.5, 44, 408, 0.2f),   // the finger's end (155 mm out): nothing beyond it
      At(camera, 190, 190, 408, 0.8f),    // on the palm, 57 mm from its centre
      At(camera, 160, 165, 408, 1.5f)};   // 7 mm from the palm centre: the palm filter drops it
  DetectorModel model = DefaultDetectorModel();
  model.ranker = CandidateRanker();
  model.tip_depth = TipDepthRegressor();  // the candidates stay where they are
  FingertipDetector svm_only(model, DetectorOptions(), Backend::kCpu, nullptr);
  const auto by_svm = svm_only.Select(candidates, hand.depth, hand.mask, camera, palm_centre, PalmDistanceOptions());
  ASSERT_EQ(by_svm.size(), 3u);
  EXPECT_FLOAT_EQ(by_svm[0].score, 0.9f);
  EXPECT_FLOAT_EQ(by_svm[1].score, 0.8f);
  EXPECT_FLOAT_EQ(by_svm[2].score, 0.2f);

  // One tree: nothing beyond (a tip) scores +2, hand beyond -1 far out and -2 near the palm.
  const RankerTree t{.feature = kBeyond12, .threshold = 0.5f, .child_feature = {kPalmDistance, kPalmDistance},
                     .child_threshold = {70, 70}, .leaf = {2, 2, -2, -1}};
  model.ranker.trees = {t};
  model.ranker.threshold = -1.5f;
  FingertipDetector ranked(model, DetectorOptions(), Backend::kCpu, nullptr);
  const auto kept = ranked.Select(candidates, hand.depth, hand.mask, camera, palm_centre, PalmDistanceOptions());
  ASSERT_EQ(kept.size(), 2u);
  EXPECT_FLOAT_EQ(kept[0].svm_score, 0.2f);  // the end of the finger first
  EXPECT_FLOAT_EQ(kept[0].score, 2.0f);
  EXPECT_FLOAT_EQ(kept[1].svm_score, 0.9f);
  EXPECT_FLOAT_EQ(kept[1].score, -1.0f);
}

// With a second stage on local maxima, suppression follows the trees' score: of two candidates
// 8 mm apart the one the trees prefer stays, whatever the SVM said. A version 3 model's candidates
// were suppressed before, so Select keeps both.
TEST(FingertipDetectorSelect, LocalMaximaAreSuppressedByTheTreesScore) {
  const Camera camera = TestCamera();
  const FlatHand hand;
  const Eigen::Vector3d palm_centre = camera.Unproject(Eigen::Vector2d(160, 160), 400.0);
  const std::vector<FingertipCandidate> candidates = {At(camera, 159.5, 50, 408, 0.9f),
                                                      At(camera, 159.5, 44, 408, 0.2f)};
  ASSERT_NEAR((candidates[0].position_mm - candidates[1].position_mm).norm(), 8.2, 0.1);
  // One tree that prefers a low SVM score.
  const RankerTree t{.feature = kSvmScore, .threshold = 0.5f, .child_feature = {kSvmScore, kSvmScore},
                     .child_threshold = {0.5f, 0.5f}, .leaf = {2, 2, 1, 1}};
  DetectorModel model = DefaultDetectorModel();
  model.ranker.trees = {t};
  model.ranker.bias = 0;
  model.ranker.threshold = 0;
  model.rank_local_maxima = true;
  model.tip_depth = TipDepthRegressor();
  const auto kept = FingertipDetector(model, DetectorOptions(), Backend::kCpu, nullptr)
                        .Select(candidates, hand.depth, hand.mask, camera, palm_centre, PalmDistanceOptions());
  ASSERT_EQ(kept.size(), 1u);
  EXPECT_FLOAT_EQ(kept[0].svm_score, 0.2f);
  EXPECT_FLOAT_EQ(kept[0].score, 2.0f);
  model.rank_local_maxima = false;
  const auto both = FingertipDetector(model, DetectorOptions(), Backend::kCpu, nullptr)
                        .Select(candidates, hand.depth, hand.mask, camera, palm_centre, PalmDistanceOptions());
  EXPECT_EQ(both.size(), 2u);
}

// Greedy suppression: best first, each kept one hides those within the radius.
TEST(SuppressNonMaxima, KeepsTheBestOfEachNeighbourhood) {
  auto at = [](double x_mm, float score) {
    FingertipCandidate c;
    c.position_mm = Eigen::Vector3d(x_mm, 0, 400);
    c.score = score;
    return c;
  };
  const auto kept = SuppressNonMaxima({at(0, 1), at(10, 3), at(20, 2), at(40, 0.5f), at(60, 0.1f)}, 15.0, 3);
  ASSERT_EQ(kept.size(), 3u);
  EXPECT_EQ(kept[0].position_mm.x(), 10);  // hides 0 and 20
  EXPECT_EQ(kept[1].position_mm.x(), 40);
  EXPECT_EQ(kept[2].position_mm.x(), 60);
}

}  // namespace
}  // namespace handtrack
