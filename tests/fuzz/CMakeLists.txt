# The fuzz seeds and regression inputs (fuzz/), replayed through the fuzz targets' own code, and
# one test per parser fix the fuzzers led to.
handtrack_add_test(NAME fuzz_corpus_test
  SOURCES corpus_replay_test.cc parser_hardening_test.cc ${PROJECT_SOURCE_DIR}/fuzz/targets.cc
  LIBS handtrack_io handtrack_generative handtrack_discriminative opencv_imgcodecs)
target_include_directories(fuzz_corpus_test PRIVATE ${PROJECT_SOURCE_DIR})
