// The main of every test program. It fixes the environment the tests rely on before any test runs,
// so that a test binary behaves the same under ctest, run by hand, or under a debugger:
// - HANDTRACK_VULKAN_VALIDATION=1: every Vulkan context, including those of the handtrack binary
//   that the CLI tests start, loads VK_LAYER_KHRONOS_validation;
// - LP_NUM_THREADS=2: lavapipe's thread count pinned (../shared/notes/lavapipe.md).
#include <gtest/gtest.h>

#include <cstdlib>

int main(int argc, char** argv) {
  setenv("HANDTRACK_VULKAN_VALIDATION", "1", /*overwrite=*/1);
  setenv("LP_NUM_THREADS", "2", /*overwrite=*/0);
  ::testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}
