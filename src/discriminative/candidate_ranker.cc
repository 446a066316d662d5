#include "discriminative/candidate_ranker.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <numeric>

#include "discriminative/fingertip_detector.h"
#include "handtrack/error.h"

namespace handtrack {
namespace {

// Shares of a disc that are hand, and hand near a surface depth.
struct DiscShares {
  float hand = 0, near = 0;
};

// What one pass over the pixels around `centre` sees: per radius in radii_px, the shares of its
// disc that are hand and hand within kNearSurfaceMm of surface_mm (pixels outside the image count
// as not hand); and the hand depths whose distance from centre lies in [ring_px.first,
// ring_px.second] (none when the ring is empty, first > second).
struct Neighbourhood {
  std::vector<DiscShares> discs;
  std::vector<float> ring;
};

// Hand depth at pixel (u, v), 0 where it is off the image, off the mask or unmeasured.
float HandDepthAt(const cv::Mat& depth_mm, const cv::Mat& hand_mask, int u, int v) {
  if (u < 0 || v < 0 || u >= depth_mm.cols || v >= depth_mm.rows || hand_mask.at<uint8_t>(v, u) == 0) return 0.f;
  const float z = depth_mm.at<float>(v, u);
  return z > 0.f ? z : 0.f;
}
// ...at the pixel nearest to (x, y).
float HandDepthAt(const cv::Mat& depth_mm, const cv::Mat& hand_mask, double x, double y) {
  return HandDepthAt(depth_mm, hand_mask, static_cast<int>(std::lround(x)), static_cast<int>(std::lround(y)));
}

// The largest s >= 0 with s^2 <= rest, or -1 when rest < 0: the half-width of a disc's row.
int RowSpan(double rest) {
  if (rest < 0) return -1;
  int s = static_cast<int>(std::sqrt(rest));
  while (static_cast<double>(s) * s > rest) --s;
  while (static_cast<double>(s + 1) * (s + 1) <= rest) ++s;
  return s;
}

// The smallest a >= 0 with a^2 >= rest: where a ring's row starts.
int RowStart(double rest) {
  if (rest <= 0) return 0;
  int a = static_cast<int>(std::ceil(std::sqrt(rest)));
  while (a > 0 && static_cast<double>(a - 1) * (a - 1) >= rest) --a;
  while (static_cast<double>(a) * a < rest) ++a;
  return a;
}

Neighbourhood Survey(const cv::Mat& depth_mm, const cv::Mat& hand_mask, const cv::Point2d& centre,
                     const std::vector<double>& radii_px, double surface_mm,
                     std::pair<double, double> ring_px = {1.0, 0.0}) {
  const int cx = static_cast<int>(std::lround(centre.x)), cy = static_cast<int>(std::lround(centre.y));
  // A disc holds the pixels within its radius, at least the centre's four neighbours.
  const size_t discs = radii_px.size();
  std::vector<double> r2(discs);
  int reach = static_cast<int>(std::max(0.0, ring_px.second));
  for (size_t k = 0; k < discs; ++k) {
    r2[k] = std::max(1.0, radii_px[k] * radii_px[k]);
    reach = std::max(reach, std::max(1, static_cast<int>(radii_px[k])));
  }
  const double ring_lo = ring_px.first * ring_px.first, ring_hi = ring_px.second * ring_px.second;
  std::vector<int> all(discs, 0), hand(discs, 0), near(discs, 0), span(discs);
  // Per row: the hand depth of each pixel (0: not hand, off the image included) and the counts of
  // hand and near pixels left of it, so that a disc's row is two look-ups.
  std::vector<float> z(2 * reach + 1);
  std::vector<int> hand_before(2 * reach + 2), near_before(2 * reach + 2);
  Neighbourhood n;
  for (int dy = -reach; dy <= reach; ++dy) {
    const double dy2 = static_cast<double>(dy) * dy;
    int widest = -1;
    for (size_t k = 0; k < discs; ++k) {
      span[k] = std::min(reach, RowSpan(r2[k] - dy2));  // reach holds every disc; min() says so
      widest = std::max(widest, span[k]);
    }
    const int ring_end = ring_lo <= ring_hi ? RowSpan(ring_hi - dy2) : -1;
    widest = std::min(reach, std::max(widest, ring_end));
    if (widest < 0) continue;
    const int y = cy + dy;
    const bool row_on_image = y >= 0 && y < depth_mm.rows;
    const float* depth_row = row_on_image ? depth_mm.ptr<float>(y) : nullptr;
    const uint8_t* mask_row = row_on_image ? hand_mask.ptr<uint8_t>(y) : nullptr;
    for (int i = 0; i <= 2 * widest; ++i) {
      const int x = cx - widest + i;
      const float d = row_on_image && x >= 0 && x < depth_mm.cols && mask_row[x] != 0 ? depth_row[x] : 0.f;
      z[i] = d > 0.f ? d : 0.f;  // HandDepthAt
      const bool is_hand = z[i] > 0.f;
      const bool is_near = is_hand && std::abs(z[i] - surface_mm) < kNearSurfaceMm;
      hand_before[i + 1] = hand_before[i] + (is_hand ? 1 : 0);
      near_before[i + 1] = near_before[i] + (is_near ? 1 : 0);
    }
    for (size_t k = 0; k < discs; ++k) {
      if (span[k] < 0) continue;
      const int first = widest - span[k], end = widest + span[k] + 1;  // columns of z
      all[k] += end - first;
      hand[k] += hand_before[end] - hand_before[first];
      near[k] += near_before[end] - near_before[first];
    }
    // The ring's pixels of this row, |dx| in [start, ring_end], on both sides.
    for (int a = RowStart(ring_lo - dy2); a <= std::min(ring_end, widest); ++a) {
      for (int i : {widest - a, widest + a}) {
        if (z[i] > 0.f) n.ring.push_back(z[i]);
        if (a == 0) break;
      }
    }
  }
  for (size_t k = 0; k < discs; ++k) {
    n.discs.push_back({static_cast<float>(hand[k]) / all[k], static_cast<float>(near[k]) / all[k]});
  }
  return n;
}

// The median of the ring's depths minus surface_mm (clipped to +-60 mm); 0 for an empty ring.
float Relief(std::vector<float> ring, double surface_mm) {
  if (ring.empty()) return 0.f;
  std::nth_element(ring.begin(), ring.begin() + ring.size() / 2, ring.end());
  return std::clamp(static_cast<float>(ring[ring.size() / 2] - surface_mm), -60.f, 60.f);
}

// How far the hand goes on from `start` in the image direction `angle` (radians), mm (see
// kRayOutward): one-pixel steps up to kRayReachMm, ending before the first step off the hand or
// across a depth jump.
float RayLength(const cv::Mat& depth_mm, const cv::Mat& hand_mask, const cv::Point2d& start, double angle,
                double px_per_mm) {
  const double dx = std::cos(angle), dy = std::sin(angle);
  float previous = 0.f, length = 0.f;
  for (double r = 0; r <= kRayReachMm * px_per_mm; r += 1.0) {
    const float z = HandDepthAt(depth_mm, hand_mask, start.x + dx * r, start.y + dy * r);
    if (z == 0.f || (previous > 0.f && std::abs(z - previous) > kRayDepthJumpMm)) break;
    previous = z;
    length = static_cast<float>(r / px_per_mm);
  }
  return length;
}

void AddRays(const cv::Mat& depth_mm, const cv::Mat& hand_mask, const cv::Point2d& p, double outward,
             double px_per_mm, RankerFeatures* f) {
  std::array<float, kNumRays> rays{};
  for (int k = 0; k < kNumRays; ++k) {
    rays[k] = px_per_mm > 0 ? RayLength(depth_mm, hand_mask, p, outward + 2 * M_PI * k / kNumRays, px_per_mm) : 0.f;
  }
  (*f)[kRayOutward] = rays[0];
  (*f)[kRayInward] = rays[kNumRays / 2];
  (*f)[kRaySideways] = std::min(rays[kNumRays / 4], rays[3 * kNumRays / 4]);
  std::sort(rays.begin(), rays.end());
  for (int k = 0; k < kNumSortedRays; ++k) {
    // The shortest, every second one, the longest: 0, 2, ..., 12, 15 of 16.
    (*f)[kRaySorted + k] = rays[k + 1 < kNumSortedRays ? 2 * k : kNumRays - 1];
  }
}

void AddPolarDepths(const cv::Mat& depth_mm, const cv::Mat& hand_mask, const cv::Point2d& p, double outward,
                    double px_per_mm, double surface_mm, RankerFeatures* f) {
  for (int i = 0; i < kNumPolarRadii; ++i) {
    for (int k = 0; k < kNumPolarAngles; ++k) {
      const double a = outward + 2 * M_PI * k / kNumPolarAngles, r = kPolarRadiiMm[i] * px_per_mm;
      const float z = HandDepthAt(depth_mm, hand_mask, p.x + std::cos(a) * r, p.y + std::sin(a) * r);
      (*f)[kPolarDepth + i * kNumPolarAngles + k] =
          z > 0.f ? std::clamp(static_cast<float>(z - surface_mm), -40.f, 40.f) : kPolarNotHand;
    }
  }
}

}  // namespace

RankerFeatures CandidateFeatures(const cv::Mat& depth_mm, const cv::Mat& hand_mask, const Camera& camera,
                                 const FingertipCandidate& candidate, const Eigen::Vector3d& palm_centre_mm,
                                 double tip_depth_offset_mm, int rank) {
  RankerFeatures f{};
  const double z = camera.ToCamera(candidate.position_mm).z();
  // A candidate not in front of the camera (not one of Detect's) has no neighbourhood: its discs
  // shrink to the one pixel under it.
  const double px_per_mm = z > 1.0 ? camera.MeanFocal() / z : 0.0;
  const double surface = z - tip_depth_offset_mm;
  const cv::Point2d p(candidate.pixel.x, candidate.pixel.y);
  f[kSvmScore] = candidate.svm_score;
  f[kPalmDistance] = static_cast<float>((candidate.position_mm - palm_centre_mm).norm());
  f[kPyramidScale] = candidate.scale;
  f[kSvmRank] = static_cast<float>(rank);
  // The 8, 14 and 22 mm discs and the 12-20 mm ring in one pass.
  const Neighbourhood around = Survey(depth_mm, hand_mask, p, {8.0 * px_per_mm, 14.0 * px_per_mm, 22.0 * px_per_mm},
                                      surface, {12.0 * px_per_mm, 20.0 * px_per_mm});
  const std::array<std::pair<int, int>, 3> discs = {{{kHand8, kNear8}, {kHand14, kNear14}, {kHand22, kNear22}}};
  for (size_t i = 0; i < discs.size(); ++i) {
    f[discs[i].first] = around.discs[i].hand;
    f[discs[i].second] = around.discs[i].near;
  }
  f[kRelief] = Relief(around.ring, surface);
  // "Beyond": along the image direction from the palm centre through the candidate.
  Eigen::Vector2d palm_px;
  Eigen::Vector2d u = Eigen::Vector2d::Zero();
  if (camera.Project(palm_centre_mm, &palm_px)) {
    u = Eigen::Vector2d(p.x, p.y) - palm_px;
    if (u.norm() > 1e-9) u.normalize();
  }
  for (const auto& [feature, along_mm] : {std::pair{kBeyond12, 12.0}, std::pair{kBeyond24, 24.0}}) {
    const cv::Point2d q(p.x + u.x() * along_mm * px_per_mm, p.y + u.y() * along_mm * px_per_mm);
    f[feature] = Survey(depth_mm, hand_mask, q, {6.0 * px_per_mm}, surface).discs[0].near;
  }
  const double outward = std::atan2(u.y(), u.x());
  AddRays(depth_mm, hand_mask, p, outward, px_per_mm, &f);
  AddPolarDepths(depth_mm, hand_mask, p, outward, px_per_mm, surface, &f);
  return f;
}

float RankerTree::Evaluate(const RankerFeatures& x) const {
  const int side = x[feature] > threshold ? 1 : 0;
  const int below = x[child_feature[side]] > child_threshold[side] ? 1 : 0;
  return leaf[2 * side + below];
}

namespace {

// The bias plus every tree's leaf, summed in tree order, so the result is the same on every run.
float SumOfTrees(float bias, const std::vector<RankerTree>& trees, const RankerFeatures& x) {
  float s = bias;
  for (const RankerTree& t : trees) s += t.Evaluate(x);
  return s;
}

// The same for several feature vectors, tree by tree; each vector's sum is still in tree order.
// The features are laid out feature by feature (x[f * n + k]) so that a tree's loop over the
// vectors reads consecutive floats and runs without branches (vectorised).
std::vector<float> SumsOfTrees(float bias, const std::vector<RankerTree>& trees, const std::vector<RankerFeatures>& xs) {
  const size_t n = xs.size();
  if (n == 0) return {};  // no vectors: nothing to sum, and no feature column to point into
  std::vector<float> x(n * kNumRankerFeatures);
  for (size_t k = 0; k < n; ++k) {
    for (int f = 0; f < kNumRankerFeatures; ++f) x[f * n + k] = xs[k][f];
  }
  std::vector<float> s(n, bias);
  for (const RankerTree& t : trees) {
    const float* root = &x[t.feature * n];
    const float* left = &x[t.child_feature[0] * n];
    const float* right = &x[t.child_feature[1] * n];
    const float root_threshold = t.threshold, left_threshold = t.child_threshold[0],
                right_threshold = t.child_threshold[1];
    const float ll = t.leaf[0], lr = t.leaf[1], rl = t.leaf[2], rr = t.leaf[3];
    for (size_t k = 0; k < n; ++k) {
      const bool side = root[k] > root_threshold;
      const float leaf_left = left[k] > left_threshold ? lr : ll;
      const float leaf_right = right[k] > right_threshold ? rr : rl;
      s[k] += side ? leaf_right : leaf_left;
    }
  }
  return s;
}

}  // namespace

float CandidateRanker::Score(const RankerFeatures& x) const { return SumOfTrees(bias, trees, x); }

std::vector<float> CandidateRanker::Scores(const std::vector<RankerFeatures>& xs) const {
  return SumsOfTrees(bias, trees, xs);
}

float TipDepthRegressor::Offset(const RankerFeatures& x) const { return SumOfTrees(bias, trees, x); }

std::vector<float> TipDepthRegressor::Offsets(const std::vector<RankerFeatures>& xs) const {
  return SumsOfTrees(bias, trees, xs);
}

namespace {

// The best split of the samples in `index` (gain of the Newton step, Chen and Guestrin Eq. 7).
struct Split {
  int feature = 0;
  float threshold = std::numeric_limits<float>::max();  // no split gains: everything goes left
  double gain = 0;
};

// The training samples with each feature replaced by its bin: the number of the feature's cuts
// (ascending quantiles) that the value exceeds, so that "x > cuts[k]" is "bin > k". A split's
// gradient sums then come from one pass over the samples per node, not one per cut.
struct BinnedSamples {
  std::vector<std::vector<float>> cuts;  // per feature
  std::vector<uint8_t> bins;             // sample i, feature f at i * kNumRankerFeatures + f
};

BinnedSamples Bin(const std::vector<RankerFeatures>& x, int cuts_per_feature) {
  const size_t n = x.size();
  BinnedSamples b;
  b.cuts.resize(kNumRankerFeatures);
  b.bins.resize(n * kNumRankerFeatures);
  for (int f = 0; f < kNumRankerFeatures; ++f) {
    std::vector<float> v(n);
    for (size_t i = 0; i < n; ++i) v[i] = x[i][f];
    std::sort(v.begin(), v.end());
    for (int q = 1; q < cuts_per_feature; ++q) b.cuts[f].push_back(v[n * q / cuts_per_feature]);
    b.cuts[f].erase(std::unique(b.cuts[f].begin(), b.cuts[f].end()), b.cuts[f].end());
    for (size_t i = 0; i < n; ++i) {
      const auto above = std::lower_bound(b.cuts[f].begin(), b.cuts[f].end(), x[i][f]) - b.cuts[f].begin();
      b.bins[i * kNumRankerFeatures + f] = static_cast<uint8_t>(above);
    }
  }
  return b;
}

Split BestSplit(const BinnedSamples& b, const std::vector<int>& index, const std::vector<double>& g,
                const std::vector<double>& h, double l2) {
  constexpr int kMaxBins = 256;
  std::vector<double> gs(kNumRankerFeatures * kMaxBins, 0.0), hs(kNumRankerFeatures * kMaxBins, 0.0);
  double G = 0, H = 0;
  for (int i : index) {
    G += g[i];
    H += h[i];
    const uint8_t* bin = &b.bins[static_cast<size_t>(i) * kNumRankerFeatures];
    for (int f = 0; f < kNumRankerFeatures; ++f) {
      gs[f * kMaxBins + bin[f]] += g[i];
      hs[f * kMaxBins + bin[f]] += h[i];
    }
  }
  Split best;
  for (int f = 0; f < kNumRankerFeatures; ++f) {
    double gl = 0, hl = 0;
    for (size_t k = 0; k < b.cuts[f].size(); ++k) {
      gl += gs[f * kMaxBins + k];
      hl += hs[f * kMaxBins + k];
      const double gr = G - gl, hr = H - hl;
      const double gain = gl * gl / (hl + l2) + gr * gr / (hr + l2) - G * G / (H + l2);
      if (gain > best.gain) best = {f, b.cuts[f][k], gain};
    }
  }
  return best;
}

// Gradient boosting of depth-two trees (Friedman 2001, with Newton leaf values): `gradients`
// fills the loss's first and second derivatives at the current scores. Returns the trees, the
// stored leaves shrunk by the learning rate.
std::vector<RankerTree> BoostTrees(const std::vector<RankerFeatures>& x, float bias,
                                   const RankerTrainingOptions& options,
                                   const std::function<void(const std::vector<double>& score, std::vector<double>* g,
                                                            std::vector<double>* h)>& gradients) {
  const size_t n = x.size();
  if (options.cuts < 2 || options.cuts > 256) throw Error("ranker training: cuts must be in [2, 256]");
  const BinnedSamples binned = Bin(x, options.cuts);
  std::vector<double> score(n, bias), g(n), h(n);
  std::vector<int> all(n);
  std::iota(all.begin(), all.end(), 0);
  std::vector<RankerTree> trees;
  for (int round = 0; round < options.rounds; ++round) {
    gradients(score, &g, &h);
    RankerTree t;
    const Split root = BestSplit(binned, all, g, h, options.l2);
    t.feature = root.feature;
    t.threshold = root.threshold;
    std::array<std::vector<int>, 2> side;
    for (int i : all) side[x[i][t.feature] > t.threshold ? 1 : 0].push_back(i);
    for (int s = 0; s < 2; ++s) {
      const Split child = BestSplit(binned, side[s], g, h, options.l2);
      t.child_feature[s] = child.feature;
      t.child_threshold[s] = child.threshold;
    }
    std::array<double, 4> gs{}, hs{};
    std::vector<int> leaf(n);
    for (size_t i = 0; i < n; ++i) {
      const int s = x[i][t.feature] > t.threshold ? 1 : 0;
      leaf[i] = 2 * s + (x[i][t.child_feature[s]] > t.child_threshold[s] ? 1 : 0);
      gs[leaf[i]] += g[i];
      hs[leaf[i]] += h[i];
    }
    for (int l = 0; l < 4; ++l) t.leaf[l] = static_cast<float>(-options.learning_rate * gs[l] / (hs[l] + options.l2));
    for (size_t i = 0; i < n; ++i) score[i] += t.leaf[leaf[i]];
    trees.push_back(t);
  }
  return trees;
}

}  // namespace

CandidateRanker TrainCandidateRanker(const std::vector<RankerFeatures>& x, const std::vector<uint8_t>& y,
                                     const RankerTrainingOptions& options) {
  CandidateRanker ranker;
  const size_t n = x.size();
  if (n == 0) return ranker;
  const double positives = std::accumulate(y.begin(), y.end(), 0.0);
  const double prior = std::clamp(positives / n, 1e-3, 1 - 1e-3);
  ranker.bias = static_cast<float>(std::log(prior / (1 - prior)));
  // Logistic loss: g = p - y, h = p (1 - p).
  ranker.trees = BoostTrees(x, ranker.bias, options, [&](const std::vector<double>& score, std::vector<double>* g,
                                                           std::vector<double>* h) {
    for (size_t i = 0; i < n; ++i) {
      const double p = 1 / (1 + std::exp(-score[i]));
      (*g)[i] = p - y[i];
      (*h)[i] = p * (1 - p);
    }
  });
  return ranker;
}

TipDepthRegressor TrainTipDepthRegressor(const std::vector<RankerFeatures>& x, const std::vector<float>& offset_mm,
                                         const RankerTrainingOptions& options) {
  TipDepthRegressor regressor;
  const size_t n = x.size();
  if (n == 0) return regressor;
  regressor.bias = static_cast<float>(std::accumulate(offset_mm.begin(), offset_mm.end(), 0.0) / n);
  // Squared loss: g = prediction - target, h = 1.
  regressor.trees = BoostTrees(x, regressor.bias, options, [&](const std::vector<double>& score,
                                                               std::vector<double>* g, std::vector<double>* h) {
    for (size_t i = 0; i < n; ++i) {
      (*g)[i] = score[i] - offset_mm[i];
      (*h)[i] = 1.0;
    }
  });
  return regressor;
}

}  // namespace handtrack
