# Synthetic motion: the seven Dexter 1 motion families generated procedurally (motions.cc) and the
# replay of real Dexter 1 trajectories by inverse kinematics (replay.cc).
add_library(handtrack_synth STATIC
  motions.cc
  replay.cc
  hand_shape.cc
)
target_link_libraries(handtrack_synth PUBLIC handtrack_model handtrack_io)
