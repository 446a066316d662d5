#include "discriminative/discriminative_config.h"

#include <string>
#include <vector>

#include "common/yaml.h"
#include "handtrack/embedded/discriminative_yaml.h"
#include "handtrack/error.h"

namespace handtrack {
namespace {

// One section of the file: optional fields with range checks that name the field. Remembers the
// keys it was asked for, so that CheckKeys can refuse any other (a typo).
class Section {
 public:
  Section(const cv::FileStorage& fs, const char* name, const std::string& source)
      : node_(fs[name]), name_(name), where_(source + ": " + name) {
    if (!node_.empty() && !node_.isNone() && !node_.isMap()) throw Error(where_ + " must be a map");
  }
  void Double(const char* key, double* value, double lo, double hi) {
    keys_.emplace_back(key);
    if (node_.empty()) return;
    const double v = yaml::ReadDoubleOr(node_, key, *value, where_);
    if (!(v >= lo && v <= hi)) {
      throw Error(where_ + "." + key + ": " + std::to_string(v) + " is outside [" +
                  std::to_string(lo) + ", " + std::to_string(hi) + "]");
    }
    *value = v;
  }
  void Int(const char* key, int* value, int lo, int hi) {
    double v = *value;
    Double(key, &v, lo, hi);
    if (v != static_cast<int>(v)) throw Error(where_ + "." + key + ": must be an integer");
    *value = static_cast<int>(v);
  }
  void Bool(const char* key, bool* value) {
    int v = *value ? 1 : 0;
    Int(key, &v, 0, 1);
    *value = v == 1;
  }
  void Vector(const char* key, Eigen::Vector3d* value) {
    keys_.emplace_back(key);
    if (node_.isMap() && !node_[key].empty()) *value = yaml::ReadVector3(node_, key, where_);
  }
  const std::string& where() const { return where_; }
  void CheckKeys() const { yaml::CheckKeys(node_, keys_, where_); }
  const std::string& name() const { return name_; }

 private:
  cv::FileNode node_;
  std::string name_;
  std::string where_;
  std::vector<std::string> keys_;
};

constexpr double kBig = 1e6;

}  // namespace

DiscriminativeOptions ParseDiscriminativeConfig(std::string_view text, const std::string& source) {
  const cv::FileStorage fs = yaml::OpenForRead(text, source);
  DiscriminativeOptions o;

  Section seg(fs, "segmentation", source);
  bool use_box = false;
  WorkspaceBox box;
  seg.Bool("use_box", &use_box);
  seg.Vector("box_min", &box.min);
  seg.Vector("box_max", &box.max);
  if (!(box.min.array() < box.max.array()).all()) {
    throw Error(seg.where() + ".box_min: must be below box_max in x, y and z");
  }
  if (use_box) o.segmentation.box = box;
  seg.Double("depth_band_mm", &o.segmentation.depth_band_mm, 1, kBig);
  seg.Int("min_nearest_pixels", &o.segmentation.min_nearest_pixels, 1, 1 << 24);
  seg.Int("min_blob_pixels", &o.segmentation.min_blob_pixels, 1, 1 << 24);

  Section palm(fs, "palm_frame", source);
  PalmFrameOptions& p = o.palm;
  palm.Double("opening_diameter_mm", &p.opening_diameter_mm, 1, kBig);
  palm.Double("hole_closing_mm", &p.hole_closing_mm, 0, kBig);
  palm.Double("palm_radius_factor", &p.palm_radius_factor, 0.1, 10);
  palm.Double("min_finger_area_mm2", &p.min_finger_area_mm2, 0, kBig);
  palm.Double("finger_distance_weight", &p.finger_distance_weight, 0, 10);
  palm.Double("ransac_threshold_mm", &p.ransac_threshold_mm, 0.01, kBig);
  palm.Int("ransac_iterations", &p.ransac_iterations, 1, 100000);
  palm.Double("plane_far_fraction", &p.plane_far_fraction, 0.05, 1);
  palm.Double("min_confidence", &p.min_confidence, 0, 1);
  palm.Bool("centre_from_wrist", &p.centre_from_wrist);
  palm.Double("wrist_width_ratio", &p.wrist_width_ratio, 1, 2);
  palm.Bool("kalman", &p.kalman);
  palm.Double("kalman_process_noise", &p.kalman_process_noise, 1e-12, kBig);
  palm.Double("kalman_measurement_noise", &p.kalman_measurement_noise, 1e-12, kBig);

  Section ret(fs, "retrieval", source);
  ret.Double("mu_mm", &o.retrieval.mu_mm, 0.1, kBig);
  ret.Double("palm_search_mm", &o.retrieval.palm_search_mm, 0, 100);
  ret.Double("palm_search_step_mm", &o.retrieval.palm_search_step_mm, 0.1, 100);
  ret.Double("free_space_weight", &o.retrieval.free_space_weight, 0, 100);
  ret.Double("free_space_tolerance_mm", &o.retrieval.free_space_tolerance_mm, 0, 100);
  ret.Double("coverage_weight", &o.retrieval.coverage_weight, 0, 100);
  ret.Double("coverage_radius_mm", &o.retrieval.coverage_radius_mm, 0.1, 100);
  ret.Double("coverage_knuckle_margin_mm", &o.retrieval.coverage_knuckle_margin_mm, -100, 100);
  ret.Double("coverage_side_margin_mm", &o.retrieval.coverage_side_margin_mm, -100, 100);
  ret.Double("coverage_plane_band_mm", &o.retrieval.coverage_plane_band_mm, 0, 100);
  ret.Double("palm_distance_margin_mm", &o.palm_distance_margin_mm, 0, kBig);

  Section db(fs, "databases", source);
  db.Int("levels", &o.databases.levels, 2, 32);
  // Unknown sections, then unknown keys in the known ones.
  std::vector<std::string> sections;
  for (const Section* section : {&seg, &palm, &ret, &db}) sections.push_back(section->name());
  yaml::CheckKeys(fs.root(), sections, source);
  for (const Section* section : {&seg, &palm, &ret, &db}) section->CheckKeys();
  return o;
}

DiscriminativeOptions LoadDiscriminativeConfig(const std::string& path) {
  return ParseDiscriminativeConfig(yaml::ReadFileText(path), path);
}

DiscriminativeOptions DefaultDiscriminativeConfig() {
  return ParseDiscriminativeConfig(embedded::discriminative_yaml, "discriminative.yaml (built in)");
}

}  // namespace handtrack
