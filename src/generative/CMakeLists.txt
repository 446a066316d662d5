# The generative half (paper Section 4): image SoG, SoG energy and gradient, optimiser.
# One source per line: several stages of this folder are added to independently.
add_library(handtrack_generative STATIC
  hsv_image.cc
  colour_similarity.cc
  colour_table.cc
  image_sog.cc
  image_sog_cpu.cc
  image_sog_vulkan.cc
  sog_energy_cpu.cc
  sog_energy_simd.cc
  sog_energy_per_leaf.cc
  sog_energy_vulkan.cc
  model_projection.cc
  sog_tracker.cc
  tracker_config.cc
)
target_link_libraries(handtrack_generative PUBLIC handtrack_common handtrack_gpu opencv_core
  handtrack_model handtrack_rig handtrack_io
  PRIVATE handtrack_shaders handtrack_yaml handtrack_config_embedded)
# The per-pixel loops are written branch-free; GCC vectorises them only when it may assume that
# float comparisons and divisions do not trap. No result changes (no fast-math reassociation).
set_source_files_properties(hsv_image.cc PROPERTIES COMPILE_OPTIONS -fno-trapping-math)
# The quadtree's CPU reference must round exactly like its shaders: no fused multiply-add.
set_source_files_properties(image_sog_cpu.cc PROPERTIES COMPILE_OPTIONS "-ffp-contract=off;-fno-trapping-math")
# The tracker's CPU similarity performs the shader's float operations in the shader's order, to
# get its bits: no fused multiply-add but the explicit ones, no reassociation (no -ffast-math).
# -fno-math-errno and -fno-trapping-math only let GCC vectorise sqrt, rounding and selects.
set_source_files_properties(sog_energy_simd.cc PROPERTIES COMPILE_OPTIONS
  "-O3;-ffp-contract=off;-fno-math-errno;-fno-trapping-math")
# The per-leaf float path (the hand-model fit's): -ffast-math lets GCC vectorise expf through
# glibc's libmvec and reassociate the per-leaf sums; it is tested against the double reference.
set_source_files_properties(sog_energy_per_leaf.cc PROPERTIES COMPILE_OPTIONS "-O3;-ffast-math")
