#include "app/overlay.h"

#include <algorithm>
#include <numeric>
#include <opencv2/imgproc.hpp>

namespace handtrack {
namespace {

// Sub-pixel drawing: OpenCV takes fixed-point coordinates with this many fractional bits.
constexpr int kShift = 4;
constexpr double kScale = 1 << kShift;

cv::Point Fixed(const Eigen::Vector2d& p) {
  return {static_cast<int>(std::lround(p.x() * kScale)), static_cast<int>(std::lround(p.y() * kScale))};
}

void DrawGaussians(const HandKinematics& hand, const Camera& camera, cv::Mat* image) {
  const HandModel& model = hand.model();
  const auto centres = hand.GaussianCentres();
  struct Disc {
    ProjectedGaussian g;
    cv::Scalar colour;
  };
  std::vector<Disc> discs;
  for (size_t j = 0; j < centres.size(); ++j) {
    Disc d;
    if (!camera.ProjectGaussian(centres[j], model.gaussians[j].sigma, &d.g)) continue;
    const Eigen::Vector3d rgb = model.gaussians[j].colour_rgb * 255.0;
    d.colour = cv::Scalar(rgb.z(), rgb.y(), rgb.x());
    discs.push_back(d);
  }
  // Far discs first, so near ones cover them.
  std::sort(discs.begin(), discs.end(), [](const Disc& a, const Disc& b) { return a.g.depth > b.g.depth; });
  cv::Mat layer = image->clone();
  for (const Disc& d : discs) {
    cv::circle(layer, Fixed(d.g.mean), static_cast<int>(d.g.sigma * kScale), d.colour, cv::FILLED,
               cv::LINE_AA, kShift);
  }
  cv::addWeighted(layer, 0.75, *image, 0.25, 0.0, *image);
}

void DrawSkeleton(const HandKinematics& hand, const Camera& camera, cv::Mat* image,
                  const cv::Scalar& colour) {
  const HandModel& model = hand.model();
  const auto sites = hand.Sites();
  for (size_t b = 0; b < model.bones.size(); ++b) {
    const Bone& bone = model.bones[b];
    Eigen::Vector2d p, q;
    const Eigen::Vector3d start = hand.JointPosition(static_cast<int>(b));
    const Eigen::Vector3d end = hand.PointOnBone(static_cast<int>(b), Eigen::Vector3d(0, bone.length, 0));
    if (bone.parent < 0) continue;  // the palm is drawn through its fingers' bases
    if (camera.Project(start, &p) && camera.Project(end, &q)) {
      cv::line(*image, Fixed(p), Fixed(q), colour, 2, cv::LINE_AA, kShift);
    }
    // Connect each finger's base to the wrist so that the palm reads as part of the skeleton.
    if (model.bones[bone.parent].parent < 0) {
      Eigen::Vector2d w;
      if (camera.Project(hand.JointPosition(bone.parent), &w) && camera.Project(start, &p)) {
        cv::line(*image, Fixed(w), Fixed(p), colour, 1, cv::LINE_AA, kShift);
      }
    }
    if (camera.Project(start, &p)) cv::circle(*image, Fixed(p), 3 * kScale, colour, cv::FILLED, cv::LINE_AA, kShift);
  }
  for (int s = 0; s < kNumSites; ++s) {
    Eigen::Vector2d p;
    if (camera.Project(sites[s], &p)) {
      cv::circle(*image, Fixed(p), 4 * kScale, s == kPalmCentre ? cv::Scalar(255, 80, 80) : cv::Scalar(0, 0, 255),
                 cv::FILLED, cv::LINE_AA, kShift);
    }
  }
}

}  // namespace

void DrawModelOverlay(const HandKinematics& hand, const Camera& camera, cv::Mat* image,
                      bool draw_gaussians, const cv::Scalar& skeleton_bgr) {
  if (draw_gaussians) DrawGaussians(hand, camera, image);
  DrawSkeleton(hand, camera, image, skeleton_bgr);
}

}  // namespace handtrack

namespace handtrack {

cv::Mat ColouriseDepth(const cv::Mat& depth, double unit_mm) {
  cv::Mat mm, scaled, colour;
  depth.convertTo(mm, CV_32F, unit_mm);
  const double near_mm = 200, far_mm = 1000;
  mm.convertTo(scaled, CV_8U, -255.0 / (far_mm - near_mm), 255.0 * far_mm / (far_mm - near_mm));
  cv::applyColorMap(scaled, colour, cv::COLORMAP_JET);
  colour.setTo(cv::Scalar(0, 0, 0), depth == 0);
  return colour;
}

std::vector<cv::Mat> FrameViews(const FrameSet& frame, const Rig& rig, std::vector<const Camera*>* cameras) {
  std::vector<cv::Mat> views;
  cameras->clear();
  const std::vector<int> rgb = rig.RgbCameraIndices();
  for (size_t k = 0; k <= rgb.size(); ++k) {
    const bool is_depth = k == rgb.size();
    if (is_depth && rig.DepthCameraIndex() < 0) break;
    const Camera& camera = rig.cameras[is_depth ? rig.DepthCameraIndex() : rgb[k]];
    cv::Mat view;
    if (is_depth && !frame.depth.empty()) view = ColouriseDepth(frame.depth, camera.depth_unit_mm);
    if (!is_depth && k < frame.rgb.size() && !frame.rgb[k].empty()) view = frame.rgb[k].clone();
    if (view.empty()) view = cv::Mat(camera.height, camera.width, CV_8UC3, cv::Scalar(0, 0, 0));
    cv::putText(view, camera.name, {4, 14}, cv::FONT_HERSHEY_SIMPLEX, 0.4, {255, 255, 255}, 1, cv::LINE_AA);
    views.push_back(view);
    cameras->push_back(&camera);
  }
  return views;
}

cv::Mat Mosaic(const std::vector<cv::Mat>& views) {
  const int cols = std::max(1, std::min<int>(3, static_cast<int>(views.size())));
  int w = 0, h = 0;
  for (const cv::Mat& v : views) {
    w = std::max(w, v.cols);
    h = std::max(h, v.rows);
  }
  const int rows = (static_cast<int>(views.size()) + cols - 1) / cols;
  cv::Mat mosaic(std::max(1, rows * h), std::max(1, cols * w), CV_8UC3, cv::Scalar(0, 0, 0));
  for (size_t i = 0; i < views.size(); ++i) {
    views[i].copyTo(mosaic(cv::Rect(static_cast<int>(i % cols) * w, static_cast<int>(i / cols) * h,
                                    views[i].cols, views[i].rows)));
  }
  return mosaic;
}

}  // namespace handtrack
