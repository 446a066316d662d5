# libFuzzer targets, one per parser of outside input (docs/fuzzing.md); built only with
# -DHANDTRACK_FUZZ=ON and clang, by scripts/run-fuzzers.sh. Build the `fuzzers` target only: the
# rest of the project is not needed.

# The parsers that live in the Vulkan-heavy libraries (generative, discriminative), compiled on
# their own so that the fuzz build needs neither those libraries nor their shaders.
add_library(handtrack_fuzz_parsers STATIC
  ${PROJECT_SOURCE_DIR}/src/generative/tracker_config.cc
  ${PROJECT_SOURCE_DIR}/src/discriminative/discriminative_config.cc
  ${PROJECT_SOURCE_DIR}/src/discriminative/detector_model_io.cc
  ${PROJECT_SOURCE_DIR}/src/discriminative/hog_cpu.cc)
target_compile_definitions(handtrack_fuzz_parsers PUBLIC VK_NO_PROTOTYPES)  # as handtrack_gpu
target_include_directories(handtrack_fuzz_parsers PUBLIC ${Vulkan_INCLUDE_DIRS})
target_link_libraries(handtrack_fuzz_parsers
  PUBLIC handtrack_common handtrack_yaml handtrack_model handtrack_rig opencv_core
  PRIVATE handtrack_config_embedded handtrack_discriminative_config_embedded opencv_imgproc opencv_objdetect)

# The targets themselves, shared with the replay test of the normal suite (tests/fuzz).
add_library(handtrack_fuzz_targets STATIC targets.cc)
target_link_libraries(handtrack_fuzz_targets PUBLIC handtrack_io handtrack_fuzz_parsers opencv_imgcodecs)

set(HANDTRACK_FUZZ_TARGETS yaml rig hand_model tracker_config discriminative_config detector_model
    poses_csv pos3d frames_csv image)
add_custom_target(fuzzers)
foreach(name ${HANDTRACK_FUZZ_TARGETS})
  add_executable(fuzz_${name} fuzz_main.cc)
  target_compile_definitions(fuzz_${name} PRIVATE HANDTRACK_FUZZ_TARGET="${name}")
  target_link_libraries(fuzz_${name} PRIVATE handtrack_fuzz_targets)
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  add_dependencies(fuzzers fuzz_${name})
endforeach()
