#include "fitting/hand_model_fit.h"

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <filesystem>
#include <cmath>
#include <limits>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "discriminative/hand_segmentation.h"
#include "fusion/hybrid_tracker.h"
#include "generative/sog_tracker.h"
#include "handtrack/error.h"
#include "model/hand_mesh.h"
#include "model/joint_limits.h"
#include "model/kinematics.h"

namespace handtrack {
namespace {

// The shape vector: overall scale, palm width, one scale per finger (thumb..little).
constexpr int kNumShape = 2 + kNumFingers;
using ShapeVector = Eigen::Matrix<double, kNumShape, 1>;
// The forearm next to the wrist (ForearmSurface: width, thickness, taper, how far it reaches into
// the palm), which the fit also finds but which is not part of the model. The unknowns are
// x = [shape, forearm, pose_0, ..., pose_{n-1}]; the forearm's factors stay within these bounds.
constexpr int kNumForearm = 4;
constexpr int kNumShared = kNumShape + kNumForearm;
constexpr double kForearmFactorMin = 0.0, kForearmFactorMax = 2.0;
// Where frame i's pose starts in x; PoseAt(n) is the length of x for n frames.
constexpr int PoseAt(int i) { return kNumShared + kNumParams * i; }

HandProportions ToProportions(const ShapeVector& q) {
  HandProportions p;
  p.global_scale = q[0];
  p.palm_width_scale = q[1];
  for (int f = 0; f < kNumFingers; ++f) p.finger_scale[f] = q[2 + f];
  return p;
}

ShapeVector FromProportions(const HandProportions& p) {
  ShapeVector q;
  q[0] = p.global_scale;
  q[1] = p.palm_width_scale;
  for (int f = 0; f < kNumFingers; ++f) q[2 + f] = p.finger_scale[f];
  return q;
}

const char* ShapeName(int k) {
  static constexpr const char* kNames[kNumShape] = {"global_scale", "palm_width_scale", "thumb_scale", "index_scale",
                                                    "middle_scale", "ring_scale",       "little_scale"};
  return kNames[k];
}

void ShapeBounds(const HandModelFitOptions& o, ShapeVector* lower, ShapeVector* upper) {
  (*lower)[0] = o.global_scale_min;
  (*upper)[0] = o.global_scale_max;
  (*lower)[1] = o.palm_width_scale_min;
  (*upper)[1] = o.palm_width_scale_max;
  for (int f = 0; f < kNumFingers; ++f) {
    (*lower)[2 + f] = o.finger_scale_min;
    (*upper)[2 + f] = o.finger_scale_max;
  }
}

// The shape parameters of `shape` that sit at a bound of `o`, each as "name value (lower bound)"
// or "(upper bound)", the value relative to the model the bounds are relative to.
std::vector<std::string> AtBounds(const HandProportions& shape, const HandModelFitOptions& o) {
  const ShapeVector q = FromProportions(shape);
  ShapeVector lower, upper;
  ShapeBounds(o, &lower, &upper);
  std::vector<std::string> out;
  for (int k = 0; k < kNumShape; ++k) {
    // Within a millionth: LM can end a hair inside a bound it has reached, and the message prints
    // six decimals.
    const double tolerance = 1e-6 * std::max(1.0, std::abs(q[k]));
    if (q[k] <= lower[k] + tolerance) out.push_back(std::string(ShapeName(k)) + " " + std::to_string(q[k]) + " (lower bound)");
    if (q[k] >= upper[k] - tolerance) out.push_back(std::string(ShapeName(k)) + " " + std::to_string(q[k]) + " (upper bound)");
  }
  return out;
}

// What one frame contributes: its images, its depth points and silhouette.
struct FrameData {
  int frame = 0;
  FrameSet set;
  std::vector<Eigen::Vector3d> points;  // hand points, world, mm (a uniform subset)
  cv::Mat depth_mm;                     // CV_32F, on the hand segment only; 0 = none
  cv::Mat outside_px;                   // CV_32F: distance to the nearest hand pixel
  Pose start = Pose::Zero();
};

// A bone's skin as a tapered capsule: axis a -> b, radius r0 at a to r1 at b.
struct Capsule {
  Eigen::Vector3d a, b;
  double r0 = 0, r1 = 0;
};

// The posed model's surface: a capsule per finger bone and the palm's rounded slab, as the mesh has them.
struct PosedSurface {
  const HandModel& model;
  std::vector<Capsule> capsules;
  Eigen::Affine3d world_to_palm;

  PosedSurface(const HandModel& model, const HandKinematics& hand) : model(model) {
    for (size_t b = 1; b < model.bones.size(); ++b) {
      const Bone& bone = model.bones[b];
      capsules.push_back({hand.JointPosition(static_cast<int>(b)),
                          hand.PointOnBone(static_cast<int>(b), Eigen::Vector3d(0, bone.length, 0)), bone.radius_proximal,
                          bone.radius_distal});
    }
    world_to_palm = hand.BoneToWorld(0).inverse();
  }

