#include "discriminative/pose_retrieval.h"

#include <algorithm>
#include <bitset>
#include <cmath>
#include <limits>

#include "handtrack/error.h"
#include "model/kinematics.h"

namespace handtrack {

PoseRetrieval::PoseRetrieval(const HandModel& model, const FingerDatabases& databases,
                             const RetrievalOptions& options)
    : model_(&model), databases_(&databases), options_(options) {
  // As the databases' tips (finger_database.cc): global parameters zero, mirrored back for a
  // left hand, so the points share the tips' frame.
  const Eigen::Matrix3d mirror = model.Mirror();
  HandKinematics kin(model);
  for (int f = 0; f < kNumFingers; ++f) {
    const std::vector<int> chain = model.FingerChain(f);
    const auto& poses = databases.finger(f).poses();
    chain_points_[f].resize(poses.size());
    Pose pose = Pose::Zero();
    for (size_t i = 0; i < poses.size(); ++i) {
      pose.segment<kParamsPerFinger>(FingerParam(static_cast<Finger>(f))) = poses[i];
      kin.Update(pose);
      for (int b : chain) {
        for (double t : {0.0, 0.5}) {
          chain_points_[f][i].push_back(mirror * kin.PointOnBone(b, Eigen::Vector3d(0, t * model.bones[b].length, 0)));
        }
      }
    }
  }
  HandKinematics rest(model);
  rest.Update(Pose::Zero());
  knuckle_y_ = std::numeric_limits<double>::infinity();
  knuckle_x_min_ = std::numeric_limits<double>::infinity();
  knuckle_x_max_ = -std::numeric_limits<double>::infinity();
  for (int f = 1; f < kNumFingers; ++f) {
    const Eigen::Vector3d base = mirror * rest.JointPosition(model.FingerChain(f).front());
    knuckle_y_ = std::min(knuckle_y_, base.y());
    knuckle_x_min_ = std::min(knuckle_x_min_, base.x());
    knuckle_x_max_ = std::max(knuckle_x_max_, base.x());
  }
}

namespace {

using CoverageBits = std::bitset<kCoverageSamples>;

double SquaredSegmentDistance(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const Eigen::Vector3d ab = b - a;
  const double t = std::clamp((p - a).dot(ab) / std::max(ab.squaredNorm(), 1e-12), 0.0, 1.0);
  return (a + t * ab - p).squaredNorm();
}

// The samples (palm frame) within `radius` of a finger's bones: the polyline through its chain's
// points and on to its tip (palm frame).
CoverageBits Covered(const std::vector<Eigen::Vector3d>& samples, const std::vector<Eigen::Vector3d>& chain,
                     const Eigen::Vector3d& tip, double radius) {
  Eigen::Vector3d lo = tip, hi = tip;
  for (const Eigen::Vector3d& p : chain) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  lo.array() -= radius;
  hi.array() += radius;
  CoverageBits covered;
  for (size_t k = 0; k < samples.size(); ++k) {
    const Eigen::Vector3d& q = samples[k];
    if ((q.array() < lo.array()).any() || (q.array() > hi.array()).any()) continue;
    for (size_t i = 0; i < chain.size(); ++i) {
      const Eigen::Vector3d& next = i + 1 < chain.size() ? chain[i + 1] : tip;
      if (SquaredSegmentDistance(q, chain[i], next) < radius * radius) {
        covered.set(k);
        break;
      }
    }
  }
  return covered;
}

// Whether `depth` is given (an image and its camera); an image that is not CV_32FC1 millimetres
// is an error, not a silently skipped test.
bool HasDepth(const DepthEvidence& depth) {
  if (depth.depth_mm != nullptr && depth.depth_mm->type() != CV_32FC1) {
    throw Error("pose retrieval: the depth image must be CV_32FC1 millimetres");
  }
  return depth.depth_mm != nullptr && depth.camera != nullptr;
}

}  // namespace

double PoseRetrieval::FreeSpaceCost(int f, int entry, const PalmFrame& palm,
                                    const DepthEvidence& depth) const {
  if (!HasDepth(depth)) throw Error("pose retrieval: the free-space test needs a depth image and its camera");
  return FreeSpaceCost(f, entry, PalmToWorld(palm), depth);
}

double PoseRetrieval::FreeSpaceCost(int f, int entry, const Eigen::Affine3d& palm_to_world,
                                    const DepthEvidence& depth) const {
  const cv::Mat& d = *depth.depth_mm;
  const Camera& camera = *depth.camera;
  const auto& points = chain_points_[f][entry];
  double cost = 0;
  for (const Eigen::Vector3d& local : points) {
    const Eigen::Vector3d world = palm_to_world * local;
    Eigen::Vector2d px;
    if (!camera.Project(world, &px) || !camera.InImage(px)) continue;  // no evidence
    const int u = static_cast<int>(px.x()), v = static_cast<int>(px.y());
    float nearest = 0;  // the nearest measured surface around the pixel; 0: none
    for (int y = std::max(0, v - 1); y <= std::min(d.rows - 1, v + 1); ++y) {
      for (int x = std::max(0, u - 1); x <= std::min(d.cols - 1, u + 1); ++x) {
        const float z = d.at<float>(y, x);
        if (z > 0 && (nearest == 0 || z < nearest)) nearest = z;
      }
    }
    if (nearest == 0) continue;  // a hole: no evidence
    const double excess = nearest - camera.ToCamera(world).z() - options_.free_space_tolerance_mm;
    cost += std::clamp(excess, 0.0, options_.mu_mm);
  }
  return points.empty() ? 0.0 : cost / static_cast<double>(points.size());
}

namespace {

struct Search {
  int r = 0;
  double mu = 0;
  // nn[c][f]: nearest-neighbour distance of candidate c in finger f's database, or +inf when
  // beyond μ (early rejection).
  std::vector<std::array<double, kNumFingers>> nn;
  // The coverage test: covered[c][f], the finger samples candidate c's entry in finger f's
  // database covers; none when samples == 0.
  std::vector<std::array<CoverageBits, kNumFingers>> covered;
  int samples = 0;
  double coverage_cost = 0;  // coverage_weight · μ
  std::vector<int> label, best_label;
  double best_cost = std::numeric_limits<double>::infinity();
  double best_uncovered = -1;
  int best_labelled = 0;
  long hypotheses = 0, rejected = 0;

