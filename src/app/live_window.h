#pragma once

// The overlay window of `track --live`: the newest frame set's views with the tracked model drawn
// on them, when a display exists; headless otherwise.
#include <memory>
#include <string>

#include <opencv2/core.hpp>

namespace handtrack::app {

// How `track --live` decides on a window (--display).
enum class DisplayMode {
  kAuto,  // a window when the X display in $DISPLAY accepts a connection, else headless
  kOff,   // headless
};
// "auto" | "off"; Error otherwise.
DisplayMode ParseDisplayMode(const std::string& text);

// Whether the X server that $DISPLAY names accepts a connection (":N", "unix:N" or "host:N").
// OpenCV's GUI backend (Qt here) aborts the process when it cannot open its display, so the
// window is opened only after this check.
bool DisplayReachable(std::string* why_not);

class LiveWindow {
 public:
  // A window, or nullptr with `why_not` saying why the run is headless.
  static std::unique_ptr<LiveWindow> Open(DisplayMode mode, std::string* why_not);
  ~LiveWindow();
  LiveWindow(const LiveWindow&) = delete;
  LiveWindow& operator=(const LiveWindow&) = delete;

  // Shows `image` and handles the window's events; false once the user pressed q or Esc or
  // closed the window.
  bool Show(const cv::Mat& image);

  static constexpr const char* kTitle = "handtrack live";

 private:
  LiveWindow() = default;
};

}  // namespace handtrack::app
