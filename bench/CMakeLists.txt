# Google Benchmark targets. Each prints JSON with --benchmark_out=FILE --benchmark_out_format=json;
# scripts/run-bench.sh runs them all and collects the JSON in build/bench-results/.
function(handtrack_add_bench name)
  add_executable(${name} ${ARGN} ${HANDTRACK_SANITIZER_SUPPORT})
  target_link_libraries(${name} PRIVATE benchmark::benchmark)
endfunction()

handtrack_add_bench(hsv_bench hsv_bench.cc)
target_link_libraries(hsv_bench PRIVATE handtrack_generative opencv_imgproc)

handtrack_add_bench(render_bench render_bench.cc)
target_link_libraries(render_bench PRIVATE handtrack_render)

handtrack_add_bench(sog_energy_bench sog_energy_bench.cc)
target_link_libraries(sog_energy_bench PRIVATE handtrack_generative)

handtrack_add_bench(image_sog_bench image_sog_bench.cc)
target_link_libraries(image_sog_bench PRIVATE handtrack_generative handtrack_render opencv_imgproc)

handtrack_add_bench(sog_tracker_bench sog_tracker_bench.cc)
target_link_libraries(sog_tracker_bench PRIVATE handtrack_generative handtrack_render handtrack_model handtrack_rig)

handtrack_add_bench(discriminative_bench discriminative_bench.cc)
target_link_libraries(discriminative_bench PRIVATE handtrack_discriminative handtrack_render handtrack_synth)

handtrack_add_bench(global_retrieval_bench global_retrieval_bench.cc)
target_link_libraries(global_retrieval_bench PRIVATE handtrack_global_retrieval handtrack_render handtrack_synth)

handtrack_add_bench(hog_bench hog_bench.cc)
target_link_libraries(hog_bench PRIVATE handtrack_fingertips handtrack_render handtrack_model handtrack_rig opencv_objdetect)

handtrack_add_bench(capture_bench capture_bench.cc)
target_link_libraries(capture_bench PRIVATE handtrack_capture opencv_imgproc)

handtrack_add_bench(fit_model_bench fit_model_bench.cc)
target_link_libraries(fit_model_bench PRIVATE handtrack_fitting handtrack_render handtrack_synth opencv_imgcodecs)
