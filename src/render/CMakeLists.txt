# The synthetic RGB-D renderer (render/renderer.h): a software z-buffer rasteriser of the hand
# model's skinned mesh, a forearm and a textured static background, and models of RGB and
# time-of-flight sensor effects. It makes the project's test data.
find_package(Threads REQUIRED)
add_library(handtrack_render STATIC
  rasteriser.cc
  renderer.cc
  scene.cc
  sensor_model.cc)
target_link_libraries(handtrack_render
  PUBLIC handtrack_model handtrack_rig opencv_core
  PRIVATE opencv_imgproc Threads::Threads)
