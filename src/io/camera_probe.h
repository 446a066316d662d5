#pragma once

#include <string>
#include <vector>

namespace handtrack {

// A camera as Aravis describes it, for `handtrack devices` and `handtrack cameras`.
struct CameraInfo {
  std::string id;        // Aravis device id, e.g. "Aravis-Fake-GV01" or "Basler-21234567"
  std::string protocol;  // "GigEVision", "USB3Vision", "Fake"
  std::string address;   // IP address for GigE Vision cameras, else empty
  std::string vendor;
  std::string model;
  std::string serial;
};

// Which Aravis interfaces to enumerate. GigE Vision discovery broadcasts on every network
// interface, so it runs only when asked (`--discover`); USB3 Vision enumeration stays on the
// local bus and is always done.
struct CameraListOptions {
  bool gige_discovery = false;  // broadcast GigE Vision discovery on all interfaces
  bool fake = false;            // Aravis's in-process fake interface (tests, demos)
};

// Lists the cameras of the enabled interfaces. Never throws for an empty list.
std::vector<CameraInfo> ListCameras(const CameraListOptions& options);

// Opens the camera at `address` (a GigE Vision IP address, or any Aravis device id) without
// broadcasting, reads its identity and closes it again. Throws handtrack::Error naming the
// address when no camera answers.
CameraInfo ProbeCamera(const std::string& address);

}  // namespace handtrack
