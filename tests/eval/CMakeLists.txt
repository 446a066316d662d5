handtrack_add_test(NAME eval_test
  SOURCES evaluation_test.cc report_io_test.cc peer_check_test.cc
  LIBS handtrack_eval handtrack_io handtrack_yaml opencv_imgcodecs)
