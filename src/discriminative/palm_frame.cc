#include "discriminative/palm_frame.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include <Eigen/Eigenvalues>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "discriminative/binary_morphology.h"
#include "model/kinematics.h"

namespace handtrack {

struct PalmFrameEstimator::Filter {
  cv::KalmanFilter kf;
  bool initialised = false;
  int missed = 0;

  Eigen::Vector3d State(int first) const {
    return {kf.statePost.at<float>(first), kf.statePost.at<float>(first + 1),
            kf.statePost.at<float>(first + 2)};
  }

  // Constant-orientation model on the 6 numbers (y, n); an orientation more than 90 degrees from
  // the state restarts the filter there (a real turn, not jitter). The filtered vectors are
  // re-orthonormalised.
  void Smooth(const PalmFrameOptions& o, Eigen::Vector3d* y, Eigen::Vector3d* n) {
    cv::Mat z(6, 1, CV_32F);
    for (int i = 0; i < 3; ++i) {
      z.at<float>(i) = static_cast<float>((*y)[i]);
      z.at<float>(3 + i) = static_cast<float>((*n)[i]);
    }
    if (!initialised || State(0).dot(*y) < 0 || State(3).dot(*n) < 0) {
      kf.init(6, 6, 0, CV_32F);
      cv::setIdentity(kf.transitionMatrix);
      cv::setIdentity(kf.measurementMatrix);
      cv::setIdentity(kf.processNoiseCov, cv::Scalar::all(o.kalman_process_noise));
      cv::setIdentity(kf.measurementNoiseCov, cv::Scalar::all(o.kalman_measurement_noise));
      cv::setIdentity(kf.errorCovPost, cv::Scalar::all(o.kalman_measurement_noise));
      z.copyTo(kf.statePost);
      initialised = true;
      return;
    }
    kf.predict();
    kf.correct(z);
    *n = State(3).normalized();
    *y = (State(0) - State(0).dot(*n) * *n).normalized();
  }
};

namespace {

struct Plane {
  Eigen::Vector3d point = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
};

// Least-squares plane through `points` (centroid + smallest principal direction).
Plane FitPlane(const std::vector<Eigen::Vector3d>& points) {
  Plane plane;
  for (const auto& p : points) plane.point += p;
  plane.point /= static_cast<double>(points.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : points) cov += (p - plane.point) * (p - plane.point).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
  plane.normal = eig.eigenvectors().col(0);
  return plane;
}

// RANSAC (Fischler and Bolles): the plane through three sampled points with the most points within
// `threshold`, refitted by least squares on its consensus set. Returns the inlier mask.
std::vector<bool> RansacPlane(const std::vector<Eigen::Vector3d>& points, const PalmFrameOptions& o,
                              std::mt19937_64* rng, Plane* best_plane) {
  std::vector<int> sample(points.size());
  for (size_t i = 0; i < points.size(); ++i) sample[i] = static_cast<int>(i);
  if (static_cast<int>(sample.size()) > o.max_ransac_points) {
    std::shuffle(sample.begin(), sample.end(), *rng);
    sample.resize(o.max_ransac_points);
  }
  std::uniform_int_distribution<int> pick(0, static_cast<int>(sample.size()) - 1);
  int best_count = -1;
  Plane best;
  for (int it = 0; it < o.ransac_iterations; ++it) {
    const Eigen::Vector3d& a = points[sample[pick(*rng)]];
    const Eigen::Vector3d& b = points[sample[pick(*rng)]];
    const Eigen::Vector3d& c = points[sample[pick(*rng)]];
    const Eigen::Vector3d n = (b - a).cross(c - a);
    if (n.norm() < 1e-6) continue;
    const Eigen::Vector3d unit = n.normalized();
    int count = 0;
    for (int i : sample) count += std::abs(unit.dot(points[i] - a)) <= o.ransac_threshold_mm;
    if (count > best_count) {
      best_count = count;
      best = {a, unit};
    }
  }
  std::vector<bool> inlier(points.size(), false);
  if (best_count < 3) return inlier;
  // Refit on the consensus of all points, then recompute the consensus once with the refit.
  for (int pass = 0; pass < 2; ++pass) {
    std::vector<Eigen::Vector3d> in;
    for (size_t i = 0; i < points.size(); ++i) {
      inlier[i] = std::abs(best.normal.dot(points[i] - best.point)) <= o.ransac_threshold_mm;
      if (inlier[i]) in.push_back(points[i]);
    }
    if (in.size() < 3) break;
    if (pass == 0) best = FitPlane(in);
  }
  *best_plane = best;
  return inlier;
}

// Percentile of `values` (copied), p in [0, 1].
double Percentile(std::vector<double> values, double p) {
  const size_t k = std::min(values.size() - 1, static_cast<size_t>(p * (values.size() - 1) + 0.5));
  std::nth_element(values.begin(), values.begin() + k, values.end());
  return values[k];
}


// Distance to the nearest zero pixel, with everything outside the image counted as zero (an arm
// that leaves the image must not look infinitely wide).
cv::Mat DistanceInside(const cv::Mat& mask) {
  cv::Mat padded, dist;
  cv::copyMakeBorder(mask, padded, 1, 1, 1, 1, cv::BORDER_CONSTANT, cv::Scalar(0));
  cv::distanceTransform(padded, dist, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  return dist(cv::Rect(1, 1, mask.cols, mask.rows)).clone();
}

// The pixels the opening removed, in blobs of at least `min_area` pixels: the fingers (the
// slivers it shaves off a noisy silhouette are smaller).
cv::Mat FingerPixels(const cv::Mat& mask, const cv::Mat& opened, double min_area) {
  cv::Mat removed = mask & ~opened;
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(removed, labels, stats, centroids, 8, CV_32S);
  std::vector<uint8_t> finger(static_cast<size_t>(n), 0);  // label 0 (not removed) stays 0
  for (int i = 1; i < n; ++i) finger[i] = stats.at<int>(i, cv::CC_STAT_AREA) >= min_area ? 255 : 0;
  cv::Mat fingers(mask.size(), CV_8UC1);
  for (int y = 0; y < labels.rows; ++y) {
    const int* l = labels.ptr<int>(y);
    uint8_t* f = fingers.ptr<uint8_t>(y);
    for (int x = 0; x < labels.cols; ++x) f[x] = finger[l[x]];
  }
  return fingers;
}

// The palm's largest inscribed circle. The forearm can be as wide as the palm, so the centre is
// the opened mask's point that maximises (distance to the silhouette) - w (distance to the
// nearest finger pixel): the palm is the wide part the fingers grow from. Without finger pixels
// (a fist) it is the widest point.
void PalmCircle(const cv::Mat& opened, const cv::Mat& fingers, double w, cv::Point* centre,
                double* radius) {
  const cv::Mat inside = DistanceInside(opened);
  cv::Mat score = inside.clone();
  if (cv::countNonZero(fingers) > 0) {
    cv::Mat to_finger;
    cv::distanceTransform(~fingers, to_finger, cv::DIST_L2, cv::DIST_MASK_PRECISE);
    score = inside - w * to_finger;
    score.setTo(-1e9, opened == 0);
  }
  cv::minMaxLoc(score, nullptr, nullptr, nullptr, centre);
  *radius = inside.at<float>(*centre);
}


// The plane of the palm (see PalmFrameOptions::plane_far_fraction): RANSAC on the palm's farther
// points, then the consensus over all palm points (the returned mask, indexed like `palm`).
std::vector<bool> FitPalmPlane(const std::vector<Eigen::Vector3d>& palm, const PalmFrameOptions& o,
                               std::mt19937_64* rng, Plane* plane) {
  std::vector<Eigen::Vector3d> far = palm;
  if (o.plane_far_fraction < 1.0) {
    std::vector<double> z;
    for (const auto& p : palm) z.push_back(p.z());
    const double z_cut = Percentile(z, 1.0 - o.plane_far_fraction);
    far.clear();
    for (const auto& p : palm) {
      if (p.z() >= z_cut) far.push_back(p);
    }
  }
  std::vector<bool> inlier = RansacPlane(far, o, rng, plane);
  const bool found = std::count(inlier.begin(), inlier.end(), true) >= 3;
  inlier.assign(palm.size(), false);
  if (!found) return inlier;
  for (size_t i = 0; i < palm.size(); ++i) {
    inlier[i] = std::abs(plane->normal.dot(palm[i] - plane->point)) <= o.ransac_threshold_mm;
  }
  return inlier;
}

// The major axis of the points projected onto the plane (point, normal n): the hand's long axis.
Eigen::Vector3d HandAxis(const std::vector<Eigen::Vector3f>& points, const Eigen::Vector3d& point,
                         const Eigen::Vector3d& n) {
  const Eigen::Vector3d e1 = n.unitOrthogonal(), e2 = n.cross(e1);
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  std::vector<Eigen::Vector2d> flat(points.size());
  for (size_t i = 0; i < flat.size(); ++i) {
    const Eigen::Vector3d d = points[i].cast<double>() - point;
    flat[i] = {e1.dot(d), e2.dot(d)};
    mean += flat[i];
  }
  mean /= static_cast<double>(flat.size());
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  for (const auto& q : flat) cov += (q - mean) * (q - mean).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(cov);
  const Eigen::Vector2d major = eig.eigenvectors().col(1);
  return (major.x() * e1 + major.y() * e2).normalized();
}

// The wrist's position along the finger axis y, relative to `centre` (the centre of the palm
// points' bounding box on the palm plane), mm; nullopt when the profile is too short or shows no
// narrowing (PalmFrameOptions::centre_from_wrist). A bin's width is the 3rd..97th percentile
// span, along x, of the hand's points in it, so that a few flying pixels do not widen it.
std::optional<double> WristAlongFingerAxis(const std::vector<Eigen::Vector3f>& points,
                                           const Eigen::Vector3d& centre, const Eigen::Vector3d& x,
                                           const Eigen::Vector3d& y, const PalmFrameOptions& o) {
  const int bins = static_cast<int>(o.profile_length_mm / o.profile_bin_mm);
  std::vector<std::vector<double>> across(bins);  // bin i: y in [-(i + 1) bin, -i bin)
  for (const Eigen::Vector3f& p : points) {
    const Eigen::Vector3d d = p.cast<double>() - centre;
    const int i = static_cast<int>(std::floor(-y.dot(d) / o.profile_bin_mm));
    if (i >= 0 && i < bins) across[i].push_back(x.dot(d));
  }
  // The profile ends at the first bin without points (the hand's end, or a gap). Each bin is
  // sorted once for both percentiles (the ranks Percentile would pick).
  std::vector<double> width;
  for (auto& a : across) {
    if (a.size() < 5) break;
    std::sort(a.begin(), a.end());
    const auto rank = [&](double p) { return a[static_cast<size_t>(p * (a.size() - 1) + 0.5)]; };
    width.push_back(rank(0.97) - rank(0.03));
  }
  const int n = static_cast<int>(width.size());
  if (n * o.profile_bin_mm < o.min_profile_mm) return std::nullopt;
  const double forearm = Percentile(std::vector<double>(width.begin() + n / 2, width.end()), 0.5);
  const double threshold = o.wrist_width_ratio * forearm;
  // The narrowing after the palm: a centre that the fingers pulled past the palm's end starts the
  // profile on fingers held together, which can be as narrow as the forearm.
  int i = 0;
  while (i < n && width[i] < threshold) ++i;
  while (i + 2 < n && !(width[i] < threshold && width[i + 1] < threshold && width[i + 2] < threshold)) ++i;
  if (i + 2 >= n) return std::nullopt;
  // Where the width crosses the threshold, between the centres of bins i - 1 and i.
  const double above = i > 0 ? width[i - 1] : threshold;
  const double t = above > width[i] ? std::clamp((threshold - width[i]) / (above - width[i]), 0.0, 1.0) : 0.5;
  return -(i + 0.5 - t) * o.profile_bin_mm;
}

}  // namespace

PalmFrameOptions PalmFrameOptionsForModel(const HandModel& model, PalmFrameOptions options) {
  options.centre_depth_mm =
      model.palm_slab_centre.z() + model.palm_half_extents.z() - model.palm_centre.z();
  options.centre_offset_mm = (model.palm_centre - model.palm_slab_centre).head<2>();
  options.wrist_to_slab_centre_mm = model.palm_slab_centre.y();
  if (model.handedness == Handedness::kLeft) options.centre_offset_mm.x() *= -1;  // mirrored x

  return options;
}

PalmFrameEstimator::PalmFrameEstimator(const PalmFrameOptions& options)
    : options_(options), filter_(std::make_unique<Filter>()) {}
PalmFrameEstimator::~PalmFrameEstimator() = default;
PalmFrameEstimator::PalmFrameEstimator(PalmFrameEstimator&&) noexcept = default;
PalmFrameEstimator& PalmFrameEstimator::operator=(PalmFrameEstimator&&) noexcept = default;

void PalmFrameEstimator::Reset() { filter_ = std::make_unique<Filter>(); }

std::optional<PalmFrame> PalmFrameEstimator::Estimate(const HandSegment& segment,
                                                      const cv::Mat& depth_mm,
                                                      const Camera& camera) {
  const auto missed = [&]() -> std::optional<PalmFrame> {
    if (++filter_->missed > options_.reset_after_missed_frames) filter_->initialised = false;
    return std::nullopt;
  };
  if (segment.points.empty() || segment.median_depth_mm <= 0) return missed();
  const double px_per_mm = camera.MeanFocal() / segment.median_depth_mm;

  // Erode/dilate: the opening removes the fingers (Section 5.2).
  const int k = std::max(3, static_cast<int>(std::lround(options_.opening_diameter_mm * px_per_mm)) | 1);
  // Close the mask's holes first (missing depth inside the hand): they would cut the palm.
  const int kc = std::max(3, static_cast<int>(std::lround(options_.hole_closing_mm * px_per_mm)) | 1);
  // Work on the hand's bounding box, padded by the kernel so the morphology is the same as on
  // the whole image.
  const cv::Rect roi = (cv::boundingRect(segment.mask) + cv::Size(2 * k, 2 * k) - cv::Point(k, k)) &
                       cv::Rect(0, 0, segment.mask.cols, segment.mask.rows);
  const cv::Point offset = roi.tl();
  // BinaryClose and BinaryOpen give cv::morphologyEx's pixels, about ten times faster for the
  // opening's disc (binary_morphology.h).
  const cv::Mat closed =
      BinaryClose(segment.mask(roi), cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(kc, kc)));
  const cv::Mat opened = BinaryOpen(closed, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(k, k)));
  const cv::Mat fingers = FingerPixels(closed, opened,
                                       options_.min_finger_area_mm2 * px_per_mm * px_per_mm);
  cv::Point centre_px;
  double max_dist = 0;
  PalmCircle(opened, fingers, options_.finger_distance_weight, &centre_px, &max_dist);
  if (max_dist < 1) return missed();
  const double palm_radius = options_.palm_radius_factor * max_dist;

