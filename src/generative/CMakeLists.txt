# The generative half (paper Section 4): image SoG, SoG energy and gradient, optimiser.
add_library(handtrack_generative STATIC hsv_image.cc)
target_link_libraries(handtrack_generative PUBLIC handtrack_common handtrack_gpu opencv_core
  PRIVATE handtrack_shaders)
# The per-pixel loops are written branch-free; GCC vectorises them only when it may assume that
# float comparisons and divisions do not trap. No result changes (no fast-math reassociation).
set_source_files_properties(hsv_image.cc PROPERTIES COMPILE_OPTIONS -fno-trapping-math)
