#include "discriminative/pose_retrieval.h"

#include <algorithm>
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
}

namespace {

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
  return FreeSpaceCost(f, entry, ModelPalmToWorld(*model_, GlobalPoseFromPalmFrame(*model_, palm)), depth);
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
  std::vector<int> label, best_label;
  double best_cost = std::numeric_limits<double>::infinity();
  int best_labelled = 0;
  long hypotheses = 0, rejected = 0;

  // Depth-first over the candidates: candidate c gets each free finger or no label.
  void Visit(int c, unsigned used, double cost, int labelled) {
    if (c == r) {
      ++hypotheses;
      const double d = cost / r;
      if (labelled > 0 && (d < best_cost - 1e-12 || (d < best_cost + 1e-12 && labelled > best_labelled))) {
        best_cost = d;
        best_labelled = labelled;
        best_label = label;
      }
      return;
    }
    label[c] = -1;
    Visit(c + 1, used, cost + mu, labelled);
    for (int f = 0; f < kNumFingers; ++f) {
      if (used & (1u << f)) continue;
      if (!std::isfinite(nn[c][f])) {
        // Rejected early: every completion of this partial labelling is a rejected hypothesis.
        ++rejected;
        continue;
      }
      label[c] = f;
      Visit(c + 1, used | (1u << f), cost + nn[c][f], labelled + 1);
    }
    label[c] = -1;
  }
};

}  // namespace

RetrievalResult PoseRetrieval::RetrieveAt(const std::vector<Eigen::Vector3d>& candidates,
                                          const PalmFrame& palm, const DepthEvidence* free_space_depth) const {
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
  std::vector<std::array<int, kNumFingers>> index(r);
  std::vector<std::array<double, kNumFingers>> tip_distance(r), free_space(r);
  for (int c = 0; c < r; ++c) {
    const Eigen::Vector3d q = world_to_palm * candidates[c];
    for (int f = 0; f < kNumFingers; ++f) {
      const FingerDatabase::Match m = databases_->finger(f).Nearest(q);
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
    }
  }
  s.label.assign(r, -1);
  s.Visit(0, 0u, 0.0, 0);
  result.hypotheses = s.hypotheses;
  result.rejected = s.rejected;
  if (s.best_label.empty()) return result;

  result.valid = true;
  result.distance = s.best_cost;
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
  const double range = options_.palm_search_mm, step = options_.palm_search_step_mm;
  const int steps = range > 0 && step > 0 ? static_cast<int>(std::floor(range / step + 1e-9)) : 0;
  RetrievalResult best;
  long hypotheses = 0, rejected = 0;
  double best_shift = 0;
  for (int i = -steps; i <= steps; ++i) {
    for (int j = -steps; j <= steps; ++j) {
      PalmFrame shifted = palm;
      shifted.origin += i * step * palm.x_axis() + j * step * palm.finger_axis();
      RetrievalResult r = RetrieveAt(candidates, shifted, free_space_depth);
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