  // Palm points (the opened mask near the palm centre) and the finger pixels' points.
  std::vector<Eigen::Vector3d> palm;
  Eigen::Vector3d finger_sum = Eigen::Vector3d::Zero();
  int finger_count = 0;
  for (size_t i = 0; i < segment.pixels.size(); ++i) {
    const cv::Point px = segment.pixels[i] - offset;
    const Eigen::Vector3d p = segment.points[i].cast<double>();
    if (opened.at<uint8_t>(px)) {
      const double dx = px.x - centre_px.x, dy = px.y - centre_px.y;
      if (dx * dx + dy * dy <= palm_radius * palm_radius) palm.push_back(p);
    } else if (fingers.at<uint8_t>(px)) {
      finger_sum += p;
      ++finger_count;
    }
  }
  if (static_cast<int>(palm.size()) < options_.min_palm_points) return missed();

  std::mt19937_64 rng(options_.seed);
  Plane plane;
  const std::vector<bool> inlier = FitPalmPlane(palm, options_, &rng, &plane);
  const int inliers = static_cast<int>(std::count(inlier.begin(), inlier.end(), true));
  const double confidence = static_cast<double>(inliers) / palm.size();
  if (inliers < 3 || confidence < options_.min_confidence) return missed();
  Eigen::Vector3d n = plane.normal;
  if (n.dot(plane.point) > 0) n = -n;  // toward the camera (the origin of the points' frame)
  (void)depth_mm;  // the points of `segment` carry the depth

