#include "generative/tracker_config.h"

#include <cmath>
#include <string>
#include <vector>

#include "common/yaml.h"
#include "handtrack/embedded/tracker_yaml.h"
#include "handtrack/error.h"
#include "handtrack/pose.h"

namespace handtrack {
namespace {

// Reads section.key into *value when present and checks lower <= value (<= upper). Remembers the
// keys it was asked for, so that CheckKeys can refuse any other (a typo).
class SectionReader {
 public:
  SectionReader(const cv::FileStorage& fs, const char* section, const std::string& source)
      : node_(fs[section]), name_(section), where_(source + ": " + section) {
    if (!node_.empty() && !node_.isNone() && !node_.isMap()) throw Error(where_ + " must be a map");
  }
  void Read(const char* key, double* value, double lower, double upper = HUGE_VAL) {
    keys_.emplace_back(key);
    if (node_.empty() || node_.isNone()) return;
    const double v = yaml::ReadDoubleOr(node_, key, *value, where_);
    if (!(v >= lower && v <= upper)) {
      throw Error(where_ + "." + key + " = " + std::to_string(v) + " is outside [" +
                  std::to_string(lower) + ", " + std::to_string(upper) + "]");
    }
    *value = v;
  }
  // A flag, written 0 or 1.
  void Read(const char* key, bool* value) {
    int v = *value ? 1 : 0;
    Read(key, &v, 0, 1);
    *value = v != 0;
  }
  void Read(const char* key, int* value, int lower, int upper) {
    double v = *value;
    Read(key, &v, lower, upper);
    if (v != std::floor(v)) throw Error(where_ + "." + key + " must be an integer");
    *value = static_cast<int>(v);
  }
  void CheckKeys() const { yaml::CheckKeys(node_, keys_, where_); }
  const std::string& name() const { return name_; }

 private:
  cv::FileNode node_;
  std::string name_;
  std::string where_;
  std::vector<std::string> keys_;
};

bool PowerOfTwo(int n) { return n > 0 && (n & (n - 1)) == 0; }

}  // namespace

TrackerConfig ParseTrackerConfig(std::string_view text, const std::string& source) {
  const cv::FileStorage fs = yaml::OpenForRead(text, source);
  TrackerConfig c;
  SectionReader q(fs, "image_sog", source);
  q.Read("root_size", &c.quadtree.root_size, 1, 4096);
  q.Read("min_size", &c.quadtree.min_size, 1, 4096);
  q.Read("max_hsv_spread", &c.quadtree.max_hsv_spread, 0.0);
  q.Read("sigma_per_size", &c.quadtree.sigma_per_size, 1e-6);
  q.Read("background_threshold", &c.quadtree.background_threshold, -HUGE_VAL);
  if (!PowerOfTwo(c.quadtree.root_size) || !PowerOfTwo(c.quadtree.min_size) ||
      c.quadtree.min_size > c.quadtree.root_size) {
    throw Error(source + ": image_sog.root_size and min_size must be powers of two, min_size <= root_size");
  }
  SectionReader e(fs, "energy", source);
  e.Read("colour_radius", &c.similarity.colour_radius, 1e-6);
  e.Read("hue_weight", &c.similarity.hue_weight, 0.0);
  e.Read("colour_clamp", &c.similarity.colour_clamp);
  e.Read("background_weight", &c.similarity.background_weight, 0.0);
  e.Read("background_reach_px", &c.background_reach_px, -1.0);
  e.Read("double_precision", &c.similarity.double_precision);
  SectionReader o(fs, "optimiser", source);
  OptimiserOptions& p = c.optimiser;
  o.Read("max_iterations", &p.max_iterations, 1, 10000);
  o.Read("translation_step_mm", &p.translation_step_mm, 0.0);
  o.Read("rotation_step_rad", &p.rotation_step_rad, 0.0);
  o.Read("finger_step_rad", &p.finger_step_rad, 0.0);
  o.Read("grow", &p.grow, 1.0);
  o.Read("shrink", &p.shrink, 1e-6, 1.0 - 1e-6);
  o.Read("max_step_multiplier", &p.max_step_multiplier, 1e-6);
  o.Read("min_step_multiplier", &p.min_step_multiplier, 0.0, p.max_step_multiplier);
  o.Read("relative_tolerance", &p.relative_tolerance, 0.0);
  o.Read("limit_weight", &p.limit_weight, 0.0);
  o.Read("extrapolation", &p.extrapolation, 0.0, 1.0);
  SectionReader f(fs, "forearm", source);
  f.Read("gaussians", &c.forearm.gaussians, 0, 100);
  f.Read("first_mm", &c.forearm.first_mm, -HUGE_VAL);
  f.Read("spacing_mm", &c.forearm.spacing_mm, 0.0);
  f.Read("sigma_per_palm_width", &c.forearm.sigma_per_palm_width, 1e-6);
  SectionReader tips(fs, "fingertips", source);
  tips.Read("enabled", &c.fingertips.enabled);
  tips.Read("sigma_per_radius", &c.fingertips.sigma_per_radius, 1e-6);
  SectionReader search(fs, "search", source);
  search.Read("fingers_per_frame", &c.search.fingers_per_frame, 0, kNumFingers);
  // Unknown sections, then unknown keys in the known ones.
  std::vector<std::string> sections;
  for (const SectionReader* section : {&q, &e, &o, &f, &tips, &search}) sections.push_back(section->name());
  yaml::CheckKeys(fs.root(), sections, source);
  for (const SectionReader* section : {&q, &e, &o, &f, &tips, &search}) section->CheckKeys();
  return c;
}

TrackerConfig LoadTrackerConfig(const std::string& path) {
  return ParseTrackerConfig(yaml::ReadFileText(path), path);
}

TrackerConfig DefaultTrackerConfig() {
  return ParseTrackerConfig(embedded::tracker_yaml, "tracker.yaml (built in)");
}

}  // namespace handtrack
