handtrack_add_test(NAME generative_test SOURCES hsv_image_test.cc
  LIBS handtrack_generative opencv_imgproc)