  // Signed distance of p to the surface, mm (negative inside); q is p in the palm frame
  // (world_to_palm * p), which the caller has at hand.
  double Distance(const Eigen::Vector3d& p, const Eigen::Vector3d& q) const {
    double d = PalmSlabDistance(model, q);
    for (const Capsule& c : capsules) {
      const Eigen::Vector3d ab = c.b - c.a;
      const double t = std::clamp((p - c.a).dot(ab) / std::max(ab.squaredNorm(), 1e-9), 0.0, 1.0);
      d = std::min(d, (p - (c.a + t * ab)).norm() - (c.r0 + t * (c.r1 - c.r0)));
    }
    return d;
  }
};

// The forearm next to the wrist, which the hand model lacks but every depth image of a hand shows,
// as the depth term sees it: an elliptic cylinder on the palm's mid-plane along the palm frame's
// -y, widening by `taper` per mm away from the wrist, its end `top` mm inside the palm (the
// forearm's thick part reaches into the heel of the hand, in front of the palm's surface). Its four
// sizes are unknowns of the fit, as factors of a typical arm: at the wrist about 0.7 of the palm's
// width and 1.3 of its thickness, 12 % wider per 100 mm, reaching 10 mm into the palm.
// Why: without it the points beyond the model's wrist had to be ignored, so nothing saw where the
// palm ends, and the fit shortened the palm and lengthened the fingers at no cost (palm bone 2-15 %
// short on the seven test hands). Only the first kReachMm beyond the wrist count, fading out over
// kFadeMm: further on, the wrist's bend turns the forearm away from the palm's axis.
struct ForearmSurface {
  static constexpr double kWidthPerPalm = 0.7;
  static constexpr double kThicknessPerPalm = 1.3;
  static constexpr double kTaperPerMm = 0.0012;
  static constexpr double kTopMm = 10.0;
  static constexpr double kReachMm = 40.0;
  static constexpr double kFadeMm = 20.0;
  double centre_x = 0, centre_z = 0, half_width = 0, half_thickness = 0, taper = 0, top = 0;

  // `factors`: width, thickness, taper and top, each relative to the typical arm above.
  ForearmSurface(const HandModel& model, const Eigen::Vector4d& factors)
      : centre_x(model.palm_slab_centre.x()),
        centre_z(model.palm_slab_centre.z()),
        half_width(factors[0] * kWidthPerPalm * model.palm_half_extents.x()),
        half_thickness(factors[1] * kThicknessPerPalm * model.palm_half_extents.z()),
        taper(factors[2] * kTaperPerMm),
        top(factors[3] * kTopMm) {}

  // Signed distance (mm, negative inside) of a point q in the palm frame. Below the end, the
  // distance to the side, to first order: (ρ − 1) / |∇ρ| with ρ the point's elliptic radius; above
  // it, to the flat end.
  double Distance(const Eigen::Vector3d& q) const {
    const double grow = 1.0 + taper * std::max(0.0, -q.y());
    const double a = grow * half_width, b = grow * half_thickness;
    const double u = (q.x() - centre_x) / a, w = (q.z() - centre_z) / b;
    const double rho = std::hypot(u, w);
    const double gradient = std::hypot(u / a, w / b) / std::max(rho, 1e-9);
    const double side = rho < 1e-9 ? -std::min(a, b) : (rho - 1.0) / gradient;
    const double above = q.y() - top;
    if (above <= 0.0) return side;
    return side > 0.0 ? std::hypot(side, above) : std::max(side, above);
  }

  // The weight of a depth point at palm-frame q: 1 up to kReachMm beyond the wrist, falling
  // linearly to 0 over the next kFadeMm, so that a point's residual does not jump as the pose moves.
  static double Reach(const Eigen::Vector3d& q) {
    return std::clamp((q.y() + kReachMm + kFadeMm) / kFadeMm, 0.0, 1.0);
  }
};

float Bilinear(const cv::Mat& image, const Eigen::Vector2d& p) {
  const double x = std::clamp(p.x() - 0.5, 0.0, image.cols - 1.001), y = std::clamp(p.y() - 0.5, 0.0, image.rows - 1.001);
  const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
  const double fx = x - x0, fy = y - y0;
  const float* r0 = image.ptr<float>(y0);
  const float* r1 = image.ptr<float>(y0 + 1);
  return static_cast<float>((1 - fy) * ((1 - fx) * r0[x0] + fx * r0[x0 + 1]) + fy * ((1 - fx) * r1[x0] + fx * r1[x0 + 1]));
}

// The geometric residuals of one frame (a fixed count per frame, so that finite differences line
// up): one per depth point, two per axis sample.
class GeometryTerm {
 public:
  GeometryTerm(const Camera& depth_camera, const HandModelFitOptions& options)
      : camera_(depth_camera), options_(options) {}

  int Count(const HandModel& model, const FrameData& f) const {
    return static_cast<int>(f.points.size()) + 2 * options_.samples_per_bone * static_cast<int>(model.bones.size() - 1);
  }

  void Residuals(const HandModel& model, const ForearmSurface& forearm, const Pose& pose, const FrameData& f,
                 double* r) const {
    HandKinematics hand(model);
    hand.Update(pose);
    const PosedSurface surface(model, hand);
    for (const Eigen::Vector3d& p : f.points) {
      const Eigen::Vector3d q = surface.world_to_palm * p;
      const double d = std::min(surface.Distance(p, q), forearm.Distance(q));
      *r++ = ForearmSurface::Reach(q) * std::clamp(d, -options_.outlier_mm, options_.outlier_mm);
    }
    const double focal = camera_.MeanFocal();
    for (const Capsule& c : surface.capsules) {
      for (int k = 1; k <= options_.samples_per_bone; ++k) {
        const double t = static_cast<double>(k) / options_.samples_per_bone;
        const Eigen::Vector3d s = c.a + t * (c.b - c.a);
        const double radius = c.r0 + t * (c.r1 - c.r0);
        Eigen::Vector2d px;
        const double z = camera_.ToCamera(s).z();
        if (!camera_.Project(s, &px) || !camera_.InImage(px)) {
          *r++ = options_.outlier_mm;
          *r++ = 0.0;
          continue;
        }
        // Outside the silhouette: how far, in mm at the sample's depth.
        *r++ = std::min(static_cast<double>(Bilinear(f.outside_px, px)) * z / focal, 2.0 * options_.outlier_mm);
        // Free space: the model's front surface in front of what depth measured (an occluded
        // sample, behind the measurement, costs nothing).
        const float measured = f.depth_mm.at<float>(static_cast<int>(px.y()), static_cast<int>(px.x()));
        const double front = z - radius;
        *r++ = measured > 0 ? std::clamp(std::min(0.0, front - measured + 3.0), -2.0 * options_.outlier_mm, 0.0) : 0.0;
      }
    }
  }

