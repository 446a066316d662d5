image_sog: {root_size: 128, min_size: 8}
optimiser:
  max_iterations: 5
  shrink: 0.25
fingertips: {enabled: 0}
search: {fingers_per_frame: 5}
