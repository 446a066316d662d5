#pragma once

// The colour term d(c_i, c_u) (sog_energy.h) of every image Gaussian i of one image against a
// list of distinct model colours u, kept while the image's colours and the list stay those it
// was computed for: every gradient step of a frame changes neither, so the table costs one pass
// per frame. Shared by the vectorised CPU path and the Vulkan host (which sends D_i, the colour
// clamp's factor, from it). Not a public header.
#include <vector>

#include "generative/sog_energy.h"

namespace handtrack {

struct DistinctColour {
  double h, s, v;
  bool operator==(const DistinctColour&) const = default;
};

// The distinct colours of `model`, in first-seen order, appended to `colours` (those already in
// it are not added again).
void AddDistinctColours(const std::vector<ProjectedModelGaussian>& model, std::vector<DistinctColour>* colours);

class ColourTable {
 public:
  // Recomputes the table unless `image`'s colours and `colours` are those of the last call.
  void Update(const ImageSoG& image, const std::vector<DistinctColour>& colours, const SimilarityOptions& options);
  // d(c_i, c_u) for u = 0 .. colour count - 1.
  const float* Row(size_t i) const { return d_.data() + i * colours_.size(); }
  // max_u d(c_i, c_u): the colour clamp's D_i when the colours are those of one camera's model
  // (0 without colours, or when none matches).
  float RowMax(size_t i) const { return row_max_[i]; }

 private:
  std::vector<float> image_colours_;  // h, s, v per image Gaussian, as last seen
  std::vector<DistinctColour> colours_;
  std::vector<float> d_;              // [i * colours + u]
  std::vector<float> row_max_;        // per image Gaussian
};

}  // namespace handtrack
