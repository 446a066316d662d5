# Input and output: cameras through Aravis, datasets, annotations, pose writers.
add_library(handtrack_io STATIC camera_probe.cc pos3d.cc)
target_link_libraries(handtrack_io PUBLIC handtrack_common handtrack_yaml PRIVATE PkgConfig::ARAVIS)
