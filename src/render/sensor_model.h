#pragma once

// What real sensors do to an ideal image: the RGB camera model and the time-of-flight depth
// camera model of the renderer. Internal to the renderer; the effects and their parameters are
// documented on RenderOptions (render/renderer.h).

#include <opencv2/core.hpp>

#include "render/rasteriser.h"
#include "render/renderer.h"

namespace handtrack::render {

// Working memory of the sensor models, kept between frames by the renderer: fresh images of this
// size cost more in page faults than the arithmetic on them. Contents never carry over.
struct SensorScratch {
  cv::Mat blurred, noise;                  // RGB
  cv::Mat range_z, event, mix, unit_noise; // depth
};

// Ideal BGR radiance (CV_32FC3, 8-bit levels) -> an 8-bit camera image: optical blur, additive
// sensor noise, then rounding and clipping to [0, 255]. `rng` supplies all randomness.
cv::Mat SimulateRgbSensor(const cv::Mat& radiance, const RenderOptions& options, cv::RNG& rng,
                          SensorScratch* scratch);

// The ideal view of the depth camera -> a time-of-flight depth image (CV_16UC1 in units of
// `depth_unit_mm`, 0 = no measurement), in this order: working range, flying and missing pixels
// at silhouettes, random and grazing-angle dropout, distance-dependent noise, quantisation.
cv::Mat SimulateDepthSensor(const RasterTarget& ideal, const RenderOptions& options,
                            double depth_unit_mm, cv::RNG& rng, SensorScratch* scratch);

}  // namespace handtrack::render
