#pragma once

#include <opencv2/core.hpp>
#include <vector>

#include "io/dataset.h"

#include "model/kinematics.h"
#include "rig/camera.h"
#include "rig/rig.h"

namespace handtrack {

// Draws what the tracker's model looks like from `camera`: every 3D Gaussian projected by Ψ as a
// disc of radius sigma_2d in its colour (blended), and the skeleton's bones as lines with the
// joints as dots. Parts behind the camera are skipped. `image` must be CV_8UC3 of the camera's size.
void DrawModelOverlay(const HandKinematics& hand, const Camera& camera, cv::Mat* image,
                      bool draw_gaussians = true, const cv::Scalar& skeleton_bgr = {40, 255, 40});

// Depth in `unit_mm` as a colour image: near (200 mm) is warm, far (1000 mm) is cold, no
// measurement is black.
cv::Mat ColouriseDepth(const cv::Mat& depth, double unit_mm);

// One view per RGB camera of `frame` (a copy; black where the camera has no image) and, when the
// rig has one, the colourised depth; each labelled with its camera's name. `cameras` receives the
// camera of each view.
std::vector<cv::Mat> FrameViews(const FrameSet& frame, const Rig& rig, std::vector<const Camera*>* cameras);

// The views side by side, three to a row.
cv::Mat Mosaic(const std::vector<cv::Mat>& views);

}  // namespace handtrack
