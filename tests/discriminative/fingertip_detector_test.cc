// The fingertip detector (paper Section 5.3): model files and their bad inputs, the palm filter,
// non-maximum suppression, CPU vs Vulkan, detection quality on held-out synthetic frames and on the
// real NYU Kinect frame.
#include "discriminative/fingertip_detector.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "common/yaml.h"
#include "discriminative/detector_training.h"
#include "gpu/vulkan_test_env.h"
#include "handtrack/error.h"
#include "model/model_io.h"
#include "rig/rig.h"
#include "test_data.h"
#include "scratch_dir.h"

namespace handtrack {
namespace {

namespace fs = std::filesystem;

fs::path TempPath(const std::string& name) {
  return testing::ScratchPath(name);
}

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

Camera DepthCamera() {
  const Rig rig = DefaultRig();
  return rig.cameras[static_cast<size_t>(rig.DepthCameraIndex())];
}

TEST(DetectorModel, DefaultLoadsAndSaveRoundTrips) {
  const DetectorModel m = DefaultDetectorModel();
  EXPECT_EQ(m.hog.window_size, 32);
  EXPECT_EQ(static_cast<int>(m.svm.weights.size()), m.hog.DescriptorLength());
  EXPECT_NE(m.trained_with.find("train-detector"), std::string::npos);
  const std::string path = TempPath("round_trip.yaml").string();
  SaveDetectorModel(m, path);
  const DetectorModel r = LoadDetectorModel(path);
  EXPECT_EQ(r.svm.weights, m.svm.weights);  // bit-exact
  EXPECT_EQ(r.svm.bias, m.svm.bias);
  EXPECT_EQ(r.threshold, m.threshold);
  EXPECT_GT(m.near_palm_mm, 0);
  EXPECT_LT(m.near_palm_threshold, m.threshold);
  EXPECT_EQ(r.near_palm_mm, m.near_palm_mm);
  EXPECT_EQ(r.near_palm_threshold, m.near_palm_threshold);
  EXPECT_EQ(r.scale_factors, m.scale_factors);
  EXPECT_EQ(r.window_mm, m.window_mm);
  EXPECT_EQ(r.tip_depth_offset_mm, m.tip_depth_offset_mm);
  EXPECT_EQ(r.hog.cell_size, m.hog.cell_size);
  EXPECT_EQ(r.hog.bins, m.hog.bins);
  EXPECT_EQ(r.hog.signed_gradient, m.hog.signed_gradient);
  ASSERT_FALSE(m.ranker.empty());
  ASSERT_EQ(r.ranker.trees.size(), m.ranker.trees.size());
  EXPECT_EQ(r.ranker.bias, m.ranker.bias);
  EXPECT_EQ(r.ranker.threshold, m.ranker.threshold);
  for (size_t t = 0; t < m.ranker.trees.size(); ++t) {
    const RankerTree &a = r.ranker.trees[t], &b = m.ranker.trees[t];
    EXPECT_EQ(a.feature, b.feature);
    EXPECT_EQ(a.threshold, b.threshold);
    EXPECT_EQ(a.child_feature, b.child_feature);
    EXPECT_EQ(a.child_threshold, b.child_threshold);
    EXPECT_EQ(a.leaf, b.leaf);
  }
  EXPECT_TRUE(m.rank_local_maxima);
  EXPECT_EQ(r.rank_local_maxima, m.rank_local_maxima);
  ASSERT_FALSE(m.tip_depth.empty());
  ASSERT_EQ(r.tip_depth.trees.size(), m.tip_depth.trees.size());
  EXPECT_EQ(r.tip_depth.bias, m.tip_depth.bias);
  for (size_t t = 0; t < m.tip_depth.trees.size(); ++t) {
    EXPECT_EQ(r.tip_depth.trees[t].feature, m.tip_depth.trees[t].feature);
    EXPECT_EQ(r.tip_depth.trees[t].child_threshold, m.tip_depth.trees[t].child_threshold);
    EXPECT_EQ(r.tip_depth.trees[t].leaf, m.tip_depth.trees[t].leaf);
  }
  EXPECT_EQ(r.source, path);
}

TEST(DetectorModel, MissingFileIsOneClearError) {
  const std::string path = TempPath("no_such_model.yaml").string();
  const std::string e = ErrorOf([&] { LoadDetectorModel(path); });
  EXPECT_NE(e.find(path), std::string::npos) << e;
  EXPECT_NE(e.find("not found"), std::string::npos) << e;
  EXPECT_EQ(e.find('\n'), std::string::npos);
}

TEST(DetectorModel, TruncatedFileIsOneClearError) {
  const std::string good = TempPath("good.yaml").string();
  SaveDetectorModel(DefaultDetectorModel(), good);
  const std::string text = yaml::ReadFileText(good);
  for (const double fraction : {0.1, 0.5, 0.97}) {
    const std::string path = TempPath("truncated.yaml").string();
    std::ofstream(path) << text.substr(0, static_cast<size_t>(text.size() * fraction));
    const std::string e = ErrorOf([&] { LoadDetectorModel(path); });
    EXPECT_NE(e.find(path), std::string::npos) << fraction << ": " << e;
    EXPECT_EQ(e.find('\n'), std::string::npos) << e;
  }
}

TEST(DetectorModel, OtherWindowSizeIsOneClearError) {
  const std::string good = TempPath("good.yaml").string();
  SaveDetectorModel(DefaultDetectorModel(), good);
  std::string text = yaml::ReadFileText(good);
  const size_t at = text.find("window_size: 32");
  ASSERT_NE(at, std::string::npos);
  text.replace(at, 15, "window_size: 48");
  const std::string path = TempPath("window48.yaml").string();
  std::ofstream(path) << text;
  const std::string e = ErrorOf([&] { LoadDetectorModel(path); });
  EXPECT_NE(e.find(path), std::string::npos) << e;
  EXPECT_NE(e.find("48x48"), std::string::npos) << e;
  EXPECT_NE(e.find("32x32"), std::string::npos) << e;
}

// `t` with its first `from` replaced by `to` (a failure when `from` is not in it).
std::string Replaced(std::string t, const std::string& from, const std::string& to) {
  const size_t at = t.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) t.replace(at, from.size(), to);
  return t;
}

// Format version 1 came before signed gradients: such a file is an unsigned-gradient model.
// Versions 1 and 2 came before the second stage: their candidates are ranked by the SVM score.
TEST(DetectorModel, EarlierVersionsLoadAndUnknownVersionsAreErrors) {
  const std::string good = TempPath("good.yaml").string();
  SaveDetectorModel(DefaultDetectorModel(), good);
  const std::string text = yaml::ReadFileText(good);
  // `t` without its ranker (the fields from ranker_trees to the end).
  auto without_ranker = [](std::string t) {
    const size_t at = t.find("ranker_trees:");
    EXPECT_NE(at, std::string::npos);
    return at == std::string::npos ? t : t.substr(0, at);
  };
  ASSERT_TRUE(DefaultDetectorModel().hog.signed_gradient);
  const std::string v2 = without_ranker(Replaced(text, "format_version: 6", "format_version: 2"));
  const DetectorModel two = ParseDetectorModel(v2, "v2.yaml");
  EXPECT_TRUE(two.hog.signed_gradient);
  EXPECT_TRUE(two.ranker.empty());
  EXPECT_FALSE(two.rank_local_maxima);
  EXPECT_EQ(two.svm.weights, DefaultDetectorModel().svm.weights);
  const std::string v1 = Replaced(Replaced(v2, "format_version: 2", "format_version: 1"), "signed_gradient: 1\n", "");
  const DetectorModel one = ParseDetectorModel(v1, "v1.yaml");
  EXPECT_FALSE(one.hog.signed_gradient);
  EXPECT_TRUE(one.ranker.empty());
  EXPECT_EQ(one.svm.weights, DefaultDetectorModel().svm.weights);
  const std::string v7 = ErrorOf([&] { ParseDetectorModel(Replaced(text, "format_version: 6", "format_version: 7"), "v7.yaml"); });
  EXPECT_NE(v7.find("v7.yaml: format_version 7 is not supported"), std::string::npos) << v7;
  const std::string no_sign = ErrorOf([&] { ParseDetectorModel(Replaced(text, "signed_gradient: 1\n", ""), "v5.yaml"); });
  EXPECT_NE(no_sign.find("v5.yaml"), std::string::npos) << no_sign;
  EXPECT_NE(no_sign.find("signed_gradient"), std::string::npos) << no_sign;
  const std::string bad = ErrorOf([&] { ParseDetectorModel(Replaced(text, "signed_gradient: 1", "signed_gradient: 2"), "s.yaml"); });
  EXPECT_NE(bad.find("s.yaml: signed_gradient must be 0 or 1"), std::string::npos) << bad;
  // A file of version 3 or later must say whether it has a second stage.
  const std::string no_ranker = ErrorOf([&] { ParseDetectorModel(without_ranker(text), "r.yaml"); });
  EXPECT_NE(no_ranker.find("r.yaml: missing field 'ranker_trees'"), std::string::npos) << no_ranker;
}

// A key no format version has is refused with the nearest known one: a misspelt field would
// otherwise leave the model as trained with something else.
TEST(DetectorModel, UnknownKeyIsOneClearError) {
  const std::string path = TempPath("typo.yaml").string();
  SaveDetectorModel(DefaultDetectorModel(), path);
  const std::string text = yaml::ReadFileText(path);
  const std::string e = ErrorOf([&] { ParseDetectorModel(Replaced(text, "near_palm_mm:", "near_plam_mm:"), "t.yaml"); });
  EXPECT_EQ(e, "t.yaml: unknown key 'near_plam_mm' (did you mean 'near_palm_mm'?)");
  const std::string extra = ErrorOf([&] { ParseDetectorModel(text + "svm_biass: 1\n", "t.yaml"); });
  EXPECT_EQ(extra, "t.yaml: unknown key 'svm_biass' (did you mean 'svm_bias'?)");
}

// Version 3's trees knew the features before the rays and re-scored suppressed candidates;
// version 4 says what its trees re-score.
TEST(DetectorModel, Version3TreesReScoreSuppressedCandidates) {
  DetectorModel m = DefaultDetectorModel();
  m.ranker.trees.resize(1);
  m.ranker.trees[0].feature = kHand8;
  m.ranker.trees[0].child_feature = {kBeyond12, kRelief};
  const std::string path = TempPath("v3.yaml").string();
  SaveDetectorModel(m, path);
  const std::string v4 = yaml::ReadFileText(path);
  const std::string v3 = Replaced(Replaced(v4, "format_version: 6", "format_version: 3"), "ranker_input: local_maxima\n", "");
  const DetectorModel three = ParseDetectorModel(v3, "v3.yaml");
  ASSERT_EQ(three.ranker.trees.size(), 1u);
  EXPECT_EQ(three.ranker.trees[0].child_feature[1], kRelief);
  EXPECT_FALSE(three.rank_local_maxima);
  // A version 3 tree on a ray is not a version 3 file.
  const std::string ray = ErrorOf([&] {
    ParseDetectorModel(Replaced(v3, "[ " + std::to_string(static_cast<int>(kHand8)) + ",",
                            "[ " + std::to_string(static_cast<int>(kRayOutward)) + ","), "ray.yaml");
  });
  EXPECT_NE(ray.find("ray.yaml: ranker_nodes names a feature that does not exist (features are 0 to " +
                     std::to_string(kRayOutward - 1) + ")"), std::string::npos) << ray;
  const std::string input = ErrorOf([&] { ParseDetectorModel(Replaced(v4, "local_maxima", "everything"), "in.yaml"); });
  EXPECT_NE(input.find("in.yaml: ranker_input must be 'local_maxima' or 'suppressed'"), std::string::npos) << input;
  const std::string missing = ErrorOf([&] { ParseDetectorModel(Replaced(v4, "ranker_input: local_maxima\n", ""), "no.yaml"); });
  EXPECT_NE(missing.find("no.yaml: ranker_input must be"), std::string::npos) << missing;
}

// Version 5 added the tip depth regressor: a version 4 file places every site at the constant
// offset, and a version 5 file must say whether it has one.
TEST(DetectorModel, Version4FilesKeepTheConstantTipDepth) {
  const std::string path = TempPath("v4.yaml").string();
  SaveDetectorModel(DefaultDetectorModel(), path);
  const std::string v5 = yaml::ReadFileText(path);
  const size_t at = v5.find("tip_depth_trees:");
  ASSERT_NE(at, std::string::npos);
  const std::string v4 = Replaced(v5.substr(0, at), "format_version: 6", "format_version: 4");
  const DetectorModel four = ParseDetectorModel(v4, "v4.yaml");
  EXPECT_TRUE(four.tip_depth.empty());
  EXPECT_EQ(four.ranker.trees.size(), DefaultDetectorModel().ranker.trees.size());
  const std::string missing = ErrorOf([&] { ParseDetectorModel(v5.substr(0, at), "no.yaml"); });
  EXPECT_NE(missing.find("no.yaml: missing field 'tip_depth_trees'"), std::string::npos) << missing;
  const std::string count = "tip_depth_trees: " + std::to_string(DefaultDetectorModel().tip_depth.trees.size());
  const std::string more = ErrorOf([&] { ParseDetectorModel(Replaced(v5, count, count + "1"), "more.yaml"); });
  EXPECT_NE(more.find("more.yaml: tip_depth_nodes has "), std::string::npos) << more;
  EXPECT_EQ(more.find('\n'), std::string::npos) << more;
}

// Version 6 added the lower SVM threshold near the palm: a version 5 file has one threshold, and
// a version 6 file must give both fields, the one near the palm not above the other.
TEST(DetectorModel, Version5FilesHaveOneSvmThreshold) {
  const std::string path = TempPath("v5.yaml").string();
  SaveDetectorModel(DefaultDetectorModel(), path);
  const std::string v6 = yaml::ReadFileText(path);
  const size_t from = v6.find("near_palm_mm:"), to = v6.find("scale_factors:");
  ASSERT_NE(from, std::string::npos);
  ASSERT_LT(from, to);
  const std::string v6_without = v6.substr(0, from) + v6.substr(to);
  const DetectorModel five = ParseDetectorModel(Replaced(v6_without, "format_version: 6", "format_version: 5"), "v5.yaml");
  EXPECT_EQ(five.near_palm_mm, 0.0);
  EXPECT_EQ(five.near_palm_threshold, five.threshold);
  EXPECT_EQ(LowestSvmThreshold(five), five.threshold);
  const std::string missing = ErrorOf([&] { ParseDetectorModel(v6_without, "no.yaml"); });
  EXPECT_NE(missing.find("no.yaml: missing field 'near_palm_mm'"), std::string::npos) << missing;
  DetectorModel above = DefaultDetectorModel();
  above.near_palm_threshold = above.threshold + 0.5f;
  SaveDetectorModel(above, path);
  const std::string e = ErrorOf([&] { LoadDetectorModel(path); });
  EXPECT_NE(e.find(path + ": near_palm_threshold must not be above threshold"), std::string::npos) << e;
  EXPECT_EQ(e.find('\n'), std::string::npos) << e;
}

// A candidate passes on its SVM score: above the threshold anywhere, above the lower one only
// nearer than near_palm_mm to the palm centre.
TEST(FingertipDetector, TheLowerSvmThresholdHoldsOnlyNearThePalm) {
  DetectorModel m;
  m.threshold = -1.0f;
  m.near_palm_threshold = -1.5f;
  m.near_palm_mm = 60.0;
  EXPECT_EQ(LowestSvmThreshold(m), -1.5f);
  const Eigen::Vector3d palm(0, 0, 400);
  auto at = [&](double x, float svm) {
    FingertipCandidate c;
    c.position_mm = palm + Eigen::Vector3d(x, 0, 0);
    c.svm_score = c.score = svm;
    return c;
  };
  const std::vector<FingertipCandidate> kept = ApplySvmThresholds(
      m, {at(100, -0.5f), at(100, -1.2f), at(40, -1.2f), at(40, -1.6f), at(59, -1.4f), at(61, -1.4f), at(61, -1.0f)},
      palm);
  ASSERT_EQ(kept.size(), 3u);
  EXPECT_EQ(kept[0].position_mm.x(), 100);
  EXPECT_EQ(kept[1].position_mm.x(), 40);
  EXPECT_EQ(kept[1].svm_score, -1.2f);
  EXPECT_EQ(kept[2].position_mm.x(), 59);
  m.near_palm_mm = 0;  // none: one threshold
  EXPECT_EQ(LowestSvmThreshold(m), -1.0f);
  EXPECT_EQ(ApplySvmThresholds(m, {at(40, -1.2f), at(40, -0.9f)}, palm).size(), 1u);
}

// The second stage's trees: a tree count that the numbers do not match, or a split on a feature
// that does not exist, is one clear error naming the file.
TEST(DetectorModel, BadRankerTreesAreErrors) {
  DetectorModel m = DefaultDetectorModel();
  ASSERT_GT(m.ranker.trees.size(), 1u);
  const std::string path = TempPath("ranker.yaml").string();
  SaveDetectorModel(m, path);
  std::string text = yaml::ReadFileText(path);
  const std::string count = "ranker_trees: " + std::to_string(m.ranker.trees.size());
  ASSERT_NE(text.find(count), std::string::npos);
  text.replace(text.find(count), count.size(), "ranker_trees: " + std::to_string(m.ranker.trees.size() + 1));
  const std::string e = ErrorOf([&] { ParseDetectorModel(text, "more.yaml"); });
  EXPECT_NE(e.find("more.yaml: ranker_nodes has " + std::to_string(10 * m.ranker.trees.size()) + " numbers"),
            std::string::npos) << e;
  EXPECT_EQ(e.find('\n'), std::string::npos) << e;

  m.ranker.trees[1].child_feature[1] = kNumRankerFeatures;
  SaveDetectorModel(m, path);
  const std::string f = ErrorOf([&] { LoadDetectorModel(path); });
  EXPECT_NE(f.find(path + ": ranker_nodes names a feature that does not exist"), std::string::npos) << f;
}

TEST(DetectorModel, WrongWeightCountIsAnError) {
  DetectorModel m = DefaultDetectorModel();
  m.svm.weights.resize(100);
  const std::string path = TempPath("short.yaml").string();
  SaveDetectorModel(m, path);
  const std::string e = ErrorOf([&] { LoadDetectorModel(path); });
  EXPECT_NE(e.find("svm_weights has 100"), std::string::npos) << e;
}

TEST(FingertipDetector, AllZeroDepthOrEmptyMaskGivesNoCandidates) {
  FingertipDetector det(DefaultDetectorModel(), DetectorOptions(), Backend::kCpu, nullptr);
  const Camera cam = DepthCamera();
  const cv::Mat zero(240, 320, CV_32FC1, cv::Scalar(0)), full(240, 320, CV_8UC1, cv::Scalar(255));
  EXPECT_TRUE(det.Detect(zero, full, cam).empty());
  const cv::Mat depth(240, 320, CV_32FC1, cv::Scalar(400)), none(240, 320, CV_8UC1, cv::Scalar(0));
  EXPECT_TRUE(det.Detect(depth, none, cam).empty());
  EXPECT_TRUE(det.Detect(cv::Mat(0, 0, CV_32FC1), cv::Mat(0, 0, CV_8UC1), cam).empty());
}

TEST(FingertipDetector, WrongImageTypesOrSizesAreErrors) {
  FingertipDetector det(DefaultDetectorModel(), DetectorOptions(), Backend::kCpu, nullptr);
  const Camera cam = DepthCamera();
  EXPECT_THROW(det.Detect(cv::Mat(240, 320, CV_16UC1), cv::Mat(240, 320, CV_8UC1), cam), Error);
  EXPECT_THROW(det.Detect(cv::Mat(240, 320, CV_32FC1), cv::Mat(240, 321, CV_8UC1), cam), Error);
  EXPECT_THROW(det.Detect(cv::Mat(240, 320, CV_32FC1), cv::Mat(240, 320, CV_32FC1), cam), Error);
  EXPECT_THROW(FingertipDetector(DefaultDetectorModel(), DetectorOptions(), Backend::kVulkan, nullptr), Error);
}

FingertipCandidate At(double x, double y, double z, float score) {
  FingertipCandidate c;
  c.position_mm = Eigen::Vector3d(x, y, z);
  c.score = score;
  return c;
}

TEST(SelectFingertips, RejectsTooNearAndTooFarAndKeepsTheFiveBest) {
  const Eigen::Vector3d palm(0, 0, 400);
  PalmDistanceOptions o;  // [20, 160] mm
  std::vector<FingertipCandidate> c = {
      At(0, 0, 410, 9.f),     // 10 mm: on the palm
      At(0, -200, 400, 8.f),  // 200 mm: the background
      At(0, -19.9, 400, 7.f), // just too near
      At(0, -160.1, 400, 7.f),// just too far
  };
  for (int k = 0; k < 7; ++k) c.push_back(At(k * 5.0, -80, 400, static_cast<float>(k)));
  const auto out = SelectFingertips(c, palm, o);
  ASSERT_EQ(out.size(), 5u);
  for (size_t i = 0; i < out.size(); ++i) EXPECT_EQ(out[i].score, 6.f - i);
  o.min_mm = 5;
  o.max_fingertips = 2;
  const auto two = SelectFingertips(c, palm, o);
  ASSERT_EQ(two.size(), 2u);
  EXPECT_EQ(two[0].score, 9.f);
  EXPECT_EQ(two[1].score, 7.f);
}

// Held-out synthetic frames: seeds that neither the shipped model's training (1), validation
// (1001) nor train-detector's own test (2001) use.
const std::vector<LabelledDepthFrame>& HeldOutFrames() {
  static const std::vector<LabelledDepthFrame> frames =
      RenderLabelledFrames(DefaultHandModel(), DepthCamera(), 4001, 14);
  return frames;
}

// The shipped model's second stage re-scores local maxima: Detect returns them unsuppressed, best
// SVM score first, each on the hand where the depth camera sees it; Select suppresses them by the
// trees' score.
TEST(FingertipDetector, CandidatesAreOnTheHandAndSelectSuppressesThem) {
  FingertipDetector det(DefaultDetectorModel(), DetectorOptions(), Backend::kCpu, nullptr);
  ASSERT_TRUE(det.model().rank_local_maxima);
  const Camera cam = DepthCamera();
  int total = 0, selected = 0;
  for (const LabelledDepthFrame& f : HeldOutFrames()) {
    const auto c = det.Detect(f.depth_mm, f.hand_mask, cam);
    total += static_cast<int>(c.size());
    EXPECT_LE(det.SecondStageInput(c, f.palm_centre).size(), static_cast<size_t>(DetectorOptions().max_local_maxima));
    for (size_t i = 0; i < c.size(); ++i) {
      if (i > 0) {
        EXPECT_GE(c[i - 1].score, c[i].score);
      }
      EXPECT_GT(c[i].score, LowestSvmThreshold(det.model()));
      EXPECT_EQ(c[i].score, c[i].svm_score);
      const cv::Point p(cvRound(c[i].pixel.x), cvRound(c[i].pixel.y));
      ASSERT_TRUE(cv::Rect(0, 0, 320, 240).contains(p));
      // Its 3D point is where the depth camera sees it.
      Eigen::Vector2d px;
      ASSERT_TRUE(cam.Project(c[i].position_mm, &px));
      EXPECT_NEAR(px.x(), c[i].pixel.x, 1e-3);
      EXPECT_NEAR(px.y(), c[i].pixel.y, 1e-3);
    }
    const auto s = det.Select(c, f.depth_mm, f.hand_mask, cam, f.palm_centre, PalmDistanceOptions());
    selected += static_cast<int>(s.size());
    EXPECT_LE(s.size(), 5u);
    for (size_t i = 0; i < s.size(); ++i) {
      if (i > 0) {
        EXPECT_GE(s[i - 1].score, s[i].score);
      }
      EXPECT_GT(s[i].score, det.model().ranker.threshold);
      for (size_t j = 0; j < i; ++j) EXPECT_GE((s[i].position_mm - s[j].position_mm).norm(), DetectorOptions().nms_radius_mm);
    }
  }
  EXPECT_GT(total, 5 * 14);
  EXPECT_GT(selected, 3 * 14);
}

// A model without a second stage on local maxima: Detect suppresses by the SVM score.
TEST(FingertipDetector, WithoutRankingLocalMaximaDetectSuppresses) {
  DetectorModel model = DefaultDetectorModel();
  model.rank_local_maxima = false;
  FingertipDetector det(model, DetectorOptions(), Backend::kCpu, nullptr);
  const Camera cam = DepthCamera();
  for (const LabelledDepthFrame& f : HeldOutFrames()) {
    const auto c = det.Detect(f.depth_mm, f.hand_mask, cam);
    EXPECT_LE(c.size(), static_cast<size_t>(DetectorOptions().max_candidates));
    for (size_t i = 0; i < c.size(); ++i) {
      for (size_t j = 0; j < i; ++j) EXPECT_GE((c[i].position_mm - c[j].position_mm).norm(), DetectorOptions().nms_radius_mm);
    }
  }
}

// 140 held-out frames (20 per motion family, seed 4001). Measured with the shipped model: recall
// 0.957 of 676 visible fingertips within 10 mm, mean error 2.00 mm, 0.33 false candidates per
// frame after the palm filter (ground-truth palm centre). With two pyramid levels and one SVM
// threshold (the model before): 0.945, 1.99 mm and 0.40; without the tip depth regressor, with
// 400 trees and with the palm filter from 30 mm: 0.917, 2.23 mm and 0.57. Version 3's second
// stage (13 features, on the SVM's 20 suppressed candidates): 0.873, 2.34 mm and 0.67. The
// bounds are the measurements rounded against us; the recall bound is the method's target.
TEST(FingertipDetector, QualityOnHeldOutSyntheticFrames) {
  FingertipDetector det(DefaultDetectorModel(), DetectorOptions(), Backend::kCpu, nullptr);
  const std::vector<LabelledDepthFrame> frames = RenderLabelledFrames(DefaultHandModel(), DepthCamera(), 4001, 140);
  const DetectionQuality q = EvaluateDetector(det, frames, DepthCamera(), PalmDistanceOptions(), 10.0);
  std::printf("held-out (seed 4001, %d frames): recall %.3f of %d visible tips within 10 mm, mean error %.2f mm, "
              "%.2f false candidates per frame\n",
              q.frames, q.Recall(), q.visible_tips, q.mean_error_mm, q.FalsePerFrame());
  EXPECT_GE(q.Recall(), 0.95);
  EXPECT_LE(q.FalsePerFrame(), 0.35);
  EXPECT_LE(q.mean_error_mm, 2.05);
}

class VulkanFingertipTest : public testing::VulkanTest {};

TEST_F(VulkanFingertipTest, VulkanDetectorMatchesCpu) {
  HANDTRACK_VULKAN_CONTEXT(ctx, false);
  FingertipDetector cpu(DefaultDetectorModel(), DetectorOptions(), Backend::kCpu, nullptr);
  FingertipDetector gpu(DefaultDetectorModel(), DetectorOptions(), Backend::kVulkan, ctx);
  EXPECT_EQ(gpu.backend(), Backend::kVulkan);
  const Camera cam = DepthCamera();
  for (size_t i = 0; i < HeldOutFrames().size(); i += 4) {
    const LabelledDepthFrame& f = HeldOutFrames()[i];
    const auto a = cpu.DetectWindows(f.depth_mm, f.hand_mask, cam, -1.0f);
    const auto b = gpu.DetectWindows(f.depth_mm, f.hand_mask, cam, -1.0f);
    ASSERT_EQ(a.size(), b.size()) << "frame " << i;
    for (size_t k = 0; k < a.size(); ++k) {
      EXPECT_NEAR(a[k].score, b[k].score, 1e-4);
      EXPECT_NEAR(a[k].pixel.x, b[k].pixel.x, 1e-2);
      EXPECT_NEAR(a[k].pixel.y, b[k].pixel.y, 1e-2);
    }
  }
}

// The real Kinect frame of the NYU Hand Pose Dataset (../shared/data/nyu/README.md): 640x480,
// fx 588.03, fy 587.07, the hand at ~750 mm, a different sensor and scale from the training data.
// The hand is the nearest blob (within 100 mm of the nearest depth); the palm centre is the
// annotated palm joint.
TEST(FingertipDetector, RealKinectFrame) {
  HANDTRACK_SKIP_WITHOUT_DATA(data);
  const std::string dir = data + "/nyu";
  const cv::Mat im = cv::imread(dir + "/depth_1_0000001.png", cv::IMREAD_UNCHANGED);
  ASSERT_EQ(im.type(), CV_8UC3);
  cv::Mat depth(im.rows, im.cols, CV_32FC1);
  for (int y = 0; y < im.rows; ++y) {
    for (int x = 0; x < im.cols; ++x) {
      const cv::Vec3b p = im.at<cv::Vec3b>(y, x);  // BGR: depth = (G << 8) | B
      depth.at<float>(y, x) = static_cast<float>((p[1] << 8) | p[0]);
    }
  }
  double nearest = 0;
  cv::minMaxLoc(depth, &nearest, nullptr, nullptr, nullptr, depth > 0);
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats((depth > 0) & (depth < nearest + 100), labels, stats, centroids, 8);
  int blob = 1;
  for (int i = 1; i < n; ++i) {
    if (stats.at<int>(i, cv::CC_STAT_AREA) > stats.at<int>(blob, cv::CC_STAT_AREA)) blob = i;
  }
  const cv::Mat mask = labels == blob;
  const Camera cam = PinholeDepthCamera("nyu_kinect", 640, 480, 588.03, 587.07, 320, 240);
  std::ifstream gt(dir + "/nyu_test_frame1_gt_uvd.txt");
  std::vector<double> uvd(42);
  for (double& v : uvd) ASSERT_TRUE(static_cast<bool>(gt >> v));
  auto joint = [&](int j) { return cam.Unproject(Eigen::Vector2d(uvd[3 * j], uvd[3 * j + 1]), uvd[3 * j + 2]); };
  FingertipDetector det(DefaultDetectorModel(), DetectorOptions(), Backend::kCpu, nullptr);
  const auto tips = det.Select(det.Detect(depth, mask, cam), depth, mask, cam, joint(13), PalmDistanceOptions());
  int found = 0;
  for (int j : {0, 2, 4, 6, 8}) {  // pinky, ring, middle, index, thumb tips
    double best = 1e9;
    for (const FingertipCandidate& c : tips) best = std::min(best, (c.position_mm - joint(j)).norm());
    std::printf("NYU fingertip joint %d: nearest candidate %.1f mm\n", j + 1, best);
    found += best <= 15.0 ? 1 : 0;
  }
  std::printf("NYU: %d of 5 fingertips within 15 mm (%zu candidates after the palm filter)\n", found, tips.size());
  // Measured: all five within 4.9-9.8 mm (with two pyramid levels 5.0-8.5 mm, before the tip
  // depth regressor 4.6-8.8 mm, version 3's second stage 3.6-9.0 mm). With the SVM score alone the ring tip's window ranked sixth, below
  // a false candidate on the palm, and 4 of 5 were found.
  EXPECT_EQ(found, 5);
}

}  // namespace
}  // namespace handtrack
