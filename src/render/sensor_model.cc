#include "render/sensor_model.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>

namespace handtrack::render {
namespace {

// Below this cosine the returned amplitude stops shrinking in the noise model: a surface seen
// edge-on is almost always a missing pixel anyway (grazing dropout), not a wildly noisy one.
constexpr double kMinNoiseFacing = 0.2;
// Flying pixels report (1 - a) z + a z_other with a uniform in this range.
constexpr double kMixLow = 0.2, kMixHigh = 0.8;

// A silhouette pixel's footprint straddles two surfaces. Returns the depth of the 4-neighbour
// that differs most from `z` by more than `threshold` (the other surface), 0 when no neighbour
// jumps, and -1 when the jump is to a neighbour without a return (nothing to mix with).
float OtherSurface(const cv::Mat& range_z, int u, int v, float z, float threshold) {
  static constexpr int kDu[4] = {1, -1, 0, 0}, kDv[4] = {0, 0, 1, -1};
  float other = 0.0f, largest = threshold;
  for (int k = 0; k < 4; ++k) {
    const int nu = u + kDu[k], nv = v + kDv[k];
    if (nu < 0 || nv < 0 || nu >= range_z.cols || nv >= range_z.rows) continue;
    const float n = range_z.at<float>(nv, nu);
    if (n == 0.0f) return -1.0f;
    if (std::abs(n - z) > largest) {
      largest = std::abs(n - z);
      other = n;
    }
  }
  return other;
}

// Depth with returns outside the sensor's working range removed (0).
void InWorkingRange(const cv::Mat& z, const RenderOptions& o, cv::Mat* out) {
  z.copyTo(*out);
  const float lo = static_cast<float>(o.depth_min_range_mm);
  const float hi = static_cast<float>(o.depth_max_range_mm);
  for (float& d : cv::Mat_<float>(*out)) {
    if (d < lo || d > hi) d = 0.0f;
  }
}

}  // namespace

cv::Mat SimulateRgbSensor(const cv::Mat& radiance, const RenderOptions& options, cv::RNG& rng,
                          SensorScratch* scratch) {
  cv::Mat& image = scratch->blurred;
  if (options.rgb_blur_sigma > 0.0) {
    cv::GaussianBlur(radiance, image, cv::Size(0, 0), options.rgb_blur_sigma,
                     options.rgb_blur_sigma, cv::BORDER_REFLECT);
  } else {
    radiance.copyTo(image);
  }
  if (options.rgb_noise_sigma > 0.0) {
    // One independent sample per channel: fill a single-channel view of the same size.
    scratch->noise.create(image.rows, image.cols * 3, CV_32FC1);
    rng.fill(scratch->noise, cv::RNG::NORMAL, 0.0, options.rgb_noise_sigma);
    image += scratch->noise.reshape(3, image.rows);
  }
  cv::Mat out;
  image.convertTo(out, CV_8UC3);  // rounds to the nearest level and clips to [0, 255]
  return out;
}

cv::Mat SimulateDepthSensor(const RasterTarget& ideal, const RenderOptions& o,
                            double depth_unit_mm, cv::RNG& rng, SensorScratch* scratch) {
  const int rows = ideal.z.rows, cols = ideal.z.cols;
  InWorkingRange(ideal.z, o, &scratch->range_z);
  const cv::Mat& range_z = scratch->range_z;
  // All randomness up front, in a fixed order: which event a pixel has, the mixing fraction of a
  // flying pixel, and its noise.
  cv::Mat& event = scratch->event;
  cv::Mat& mix = scratch->mix;
  cv::Mat& noise = scratch->unit_noise;
  event.create(rows, cols, CV_32FC1);
  mix.create(rows, cols, CV_32FC1);
  noise.create(rows, cols, CV_32FC1);
  rng.fill(event, cv::RNG::UNIFORM, 0.0, 1.0);
  rng.fill(mix, cv::RNG::UNIFORM, kMixLow, kMixHigh);
  rng.fill(noise, cv::RNG::NORMAL, 0.0, 1.0);

  const float threshold = static_cast<float>(o.depth_edge_threshold_mm);
  const double p_fly = o.flying_pixel_probability;
  const double p_edge_missing = (1.0 - p_fly) * o.edge_dropout_probability;
  cv::Mat depth(rows, cols, CV_16UC1, cv::Scalar(0));
  for (int v = 0; v < rows; ++v) {
    for (int u = 0; u < cols; ++u) {
      double z = range_z.at<float>(v, u);
      if (z == 0.0) continue;
      const double e = event.at<float>(v, u);
      const double facing = ideal.facing.at<float>(v, u);
      const float other = OtherSurface(range_z, u, v, static_cast<float>(z), threshold);
      if (other != 0.0f) {
        // Silhouette: a flying pixel (mixed phase of both surfaces), a rejected one, or kept.
        if (other > 0.0f && e < p_fly) {
          z += mix.at<float>(v, u) * (other - z);
        } else if (e >= p_fly && e < p_fly + p_edge_missing) {
          continue;
        }
      } else {
        // Anywhere: random dropout, plus grazing incidence sending little light back.
        const double tilt2 = (1.0 - facing) * (1.0 - facing);
        const double p_missing = o.dropout_fraction + o.grazing_dropout * tilt2 * tilt2;
        if (e < p_missing) continue;
      }
      // Phase noise: an electronics floor plus shot noise of an amplitude ~ cos / z^2.
      const double sigma = o.depth_noise_a_mm +
                           o.depth_noise_b_per_mm * z * z / std::max(facing, kMinNoiseFacing);
      z += sigma * noise.at<float>(v, u);
      // Quantisation to the stored unit (rounding); 0 is reserved for "no measurement".
      const double units = std::round(z / depth_unit_mm);
      depth.at<std::uint16_t>(v, u) = static_cast<std::uint16_t>(std::clamp(
          units, 1.0, static_cast<double>(std::numeric_limits<std::uint16_t>::max())));
    }
  }
  return depth;
}

}  // namespace handtrack::render
