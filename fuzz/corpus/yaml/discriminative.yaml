%YAML:1.0
---
# Parameters of the discriminative estimator (paper Section 5; src/discriminative). Every value
# has the same default in code (discriminative_config.h documents each); `handtrack detect
# --config FILE` reads a file like this one, and any field left out keeps its default.
#
# segmentation: the hand from depth (hand_segmentation.h). use_box 1: the hand is the largest
# blob inside the workspace box (depth camera frame, mm); 0: the nearest blob in depth.
segmentation:
  use_box: 0
  box_min: [ -250., -250., 150. ]
  box_max: [ 250., 250., 650. ]
  depth_band_mm: 150.
  min_nearest_pixels: 30
  min_blob_pixels: 80
# palm_frame: opening, RANSAC plane, axes, Kalman filter (palm_frame.h).
palm_frame:
  opening_diameter_mm: 40.
  hole_closing_mm: 8.
  palm_radius_factor: 1.3
  min_finger_area_mm2: 150.
  finger_distance_weight: 0.3
  ransac_threshold_mm: 5.
  ransac_iterations: 60
  plane_far_fraction: 0.6
  min_confidence: 0.2
  centre_from_wrist: 1
  wrist_width_ratio: 1.08
  kalman: 1
  kalman_process_noise: 4.0e-3
  kalman_measurement_noise: 2.0e-3
# retrieval: hypothesise and test (pose_retrieval.h); databases: levels per DoF (finger_database.h).
retrieval:
  mu_mm: 20.
  palm_search_mm: 5.
  palm_search_step_mm: 5.
  free_space_weight: 0.5
  free_space_tolerance_mm: 5.
  coverage_weight: 0.25
  coverage_radius_mm: 15.
  coverage_knuckle_margin_mm: 10.
  coverage_side_margin_mm: 10.
  coverage_plane_band_mm: 20.
  palm_distance_margin_mm: 15.
databases:
  levels: 8
