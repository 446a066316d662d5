#include <algorithm>
#include <cmath>

#include "generative/image_sog.h"

namespace handtrack {

// Squares by their Gaussians: a leaf's sigma is half its side at the default sigma_per_size
// (0.5), so the gap between two squares along an axis is |μb - μf| - (σb + σf) there. The test
// is per axis (Chebyshev), as squares are; brute force, as a camera has a few hundred leaves of
// each kind.
void KeepBackgroundNearForeground(double reach_px, ImageSoG* sog) {
  if (reach_px < 0) return;
  auto near = [&](const ImageGaussian& b) {
    for (const ImageGaussian& f : sog->gaussians) {
      const double limit = reach_px + double(b.sigma) + double(f.sigma);
      if (std::fabs(double(b.x) - f.x) <= limit && std::fabs(double(b.y) - f.y) <= limit) return true;
    }
    return false;
  };
  std::vector<ImageGaussian>& bg = sog->background;
  bg.erase(std::remove_if(bg.begin(), bg.end(), [&](const ImageGaussian& b) { return !near(b); }), bg.end());
}

}  // namespace handtrack