 private:
  const Camera& camera_;
  const HandModelFitOptions& options_;
};

// Each frame's image SoGs (paper Section 4), built once: they depend on the images, not on the
// shape that the fit varies.
std::vector<std::vector<ImageSoG>> ImageSoGs(const HandModel& base, const Rig& rig, const TrackerConfig& config,
                                             const std::vector<cv::Mat>& backgrounds,
                                             const std::vector<FrameData>& frames) {
  SogTracker tracker(base, rig, config, Backend::kCpu, nullptr);
  tracker.SetBackgrounds(backgrounds);
  std::vector<std::vector<ImageSoG>> out;
  for (const FrameData& f : frames) {
    tracker.SetImages(f.set);
    out.push_back(tracker.image_sogs());
  }
  return out;
}

// The SoG energy of every frame for one shape: one tracker per frame, on that frame's image SoGs.
class SogTerm {
 public:
  SogTerm(const HandModel& model, const Rig& rig, const TrackerConfig& config,
          const std::vector<const std::vector<ImageSoG>*>& image_sogs)
      : model_(model) {
    for (const std::vector<ImageSoG>* sogs : image_sogs) {
      trackers_.push_back(std::make_unique<SogTracker>(model_, rig, config, Backend::kCpu, nullptr));
      trackers_.back()->SetImageSoGs(*sogs);
    }
  }
  SogEnergy Evaluate(int frame, const Pose& pose) { return trackers_[frame]->Evaluate(pose); }
  SogTracker& tracker(int frame) { return *trackers_[frame]; }

 private:
  HandModel model_;  // the trackers keep a reference
  std::vector<std::unique_ptr<SogTracker>> trackers_;
};

// Levenberg-Marquardt over x = [shape, pose_0, ..., pose_{n-1}].
class JointFit {
 public:
  JointFit(const HandModel& base, const Rig& rig, const TrackerConfig& config, const std::vector<cv::Mat>& backgrounds,
           std::vector<FrameData>* frames, const HandModelFitOptions& options)
      : base_(base),
        rig_(rig),
        config_(config),
        frames_(*frames),
        image_sogs_(ImageSoGs(base, rig, config, backgrounds, *frames)),
        options_(options),
        geometry_(rig.cameras[rig.DepthCameraIndex()], options) {
    ShapeBounds(options_, &lower_, &upper_);
    // The prior's residual per unit of each shared parameter: the proportions (palm width and the
    // finger scales) pulled firmer than the overall scale and the forearm.
    prior_scale_.setConstant(std::sqrt(options_.shape_prior_weight));
    prior_scale_.segment<kNumShape - 1>(1).setConstant(std::sqrt(options_.proportion_prior_weight));
  }

  int size() const { return PoseAt(static_cast<int>(frames_.size())); }

  // What a run moves.
  enum class Free { kGlobal, kPoses, kAll };

  // Runs `iterations` LM steps on the `free` parameters. Returns the final cost.
  double Run(Eigen::VectorXd* x, int iterations, Free free) {
    double lambda = 1e-2;
    Eigen::VectorXd r = Residuals(*x);
    double cost = r.squaredNorm();
    for (int it = 0; it < iterations; ++it) {
      const Eigen::MatrixXd J = Jacobian(*x, r, free);
      const Eigen::MatrixXd JtJ = J.transpose() * J;
      const Eigen::VectorXd g = J.transpose() * r;
      bool accepted = false;
      for (int attempt = 0; attempt < 10 && !accepted; ++attempt) {
        Eigen::MatrixXd A = JtJ;
        A.diagonal() += lambda * (JtJ.diagonal().array() + 1e-6).matrix();
        const Eigen::VectorXd step = A.ldlt().solve(-g);
        const Eigen::VectorXd candidate = Project(*x + step);
        const Eigen::VectorXd rc = Residuals(candidate);
        const double c = rc.squaredNorm();
        if (std::isfinite(c) && c < cost) {
          *x = candidate;
          r = rc;
          const double gain = cost - c;
          cost = c;
          lambda = std::max(lambda / 3.0, 1e-7);
          accepted = true;
          if (gain < 1e-6 * cost) return cost;
        } else {
          lambda *= 4.0;
        }
      }
      if (!accepted) return cost;
    }
    return cost;
  }

  Pose PoseOf(const Eigen::VectorXd& x, int i) const { return x.segment<kNumParams>(PoseAt(i)); }
  ShapeVector ShapeOf(const Eigen::VectorXd& x) const { return x.head<kNumShape>(); }
  HandModel ModelOf(const ShapeVector& q) const { return ApplyProportions(base_, ToProportions(q), false); }
  ForearmSurface ForearmOf(const HandModel& model, const Eigen::VectorXd& x) const {
    return ForearmSurface(model, x.segment<kNumForearm>(kNumShape));
  }

  // The poses in x place the base model: a shape keeps each frame's palm-centre site where the
  // base model at that pose has it (the shape scales about the wrist), so that the overall size
  // and the translations are not one coupled valley for the optimiser.
  Pose Actual(const HandModel& model, const Pose& pose) const {
    HandKinematics from(base_), to(model);
    from.Update(pose);
    to.Update(pose);
    Pose out = pose;
    out.segment<3>(kTx) += from.Sites()[kPalmCentre] - to.Sites()[kPalmCentre];
    return out;
  }
  Pose ActualPoseOf(const Eigen::VectorXd& x, int i) const { return Actual(ModelOf(ShapeOf(x)), PoseOf(x, i)); }