  // Depth-first over the candidates: candidate c gets each free finger or no label.
  void Visit(int c, unsigned used, double cost, int labelled, const CoverageBits& union_covered) {
    if (c == r) {
      ++hypotheses;
      const double uncovered = samples > 0 ? 1.0 - static_cast<double>(union_covered.count()) / samples : -1;
      const double d = cost / r + (samples > 0 ? coverage_cost * uncovered : 0.0);
      if (labelled > 0 && (d < best_cost - 1e-12 || (d < best_cost + 1e-12 && labelled > best_labelled))) {
        best_cost = d;
        best_labelled = labelled;
        best_label = label;
        best_uncovered = uncovered;
      }
      return;
    }
    label[c] = -1;
    Visit(c + 1, used, cost + mu, labelled, union_covered);
    for (int f = 0; f < kNumFingers; ++f) {
      if (used & (1u << f)) continue;
      if (!std::isfinite(nn[c][f])) {
        // Rejected early: every completion of this partial labelling is a rejected hypothesis.
        ++rejected;
        continue;
      }
      label[c] = f;
      Visit(c + 1, used | (1u << f), cost + nn[c][f], labelled + 1,
            samples > 0 ? union_covered | covered[c][f] : union_covered);
    }
    label[c] = -1;
  }
};

}  // namespace

Eigen::Affine3d PoseRetrieval::PalmToWorld(const PalmFrame& palm) const {
  return ModelPalmToWorld(*model_, GlobalPoseFromPalmFrame(*model_, palm));
}

std::vector<Eigen::Vector3d> PoseRetrieval::FingerSamples(const std::vector<Eigen::Vector3f>& hand_points,
                                                        const PalmFrame& palm) const {
  const Eigen::Affine3d world_to_palm = PalmToWorld(palm).inverse();
  std::vector<Eigen::Vector3d> fingers;
  for (const Eigen::Vector3f& point : hand_points) {
    const Eigen::Vector3d world = point.cast<double>();
    const Eigen::Vector3d q = world_to_palm * world;
    if (q.y() < 0) continue;  // the forearm's side of the wrist
    if (q.y() > knuckle_y_ - options_.coverage_knuckle_margin_mm ||
        q.x() < knuckle_x_min_ - options_.coverage_side_margin_mm ||
        q.x() > knuckle_x_max_ + options_.coverage_side_margin_mm ||
        std::abs(q.z()) > options_.coverage_plane_band_mm) {
      fingers.push_back(world);
    }
  }
  const size_t stride = (fingers.size() + kCoverageSamples - 1) / kCoverageSamples;
  std::vector<Eigen::Vector3d> samples;
  for (size_t k = 0; k < fingers.size(); k += std::max<size_t>(stride, 1)) samples.push_back(fingers[k]);
  return samples;
}

RetrievalResult PoseRetrieval::RetrieveAt(const std::vector<Eigen::Vector3d>& candidates,
                                          const PalmFrame& palm, const DepthEvidence* free_space_depth,
                                          const std::vector<Eigen::Vector3d>& finger_samples,
                                          const UnshiftedMatches* unshifted) const {
  RetrievalResult result;
  const int r = std::min<int>(static_cast<int>(candidates.size()), options_.max_candidates);
  result.labels.assign(candidates.size(), -1);
  result.tip_distance_mm.assign(candidates.size(), -1.0);
  result.free_space_mm.assign(candidates.size(), -1.0);
  if (r == 0) return result;

  const Pose global = GlobalPoseFromPalmFrame(*model_, palm);
  const Eigen::Affine3d palm_to_world = ModelPalmToWorld(*model_, global);
  const Eigen::Affine3d world_to_palm = palm_to_world.inverse();
  Search s;
  s.r = r;
  s.mu = options_.mu_mm;
  s.nn.resize(r);
  s.samples = static_cast<int>(finger_samples.size());
  s.coverage_cost = options_.coverage_weight * options_.mu_mm;
  s.covered.resize(s.samples > 0 ? r : 0);
  std::vector<Eigen::Vector3d> samples_in_palm;
  for (const Eigen::Vector3d& w : finger_samples) samples_in_palm.push_back(world_to_palm * w);
  std::vector<std::array<int, kNumFingers>> index(r);
  std::vector<std::array<double, kNumFingers>> tip_distance(r), free_space(r);
  for (int c = 0; c < r; ++c) {
    const Eigen::Vector3d q = world_to_palm * candidates[c];
    for (int f = 0; f < kNumFingers; ++f) {
      FingerDatabase::Match m;
      if (unshifted != nullptr && unshifted->shift_mm == 0) {
        m = unshifted->match[c][f];  // this frame's, looked up already
      } else if (unshifted != nullptr &&
                 unshifted->match[c][f].distance_mm - unshifted->shift_mm > options_.mu_mm + 1e-6) {
        m.distance_mm = std::numeric_limits<double>::infinity();  // cannot pass (the slack: rounding)
      } else {
        m = databases_->finger(f).Nearest(q);
      }
      index[c][f] = m.index;
      tip_distance[c][f] = m.distance_mm;
      free_space[c][f] = 0;
      // The early rejection stays the paper's: on the tip distance alone.
      if (m.distance_mm > options_.mu_mm) {
        s.nn[c][f] = std::numeric_limits<double>::infinity();
        continue;
      }
      if (free_space_depth) free_space[c][f] = FreeSpaceCost(f, m.index, palm_to_world, *free_space_depth);
      s.nn[c][f] = m.distance_mm + options_.free_space_weight * free_space[c][f];
      if (s.samples > 0) {
        s.covered[c][f] = Covered(samples_in_palm, chain_points_[f][m.index],
                                  databases_->finger(f).tips()[m.index].cast<double>(),
                                  options_.coverage_radius_mm);
      }
    }
  }
  s.label.assign(r, -1);
  s.Visit(0, 0u, 0.0, 0, CoverageBits());
  result.hypotheses = s.hypotheses;
  result.rejected = s.rejected;
  if (s.best_label.empty()) return result;

  result.valid = true;
  result.distance = s.best_cost;
  result.uncovered = s.best_uncovered;
  result.pose = global;
  for (int c = 0; c < r; ++c) {
    const int f = s.best_label[c];
    result.labels[c] = f;
    if (f < 0) continue;
    result.tip_distance_mm[c] = tip_distance[c][f];
    result.free_space_mm[c] = free_space[c][f];
    result.fixed[f] = true;
    result.pose.segment<kParamsPerFinger>(FingerParam(static_cast<Finger>(f))) =
        databases_->finger(f).poses()[index[c][f]];
  }
  return result;
}

RetrievalResult PoseRetrieval::Retrieve(const std::vector<Eigen::Vector3d>& candidates,
                                        const PalmFrame& palm, const DepthEvidence& depth) const {
  const DepthEvidence* free_space_depth =
      HasDepth(depth) && options_.free_space_weight > 0 ? &depth : nullptr;
  // The samples are chosen once, in the given palm frame, so that every shift is scored on the
  // same points.
  const std::vector<Eigen::Vector3d> finger_samples =
      depth.hand_points != nullptr && options_.coverage_weight > 0
          ? FingerSamples(*depth.hand_points, palm)
          : std::vector<Eigen::Vector3d>();
  const double range = options_.palm_search_mm, step = options_.palm_search_step_mm;
  const int steps = range > 0 && step > 0 ? static_cast<int>(std::floor(range / step + 1e-9)) : 0;
  UnshiftedMatches unshifted;
  if (steps > 0) {
    const Eigen::Affine3d world_to_palm = PalmToWorld(palm).inverse();
    const int r = std::min<int>(static_cast<int>(candidates.size()), options_.max_candidates);
    for (int c = 0; c < r; ++c) {
      const Eigen::Vector3d q = world_to_palm * candidates[c];
      std::array<FingerDatabase::Match, kNumFingers> m;
      for (int f = 0; f < kNumFingers; ++f) m[f] = databases_->finger(f).Nearest(q);
      unshifted.match.push_back(m);
    }
  }
  RetrievalResult best;
  long hypotheses = 0, rejected = 0;
  double best_shift = 0;
  for (int i = -steps; i <= steps; ++i) {
    for (int j = -steps; j <= steps; ++j) {
      PalmFrame shifted = palm;
      shifted.origin += i * step * palm.x_axis() + j * step * palm.finger_axis();
      unshifted.shift_mm = step * std::hypot(i, j);
      RetrievalResult r = RetrieveAt(candidates, shifted, free_space_depth, finger_samples,
                                     steps > 0 ? &unshifted : nullptr);
      hypotheses += r.hypotheses;
      rejected += r.rejected;
      if (!r.valid) continue;
      const double shift = std::hypot(i, j);
      const auto labelled = [](const RetrievalResult& x) {
        return std::count_if(x.labels.begin(), x.labels.end(), [](int l) { return l >= 0; });
      };
      const bool better =
          !best.valid || r.distance < best.distance - 1e-9 ||
          (r.distance < best.distance + 1e-9 &&
           (labelled(r) > labelled(best) || (labelled(r) == labelled(best) && shift < best_shift)));
      if (better) {
        best = std::move(r);
        best_shift = shift;
      }
    }
  }
  if (!best.valid) {
    best.labels.assign(candidates.size(), -1);
    best.tip_distance_mm.assign(candidates.size(), -1.0);
    best.free_space_mm.assign(candidates.size(), -1.0);
  }
  best.hypotheses = hypotheses;
  best.rejected = rejected;
  return best;
}

std::array<Eigen::Vector3d, kNumFingers> PoseRetrieval::RetrievedTips(const RetrievalResult& result) const {
  std::array<Eigen::Vector3d, kNumFingers> tips;
  tips.fill(Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN()));
  if (!result.valid) return tips;
  HandKinematics kin(*model_);
  kin.Update(result.pose);
  const auto sites = kin.Sites();
  for (int f = 0; f < kNumFingers; ++f) {
    if (result.fixed[f]) tips[f] = sites[f];
  }
  return tips;
}

}  // namespace handtrack
