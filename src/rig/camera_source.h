#pragma once

#include <string>

namespace handtrack {

// Whether a GigE Vision stream asks the camera to resend lost packets.
enum class PacketResend {
  kAuto,    // when the camera says it can (its GVCP capability register's PACKETRESEND bit)
  kAlways,
  kNever,
};

// How `Camera::source` names the live camera.
enum class SourceLookup {
  kDeviceId,  // an Aravis device id ("Basler-21234567"); found by enumerating the interfaces
  kSerial,    // the camera's serial number; found by enumerating the interfaces
  kAddress,   // a GigE Vision IP address: opened directly, nothing is broadcast
};

// When the camera takes an image.
enum class TriggerMode {
  kFreeRun,   // at `frame_rate`, on the camera's own clock
  kSoftware,  // on TriggerSoftware, sent by the host for every frame set
  kLine,      // on a hardware line (`trigger_line`): cameras wired to one pulse expose together
};

// The capture settings of one live camera: the optional `source:` block of a rig camera
// (rig.h). Every field has a default, so `source: "192.168.1.20"` alone (a device id or address)
// and rig files without any source keep working.
struct CameraSource {
  SourceLookup lookup = SourceLookup::kDeviceId;
  // GenICam PixelFormat name the camera must deliver. Empty: RGB8 for rgb cameras, Mono16 for
  // depth cameras. Supported: RGB8, BGR8, Mono8 (rgb cameras); Mono16, Coord3D_C16 (depth).
  std::string pixel_format;
  // Region of interest on the sensor: its origin; its size is the camera's image_width x
  // image_height (the calibration is for that image).
  int offset_x = 0;
  int offset_y = 0;
  double frame_rate = 0.0;  // Hz; 0: keep the camera's setting
  TriggerMode trigger = TriggerMode::kFreeRun;
  std::string trigger_line = "Line1";  // the TriggerSource for TriggerMode::kLine
  // GigE Vision packet size in bytes; 0: negotiate (Aravis's auto packet size). Aravis's fake
  // stays at 1400 when negotiating (../shared/notes/aravis.md): set it explicitly there.
  int packet_size = 0;
  // GigE Vision receive socket buffer in bytes; 0: the system default. Without CAP_NET_RAW the
  // default (~212 KB) loses most 320x240 RGB8 frames; 4 MiB loses none on loopback.
  int socket_buffer_bytes = 4 * 1024 * 1024;
  // Ask the camera to resend lost packets (GigE Vision). A resent packet turns an image that
  // would have been lost into a late one (by a round trip); a camera that advertises resend but
  // does not answer makes every failed image wait for Aravis's frame timeout instead.
  PacketResend packet_resend = PacketResend::kAuto;
  // Depth cameras: the GenICam float feature holding millimetres per depth unit (e.g.
  // Scan3dCoordinateScale with Scan3dDistanceUnit = Millimeter). Empty: the rig's depth_unit_mm.
  std::string depth_scale_feature;
  // A camera that sends no frame for this long is reported as lost (seconds, > 0).
  double frame_timeout_s = 2.0;

  bool operator==(const CameraSource&) const = default;
};

}  // namespace handtrack
