# Person-specific hand model (paper Section 4.1): shape and poses fitted to a few static frames.
add_library(handtrack_fitting STATIC
  hand_model_fit.cc
)
target_link_libraries(handtrack_fitting PUBLIC
  handtrack_fusion
  handtrack_synth
  handtrack_io
  opencv_imgproc
  opencv_imgcodecs
)
