handtrack_add_test(NAME fitting_test
  SOURCES
  hand_model_fit_test.cc
  LIBS handtrack_fitting handtrack_discriminative handtrack_io handtrack_render)
target_compile_definitions(fitting_test PRIVATE HANDTRACK_BINARY="$<TARGET_FILE:handtrack>")
add_dependencies(fitting_test handtrack)
