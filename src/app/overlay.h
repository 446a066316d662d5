#pragma once

#include <opencv2/core.hpp>

#include "model/kinematics.h"
#include "rig/camera.h"

namespace handtrack {

// Draws what the tracker's model looks like from `camera`: every 3D Gaussian projected by Ψ as a
// disc of radius sigma_2d in its colour (blended), and the skeleton's bones as lines with the
// joints as dots. Parts behind the camera are skipped. `image` must be CV_8UC3 of the camera's size.
void DrawModelOverlay(const HandKinematics& hand, const Camera& camera, cv::Mat* image,
                      bool draw_gaussians = true, const cv::Scalar& skeleton_bgr = {40, 255, 40});

}  // namespace handtrack