  // Hand axes: PCA of C_b projected onto the palm plane.
  Eigen::Vector3d y = HandAxis(segment.points, plane.point, n);

  // Palm centre: centroid of the consensus set's bounding box in the plane's (x, y) axes. The box
  // spans the 1st..99th percentiles, so a few stray consensus points cannot stretch it.
  const auto centre_on_plane = [&](const Eigen::Vector3d& yy) {
    const Eigen::Vector3d xx = yy.cross(n);
    std::vector<double> a, b;
    for (size_t i = 0; i < palm.size(); ++i) {
      if (!inlier[i]) continue;
      const Eigen::Vector3d d = palm[i] - plane.point;
      a.push_back(xx.dot(d));
      b.push_back(yy.dot(d));
    }
    const double ac = 0.5 * (Percentile(a, 0.01) + Percentile(a, 0.99));
    const double bc = 0.5 * (Percentile(b, 0.01) + Percentile(b, 0.99));
    return Eigen::Vector3d(plane.point + ac * xx + bc * yy);
  };
  const Eigen::Vector3d points_centre = centre_on_plane(y);
  // Sign of the finger axis: toward the removed (finger) pixels; else keep the previous
  // direction; else fingers up in the image (-y of the camera).
  bool decided = false;
  if (finger_count >= options_.finger_side_min_pixels) {
    const double s = y.dot(finger_sum / finger_count - points_centre);
    if (std::abs(s) >= options_.finger_side_min_mm) {
      if (s < 0) y = -y;
      decided = true;
    }
  }
  Filter& f = *filter_;
  if (!decided) {
    if (f.initialised) {
      if (y.dot(f.State(0)) < 0) y = -y;
    } else if (y.y() > 0) {  // image up is -y of the camera
      y = -y;
    }
  }

