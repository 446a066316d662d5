#pragma once

#include <cstddef>
#include <stdexcept>
#include <string>
#include <string_view>

namespace handtrack {

// An error caused by what the user gave us: a file, a flag, a device, a camera. what() is a single
// line that names the file (and field) or device, so that the command line can print it as is and
// exit non-zero. Programming errors are not reported through this type.
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
};

// Text from a file as an Error message may quote it: control characters (a '\r' inside a CSV
// cell, a NUL, an escape sequence) written as \xNN so that the message stays one line and prints
// as it is, and at most `max_chars` characters of it, then "...".
inline std::string Excerpt(std::string_view text, std::size_t max_chars = 60) {
  static constexpr char kHex[] = "0123456789abcdef";
  std::string out;
  for (std::size_t i = 0; i < text.size(); ++i) {
    if (i == max_chars) return out + "...";
    const unsigned char c = static_cast<unsigned char>(text[i]);
    if (c < 0x20 || c == 0x7f) {
      out += "\\x";
      out += kHex[c >> 4];
      out += kHex[c & 15];
    } else {
      out += static_cast<char>(c);
    }
  }
  return out;
}

}  // namespace handtrack