  double DepthRms(const Eigen::VectorXd& x, int i) const {
    const HandModel model = ModelOf(ShapeOf(x));
    std::vector<double> r(geometry_.Count(model, frames_[i]));
    geometry_.Residuals(model, ForearmOf(model, x), Actual(model, PoseOf(x, i)), frames_[i], r.data());
    double sum = 0;
    int n = 0;
    for (size_t k = 0; k < frames_[i].points.size(); ++k) {
      if (std::abs(r[k]) < options_.outlier_mm && r[k] != 0.0) {
        sum += r[k] * r[k];
        ++n;
      }
    }
    return n > 0 ? std::sqrt(sum / n) : 0.0;
  }

  // x with the shape and forearm within their bounds and every pose within the joint limits.
  Eigen::VectorXd Projected(const Eigen::VectorXd& x) const { return Project(x); }

  // A finger that the Levenberg-Marquardt steps cannot carry to the right side of the depth
  // surface (a fist's finger tracked half open, lying in front of what depth measured): for every
  // frame and finger but the thumb, a few flexions of the whole finger (kBase at the knuckle, kCurl
  // at the middle joint, 0.7 of it at the last) are tried with the rest of x held, and whatever
  // lowers the cost is kept (each try changes one frame's pose only, so it is judged on that
  // frame's residuals alone). Measured on a 1.08 hand's fist (150-frame calibration, starts from the
  // earlier 8x8-cell detector): the little finger lay up to 30 mm in front of the depth; re-seeded,
  // the fit's palm came out 1.8 % short instead of 6 %.
  void ReseedFingers(Eigen::VectorXd* x) const {
    static constexpr double kBase[] = {0.0, 0.4, 0.8, 1.2, 1.5};  // radians
    static constexpr double kCurl[] = {0.0, 0.5, 1.0, 1.4};
    const HandModel model = ModelOf(ShapeOf(*x));
    const ForearmSurface forearm = ForearmOf(model, *x);
    for (int i = 0; i < static_cast<int>(frames_.size()); ++i) {
      SogTerm sog(model, rig_, config_, {&image_sogs_[i]});
      Pose pose = PoseOf(*x, i);
      double cost = FrameCost(model, forearm, &sog, i, pose);
      for (int f = 1; f < kNumFingers; ++f) {
        const int at = FingerParam(static_cast<Finger>(f));
        for (double base : kBase) {
          for (double curl : kCurl) {
            Pose tried = pose;
            tried[at] = base;
            tried[at + 2] = curl;
            tried[at + 3] = 0.7 * curl;
            tried = ClampToLimits(model, tried);
            const double c = FrameCost(model, forearm, &sog, i, tried);
            if (c < cost) {
              cost = c;
              pose = tried;
            }
          }
        }
      }
      x->segment<kNumParams>(PoseAt(i)) = pose;
    }
  }

  double Energy(const Eigen::VectorXd& x, int i) {
    SogTerm sog(ModelOf(ShapeOf(x)), rig_, config_, {&image_sogs_[i]});
    return sog.Evaluate(0, ActualPoseOf(x, i)).value;
  }

 private:
  Eigen::VectorXd Project(Eigen::VectorXd x) const {
    x.head<kNumShape>() = x.head<kNumShape>().cwiseMax(lower_).cwiseMin(upper_);
    x.segment<kNumForearm>(kNumShape) = x.segment<kNumForearm>(kNumShape).cwiseMax(kForearmFactorMin).cwiseMin(kForearmFactorMax);
    const HandModel model = ModelOf(ShapeOf(x));
    for (size_t i = 0; i < frames_.size(); ++i) {
      x.segment<kNumParams>(PoseAt(i)) = ClampToLimits(model, PoseOf(x, static_cast<int>(i)));
    }
    return x;
  }

  // Residual layout: per frame [geometry..., sog], then the shape prior.
  Eigen::VectorXd Residuals(const Eigen::VectorXd& x) const {
    const HandModel model = ModelOf(ShapeOf(x));
    SogTerm sog(model, rig_, config_, AllImageSoGs());
    return Assemble(model, x, &sog, nullptr);
  }

  // Frame i's geometry and SoG residuals at `pose` (as x holds it), squared and summed; `sog`
  // holds frame i's image SoGs alone.
  double FrameCost(const HandModel& model, const ForearmSurface& forearm, SogTerm* sog, int i, const Pose& pose) const {
    std::vector<double> r(geometry_.Count(model, frames_[i]));
    const Pose actual = Actual(model, pose);
    geometry_.Residuals(model, forearm, actual, frames_[i], r.data());
    const double s = SogResidual(sog->Evaluate(0, actual).value);
    return Eigen::Map<const Eigen::VectorXd>(r.data(), static_cast<Eigen::Index>(r.size())).squaredNorm() + s * s;
  }

  // The SoG term's residual for a frame of energy e: sqrt(w_sog (1 - e)), 0 with the term off.
  double SogResidual(double e) const {
    return options_.sog_weight > 0 ? std::sqrt(options_.sog_weight * std::max(1.0 - e, 1e-12)) : 0.0;
  }

  std::vector<const std::vector<ImageSoG>*> AllImageSoGs() const {
    std::vector<const std::vector<ImageSoG>*> all;
    for (const auto& sogs : image_sogs_) all.push_back(&sogs);
    return all;
  }

  Eigen::VectorXd Assemble(const HandModel& model, const Eigen::VectorXd& x, SogTerm* sog,
                           std::vector<SogEnergy>* energies) const {
    int count = kNumShared;
    for (const FrameData& f : frames_) count += geometry_.Count(model, f) + 1;
    Eigen::VectorXd r(count);
    const ForearmSurface forearm = ForearmOf(model, x);
    int at = 0;
    for (size_t i = 0; i < frames_.size(); ++i) {
      const Pose pose = Actual(model, PoseOf(x, static_cast<int>(i)));
      geometry_.Residuals(model, forearm, pose, frames_[i], r.data() + at);
      at += geometry_.Count(model, frames_[i]);
      const SogEnergy e = sog->Evaluate(static_cast<int>(i), pose);
      if (energies) energies->push_back(e);
      r[at++] = SogResidual(e.value);
    }
    r.tail<kNumShared>() = prior_scale_.cwiseProduct((x.head<kNumShared>().array() - 1.0).matrix());
    return r;
  }

