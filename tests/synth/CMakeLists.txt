handtrack_add_test(NAME synth_test
  SOURCES
    motions_test.cc
    replay_test.cc
    hand_shape_test.cc
  LIBS handtrack_synth handtrack_rig)
