%YAML:1.0
---
# Parameters of the tracker (src/generative, src/discriminative, src/fusion). Every value has the
# same default in code; this file documents them and `track --config FILE` overrides them.
#
# image_sog: quadtree clustering of each camera image into 2D Gaussians (image_sog.h)
image_sog:
  root_size: 256
  min_size: 4
  max_hsv_spread: 0.06
  sigma_per_size: 0.5
  background_threshold: 0.08
# energy: the SoG colour similarity (sog_energy.h)
energy:
  colour_radius: 1.0
  hue_weight: 2.0
  # 1: an image Gaussian's clamp is E_ii times the best colour similarity any model Gaussian
  # offers it (sog_energy.h, SimilarityOptions::colour_clamp); 0: E_ii, the paper's clamp.
  colour_clamp: 1
  # Weight of the background term (sog_energy.h, SimilarityOptions::background_weight): model
  # Gaussians over leaves that match the static background lower E_sim; 0 is the paper's energy.
  background_weight: 0.25
  # Background leaves farther than this (pixels) from every image Gaussian are left out
  # (tracker_config.h); -1 keeps all.
  background_reach_px: 32.
  # 1: the CPU backend evaluates in double precision (the reference) instead of the vectorised
  # single-precision path; slower, for checks.
  double_precision: 0
# optimiser: gradient ascent on ε = E_sim / e_self - limit_weight * E_lim (tracker_config.h,
# sog_tracker.h) with a step length per parameter (Stoll et al. 2011): each starts at its group's
# value (translation_step_mm for tx, ty, tz; rotation_step_rad for rx, ry, rz; finger_step_rad for
# each finger angle), grows by `grow` while its gradient keeps its sign and shrinks by `shrink`
# when it flips, or everywhere after a step that does not raise ε, within [min_step_multiplier,
# max_step_multiplier] times its first value.
optimiser:
  max_iterations: 20
  translation_step_mm: 2.0
  rotation_step_rad: 0.02
  finger_step_rad: 0.06
  grow: 1.2
  shrink: 0.5
  max_step_multiplier: 6.0
  min_step_multiplier: 0.04
  relative_tolerance: 1.0e-5
  limit_weight: 0.1
  extrapolation: 0.5
# forearm: Gaussians added to the hand model's for tracking, rigidly on the palm bone along -y
# (tracker_config.h, ForearmOptions): the cameras see the forearm, which the hand model lacks.
forearm:
  gaussians: 10
  first_mm: 35.0
  spacing_mm: 25.0
  sigma_per_palm_width: 0.5
# fingertips: a Gaussian added on each fingertip site, where the skin's rounded tip runs on past
# the hand model's last Gaussian (tracker_config.h, FingertipOptions); sigma = sigma_per_radius
# times the tip bone's distal radius.
fingertips:
  enabled: 1
  sigma_per_radius: 0.6
# search: the sog method's way back from a lost finger (tracker_config.h, FingerSearchOptions):
# after each frame's optimisation, this many fingers, in turn, are tried at nine other flexions
# (SogTracker::SearchFinger); 0 turns it off. The fusion (hybrid) does not search: its depth
# retrieval does that job.
search:
  fingers_per_frame: 1
