handtrack_add_test(NAME render_test
  SOURCES renderer_test.cc
  LIBS handtrack_render opencv_imgproc opencv_imgcodecs)
