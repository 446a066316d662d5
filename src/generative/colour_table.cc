#include "generative/colour_table.h"

#include <algorithm>

namespace handtrack {

void AddDistinctColours(const std::vector<ProjectedModelGaussian>& model, std::vector<DistinctColour>* colours) {
  for (const ProjectedModelGaussian& m : model) {
    const DistinctColour c{m.h, m.s, m.v};
    bool known = false;
    for (const DistinctColour& k : *colours) known |= k == c;
    if (!known) colours->push_back(c);
  }
}

void ColourTable::Update(const ImageSoG& image, const std::vector<DistinctColour>& colours,
                         const SimilarityOptions& options) {
  const size_t n = image.gaussians.size();
  bool same = colours_ == colours && image_colours_.size() == 3 * n;
  for (size_t i = 0; same && i < n; ++i) {
    const ImageGaussian& g = image.gaussians[i];
    same = image_colours_[3 * i] == g.h && image_colours_[3 * i + 1] == g.s && image_colours_[3 * i + 2] == g.v;
  }
  if (same) return;
  colours_ = colours;
  image_colours_.resize(3 * n);
  d_.resize(n * colours.size());
  row_max_.assign(n, 0.0f);
  for (size_t i = 0; i < n; ++i) {
    const ImageGaussian& g = image.gaussians[i];
    image_colours_[3 * i] = g.h;
    image_colours_[3 * i + 1] = g.s;
    image_colours_[3 * i + 2] = g.v;
    for (size_t u = 0; u < colours.size(); ++u) {
      const float d =
          static_cast<float>(ColourSimilarity(g.h, g.s, g.v, colours[u].h, colours[u].s, colours[u].v, options));
      d_[i * colours.size() + u] = d;
      row_max_[i] = std::max(row_max_[i], d);
    }
  }
}

}  // namespace handtrack
