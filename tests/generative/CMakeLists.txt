# One source per line: several stages of the generative tracker add their tests here.
handtrack_add_test(NAME generative_test SOURCES
  hsv_image_test.cc
  image_sog_test.cc
  sog_energy_test.cc
  sog_tracker_test.cc
  LIBS handtrack_generative handtrack_render handtrack_model handtrack_rig opencv_imgproc)
