cmake_minimum_required(VERSION 3.25)
project(handtrack VERSION 0.1.0 LANGUAGES CXX)

# Sridhar, Oulasvirta, Theobalt, "Interactive Markerless Articulated Hand Motion Tracking Using
# RGB and Depth Data", ICCV 2013. See docs/design.md for the data flow and the contracts.

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(HANDTRACK_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(HANDTRACK_BUILD_TESTS "Build the GoogleTest suite" ON)
option(HANDTRACK_BUILD_BENCH "Build the Google Benchmark targets" ON)
option(HANDTRACK_FUZZ "Build the libFuzzer targets of fuzz/ (clang; docs/fuzzing.md)" OFF)

add_compile_options(-Wall -Wextra)
if(HANDTRACK_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
  # Every executable gets src/common/sanitizer_support.cc: it keeps the Vulkan driver libraries
  # loaded so that their process-lifetime allocations can be told from handtrack's own leaks.
  set(HANDTRACK_SANITIZER_SUPPORT ${CMAKE_CURRENT_SOURCE_DIR}/src/common/sanitizer_support.cc)
endif()

if(HANDTRACK_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "HANDTRACK_FUZZ needs clang (libFuzzer): configure with CXX=clang++")
  endif()
  # Everything is instrumented for coverage and checked by ASan and UBSan; only the fuzz
  # executables link libFuzzer's main (fuzz/CMakeLists.txt).
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=address,undefined)
endif()

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs videoio)
find_package(Vulkan REQUIRED COMPONENTS glslangValidator)
find_package(CLI11 CONFIG REQUIRED)
find_package(nlohmann_json CONFIG REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(ARAVIS REQUIRED IMPORTED_TARGET aravis-0.8)

include(EmbedFiles)

add_subdirectory(shaders)
add_subdirectory(config)
add_subdirectory(src)

if(HANDTRACK_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  add_subdirectory(tests)
endif()

if(HANDTRACK_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()

if(HANDTRACK_FUZZ)
  add_subdirectory(fuzz)
endif()