  // Kalman filter on (finger axis, normal) against jitter.
  if (options_.kalman) f.Smooth(options_, &y, &n);
  f.missed = 0;

  // The centre along the finger axis from the wrist, where the profile shows one.
  PalmFrame out;
  Eigen::Vector3d surface_centre = points_centre;
  if (options_.centre_from_wrist) {
    if (const auto wrist = WristAlongFingerAxis(segment.points, points_centre, y.cross(n), y, options_)) {
      surface_centre = points_centre + (*wrist + options_.wrist_to_slab_centre_mm) * y;
      out.centre_from_wrist = true;
    }
  }
  out.rotation.col(0) = y.cross(n);
  out.rotation.col(1) = y;
  out.rotation.col(2) = n;
  out.surface_centre = surface_centre;
  out.origin = surface_centre - options_.centre_depth_mm * n +
               options_.centre_offset_mm.x() * out.rotation.col(0) + options_.centre_offset_mm.y() * y;
  out.confidence = confidence;
  Eigen::Vector2d pix;
  if (camera.Project(surface_centre, &pix)) {
    out.centre_pixel = cv::Point2f(static_cast<float>(pix.x()), static_cast<float>(pix.y()));
  } else {
    out.centre_pixel = cv::Point2f(static_cast<float>(centre_px.x + offset.x),
                                   static_cast<float>(centre_px.y + offset.y));
  }
  out.palm_radius_px = static_cast<float>(max_dist);
  return out;
}

Pose GlobalPoseFromPalmFrame(const HandModel& model, const PalmFrame& palm) {
  Pose pose = Pose::Zero();
  pose.segment<3>(kRx) = EulerZYX(palm.rotation);
  pose.segment<3>(kTx) = palm.origin - RotationZYX(pose.segment<3>(kRx)) * model.Mirror() * model.palm_centre;
  return pose;
}

PalmFrame PalmFrameOfPose(const HandModel& model, const Pose& pose) {
  HandKinematics kin(model);
  kin.Update(pose);
  PalmFrame frame;
  frame.origin = kin.Sites()[kPalmCentre];
  frame.rotation = RotationZYX(pose.segment<3>(kRx));
  frame.surface_centre = frame.origin;
  frame.confidence = 1;
  return frame;
}

}  // namespace handtrack
