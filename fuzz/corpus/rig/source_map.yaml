cameras:
  - name: cam
    kind: rgb
    source:
      serial: "ABC123"
      pixel_format: BayerRG8
      region: [16, 8, 320, 240]
      frame_rate: 30.
      trigger: "line:Line1"
      packet_size: 1500
      socket_buffer: auto
      packet_resend: always
      depth_scale_feature: Scan3dCoordinateScale
      frame_timeout_s: 2.
    image_width: 320
    image_height: 240
    camera_matrix: !!opencv-matrix
      rows: 3
      cols: 3
      dt: d
      data: [ 300., 0., 159.5, 0., 300., 119.5, 0., 0., 1. ]
    distortion_coefficients: !!opencv-matrix
      rows: 5
      cols: 1
      dt: d
      data: [ 0.1, -0.2, 0., 0., 0.01 ]
    rotation: !!opencv-matrix
      rows: 3
      cols: 3
      dt: d
      data: [ 0., -1., 0., 1., 0., 0., 0., 0., 1. ]
    translation: !!opencv-matrix
      rows: 3
      cols: 1
      dt: d
      data: [ 10., 20., 30. ]
