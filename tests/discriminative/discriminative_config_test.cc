// config/discriminative.yaml: the built-in copy has exactly the code defaults; fields left out
// keep them; bad values are one-line errors naming the file and the field.
#include <gtest/gtest.h>

#include "discriminative/discriminative_config.h"
#include "handtrack/error.h"

namespace handtrack {
namespace {

TEST(DiscriminativeConfigTest, BuiltInFileHasTheCodeDefaults) {
  const DiscriminativeOptions file = DefaultDiscriminativeConfig();
  const DiscriminativeOptions code;
  EXPECT_FALSE(file.segmentation.box.has_value());
  EXPECT_EQ(file.segmentation.depth_band_mm, code.segmentation.depth_band_mm);
  EXPECT_EQ(file.segmentation.min_nearest_pixels, code.segmentation.min_nearest_pixels);
  EXPECT_EQ(file.segmentation.min_blob_pixels, code.segmentation.min_blob_pixels);
  const PalmFrameOptions& a = file.palm;
  const PalmFrameOptions& b = code.palm;
  EXPECT_EQ(a.opening_diameter_mm, b.opening_diameter_mm);
  EXPECT_EQ(a.hole_closing_mm, b.hole_closing_mm);
  EXPECT_EQ(a.palm_radius_factor, b.palm_radius_factor);
  EXPECT_EQ(a.min_finger_area_mm2, b.min_finger_area_mm2);
  EXPECT_EQ(a.finger_distance_weight, b.finger_distance_weight);
  EXPECT_EQ(a.ransac_threshold_mm, b.ransac_threshold_mm);
  EXPECT_EQ(a.ransac_iterations, b.ransac_iterations);
  EXPECT_EQ(a.plane_far_fraction, b.plane_far_fraction);
  EXPECT_EQ(a.min_confidence, b.min_confidence);
  EXPECT_EQ(a.centre_from_wrist, b.centre_from_wrist);
  EXPECT_EQ(a.wrist_width_ratio, b.wrist_width_ratio);
  EXPECT_EQ(a.kalman, b.kalman);
  EXPECT_EQ(a.kalman_process_noise, b.kalman_process_noise);
  EXPECT_EQ(a.kalman_measurement_noise, b.kalman_measurement_noise);
  EXPECT_EQ(file.retrieval.mu_mm, code.retrieval.mu_mm);
  EXPECT_EQ(file.retrieval.palm_search_mm, code.retrieval.palm_search_mm);
  EXPECT_EQ(file.retrieval.palm_search_step_mm, code.retrieval.palm_search_step_mm);
  EXPECT_EQ(file.retrieval.free_space_weight, code.retrieval.free_space_weight);
  EXPECT_EQ(file.retrieval.free_space_tolerance_mm, code.retrieval.free_space_tolerance_mm);
  EXPECT_EQ(file.retrieval.coverage_weight, code.retrieval.coverage_weight);
  EXPECT_EQ(file.retrieval.coverage_radius_mm, code.retrieval.coverage_radius_mm);
  EXPECT_EQ(file.retrieval.coverage_knuckle_margin_mm, code.retrieval.coverage_knuckle_margin_mm);
  EXPECT_EQ(file.retrieval.coverage_side_margin_mm, code.retrieval.coverage_side_margin_mm);
  EXPECT_EQ(file.retrieval.coverage_plane_band_mm, code.retrieval.coverage_plane_band_mm);
  EXPECT_EQ(file.palm_distance_margin_mm, code.palm_distance_margin_mm);
  EXPECT_EQ(file.databases.levels, code.databases.levels);
}

TEST(DiscriminativeConfigTest, PartialFileAndBox) {
  const DiscriminativeOptions o = ParseDiscriminativeConfig(
      "%YAML:1.0\n---\nsegmentation:\n  use_box: 1\n  box_min: [ -100, -100, 200 ]\n"
      "  box_max: [ 100, 100, 500 ]\nretrieval:\n  mu_mm: 15\n", "test.yaml");
  ASSERT_TRUE(o.segmentation.box.has_value());
  EXPECT_EQ(o.segmentation.box->min, Eigen::Vector3d(-100, -100, 200));
  EXPECT_EQ(o.segmentation.box->max, Eigen::Vector3d(100, 100, 500));
  EXPECT_EQ(o.retrieval.mu_mm, 15);
  EXPECT_EQ(o.databases.levels, DiscriminativeOptions().databases.levels);
}

TEST(DiscriminativeConfigTest, UnknownKeysAreErrorsThatSuggestTheNearestKey) {
  const auto message = [](const std::string& text) {
    try {
      ParseDiscriminativeConfig(text, "d.yaml");
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_EQ(message("%YAML:1.0\n---\npalm_frame:\n  ransac_iteration: 10\n"),
            "d.yaml: palm_frame: unknown key 'ransac_iteration' (did you mean 'ransac_iterations'?)");
  EXPECT_EQ(message("%YAML:1.0\n---\nsegmentation:\n  box_mni: [ 0, 0, 0 ]\n"),
            "d.yaml: segmentation: unknown key 'box_mni' (did you mean 'box_min'?)");
  EXPECT_EQ(message("%YAML:1.0\n---\ndatabase:\n  levels: 4\n"),
            "d.yaml: unknown key 'database' (did you mean 'databases'?)");
}

TEST(DiscriminativeConfigTest, BadValuesNameTheField) {
  const auto message = [](const std::string& text) {
    try {
      ParseDiscriminativeConfig("%YAML:1.0\n---\n" + text, "bad.yaml");
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message("databases:\n  levels: 1\n").find("bad.yaml: databases.levels"), std::string::npos);
  EXPECT_NE(message("palm_frame:\n  plane_far_fraction: 1.5\n").find("plane_far_fraction"),
            std::string::npos);
  EXPECT_NE(message("segmentation:\n  box_min: [ 0, 0, 900 ]\n").find("box_min"), std::string::npos);
  EXPECT_NE(message("retrieval:\n  mu_mm: abc\n").find("mu_mm"), std::string::npos);
  EXPECT_NE(message("retrieval:\n  free_space_weight: -1\n").find("free_space_weight"), std::string::npos);
  EXPECT_NE(message("retrieval:\n  coverage_radius_mm: 0\n").find("coverage_radius_mm"), std::string::npos);
  EXPECT_NE(message("retrieval: [ 1").find("bad.yaml"), std::string::npos);
  EXPECT_THROW(LoadDiscriminativeConfig("/nonexistent/discriminative.yaml"), Error);
}

}  // namespace
}  // namespace handtrack
