# Tests of the discriminative estimator (src/discriminative/).
handtrack_add_test(NAME discriminative_palm_test
  SOURCES palm_frame_test.cc
  LIBS handtrack_discriminative handtrack_render handtrack_synth opencv_imgproc opencv_imgcodecs)
handtrack_add_test(NAME discriminative_morphology_test
  SOURCES binary_morphology_test.cc
  LIBS handtrack_discriminative opencv_imgproc)
handtrack_add_test(NAME discriminative_hog_test
  SOURCES hog_test.cc
  LIBS handtrack_fingertips opencv_imgproc opencv_objdetect)
handtrack_add_test(NAME discriminative_database_test
  SOURCES finger_database_test.cc
  LIBS handtrack_discriminative)
handtrack_add_test(NAME discriminative_retrieval_test
  SOURCES pose_retrieval_test.cc
  LIBS handtrack_discriminative handtrack_render handtrack_synth)
handtrack_add_test(NAME discriminative_global_retrieval_test
  SOURCES global_pose_retrieval_test.cc
  LIBS handtrack_global_retrieval handtrack_render handtrack_synth)
handtrack_add_test(NAME discriminative_fingertip_test
  SOURCES fingertip_detector_test.cc
  LIBS handtrack_fingertip_training handtrack_model handtrack_yaml opencv_imgproc opencv_imgcodecs)
handtrack_add_test(NAME discriminative_estimator_test
  SOURCES discriminative_estimator_test.cc
  LIBS handtrack_discriminative handtrack_render handtrack_synth)
handtrack_add_test(NAME discriminative_config_test
  SOURCES discriminative_config_test.cc
  LIBS handtrack_discriminative)
handtrack_add_test(NAME discriminative_ranker_test
  SOURCES candidate_ranker_test.cc
  LIBS handtrack_fingertips)
