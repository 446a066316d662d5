cameras:
  - name: rgb0
    kind: rgb
    image_width: 320
    image_height: 240
    camera_matrix: [300., 0., 159.5, 0., 300., 119.5, 0., 0., 1.]
    distortion_coefficients: [0., 0., 0., 0., 0.]
    rotation: [1., 0., 0., 0., 1., 0., 0., 0., 1.]
    translation: [0., 0., 0.]
