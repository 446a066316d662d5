handtrack_add_test(NAME io_test SOURCES camera_probe_test.cc pos3d_test.cc
  LIBS handtrack_io PkgConfig::ARAVIS LOCK loopback_gige)
