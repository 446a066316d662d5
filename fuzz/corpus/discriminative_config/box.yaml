segmentation:
  use_box: 1
  box_min: [-100., -100., 200.]
  box_max: [100., 100., 500.]
databases: {levels: 3}
