%YAML:1.0
---
format_version: 1
trained_with: "handtrack train-detector --seed 1"
window_size: 32
cell_size: 16
block_size: 32
block_stride: 16
bins: 2
l2hys_threshold: 0.2
window_mm: 60.
depth_range_mm: 100.
tip_depth_offset_mm: 8.
threshold: 0.5
scale_factors: [ 0.8, 1., 1.25 ]
svm_bias: -0.5
svm_weights: [ 0.1, -0.2, 0.3, -0.4, 0.5, -0.6, 0.7, -0.8 ]