  // Columns of parameters that are not free stay zero (the damped step leaves them unchanged).
  Eigen::MatrixXd Jacobian(const Eigen::VectorXd& x, const Eigen::VectorXd& r, Free free) const {
    Eigen::MatrixXd J = Eigen::MatrixXd::Zero(r.size(), size());
    const HandModel model = ModelOf(ShapeOf(x));
    // Pose columns: geometry by forward differences within the frame's block, SoG analytically.
    SogTerm sog(model, rig_, config_, AllImageSoGs());
    const ForearmSurface forearm = ForearmOf(model, x);
    int at = 0;
    for (size_t i = 0; i < frames_.size(); ++i) {
      const int n = geometry_.Count(model, frames_[i]);
      const Pose pose = Actual(model, PoseOf(x, static_cast<int>(i)));
      std::vector<double> rh(n);
      const int free_params = free == Free::kGlobal ? kNumGlobalParams : kNumParams;
      for (int k = 0; k < free_params; ++k) {
        const double h = k < 3 ? 1e-3 : 1e-5;
        Pose ph = pose;
        ph[k] += h;
        geometry_.Residuals(model, forearm, ph, frames_[i], rh.data());
        for (int m = 0; m < n; ++m) J(at + m, PoseAt(i) + k) = (rh[m] - r[at + m]) / h;
      }
      const SogEnergy e = sog.Evaluate(static_cast<int>(i), pose);
      const double rs = r[at + n];
      for (int k = 0; k < free_params && rs > 0; ++k) {  // rs = 0: the SoG term is off (weight 0)
        J(at + n, PoseAt(i) + k) = -options_.sog_weight * e.gradient[k] / (2.0 * rs);
      }
      at += n + 1;
    }
    if (free != Free::kAll) return J;
    // Shape and forearm columns: everything by forward differences.
    for (int k = 0; k < kNumShared; ++k) {
      Eigen::VectorXd xh = x;
      xh[k] += 1e-4;
      const Eigen::VectorXd rh = Residuals(xh);
      J.col(k) = (rh - r) / 1e-4;
    }
    return J;
  }

