# The fits take 5-30 s of CPU each: they hold the loopback_gige lock so that they never run beside
# the live tests, whose frame timing (GigE Vision fakes, packet deadlines) a loaded CPU breaks.
handtrack_add_test(NAME fitting_test
  SOURCES
  hand_model_fit_test.cc
  LIBS handtrack_fitting handtrack_discriminative handtrack_io
  LOCK loopback_gige)
target_compile_definitions(fitting_test PRIVATE HANDTRACK_BINARY="$<TARGET_FILE:handtrack>")
add_dependencies(fitting_test handtrack)
