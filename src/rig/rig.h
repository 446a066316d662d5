#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "rig/camera.h"

namespace handtrack {

// The calibrated cameras of one capture set-up: several RGB cameras and (usually) one depth
// camera, whose frame is the world frame of a dataset (as in Dexter 1).
struct Rig {
  std::vector<Camera> cameras;
  std::string source;  // file it was read from, for messages

  int DepthCameraIndex() const;                // -1 when the rig has no depth camera
  std::vector<int> RgbCameraIndices() const;
  int Find(std::string_view name) const;       // -1 when absent
};

// Reads and validates a rig YAML (cv::FileStorage layout; see config/rig_default.yaml):
//   cameras: a sequence of maps with name, kind (rgb | depth), image_width, image_height,
//   camera_matrix and distortion_coefficients (as OpenCV's calibration writes them), rotation (3x3,
//   world -> camera), translation (3x1, mm), depth_unit_mm (depth cameras; default 1), and an
//   optional `source`: a string (device id or address) or a map with exactly one of device_id,
//   serial, address and the capture settings of rig/camera_source.h (pixel_format, region
//   [x, y, width, height], frame_rate, trigger free_run | software | line:NAME, packet_size,
//   socket_buffer bytes | auto, packet_resend auto | never | always, depth_scale_feature,
//   frame_timeout_s).
// Throws handtrack::Error naming the file, the camera and the field: a missing file, a truncated
// YAML, a singular K, a non-orthonormal or improper R, a zero or negative image size, duplicate
// camera names, more than one depth camera, NaN anywhere.
Rig LoadRig(const std::string& path);
Rig ParseRig(std::string_view yaml, const std::string& source);

// The default rig (config/rig_default.yaml, embedded at build time): five 320x240 RGB cameras on a
// hemisphere facing the hand workspace and one 320x240 depth camera at the world origin looking
// along +z; the hand 300-450 mm away.
Rig DefaultRig();

// Writes the rig so that LoadRig reads it back equal (temporary file + rename).
void SaveRig(const Rig& rig, const std::string& path);

// Checks one camera; throws handtrack::Error naming `source` and the camera. Used by LoadRig and
// by code that builds rigs in memory.
void ValidateCamera(const Camera& camera, const std::string& source);

}  // namespace handtrack
