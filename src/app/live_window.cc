#include "app/live_window.h"

#include <sys/socket.h>
#include <sys/un.h>
#include <netdb.h>
#include <unistd.h>

#include <cstdlib>
#include <cstring>
#include <opencv2/highgui.hpp>

#include "handtrack/error.h"

namespace handtrack::app {
namespace {

// Connects a stream socket to `addr`; true on success.
bool Connects(int family, const sockaddr* addr, socklen_t length) {
  const int fd = socket(family, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return false;
  const bool ok = connect(fd, addr, length) == 0;
  close(fd);
  return ok;
}

// The X server's local socket, "/tmp/.X11-unix/X<N>", in the filesystem or the abstract namespace.
bool LocalServerListens(const std::string& number) {
  const std::string path = "/tmp/.X11-unix/X" + number;
  for (bool abstract : {true, false}) {
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    const size_t offset = abstract ? 1 : 0;  // abstract names start with a NUL byte
    if (path.size() + offset >= sizeof(addr.sun_path)) return false;
    std::memcpy(addr.sun_path + offset, path.data(), path.size());
    const socklen_t length = static_cast<socklen_t>(offsetof(sockaddr_un, sun_path) + offset + path.size());
    if (Connects(AF_UNIX, reinterpret_cast<const sockaddr*>(&addr), length)) return true;
  }
  return false;
}

// "host:N": TCP port 6000 + N.
bool RemoteServerListens(const std::string& host, const std::string& number) {
  addrinfo hints{};
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* found = nullptr;
  const std::string port = std::to_string(6000 + std::atoi(number.c_str()));
  if (getaddrinfo(host.c_str(), port.c_str(), &hints, &found) != 0) return false;
  bool ok = false;
  for (addrinfo* a = found; a && !ok; a = a->ai_next) ok = Connects(a->ai_family, a->ai_addr, a->ai_addrlen);
  freeaddrinfo(found);
  return ok;
}

}  // namespace

DisplayMode ParseDisplayMode(const std::string& text) {
  if (text == "auto") return DisplayMode::kAuto;
  if (text == "off") return DisplayMode::kOff;
  throw Error("--display: '" + text + "' is not auto or off");
}

bool DisplayReachable(std::string* why_not) {
  const char* display = std::getenv("DISPLAY");
  if (!display || !*display) {
    *why_not = "no display ($DISPLAY is not set)";
    return false;
  }
  // [host]:number[.screen]
  const std::string name(display);
  const size_t colon = name.rfind(':');
  if (colon == std::string::npos || colon + 1 >= name.size()) {
    *why_not = "$DISPLAY '" + name + "' is not [host]:number";
    return false;
  }
  std::string host = name.substr(0, colon);
  const std::string number = name.substr(colon + 1, name.find('.', colon) - colon - 1);
  if (host.rfind("unix", 0) == 0 || host.find('/') != std::string::npos) host.clear();
  const bool ok = host.empty() ? LocalServerListens(number) : RemoteServerListens(host, number);
  if (!ok) *why_not = "the X display '" + name + "' does not accept a connection";
  return ok;
}

std::unique_ptr<LiveWindow> LiveWindow::Open(DisplayMode mode, std::string* why_not) {
  if (mode == DisplayMode::kOff) {
    *why_not = "--display off";
    return nullptr;
  }
  if (!DisplayReachable(why_not)) return nullptr;
  // Should the X server still refuse Qt (authorisation), Qt falls back to drawing off screen
  // instead of aborting the tracker.
  setenv("QT_QPA_PLATFORM", "xcb;offscreen", /*overwrite=*/0);
  try {
    cv::namedWindow(kTitle, cv::WINDOW_AUTOSIZE);
  } catch (const cv::Exception& e) {
    *why_not = std::string("the window did not open: ") + e.what();
    return nullptr;
  }
  return std::unique_ptr<LiveWindow>(new LiveWindow());
}

LiveWindow::~LiveWindow() {
  try {
    cv::destroyWindow(kTitle);
    cv::waitKey(1);
  } catch (const cv::Exception&) {
  }
}

bool LiveWindow::Show(const cv::Mat& image) {
  cv::imshow(kTitle, image);
  const int key = cv::waitKey(1);
  if (key == 'q' || key == 27) return false;
  return cv::getWindowProperty(kTitle, cv::WND_PROP_VISIBLE) > 0;
}

}  // namespace handtrack::app
