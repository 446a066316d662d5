#pragma once

#include <stdexcept>
#include <string>

namespace handtrack {

// An error caused by what the user gave us: a file, a flag, a device, a camera. what() is a single
// line that names the file (and field) or device, so that the command line can print it as is and
// exit non-zero. Programming errors are not reported through this type.
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
};

}  // namespace handtrack
