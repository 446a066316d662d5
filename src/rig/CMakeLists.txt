# Cameras (intrinsics, extrinsics, OpenCV distortion, projection Ψ with Jacobians) and rig files.
add_library(handtrack_rig STATIC camera.cc rig.cc)
target_link_libraries(handtrack_rig
  PUBLIC handtrack_common handtrack_yaml
  PRIVATE handtrack_config_embedded opencv_core)
