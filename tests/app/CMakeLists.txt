# One source per line: commands' tests are added independently.
handtrack_add_test(NAME app_test SOURCES
  cli_test.cc
  eval_cli_test.cc
  synth_cli_test.cc
  track_cli_test.cc
  LIBS handtrack_eval handtrack_io handtrack_model handtrack_synth nlohmann_json::nlohmann_json opencv_imgcodecs opencv_core)
target_compile_definitions(app_test PRIVATE HANDTRACK_BINARY="$<TARGET_FILE:handtrack>")
add_dependencies(app_test handtrack)
handtrack_add_test(NAME detect_cli_test SOURCES detect_cli_test.cc LIBS handtrack_fingertips opencv_imgcodecs)
target_compile_definitions(detect_cli_test PRIVATE HANDTRACK_BINARY="$<TARGET_FILE:handtrack>")
add_dependencies(detect_cli_test handtrack)
handtrack_add_test(NAME fit_model_cli_test SOURCES fit_model_cli_test.cc LIBS handtrack_model opencv_imgcodecs opencv_core)
target_compile_definitions(fit_model_cli_test PRIVATE HANDTRACK_BINARY="$<TARGET_FILE:handtrack>")
add_dependencies(fit_model_cli_test handtrack)
handtrack_add_test(NAME train_detector_cli_test SOURCES train_detector_cli_test.cc LIBS handtrack_fingertips)
target_compile_definitions(train_detector_cli_test PRIVATE HANDTRACK_BINARY="$<TARGET_FILE:handtrack>")
add_dependencies(train_detector_cli_test handtrack)
# serve-fake, record, cameras and track --live over GigE Vision fakes on loopback: one at a time,
# with no other test beside them (SERIAL: a loaded CPU puts the fakes' threads out of step).
handtrack_add_test(NAME live_cli_test SOURCES
  live_cli_test.cc
  LIBS handtrack_io handtrack_rig opencv_core nlohmann_json::nlohmann_json LOCK loopback_gige SERIAL)
target_compile_definitions(live_cli_test PRIVATE HANDTRACK_BINARY="$<TARGET_FILE:handtrack>")
add_dependencies(live_cli_test handtrack)
