# One static library per stage of the pipeline (docs/design.md, "Where things live").
add_library(handtrack_common INTERFACE)
target_include_directories(handtrack_common INTERFACE
  ${PROJECT_SOURCE_DIR}/include ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(handtrack_common INTERFACE Eigen3::Eigen)

# Shared helpers: YAML via cv::FileStorage with errors that name the file and field.
add_library(handtrack_yaml STATIC common/yaml.cc)
target_link_libraries(handtrack_yaml PUBLIC handtrack_common opencv_core)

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
