#pragma once

#include <cstdlib>
#include <filesystem>
#include <string>

namespace handtrack::testing {

// The real reference data beside the checkout (../shared/data), or $HANDTRACK_DATA. Empty when
// neither exists: tests that need it skip with HANDTRACK_SKIP_WITHOUT_DATA.
inline std::string SharedDataDir() {
  const char* env = std::getenv("HANDTRACK_DATA");
  const std::string dir = env != nullptr ? env : HANDTRACK_TEST_DATA_DEFAULT;
  return std::filesystem::is_directory(dir) ? dir : std::string();
}

}  // namespace handtrack::testing

#define HANDTRACK_SKIP_WITHOUT_DATA(dir_var)                                                   \
  const std::string dir_var = ::handtrack::testing::SharedDataDir();                           \
  if (dir_var.empty()) {                                                                       \
    GTEST_SKIP() << "real reference data not found (../shared/data beside the checkout, or "   \
                    "$HANDTRACK_DATA): skipped";                                               \
  }
