handtrack_add_test(NAME io_test
  SOURCES camera_probe_test.cc dataset_test.cc pos3d_test.cc poses_csv_test.cc
  LIBS handtrack_io handtrack_model PkgConfig::ARAVIS opencv_imgcodecs LOCK loopback_gige)
