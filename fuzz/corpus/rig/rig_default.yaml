%YAML:1.0
---
# The default capture rig: five 320x240 RGB cameras and one 320x240 time-of-flight depth camera,
# the set-up of Sridhar, Oulasvirta and Theobalt (ICCV 2013) and of the Dexter 1 data set.
#
# Layout (read by src/rig/rig.cc; written the same way by SaveRig):
#   cameras: a sequence, one map per camera:
#     name                     unique; names the image folder rgb/<name>/ of a dataset
#     kind                     rgb | depth (at most one depth camera)
#     source                   optional: how to open the live camera (not used for datasets)
#     image_width/height       pixels
#     depth_unit_mm            depth cameras: millimetres per stored depth unit (default 1)
#     camera_matrix            K = [fx s cx; 0 fy cy; 0 0 1], pixels      (as OpenCV calibration
#     distortion_coefficients  k1 k2 p1 p2 k3 (OpenCV's model; 4 = k3 0)   writes them)
#     rotation, translation    world -> camera: x_cam = R x_world + t, millimetres
#   Matrices may also be flat row-major sequences, e.g. rotation: [1, 0, 0, 0, 1, 0, 0, 0, 1].
#   Comments must be on their own lines (OpenCV keeps a trailing "# ..." as part of a value).
#
# World frame = the depth camera's frame (as in Dexter 1): x right, y down, z forward, mm.
# The hand workspace is the box x, y in [-100, 100], z in [300, 450]; its centre W = (0, 0, 375).
# The depth camera sits at the origin looking along +z: Creative Interactive Gesture Camera
# (Dexter 1), fx = fy = 224.5, principal point (160, 120), images already undistorted.
# The RGB cameras: fx = fy = 300 (56 degrees horizontal field of view), principal point
# (159.5, 119.5), no distortion, each on a sphere of radius 500 mm around W on the depth camera's
# side (z < 375), looking exactly at W, with its image "down" (camera +y) as close to world +y
# (down) as its viewing direction allows: camera z = (W - C)/|W - C|, camera y = world +y made
# orthogonal to z, camera x = y cross z; the rows of R are x, y, z and t = -R C. Elevation is the
# angle from the -z axis (seen from W), azimuth the angle in the image plane from +x towards +y
# (so -90 is straight up):
#   rgb0  elevation 12, azimuth  -90  ->  centre C = (0.0, -104.0, -114.1) mm
#   rgb1  elevation 40, azimuth -135  ->  centre C = (-227.3, -227.3, -8.0) mm
#   rgb2  elevation 40, azimuth  -45  ->  centre C = (227.3, -227.3, -8.0) mm
#   rgb3  elevation 40, azimuth   45  ->  centre C = (227.3, 227.3, -8.0) mm
#   rgb4  elevation 40, azimuth  135  ->  centre C = (-227.3, 227.3, -8.0) mm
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
      data: [ 0., 0., 0., 0., 0. ]
    rotation: !!opencv-matrix
      rows: 3
      cols: 3
      dt: d
      data: [ 0.86001212064590515, 0., -0.51027360537473676,
              -0.23192929258475589, 0.8907367986205198, -0.3908922598676034,
              0.45451947767204359, 0.45451947767204365, 0.76604444311897801 ]
    translation: !!opencv-matrix
      rows: 3
      cols: 1
      dt: d
      data: [ 191.35260201552626, 146.58459745035128, 212.7333338303832 ]
  - name: rgb2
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
      data: [ 0.86001212064590526, 0., 0.51027360537473687,
              0.23192929258475592, 0.89073679862051991, -0.3908922598676034,
              -0.45451947767204365, 0.45451947767204359, 0.76604444311897801 ]
    translation: !!opencv-matrix
      rows: 3
      cols: 1
      dt: d
      data: [ -191.35260201552632, 146.58459745035128, 212.7333338303832 ]
  - name: rgb3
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
      data: [ 0.86001212064590526, 0., 0.51027360537473687,
              -0.23192929258475592, 0.89073679862051991, 0.3908922598676034,
              -0.45451947767204365, -0.45451947767204359, 0.76604444311897801 ]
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
      rows: 3
      cols: 1
      dt: d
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
      cols: 1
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
