handtrack_add_test(NAME io_test
  SOURCES camera_probe_test.cc dataset_test.cc pos3d_test.cc poses_csv_test.cc
  LIBS handtrack_io handtrack_model PkgConfig::ARAVIS opencv_imgcodecs LOCK loopback_gige)

# Live capture: the synchroniser alone, then GigE Vision fakes on loopback (127.0.0.x only).
handtrack_add_test(NAME capture_test
  SOURCES
  synchroniser_test.cc
  rig_capture_test.cc
  LIBS handtrack_capture handtrack_io PkgConfig::ARAVIS LOCK loopback_gige SERIAL)
