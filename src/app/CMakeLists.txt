# The handtrack command line (docs/design.md, "Command line").
# One source per line: commands are added independently.
add_library(handtrack_app STATIC
  overlay.cc
  demo_command.cc
  devices_command.cc
  model_command.cc
  eval_command.cc
  synth_command.cc
  view_command.cc
  track_command.cc
  report_command.cc
  cameras_command.cc
  record_command.cc
  serve_fake_command.cc
  live_track.cc
  live_window.cc
  method_tracker.cc
  train_detector_command.cc
  detect_command.cc
  detections_overlay.cc
  fit_model_command.cc
)
target_link_libraries(handtrack_app PUBLIC
  handtrack_model
  handtrack_rig
  handtrack_generative
  handtrack_io
  handtrack_capture
  handtrack_eval
  handtrack_render
  handtrack_synth
  handtrack_fingertip_training
  handtrack_discriminative
  handtrack_fusion
  handtrack_fitting
  handtrack_yaml
  CLI11::CLI11
  opencv_imgproc
  opencv_imgcodecs
  opencv_videoio
  opencv_highgui
  nlohmann_json::nlohmann_json
)

add_executable(handtrack main.cc ${HANDTRACK_SANITIZER_SUPPORT})
target_link_libraries(handtrack PRIVATE handtrack_app)
