handtrack_add_test(NAME model_test
  SOURCES
    kinematics_test.cc
    joint_limits_test.cc
    hand_mesh_test.cc
    model_io_test.cc
  LIBS handtrack_model)
