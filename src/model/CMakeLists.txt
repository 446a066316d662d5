# The hand model (docs/design.md, "The hand model"): skeleton, kinematics and Jacobians, joint
# limits, the Sum-of-Gaussians body model, the skinned mesh, and their YAML files.
add_library(handtrack_model STATIC
  hand_mesh.cc
  hand_model.cc
  joint_limits.cc
  kinematics.cc
  model_io.cc)
target_link_libraries(handtrack_model
  PUBLIC handtrack_common handtrack_yaml
  PRIVATE handtrack_config_embedded opencv_core)
