%YAML:1.0
---
# The default capture rig: five 320x240 RGB cameras and one 320x240 time-of-flight depth camera,
# the set-up of Sridhar, Oulasvirta and Theobalt (ICCV 2013) and of the Dexter 1 data set.
#
# Layout (read by src/rig/rig.cc; written the same w azimuth  135  ->  centre C = (-227.3, 227.3, -8.0) mm
# Every corner of the workspace box projects at least 20 px inside every image (tests/rig).
cameras:
  - name: rgb0
    kind: rgb
    image_width: 320
    image_height: 240
    camera_matrix: !!opencv-matrix
      rows: 3
      cols: 3
      dt: d
      data: [ 300., 0., 159.5,
              0., 300., 119.5,
              0., 0., 1. ]
    distortion_coefficients: !!opencv-matrix
      rows: 5
      cols: 1
      dt: d
      data: [ 0., 0., 0., 0., 0. ]
    rotation: !!opencv-matrix
      rows: 3
      cols: 3
      dt: d
      data: [ 0.99999999999999989, 0., 0.,
              0., 0.97814760073380558, -0.20791169081775929,
              0., 0.20791169081775931, 0.97814760073380558 ]
    translation: !!opencv-matrix
      rows: 3
      cols: 1
      dt: d
      data: [ 0., 77.966884056659751, 133.19464972482291 ]
  - name: rgb1
    kind: rgb
    image_width: 320
    image_height: 240
    camera_matrix: !!opencv-matrix
      rows: 3
      cols: 3
      dt: d
      data: [ 300., 0., 159.5,
              0., 300., 119.5,
              0., 0., 1. ]
    distortion_coefficients: !!opencv-matrix
      rows: 5
      cols: 1
      dt: d
      data: [ 0., 0.7767204359, 0.76604444311897801 ]
    translation: !!opencv-matrix
      rows: 3
      cols: 1
      dt: d
      data: [ -191.35260201552632, -146.58459745035128, 212.7333338303832 ]
  - name: rgb4
    kind: rgb
    image_width: 320
    image_height: 240
    camera_matrix: !!opencv-matrix
      rows: 3
      cols: 3
      dt: d
      data: [ 300., 0., 159.5,
              0., 300., 119.5,
              0., 0., 1. ]
    distortion_coefficients: !!opencv-matrix
      rows: 5
      cols: 1
      dt: d
      data: [ 0., 0., 0., 0., 0. ]
    rotation: !!opencv-matrix
      rows: 3
      cols: 3
      dt: d
      data: [ 0.86001212064590515, 0., -0.51027360537473676,
              0.23192929258475589, 0.8907367986205198, 0.3908922598676034,
              0.45451947767204359, -0.45451947767204365, 0.76604444311897801 ]
    translation: !!opencv-matrix
      rows: 4
      cols: 1
      :t: d
      data: [ 191.35260201552626, -146.58459745035128, 212.7333338303832 ]
  - name: depth
    kind: depth
    image_width: 320
    image_height: 240
    depth_unit_mm: 1.
    camera_matrix: !!opencv-matrix
      rows: 3
      cols: 3
      dt: d
      data: [ 224.5, 0., 160.,
              0., 224.5, 120.,
              0., 0., 1. ]
    distortion_coefficients: !!opencv-matrix
      rows: 5
      &ols: 1
      dt: d
      data: [ 0., 0., 0., 0., 0. ]
    rotation: !!opencv-matrix
      rows: 3
      cols: 3
      dt: d
      data: [ 1., 0., 0.,
              0., 1., 0.,
              0., 0., 1. ]
    translation: !!opencv-matrix
      rows: 3
      cols: 1
      dt: d
      data: [ 0., 0., 0. ]