  const HandModel& base_;
  const Rig& rig_;
  const TrackerConfig& config_;
  std::vector<FrameData>& frames_;
  std::vector<std::vector<ImageSoG>> image_sogs_;  // per frame, per RGB camera
  const HandModelFitOptions& options_;
  GeometryTerm geometry_;
  ShapeVector lower_, upper_;
  Eigen::Matrix<double, kNumShared, 1> prior_scale_;
};

// The frame's depth points and silhouette; false when depth shows no hand.
bool PrepareFrame(const DatasetReader& reader, int position, const DiscriminativeOptions& discriminative,
                  const HandModelFitOptions& options, FrameData* out) {
  const Rig& rig = reader.rig();
  const Camera& camera = rig.cameras[rig.DepthCameraIndex()];
  out->set = reader.ReadFrame(position);
  out->frame = out->set.index;
  if (!out->set.depth_present) return false;
  out->depth_mm = DepthToMillimetres(out->set.depth, camera.depth_unit_mm);
  const std::optional<HandSegment> segment = SegmentHand(out->depth_mm, camera, discriminative.segmentation);
  if (!segment) return false;
  const size_t stride = std::max<size_t>(1, segment->points.size() / std::max(1, options.points_per_frame));
  for (size_t k = 0; k < segment->points.size(); k += stride) {
    const Eigen::Vector3d pc = segment->points[k].cast<double>();
    out->points.push_back(camera.R.transpose() * (pc - camera.t));
  }
  cv::Mat background;
  cv::compare(segment->mask, 0, background, cv::CMP_EQ);
  cv::distanceTransform(background, out->outside_px, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);
  // Free space is measured on the hand only. Beyond its outline the depth is the background, far
  // behind, so a sample a pixel outside it cost the free-space term's full 30 mm at once, on top
  // of the silhouette term's few mm; that step made the fist frames' curled fingertips push the
  // whole shape (the palm 5.9-9.4 % short and the fingers long on three of the hands measured).
  out->depth_mm.setTo(0.0f, background);
  return true;
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

// Each Gaussian's colour: the median RGB of the image pixels within half its projected sigma in
// every camera, where the pixel differs from the static background (the hand, not the wall).
// Returns the median over the Gaussians (the skin colour).
Eigen::Vector3d MeasureColours(const std::vector<FrameData>& frames, const std::vector<Pose>& poses,
                               const std::vector<cv::Mat>& backgrounds, const Rig& rig, HandModel* model) {
  HandKinematics hand(*model);
  const std::vector<int> rgb = rig.RgbCameraIndices();
  std::vector<std::array<std::vector<double>, 3>> samples(model->gaussians.size());
  for (size_t i = 0; i < frames.size(); ++i) {
    hand.Update(poses[i]);
    const auto centres = hand.GaussianCentres();
    for (size_t k = 0; k < rgb.size(); ++k) {
      const cv::Mat& image = frames[i].set.rgb[k];
      if (image.empty()) continue;
      const Camera& camera = rig.cameras[rgb[k]];
      for (size_t j = 0; j < centres.size(); ++j) {
        ProjectedGaussian g;
        if (!camera.ProjectGaussian(centres[j], model->gaussians[j].sigma, &g)) continue;
        const int radius = std::max(1, static_cast<int>(0.5 * g.sigma));
        for (int v = static_cast<int>(g.mean.y()) - radius; v <= static_cast<int>(g.mean.y()) + radius; ++v) {
          for (int u = static_cast<int>(g.mean.x()) - radius; u <= static_cast<int>(g.mean.x()) + radius; ++u) {
            if (u < 0 || v < 0 || u >= image.cols || v >= image.rows) continue;
            const cv::Vec3b bgr = image.at<cv::Vec3b>(v, u);
            if (k < backgrounds.size() && !backgrounds[k].empty()) {
              const cv::Vec3b b = backgrounds[k].at<cv::Vec3b>(v, u);
              if (std::abs(bgr[0] - b[0]) + std::abs(bgr[1] - b[1]) + std::abs(bgr[2] - b[2]) < 30) continue;
            }
            for (int c = 0; c < 3; ++c) samples[j][c].push_back(bgr[2 - c] / 255.0);
          }
        }
      }
    }
  }
  std::array<std::vector<double>, 3> skin;
  for (size_t j = 0; j < samples.size(); ++j) {
    if (samples[j][0].size() < 4) continue;
    for (int c = 0; c < 3; ++c) {
      model->gaussians[j].colour_rgb[c] = Median(samples[j][c]);
      skin[c].push_back(model->gaussians[j].colour_rgb[c]);
    }
  }
  return Eigen::Vector3d(Median(skin[0]), Median(skin[1]), Median(skin[2]));
}

// Mean absolute change of the depth between two frames, mm, over the pixels measured in both
// where either is nearer than kNearMm (the hand, not the room behind it).
constexpr double kNearMm = 700.0;
double DepthChange(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat valid, diff, near;
  cv::bitwise_and(a > 0, b > 0, valid);
  cv::bitwise_or(a < kNearMm, b < kNearMm, near);
  cv::bitwise_and(valid, near, valid);
  cv::absdiff(a, b, diff);
  return cv::countNonZero(valid) > 0 ? cv::mean(diff, valid)[0] : 1e9;
}

// Each frame's start pose: the hybrid tracker (paper Section 6) with the base model, run from the
// dataset's first frame with its first pose from depth, read at `positions`. Through the moves
// between the held poses it keeps the fingers' identities, which a held fist or pinch alone does
// not show. nullopt where the tracker saw no hand.
std::vector<std::optional<Pose>> TrackedStarts(const DatasetReader& reader, const std::vector<int>& positions,
                                               const HandModel& base, const DetectorModel& detector,
                                               const DiscriminativeOptions& discriminative, const TrackerConfig& config,
                                               const std::vector<cv::Mat>& backgrounds) {
  const Rig& rig = reader.rig();
  SogTracker sog(base, rig, config, Backend::kCpu, nullptr);
  sog.SetBackgrounds(backgrounds);
  DiscriminativeEstimator estimator(base, detector, discriminative, Backend::kCpu, nullptr);
  HybridTracker hybrid(&sog, &estimator, rig);
  hybrid.ResetWithoutPose(RestPose(base));
  const int last = *std::max_element(positions.begin(), positions.end());
  std::vector<std::optional<Pose>> at(last + 1);
  for (int i = 0; i <= last; ++i) {
    const HybridFrameResult r = hybrid.Track(reader.ReadFrame(i));
    if (r.winner != Winner::kNoHand && r.winner != Winner::kNoImage) at[i] = r.pose;
  }
  std::vector<std::optional<Pose>> out;
  for (int p : positions) out.push_back(at[p]);
  return out;
}

// The tracker's energy as the fit uses it, for its SoG term and for tracking its start poses:
// without the background term (SimilarityOptions::background_weight), with the six forearm
// Gaussians of sigma 0.4 palm half widths the fit was built on and without the fingertip
// Gaussians (FingertipOptions). All came to the tracker later, and the first two pull on the
// sizes the fit is there to find: the background term charges every Gaussian for its tails
// beyond the silhouette, and the starts are tracked with the base model, a hand of another size
// by design, which it charges for overflowing the hand; the fit's free-space term already keeps
// the model off the background, from depth. Measured: with the background term in the fit's SoG term 5
// of the 22 fit tests failed (1.15 and shape 1, from the true poses and from depth, and the
// bounds test), in the starts' tracking 2 more (1.08 and shape 2 from depth); with the tracker's
// ten forearm Gaussians 8; with the fingertip Gaussians 4 (the bounds test, 1.08, shape 1 and
// shape 3 from depth): they move where the fingertips pull, and the fit trades finger length
// against overall size.
// Its energy is also rounded as before: the per-leaf float path (SimilarityOptions::
// shader_arithmetic), not the tracker's, which rounds like the shader. Which basin a fit from
// depth ends in depends on that rounding, through the tracked starts and the finite differences:
// with the tracker's path 2 of the 7 fits from depth left their bounds (1.08: mean bone error
// 1.21 mm against 1.18; 1.15: palm bone -12 %); with the double reference in its SoG term (the
// starts tracked with the tracker's path) 3 (0.92, 1.08, 1.15). Still so with free space on the
// hand only (below): the starts tracked with the tracker's own config put the 0.85 hand's palm
// 6.2 % short.
// The discriminative stage of the starts' tracking is the caller's as it is: it once had to be
// frozen too (without the retrieval's free-space test, the palm centre from the palm points
// alone), until the fit measured free space on the hand only; since then the fits from depth
// meet their bounds with the shipped options (palm bone -3.5 to +1.2 % on the seven hands).
TrackerConfig FitTrackerConfig(TrackerConfig c) {
  c.similarity.background_weight = 0;
  c.similarity.shader_arithmetic = false;
  c.forearm.gaussians = 6;
  c.forearm.sigma_per_palm_width = 0.4;
  c.fingertips.enabled = false;
  return c;
}

// x for the start poses with the overall scale `size` (the poses place the base model).
Eigen::VectorXd StartVector(const std::vector<FrameData>& frames, double size, int length) {
  Eigen::VectorXd x(length);
  x.head<kNumShared>().setOnes();
  x[0] = size;
  for (size_t i = 0; i < frames.size(); ++i) x.segment<kNumParams>(PoseAt(i)) = frames[i].start;
  return x;
}

}  // namespace

std::vector<int> StillFrames(const DatasetReader& reader, int count, StillnessReport* report) {
  if (!reader.has_depth()) throw Error(reader.dir().string() + ": the dataset has no depth camera; fit-model needs depth");
  const Camera& camera = reader.rig().cameras[reader.rig().DepthCameraIndex()];
  const int n = reader.frame_count();
  std::vector<cv::Mat> depth(n);
  for (int i = 0; i < n; ++i) {
    const FrameSet f = reader.ReadFrame(i);
    if (f.depth_present) depth[i] = DepthToMillimetres(f.depth, camera.depth_unit_mm);
  }
  // Stillness: the largest change to the frames up to kHalf away (depth noise alone sets the
  // floor), so that the slow start of a movement does not count as held.
  constexpr int kHalf = 3;
  std::vector<std::pair<double, int>> scored;
  for (int i = kHalf; i + kHalf < n; ++i) {
    double change = 0;
    for (int d = -kHalf; d <= kHalf && change < 1e9; ++d) {
      if (depth[i + d].empty()) change = 1e9;
      else if (d != 0) change = std::max(change, DepthChange(depth[i], depth[i + d]));
    }
    if (change < 1e9) scored.push_back({change, i});
  }
  if (report != nullptr) *report = StillnessReport{static_cast<int>(scored.size())};
  if (scored.empty()) return {};
  // Still: within twice the stillest frame's change (plus 0.5 mm of noise). Among those, the
  // poses that differ most from one another (farthest-point sampling on the depth change), so
  // that an open hand, a spread one and a fist all count rather than four frames of one hold.
  const double floor = std::min_element(scored.begin(), scored.end())->first;
  if (report != nullptr) {
    report->stillest = reader.frame_index(std::min_element(scored.begin(), scored.end())->second);
    report->stillest_change_mm = floor;
  }
  std::vector<int> still;
  for (const auto& [score, i] : scored) {
    if (score <= 2.0 * floor + 0.5) still.push_back(i);
  }
  std::vector<int> chosen = {std::min_element(scored.begin(), scored.end())->second};
  while (static_cast<int>(chosen.size()) < count) {
    int best = -1;
    double best_change = 0;
    for (int i : still) {
      double nearest = 1e18;
      for (int c : chosen) nearest = std::min(nearest, DepthChange(depth[i], depth[c]));
      if (nearest > best_change) {
        best_change = nearest;
        best = i;
      }
    }
    if (best < 0 || best_change <= 2.0 * floor + 0.5) break;  // no other pose is held
    chosen.push_back(best);
  }
  std::sort(chosen.begin(), chosen.end());
  return chosen;
}

namespace {

// The palm's length (the overall scale) and the fingers' lengths trade against each other: a fit
// that settles with the palm short and the fingers long explains the depth almost as well, and its
// steps do not leave that valley, because changing the palm's length alone moves every knuckle
// away from where the poses hold it. So from the fitted poses a few other palm lengths are tried
// (`palm_sweep`, with the fingers' own lengths kept: their scales divided by the factor), each
// with the poses and then everything refitted briefly, and the fit goes on from the best if it
// beats the fit. Measured on a 1.08 hand (150-frame calibration, seed 2, starts from the earlier
// 8x8-cell detector): from an overall scale of 1.026 (cost 3920) the factor 0.9 reached 1.053
// (cost 3212).
// `cost` is the cost at *x; returns the cost where *x ends.
double SweepPalmLength(JointFit& fit, const HandModelFitOptions& options, double cost, Eigen::VectorXd* x) {
  double best_cost = cost;
  Eigen::VectorXd best;
  for (double factor : options.palm_sweep) {
    Eigen::VectorXd y = *x;
    y[0] *= factor;
    for (int f = 0; f < kNumFingers; ++f) y[2 + f] /= factor;
    y = fit.Projected(y);
    fit.Run(&y, options.pose_iterations, JointFit::Free::kPoses);
    const double swept = fit.Run(&y, options.start_iterations, JointFit::Free::kAll);
    if (swept < best_cost) {
      best_cost = swept;
      best = y;
    }
  }
  if (best.size() == 0) return cost;  // no other palm length explained the frames better
  *x = best;
  return fit.Run(x, options.iterations, JointFit::Free::kAll);
}

}  // namespace

HandModelFitResult FitHandModel(const DatasetReader& reader, const std::vector<int>& positions, const HandModel& base,
                                const DetectorModel& detector, const DiscriminativeOptions& discriminative,
                                const TrackerConfig& tracker, const HandModelFitOptions& options,
                                const std::vector<Pose>& starts) {
  const auto t0 = std::chrono::steady_clock::now();
  const std::string name = reader.dir().string();
  if (!reader.has_depth()) throw Error(name + ": the dataset has no depth camera; fit-model needs depth");
  if (reader.rig().RgbCameraIndices().empty()) throw Error(name + ": the dataset has no RGB camera");
  HandModelFitResult result;
  if (!starts.empty() && starts.size() != positions.size()) throw Error("FitHandModel: one start pose per frame");
  for (int position : positions) {
    if (position < 0 || position >= reader.frame_count()) {
      throw Error(name + ": frame position " + std::to_string(position) + " is not in the dataset (it has " +
                  std::to_string(reader.frame_count()) + " frames)");
    }
  }
  const std::vector<cv::Mat> backgrounds = ReadBackgrounds(reader.dir().string(), reader.rig());
  std::vector<std::optional<Pose>> start;
  if (starts.empty()) {
    start = TrackedStarts(reader, positions, base, detector, discriminative, FitTrackerConfig(tracker), backgrounds);
  } else {
    start.assign(starts.begin(), starts.end());
  }
  std::vector<FrameData> frames;
  for (size_t n = 0; n < positions.size(); ++n) {
    FrameData f;
    if (start[n] && PrepareFrame(reader, positions[n], discriminative, options, &f)) {
      f.start = ClampToLimits(base, *start[n]);
      frames.push_back(std::move(f));
    } else {
      result.skipped.push_back(reader.frame_index(positions[n]));
    }
  }
  if (frames.size() < 2) {
    throw Error(name + ": only " + std::to_string(frames.size()) + " of " + std::to_string(positions.size()) +
                " frames show a hand in depth; fit-model needs at least two");
  }
  // The joint fit's SoG term keeps the paper's clamp E_ii (sog_energy.h, colour_clamp): what sizes
  // the hand is the pull of silhouette leaves that the model does not yet cover, and the colour
  // clamp, which the tracker uses to remove that pull, saturates them as soon as the model covers
  // them as it covers skin. Measured: with it, the fit from the true poses left a 1.08 hand at the
  // default size (no LM step was accepted).
  TrackerConfig fit_config = FitTrackerConfig(tracker);
  fit_config.similarity.colour_clamp = false;
  JointFit fit(base, reader.rig(), fit_config, backgrounds, &frames, options);
  // The overall size is the fit's widest basin: a hand started at the wrong size settles with
  // its fingers stretched or shrunk to make up for it. So start at a few sizes, and take the best
  // few (`finalists`) to the end: after a few steps the starts' costs do not yet tell the basins
  // apart reliably.
  std::vector<std::pair<double, Eigen::VectorXd>> started;
  for (double size : options.start_scales) {
    Eigen::VectorXd x = StartVector(frames, size, fit.size());
    // The hands settle rigidly, then the poses on the start shape, so that the shape does not
    // absorb a bad start.
    fit.Run(&x, options.pose_iterations, JointFit::Free::kGlobal);
    fit.Run(&x, options.pose_iterations, JointFit::Free::kPoses);
    const double cost = fit.Run(&x, options.start_iterations, JointFit::Free::kAll);
    started.emplace_back(cost, std::move(x));
  }
  std::stable_sort(started.begin(), started.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  started.resize(std::min(started.size(), static_cast<size_t>(std::max(1, options.finalists))));
  Eigen::VectorXd x;
  double best_cost = std::numeric_limits<double>::infinity();
  for (auto& start : started) {
    Eigen::VectorXd& y = start.second;
    fit.Run(&y, options.iterations, JointFit::Free::kAll);
    fit.ReseedFingers(&y);
    fit.Run(&y, options.pose_iterations, JointFit::Free::kPoses);
    const double cost =
        SweepPalmLength(fit, options, fit.Run(&y, options.iterations, JointFit::Free::kAll), &y);
    if (cost < best_cost) {
      best_cost = cost;
      x = y;
    }
  }

  // A frame whose pose the fit could not find (a flipped or tangled start) pulls the shape with
  // it: frames that fit the depth much worse than the others are left out and the rest refitted.
  std::vector<double> rms;
  for (size_t i = 0; i < frames.size(); ++i) rms.push_back(fit.DepthRms(x, static_cast<int>(i)));
  std::vector<double> sorted = rms;
  std::sort(sorted.begin(), sorted.end());
  const double limit = std::max(options.frame_outlier_factor * sorted[sorted.size() / 2], options.frame_outlier_min_mm);
  std::vector<FrameData> kept;
  std::vector<Pose> kept_poses;
  for (size_t i = 0; i < frames.size(); ++i) {
    if (rms[i] <= limit) {
      kept.push_back(std::move(frames[i]));
      kept_poses.push_back(fit.PoseOf(x, static_cast<int>(i)));
    } else {
      result.unfitted.push_back(frames[i].frame);
    }
  }
  if (kept.size() < 2) {
    throw Error(name + ": only " + std::to_string(kept.size()) + " frames could be fitted (depth RMS above " +
                std::to_string(limit) + " mm in the others); fit-model needs at least two");
  }
  frames = std::move(kept);
  Eigen::VectorXd y(PoseAt(static_cast<int>(frames.size())));
  y.head<kNumShared>() = x.head<kNumShared>();
  for (size_t i = 0; i < frames.size(); ++i) y.segment<kNumParams>(PoseAt(i)) = kept_poses[i];
  x = y;
  JointFit refit(base, reader.rig(), fit_config, backgrounds, &frames, options);
  if (!result.unfitted.empty()) refit.Run(&x, options.iterations, JointFit::Free::kAll);

  result.shape = ToProportions(refit.ShapeOf(x));
  result.clamped = AtBounds(result.shape, options);
  result.model = ApplyProportions(base, result.shape, /*rebuild_mesh=*/true);
  std::vector<Pose> poses;
  for (size_t i = 0; i < frames.size(); ++i) {
    FittedFrame f;
    f.frame = frames[i].frame;
    f.pose = refit.ActualPoseOf(x, static_cast<int>(i));
    f.depth_rms_mm = refit.DepthRms(x, static_cast<int>(i));
    f.energy = refit.Energy(x, static_cast<int>(i));
    poses.push_back(f.pose);
    result.frames.push_back(f);
  }
  result.skin_rgb = MeasureColours(frames, poses, backgrounds, reader.rig(), &result.model);
  result.model.skin_rgb = result.skin_rgb;
  result.model.name = base.name + ", fitted to " + name;
  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return result;
}

}  // namespace handtrack
