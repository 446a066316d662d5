# The discriminative half (paper Section 5): hand segmentation and palm frame, HOG + SVM
# fingertips, per-finger databases, hypothesis testing. Two libraries, one per line of work:
# handtrack_fingertips (HOG features, SVM, detector) and handtrack_discriminative (palm frame,
# finger databases, retrieval; links the fingertips).

# HOG + linear SVM fingertip detector (Section 5.3): CPU reference and Vulkan shaders.
add_library(handtrack_fingertips STATIC
  hog_cpu.cc
  hog_vulkan.cc
  candidate_ranker.cc
  fingertip_detector.cc
  detector_model_io.cc
  detector_default.cc
)
target_link_libraries(handtrack_fingertips
  PUBLIC handtrack_common handtrack_gpu handtrack_rig opencv_core
  PRIVATE handtrack_shaders handtrack_yaml handtrack_config_embedded opencv_imgproc opencv_objdetect)
# Per-pixel loops with float comparisons and square roots vectorise only when GCC may assume that
# no floating-point exception is observed and that sqrt sets no errno. Neither changes a value:
# this code never reads errno after a math function, nor the floating-point environment.
target_compile_options(handtrack_fingertips PRIVATE -fno-math-errno -fno-trapping-math)
# Training and evaluation of the detector on synthetic depth (renderer + motions + kinematics).
add_library(handtrack_fingertip_training STATIC
  detector_training.cc
)
target_link_libraries(handtrack_fingertip_training
  PUBLIC handtrack_fingertips handtrack_model handtrack_rig
  PRIVATE handtrack_render handtrack_synth opencv_imgproc)

# Palm frame, finger databases, hypothesise-and-test retrieval (Sections 5.1, 5.2, 5.4).
find_library(HANDTRACK_LZ4_LIBRARY lz4 REQUIRED)  # FLANN's C++ headers call LZ4 (serialisation)
add_library(handtrack_discriminative STATIC
  binary_morphology.cc
  discriminative_config.cc
  discriminative_estimator.cc
  finger_database.cc
  hand_segmentation.cc
  palm_frame.cc
  pose_retrieval.cc
)
target_link_libraries(handtrack_discriminative
  PUBLIC handtrack_fingertips handtrack_model handtrack_rig opencv_core
  PRIVATE handtrack_yaml handtrack_discriminative_config_embedded opencv_imgproc opencv_video
          ${HANDTRACK_LZ4_LIBRARY})
target_compile_options(handtrack_discriminative PRIVATE -fno-math-errno -fno-trapping-math)  # as above

# Global pose retrieval on normalised depth images: the paper's "sog+gpimage" comparison baseline.
find_package(Threads REQUIRED)  # the database renders entries in parallel
add_library(handtrack_global_retrieval STATIC
  global_pose_retrieval.cc
)
target_link_libraries(handtrack_global_retrieval
  PUBLIC handtrack_discriminative handtrack_model handtrack_rig opencv_core
  PRIVATE handtrack_render handtrack_synth opencv_imgproc Threads::Threads)
