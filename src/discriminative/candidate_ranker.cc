#include "discriminative/candidate_ranker.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include "discriminative/fingertip_detector.h"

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

Neighbourhood Survey(const cv::Mat& depth_mm, const cv::Mat& hand_mask, const cv::Point2d& centre,
                     const std::vector<double>& radii_px, double surface_mm,
                     std::pair<double, double> ring_px = {1.0, 0.0}) {
  const int cx = static_cast<int>(std::lround(centre.x)), cy = static_cast<int>(std::lround(centre.y));
  // A disc holds the pixels within its radius, at least the centre's four neighbours.
  std::vector<double> r2(radii_px.size());
  int reach = static_cast<int>(std::max(0.0, ring_px.second));
  for (size_t k = 0; k < radii_px.size(); ++k) {
    r2[k] = std::max(1.0, radii_px[k] * radii_px[k]);
    reach = std::max(reach, std::max(1, static_cast<int>(radii_px[k])));
  }
  const double ring_lo = ring_px.first * ring_px.first, ring_hi = ring_px.second * ring_px.second;
  std::vector<int> all(radii_px.size(), 0), hand(radii_px.size(), 0), near(radii_px.size(), 0);
  Neighbourhood n;
  for (int dy = -reach; dy <= reach; ++dy) {
    for (int dx = -reach; dx <= reach; ++dx) {
      const double d2 = dx * dx + dy * dy;
      const int x = cx + dx, y = cy + dy;
      const bool inside = x >= 0 && y >= 0 && x < depth_mm.cols && y < depth_mm.rows;
      const float z = inside ? depth_mm.at<float>(y, x) : 0.f;
      const bool is_hand = inside && hand_mask.at<uint8_t>(y, x) != 0 && z > 0.f;
      const bool is_near = is_hand && std::abs(z - surface_mm) < kNearSurfaceMm;
      for (size_t k = 0; k < radii_px.size(); ++k) {
        if (d2 > r2[k]) continue;
        ++all[k];
        hand[k] += is_hand ? 1 : 0;
        near[k] += is_near ? 1 : 0;
      }
      if (is_hand && d2 >= ring_lo && d2 <= ring_hi) n.ring.push_back(z);
    }
  }
  for (size_t k = 0; k < radii_px.size(); ++k) {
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
  return f;
}

float RankerTree::Evaluate(const RankerFeatures& x) const {
  const int side = x[feature] > threshold ? 1 : 0;
  const int below = x[child_feature[side]] > child_threshold[side] ? 1 : 0;
  return leaf[2 * side + below];
}

float CandidateRanker::Score(const RankerFeatures& x) const {
  // Summed in tree order, so the CPU score is the same on every run.
  float s = bias;
  for (const RankerTree& t : trees) s += t.Evaluate(x);
  return s;
}

namespace {

// The best split of the samples in `index` (gain of the Newton step, Chen and Guestrin Eq. 7).
struct Split {
  int feature = 0;
  float threshold = std::numeric_limits<float>::max();  // no split gains: everything goes left
  double gain = 0;
};

Split BestSplit(const std::vector<RankerFeatures>& x, const std::vector<int>& index, const std::vector<double>& g,
                const std::vector<double>& h, const std::vector<std::vector<float>>& cuts, double l2) {
  double G = 0, H = 0;
  for (int i : index) {
    G += g[i];
    H += h[i];
  }
  Split best;
  for (int f = 0; f < kNumRankerFeatures; ++f) {
    for (float t : cuts[f]) {
      double gl = 0, hl = 0;
      for (int i : index) {
        if (!(x[i][f] > t)) {
          gl += g[i];
          hl += h[i];
        }
      }
      const double gr = G - gl, hr = H - hl;
      const double gain = gl * gl / (hl + l2) + gr * gr / (hr + l2) - G * G / (H + l2);
      if (gain > best.gain) best = {f, t, gain};
    }
  }
  return best;
}

}  // namespace

CandidateRanker TrainCandidateRanker(const std::vector<RankerFeatures>& x, const std::vector<uint8_t>& y,
                                     const RankerTrainingOptions& options) {
  CandidateRanker ranker;
  const size_t n = x.size();
  if (n == 0) return ranker;
  // Per feature, its quantiles as the thresholds a split may use.
  std::vector<std::vector<float>> cuts(kNumRankerFeatures);
  for (int f = 0; f < kNumRankerFeatures; ++f) {
    std::vector<float> v(n);
    for (size_t i = 0; i < n; ++i) v[i] = x[i][f];
    std::sort(v.begin(), v.end());
    for (int q = 1; q < options.cuts; ++q) cuts[f].push_back(v[n * q / options.cuts]);
    cuts[f].erase(std::unique(cuts[f].begin(), cuts[f].end()), cuts[f].end());
  }
  const double positives = std::accumulate(y.begin(), y.end(), 0.0);
  const double prior = std::clamp(positives / n, 1e-3, 1 - 1e-3);
  ranker.bias = static_cast<float>(std::log(prior / (1 - prior)));
  std::vector<double> score(n, ranker.bias), g(n), h(n);
  std::vector<int> all(n);
  std::iota(all.begin(), all.end(), 0);
  for (int round = 0; round < options.rounds; ++round) {
    for (size_t i = 0; i < n; ++i) {
      const double p = 1 / (1 + std::exp(-score[i]));
      g[i] = p - y[i];
      h[i] = p * (1 - p);
    }
    RankerTree t;
    const Split root = BestSplit(x, all, g, h, cuts, options.l2);
    t.feature = root.feature;
    t.threshold = root.threshold;
    std::array<std::vector<int>, 2> side;
    for (int i : all) side[x[i][t.feature] > t.threshold ? 1 : 0].push_back(i);
    for (int s = 0; s < 2; ++s) {
      const Split child = BestSplit(x, side[s], g, h, cuts, options.l2);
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
    ranker.trees.push_back(t);
  }
  return ranker;
}

}  // namespace handtrack
