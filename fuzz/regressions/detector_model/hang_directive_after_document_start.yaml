  %YAML:1.0
W----Çformat







!



















ormat_version: 6
t	*rained_with: "handoffset_mm: 8.
threshold: 0.5
scale_factors: [‡œ—∆, 1., 1.25 ]
svm_bias: -0.5
svm_we%%YA

ML:1.0
W---Çformat















&








ient: 1
window_mm: 60.
depth_range_mm: 100.
tip_depth_offset_mm: 8.
threshold: 0.5
scale_factors: [‡œ—∆, 1., 1.25 ]
svm_bias: -0.5
svm_we%%YA
