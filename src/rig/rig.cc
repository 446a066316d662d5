#include "rig/rig.h"

#include <Eigen/LU>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <opencv2/core.hpp>
#include <set>

#include "common/yaml.h"
#include "handtrack/embedded/rig_default_yaml.h"
#include "handtrack/error.h"

namespace handtrack {
namespace {

// R must be a rotation to this tolerance: ||R^T R - I||_max. Calibration tools write R with
// ~15 digits, so anything worse than 1e-6 is a typo or a matrix that is not a rotation.
constexpr double kOrthonormalTolerance = 1e-6;

// A number for a message: "%g" keeps it short ("300", "0.002", "1e-12").
std::string Number(double v) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%g", v);
  return buffer;
}

const char* KindName(CameraKind kind) { return kind == CameraKind::kDepth ? "depth" : "rgb"; }

CameraKind ParseKind(const std::string& text, const std::string& where) {
  if (text == "rgb") return CameraKind::kRgb;
  if (text == "depth") return CameraKind::kDepth;
  throw Error(where + ": field 'kind' must be 'rgb' or 'depth', got '" + text + "'");
}

// "<source>: cameras[2] 'rgb2'" - the prefix of every message about one camera of a rig.
std::string CameraWhere(const std::string& source, size_t index, const std::string& name) {
  return source + ": cameras[" + std::to_string(index) + "] '" + name + "'";
}

// The intrinsic matrix must be OpenCV's upper-triangular form [fx s cx; 0 fy cy; 0 0 1] with
// positive focal lengths; anything else cannot be inverted (Unproject) or is not a calibration.
void ValidateIntrinsics(const Eigen::Matrix3d& K, const std::string& where) {
  const std::string field = where + ": field 'camera_matrix'";
  if (!K.allFinite()) throw Error(field + " has a non-finite entry");
  if (K(1, 0) != 0.0 || K(2, 0) != 0.0 || K(2, 1) != 0.0 || K(2, 2) != 1.0) {
    throw Error(field + " must have the form [fx s cx; 0 fy cy; 0 0 1]");
  }
  if (!(K(0, 0) > 0.0) || !(K(1, 1) > 0.0)) {
    throw Error(field + " is singular: fx = " + Number(K(0, 0)) + " and fy = " + Number(K(1, 1)) +
                " must be positive");
  }
  if (std::abs(K.determinant()) < 1e-9) throw Error(field + " is singular (det K ~ 0)");
}

// R maps world to camera, so it must be a proper rotation: orthonormal and det(R) = +1 (a
// reflection would mirror the image and flip every Jacobian's handedness).
void ValidateRotation(const Eigen::Matrix3d& R, const std::string& where) {
  const std::string field = where + ": field 'rotation'";
  if (!R.allFinite()) throw Error(field + " has a non-finite entry");
  const double off = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (off > kOrthonormalTolerance) {
    throw Error(field + " is not orthonormal (max |R^T R - I| = " + Number(off) + ")");
  }
  if (R.determinant() < 0.0) throw Error(field + " is a reflection (det R = -1), not a rotation");
}

// ValidateCamera with the message prefix already chosen (file, index and name).
void ValidateCameraAt(const Camera& c, const std::string& where) {
  if (c.name.empty()) throw Error(where + ": field 'name' is empty");
  if (c.width <= 0) throw Error(where + ": field 'image_width' must be positive");
  if (c.height <= 0) throw Error(where + ": field 'image_height' must be positive");
  ValidateIntrinsics(c.K, where);
  if (!c.distortion.allFinite()) {
    throw Error(where + ": field 'distortion_coefficients' has a non-finite entry");
  }
  ValidateRotation(c.R, where);
  if (!c.t.allFinite()) throw Error(where + ": field 'translation' has a non-finite entry");
  if (!std::isfinite(c.depth_unit_mm) || c.depth_unit_mm <= 0.0) {
    throw Error(where + ": field 'depth_unit_mm' must be a positive number");
  }
}

// Checks that hold between cameras: at least one camera, unique names (they name the image
// folders rgb/<camera>/ of a dataset), at most one depth camera (its frame is the world frame).
void ValidateRigAt(const Rig& rig, const std::string& source) {
  if (rig.cameras.empty()) throw Error(source + ": field 'cameras' is empty");
  std::set<std::string> names;
  int depth_cameras = 0;
  for (size_t i = 0; i < rig.cameras.size(); ++i) {
    const Camera& c = rig.cameras[i];
    const std::string where = CameraWhere(source, i, c.name);
    ValidateCameraAt(c, where);
    if (!names.insert(c.name).second) {
      throw Error(where + ": field 'name' is used by two cameras");
    }
    if (c.kind == CameraKind::kDepth && ++depth_cameras > 1) {
      throw Error(where + ": field 'kind': a second depth camera (a rig has at most one: its "
                          "frame is the world frame)");
    }
  }
}

// OpenCV's calibration writes 5 coefficients (k1 k2 p1 p2 k3); older tools write 4 (k3 = 0). The
// rational (8) and thin-prism (12, 14) models are not supported: refuse them rather than drop
// terms.
Eigen::Matrix<double, 5, 1> ReadDistortion(const cv::FileNode& map, const std::string& where) {
  const char* key = "distortion_coefficients";
  const cv::FileNode node = map[key];
  int64_t count = 5;  // a malformed or missing field is left to ReadMatrix to report
  if (node.isSeq()) {
    count = static_cast<int64_t>(node.size());
  } else if (node.isMap() && node["rows"].isInt() && node["cols"].isInt()) {
    count = static_cast<int64_t>(static_cast<int>(node["rows"])) * static_cast<int>(node["cols"]);
  }
  if (count != 4 && count != 5) {
    throw Error(where + ": field '" + key +
                "' must have 5 (k1 k2 p1 p2 k3) or 4 coefficients, got " + std::to_string(count));
  }
  Eigen::Matrix<double, 5, 1> d = Eigen::Matrix<double, 5, 1>::Zero();
  d.head(count) = yaml::ReadMatrix(map, key, static_cast<int>(count), 1, where);
  return d;
}

const char* LookupKey(SourceLookup lookup) {
  switch (lookup) {
    case SourceLookup::kSerial: return "serial";
    case SourceLookup::kAddress: return "address";
    case SourceLookup::kDeviceId: break;
  }
  return "device_id";
}

// "free_run", "software" or "line:<TriggerSource>".
void ParseTrigger(const std::string& text, const std::string& where, CameraSource* s) {
  if (text == "free_run") {
    s->trigger = TriggerMode::kFreeRun;
  } else if (text == "software") {
    s->trigger = TriggerMode::kSoftware;
  } else if (text.rfind("line:", 0) == 0 && text.size() > 5) {
    s->trigger = TriggerMode::kLine;
    s->trigger_line = text.substr(5);
  } else {
    throw Error(where + ": field 'trigger' must be free_run, software or line:<name>, got '" + text + "'");
  }
}

std::string TriggerText(const CameraSource& s) {
  if (s.trigger == TriggerMode::kSoftware) return "software";
  if (s.trigger == TriggerMode::kLine) return "line:" + s.trigger_line;
  return "free_run";
}

// An integer field of the source block that must be >= `min`.
int ReadIntAtLeast(const cv::FileNode& map, const char* key, int fallback, int min, const std::string& where) {
  if (map[key].isNone()) return fallback;
  const int v = yaml::ReadInt(map, key, where);
  if (v < min) throw Error(where + ": field '" + key + "' must be >= " + std::to_string(min));
  return v;
}

// The camera's optional `source`: a string (a device id or address, the other settings
// default) or a map with exactly one of device_id, serial, address and the capture settings of
// CameraSource (camera_source.h).
void ReadSource(const cv::FileNode& camera, const std::string& camera_where, Camera* c) {
  const cv::FileNode node = camera["source"];
  if (node.isNone()) return;
  if (node.isString()) {
    c->source = yaml::ReadString(camera, "source", camera_where);
    return;
  }
  const std::string where = camera_where + ": source";
  if (!node.isMap()) throw Error(camera_where + ": field 'source' must be a string or a map");
  CameraSource& s = c->source_options;
  int lookups = 0;
  for (SourceLookup lookup : {SourceLookup::kDeviceId, SourceLookup::kSerial, SourceLookup::kAddress}) {
    const char* key = LookupKey(lookup);
    if (node[key].isNone()) continue;
    c->source = yaml::ReadString(node, key, where);
    if (c->source.empty()) throw Error(where + ": field '" + key + "' is empty");
    s.lookup = lookup;
    ++lookups;
  }
  if (lookups != 1) {
    throw Error(where + ": needs exactly one of 'device_id', 'serial', 'address' (got " +
                std::to_string(lookups) + ")");
  }
  s.pixel_format = yaml::ReadStringOr(node, "pixel_format", "", where);
  const cv::FileNode region = node["region"];
  if (!region.isNone()) {
    const Eigen::MatrixXd r = yaml::ReadMatrix(node, "region", 4, 1, where);
    if (r(0) < 0 || r(1) < 0 || r(0) != std::floor(r(0)) || r(1) != std::floor(r(1))) {
      throw Error(where + ": field 'region' must start at a non-negative whole pixel");
    }
    if (r(2) != c->width || r(3) != c->height) {
      throw Error(where + ": field 'region' is " + Number(r(2)) + "x" + Number(r(3)) +
                  " but the camera's image_width x image_height is " + std::to_string(c->width) +
                  "x" + std::to_string(c->height) + " (the calibration is for that image)");
    }
    s.offset_x = static_cast<int>(r(0));
    s.offset_y = static_cast<int>(r(1));
  }
  s.frame_rate = yaml::ReadDoubleOr(node, "frame_rate", 0.0, where);
  if (!(s.frame_rate >= 0.0)) throw Error(where + ": field 'frame_rate' must be >= 0 (0: the camera's own)");
  ParseTrigger(yaml::ReadStringOr(node, "trigger", "free_run", where), where, &s);
  s.packet_size = ReadIntAtLeast(node, "packet_size", 0, 0, where);
  if (s.packet_size != 0 && s.packet_size < 576) {
    throw Error(where + ": field 'packet_size' must be 0 (negotiate) or at least 576 bytes");
  }
  if (node["socket_buffer"].isString()) {
    const std::string text = yaml::ReadString(node, "socket_buffer", where);
    if (text != "auto") throw Error(where + ": field 'socket_buffer' must be 'auto' or a size in bytes");
    s.socket_buffer_bytes = 0;
  } else {
    s.socket_buffer_bytes = ReadIntAtLeast(node, "socket_buffer", s.socket_buffer_bytes, 1, where);
  }
  const std::string resend = yaml::ReadStringOr(node, "packet_resend", "auto", where);
  if (resend != "never" && resend != "always" && resend != "auto") {
    throw Error(where + ": field 'packet_resend' must be 'auto', 'never' or 'always', got '" + resend + "'");
  }
  s.packet_resend = resend == "always" ? PacketResend::kAlways
                    : resend == "never" ? PacketResend::kNever
                                        : PacketResend::kAuto;
  s.depth_scale_feature = yaml::ReadStringOr(node, "depth_scale_feature", "", where);
  s.frame_timeout_s = yaml::ReadDoubleOr(node, "frame_timeout_s", s.frame_timeout_s, where);
  if (!(s.frame_timeout_s > 0.0)) throw Error(where + ": field 'frame_timeout_s' must be positive");
  yaml::CheckKeys(node,
                  {"device_id", "serial", "address", "pixel_format", "region", "frame_rate", "trigger",
                   "packet_size", "socket_buffer", "packet_resend", "depth_scale_feature", "frame_timeout_s"},
                  where);
}

// The source as ReadSource reads it back: the short string form when only the device is set.
void WriteSource(cv::FileStorage& fs, const Camera& c) {
  const CameraSource& s = c.source_options;
  if (s == CameraSource()) {
    if (!c.source.empty()) fs << "source" << c.source;
    return;
  }
  fs << "source" << "{";
  fs << LookupKey(s.lookup) << c.source;
  if (!s.pixel_format.empty()) fs << "pixel_format" << s.pixel_format;
  fs << "region" << "[" << s.offset_x << s.offset_y << c.width << c.height << "]";
  fs << "frame_rate" << s.frame_rate;
  fs << "trigger" << TriggerText(s);
  fs << "packet_size" << s.packet_size;
  if (s.socket_buffer_bytes == 0) {
    fs << "socket_buffer" << "auto";
  } else {
    fs << "socket_buffer" << s.socket_buffer_bytes;
  }
  fs << "packet_resend"
     << (s.packet_resend == PacketResend::kAlways ? "always" : s.packet_resend == PacketResend::kNever ? "never" : "auto");
  if (!s.depth_scale_feature.empty()) fs << "depth_scale_feature" << s.depth_scale_feature;
  fs << "frame_timeout_s" << s.frame_timeout_s;
  fs << "}";
}

// One entry of the `cameras` sequence. `index_where` is "<source>: cameras[i]"; once the name is
// read, messages name the camera too.
Camera ReadCamera(const cv::FileNode& node, const std::string& index_where) {
  Camera c;
  c.name = yaml::ReadString(node, "name", index_where);
  const std::string where = index_where + " '" + c.name + "'";
  c.kind = ParseKind(yaml::ReadString(node, "kind", where), where);
  c.width = yaml::ReadInt(node, "image_width", where);
  c.height = yaml::ReadInt(node, "image_height", where);
  c.K = yaml::ReadMatrix(node, "camera_matrix", 3, 3, where);
  c.distortion = ReadDistortion(node, where);
  c.R = yaml::ReadMatrix(node, "rotation", 3, 3, where);
  c.t = yaml::ReadVector3(node, "translation", where);
  c.depth_unit_mm = yaml::ReadDoubleOr(node, "depth_unit_mm", 1.0, where);
  ReadSource(node, where, &c);
  yaml::CheckKeys(node,
                  {"name", "kind", "source", "image_width", "image_height", "depth_unit_mm", "camera_matrix",
                   "distortion_coefficients", "rotation", "translation"},
                  where);
  return c;  // validated with the whole rig, by ValidateRigAt
}

cv::Mat ToMat(const Eigen::MatrixXd& m) {
  cv::Mat out(static_cast<int>(m.rows()), static_cast<int>(m.cols()), CV_64F);
  for (int r = 0; r < out.rows; ++r)
    for (int c = 0; c < out.cols; ++c) out.at<double>(r, c) = m(r, c);
  return out;
}

// One camera as a map, with the intrinsics under the keys OpenCV's calibration sample uses
// (camera_matrix, distortion_coefficients as !!opencv-matrix, image_width, image_height).
void WriteCamera(cv::FileStorage& fs, const Camera& c) {
  fs << "{";
  fs << "name" << c.name;
  fs << "kind" << KindName(c.kind);
  WriteSource(fs, c);
  fs << "image_width" << c.width << "image_height" << c.height;
  if (c.kind == CameraKind::kDepth || c.depth_unit_mm != 1.0) {
    fs << "depth_unit_mm" << c.depth_unit_mm;
  }
  fs << "camera_matrix" << ToMat(c.K);
  fs << "distortion_coefficients" << ToMat(c.distortion);
  fs << "rotation" << ToMat(c.R);
  fs << "translation" << ToMat(c.t);
  fs << "}";
}

}  // namespace

