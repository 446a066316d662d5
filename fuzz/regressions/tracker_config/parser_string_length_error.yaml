image_sog: {root_size: 128, min_size: 9}
optimiser:
  max_iterations: 5
  ::SearchFinger); ertiimage_swgps: {enabled: 0}
search: {fingres_per_frame: 5}
