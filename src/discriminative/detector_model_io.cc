// Detector model files (YAML through cv::FileStorage; layout in config/fingertip_detector.yaml).
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>
#include <opencv2/core.hpp>

#include "common/yaml.h"
#include "discriminative/candidate_ranker.h"
#include "discriminative/fingertip_detector.h"
#include "handtrack/error.h"

namespace handtrack {
namespace {

// The detector's windows are the paper's 32x32 (Section 5.3); the training patches, the scale
// rule and the shipped model assume it.
constexpr int kWindowSize = 32;

// The values of ranker_input (DetectorModel::rank_local_maxima).
constexpr const char* kRankerInputLocalMaxima = "local_maxima";
constexpr const char* kRankerInputSuppressed = "suppressed";

std::vector<double> ReadNumbers(const cv::FileNode& map, const char* key, const std::string& where) {
  const cv::FileNode n = map[key];
  if (n.empty()) throw Error(where + ": missing field '" + key + "'");
  if (!n.isSeq()) throw Error(where + ": field '" + key + "' is not a sequence of numbers");
  std::vector<double> v;
  for (const cv::FileNode& e : n) {
    if (!e.isReal() && !e.isInt()) throw Error(where + ": field '" + key + "' has a non-numeric entry");
    const double x = static_cast<double>(e);
    if (!std::isfinite(x)) throw Error(where + ": field '" + key + "' has a non-finite entry");
    v.push_back(x);
  }
  return v;
}

// Ten numbers per tree: feature, threshold, then the left and the right child's feature and
// threshold, then the four leaves (RankerTree).
constexpr int kNumbersPerTree = 10;

// `n`: how many features the file's format version knows (version 3: those before the rays).
int FeatureIndex(double v, int n, const std::string& key, const std::string& where) {
  if (v != std::floor(v) || v < 0 || v >= static_cast<double>(n)) {
    throw Error(where + ": " + key + " names a feature that does not exist (features are 0 to " +
                std::to_string(n - 1) + "); retrain with handtrack train-detector");
  }
  return static_cast<int>(v);
}

// `trees` trees from the field `<prefix>_nodes`, on the first `features` features.
std::vector<RankerTree> ReadTrees(const cv::FileNode& root, const std::string& prefix, int trees, int features,
                                  const std::string& where) {
  const std::string key = prefix + "_nodes";
  const std::vector<double> v = ReadNumbers(root, key.c_str(), where);
  if (v.size() != static_cast<size_t>(trees) * kNumbersPerTree) {
    throw Error(where + ": " + key + " has " + std::to_string(v.size()) + " numbers, " + std::to_string(trees) +
                " trees need " + std::to_string(static_cast<int64_t>(trees) * kNumbersPerTree) + " (truncated file?)");
  }
  std::vector<RankerTree> out;
  for (int t = 0; t < trees; ++t) {
    const double* n = &v[static_cast<size_t>(t) * kNumbersPerTree];
    RankerTree tree;
    tree.feature = FeatureIndex(n[0], features, key, where);
    tree.threshold = static_cast<float>(n[1]);
    for (int s = 0; s < 2; ++s) {
      tree.child_feature[s] = FeatureIndex(n[2 + 2 * s], features, key, where);
      tree.child_threshold[s] = static_cast<float>(n[3 + 2 * s]);
    }
    for (int l = 0; l < 4; ++l) tree.leaf[l] = static_cast<float>(n[6 + l]);
    out.push_back(tree);
  }
  return out;
}

int ReadTreeCount(const cv::FileNode& root, const std::string& key, const std::string& where) {
  const int trees = yaml::ReadInt(root, key.c_str(), where);
  if (trees < 0) throw Error(where + ": " + key + " must be >= 0");
  return trees;
}

CandidateRanker ReadRanker(const cv::FileNode& root, int version, const std::string& where) {
  CandidateRanker r;
  const int trees = ReadTreeCount(root, "ranker_trees", where);
  if (trees == 0) return r;
  r.bias = static_cast<float>(yaml::ReadDouble(root, "ranker_bias", where));
  r.threshold = static_cast<float>(yaml::ReadDouble(root, "ranker_threshold", where));
  r.trees = ReadTrees(root, "ranker", trees, version >= 4 ? kNumRankerFeatures : kRayOutward, where);
  return r;
}

TipDepthRegressor ReadTipDepth(const cv::FileNode& root, const std::string& where) {
  TipDepthRegressor r;
  const int trees = ReadTreeCount(root, "tip_depth_trees", where);
  if (trees == 0) return r;
  r.bias = static_cast<float>(yaml::ReadDouble(root, "tip_depth_bias", where));
  r.trees = ReadTrees(root, "tip_depth", trees, kNumRankerFeatures, where);
  return r;
}

// Every key a model file of some format version has (the comments: the version that added
// them). An older file may carry a later version's fields, which its version ignores; any other
// key is refused, a typo would otherwise leave a field at its default.
void CheckKeys(const cv::FileNode& root, const std::string& where) {
  yaml::CheckKeys(root,
                  {"format_version", "trained_with", "window_size", "cell_size", "block_size", "block_stride",
                   "bins", "l2hys_threshold", "window_mm", "depth_range_mm", "tip_depth_offset_mm", "threshold",
                   "scale_factors", "svm_bias", "svm_weights",
                   "signed_gradient",                                                    // 2
                   "ranker_trees", "ranker_bias", "ranker_threshold", "ranker_nodes",  // 3
                   "ranker_input",                                                       // 4
                   "tip_depth_trees", "tip_depth_bias", "tip_depth_nodes",              // 5
                   "near_palm_mm", "near_palm_threshold"},                               // 6
                  where);
}

void WriteTrees(const std::vector<RankerTree>& trees, const std::string& prefix, cv::FileStorage& fs) {
  fs << prefix + "_nodes" << "[:";
  for (const RankerTree& t : trees) {
    fs << t.feature << static_cast<double>(t.threshold);
    for (int s = 0; s < 2; ++s) fs << t.child_feature[s] << static_cast<double>(t.child_threshold[s]);
    for (float l : t.leaf) fs << static_cast<double>(l);
  }
  fs << "]";
}

void WriteRanker(const CandidateRanker& r, cv::FileStorage& fs) {
  fs << "ranker_trees" << static_cast<int>(r.trees.size());
  if (r.empty()) return;
  fs << "ranker_bias" << static_cast<double>(r.bias) << "ranker_threshold" << static_cast<double>(r.threshold);
  WriteTrees(r.trees, "ranker", fs);
}

void WriteTipDepth(const TipDepthRegressor& r, cv::FileStorage& fs) {
  fs << "tip_depth_trees" << static_cast<int>(r.trees.size());
  if (r.empty()) return;
  fs << "tip_depth_bias" << static_cast<double>(r.bias);
  WriteTrees(r.trees, "tip_depth", fs);
}

}  // namespace

DetectorModel ParseDetectorModel(const std::string& text, const std::string& source) {
  cv::FileStorage fs = yaml::OpenForRead(text, source);
  const cv::FileNode root = fs.root();
  const std::string& w = source;
  const int version = yaml::ReadInt(root, "format_version", w);
  if (version < 1 || version > kDetectorModelFormatVersion) {
    throw Error(w + ": format_version " + std::to_string(version) + " is not supported (expected 1 to " +
                std::to_string(kDetectorModelFormatVersion) + "); retrain with handtrack train-detector");
  }
  CheckKeys(root, w);
  DetectorModel m;
  m.source = source;
  m.hog.window_size = yaml::ReadInt(root, "window_size", w);
  if (m.hog.window_size != kWindowSize) {
    throw Error(w + ": the model is for " + std::to_string(m.hog.window_size) + "x" +
                std::to_string(m.hog.window_size) + " windows; the detector uses " +
                std::to_string(kWindowSize) + "x" + std::to_string(kWindowSize) +
                " (retrain with handtrack train-detector)");
  }
  m.hog.cell_size = yaml::ReadInt(root, "cell_size", w);
  m.hog.block_size = yaml::ReadInt(root, "block_size", w);
  m.hog.block_stride = yaml::ReadInt(root, "block_stride", w);
  m.hog.bins = yaml::ReadInt(root, "bins", w);
  m.hog.l2hys_threshold = static_cast<float>(yaml::ReadDouble(root, "l2hys_threshold", w));
  // Version 1 knew unsigned gradients only.
  if (version >= 2) {
    const int signed_gradient = yaml::ReadInt(root, "signed_gradient", w);
    if (signed_gradient != 0 && signed_gradient != 1) throw Error(w + ": signed_gradient must be 0 or 1");
    m.hog.signed_gradient = signed_gradient == 1;
  }
  CheckHogParams(m.hog, w);
  m.window_mm = yaml::ReadDouble(root, "window_mm", w);
  m.depth_range_mm = yaml::ReadDouble(root, "depth_range_mm", w);
  m.tip_depth_offset_mm = yaml::ReadDouble(root, "tip_depth_offset_mm", w);
  m.threshold = static_cast<float>(yaml::ReadDouble(root, "threshold", w));
  m.scale_factors = ReadNumbers(root, "scale_factors", w);
  m.trained_with = yaml::ReadStringOr(root, "trained_with", "", w);
  if (!(m.window_mm > 0) || !(m.depth_range_mm > 0)) {
    throw Error(w + ": window_mm and depth_range_mm must be > 0");
  }
  if (m.scale_factors.empty()) throw Error(w + ": scale_factors is empty");
  for (double f : m.scale_factors) {
    if (!(f > 0)) throw Error(w + ": scale_factors must be > 0");
  }
  const std::vector<double> weights = ReadNumbers(root, "svm_weights", w);
  if (weights.size() != static_cast<size_t>(m.hog.DescriptorLength())) {
    throw Error(w + ": svm_weights has " + std::to_string(weights.size()) + " numbers, the HOG descriptor of a " +
                std::to_string(m.hog.window_size) + "x" + std::to_string(m.hog.window_size) + " window " +
                std::to_string(m.hog.DescriptorLength()) + " (truncated file?)");
  }
  m.svm.weights.assign(weights.begin(), weights.end());
  m.svm.bias = static_cast<float>(yaml::ReadDouble(root, "svm_bias", w));
  // Version 3 added the second stage; earlier files rank by the SVM score. Version 3's trees
  // re-score the candidates left after non-maximum suppression, version 4's the local maxima.
  if (version >= 3) m.ranker = ReadRanker(root, version, w);
  if (version >= 4 && !m.ranker.empty()) {
    const std::string input = yaml::ReadStringOr(root, "ranker_input", "", w);
    if (input != kRankerInputLocalMaxima && input != kRankerInputSuppressed) {
      throw Error(w + ": ranker_input must be '" + std::string(kRankerInputLocalMaxima) + "' or '" +
                  kRankerInputSuppressed + "'");
    }
    m.rank_local_maxima = input == kRankerInputLocalMaxima;
  }
  // Version 5 added the tip depth regressor; earlier files place every site at the constant offset.
  if (version >= 5) m.tip_depth = ReadTipDepth(root, w);
  // Version 6 added the threshold near the palm; earlier files have one threshold.
  m.near_palm_threshold = m.threshold;
  if (version >= 6) {
    m.near_palm_mm = yaml::ReadDouble(root, "near_palm_mm", w);
    m.near_palm_threshold = static_cast<float>(yaml::ReadDouble(root, "near_palm_threshold", w));
    if (!(m.near_palm_mm >= 0)) throw Error(w + ": near_palm_mm must be >= 0");
    if (m.near_palm_mm > 0 && m.near_palm_threshold > m.threshold) {
      throw Error(w + ": near_palm_threshold must not be above threshold (it lowers the threshold near the palm)");
    }
  }
  return m;
}

DetectorModel LoadDetectorModel(const std::string& path) {
  if (!std::filesystem::exists(path)) {
    throw Error(path + ": detector model not found (train one with handtrack train-detector --out " + path + ")");
  }
  return ParseDetectorModel(yaml::ReadFileText(path), path);
}

void SaveDetectorModel(const DetectorModel& m, const std::string& path) {
  cv::FileStorage fs(".yaml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
  fs.writeComment("handtrack fingertip detector: HOG (Dalal and Triggs) + linear SVM on depth,");
  fs.writeComment("Sridhar et al., ICCV 2013, Section 5.3. See src/discriminative/fingertip_detector.h.");
  if (!m.trained_with.empty()) fs.writeComment("Reproduce with: " + m.trained_with);
  fs << "format_version" << kDetectorModelFormatVersion;
  fs << "trained_with" << m.trained_with;
  fs << "window_size" << m.hog.window_size << "cell_size" << m.hog.cell_size << "block_size"
     << m.hog.block_size << "block_stride" << m.hog.block_stride << "bins" << m.hog.bins
     << "l2hys_threshold" << static_cast<double>(m.hog.l2hys_threshold) << "signed_gradient"
     << (m.hog.signed_gradient ? 1 : 0);
  fs << "window_mm" << m.window_mm << "depth_range_mm" << m.depth_range_mm << "tip_depth_offset_mm"
     << m.tip_depth_offset_mm << "threshold" << static_cast<double>(m.threshold);
  fs << "near_palm_mm" << m.near_palm_mm << "near_palm_threshold" << static_cast<double>(m.near_palm_threshold);
  fs << "scale_factors" << m.scale_factors;
  fs << "svm_bias" << static_cast<double>(m.svm.bias);
  fs << "svm_weights" << "[:";
  for (float v : m.svm.weights) fs << static_cast<double>(v);
  fs << "]";
  WriteRanker(m.ranker, fs);
  if (!m.ranker.empty()) fs << "ranker_input" << (m.rank_local_maxima ? kRankerInputLocalMaxima : kRankerInputSuppressed);
  WriteTipDepth(m.tip_depth, fs);
  yaml::WriteFileAtomically(path, fs.releaseAndGetString());
}

}  // namespace handtrack