int Rig::DepthCameraIndex() const {
  for (size_t i = 0; i < cameras.size(); ++i) {
    if (cameras[i].kind == CameraKind::kDepth) return static_cast<int>(i);
  }
  return -1;
}

std::vector<int> Rig::RgbCameraIndices() const {
  std::vector<int> out;
  for (size_t i = 0; i < cameras.size(); ++i) {
    if (cameras[i].kind == CameraKind::kRgb) out.push_back(static_cast<int>(i));
  }
  return out;
}

int Rig::Find(std::string_view name) const {
  for (size_t i = 0; i < cameras.size(); ++i) {
    if (cameras[i].name == name) return static_cast<int>(i);
  }
  return -1;
}

void ValidateCamera(const Camera& camera, const std::string& source) {
  ValidateCameraAt(camera, source + ": camera '" + camera.name + "'");
}

// The layout is documented in rig.h and config/rig_default.yaml.
Rig ParseRig(std::string_view text, const std::string& source) {
  cv::FileStorage fs = yaml::OpenForRead(text, source);
  const cv::FileNode list = fs["cameras"];
  if (list.empty() || list.isNone()) throw Error(source + ": missing field 'cameras'");
  if (!list.isSeq()) throw Error(source + ": field 'cameras' must be a sequence of cameras");
  Rig rig;
  rig.source = source;
  for (size_t i = 0; i < list.size(); ++i) {
    rig.cameras.push_back(ReadCamera(list[static_cast<int>(i)],
                                     source + ": cameras[" + std::to_string(i) + "]"));
  }
  yaml::CheckKeys(fs.root(), {"cameras"}, source);
  ValidateRigAt(rig, source);
  return rig;
}

Rig LoadRig(const std::string& path) { return ParseRig(yaml::ReadFileText(path), path); }

Rig DefaultRig() { return ParseRig(embedded::rig_default_yaml, "config/rig_default.yaml"); }

// Validates first, so a file that LoadRig would refuse is never written.
void SaveRig(const Rig& rig, const std::string& path) {
  ValidateRigAt(rig, path);
  cv::FileStorage fs(".yaml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY);
  fs << "cameras" << "[";
  for (const Camera& c : rig.cameras) WriteCamera(fs, c);
  fs << "]";
  yaml::WriteFileAtomically(path, fs.releaseAndGetString());
}

}  // namespace handtrack
