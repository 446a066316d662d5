# Scoring poses against ground truth (fingertip / palm centre errors, the paper's Fig. 6) and the
# report files of `handtrack eval`.
add_library(handtrack_eval STATIC evaluation.cc report_io.cc)
target_link_libraries(handtrack_eval
  PUBLIC handtrack_common handtrack_io nlohmann_json::nlohmann_json
  PRIVATE handtrack_yaml opencv_core opencv_imgproc opencv_imgcodecs)
