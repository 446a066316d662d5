# handtrack_add_test(NAME <exe> SOURCES ... LIBS ... [LOCK <resource>] [SERIAL])
# One GoogleTest executable per stage; every TEST becomes its own CTest entry. The tests find the
# real reference data in ../shared/data beside the checkout (HANDTRACK_DATA overrides it) and run the
# Vulkan path under VK_LAYER_KHRONOS_validation (tests/test_main.cc, tests/gpu/vulkan_test_env.h).
set(HANDTRACK_TEST_DATA "${PROJECT_SOURCE_DIR}/../shared/data")
function(handtrack_add_test)
  cmake_parse_arguments(ARG "SERIAL" "NAME;LOCK" "SOURCES;LIBS" ${ARGN})
  add_executable(${ARG_NAME} ${ARG_SOURCES} ${PROJECT_SOURCE_DIR}/tests/test_main.cc
    ${HANDTRACK_SANITIZER_SUPPORT})
  target_link_libraries(${ARG_NAME} PRIVATE ${ARG_LIBS} GTest::gtest)
  target_include_directories(${ARG_NAME} PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_compile_definitions(${ARG_NAME} PRIVATE
    HANDTRACK_TEST_DATA_DEFAULT="${HANDTRACK_TEST_DATA}"
    HANDTRACK_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  set(lock)
  if(ARG_LOCK)
    # Tests that need one shared thing (e.g. the GigE Vision fake on 127.0.0.1) never overlap.
    set(lock RESOURCE_LOCK ${ARG_LOCK})
  endif()
  if(ARG_SERIAL)
    # Timing-sensitive tests (live cameras: frame periods, packet deadlines) run with nothing
    # beside them: under a loaded CPU the fakes' threads fall out of step.
    list(APPEND lock RUN_SERIAL TRUE)
  endif()
  # The test environment is set by tests/test_main.cc, not here: gtest_discover_tests cannot pass
  # a multi-variable ENVIRONMENT through (it splits the list).
  gtest_discover_tests(${ARG_NAME} DISCOVERY_TIMEOUT 60 PROPERTIES ${lock})
endfunction()

# The documentation: every relative link in README.md and docs/ resolves, the README stays within
# 150 lines, and the commands it shows exist with the flags they use (scripts/check-docs.sh).
add_test(NAME DocsLinks COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/check-docs.sh)
set_tests_properties(DocsLinks PROPERTIES ENVIRONMENT "HANDTRACK_BINARY=$<TARGET_FILE:handtrack>")

add_subdirectory(model)
add_subdirectory(rig)
add_subdirectory(gpu)
add_subdirectory(generative)
add_subdirectory(discriminative)
add_subdirectory(fusion)
add_subdirectory(io)
add_subdirectory(render)
add_subdirectory(synth)
add_subdirectory(eval)
add_subdirectory(fitting)
add_subdirectory(app)
add_subdirectory(fuzz)
