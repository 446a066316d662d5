#include "rig/rig.h"

#include <Eigen/LU>
#include <cmath>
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
  int count = 5;  // a malformed or missing field is left to ReadMatrix to report
  if (node.isSeq()) {
    count = static_cast<int>(node.size());
  } else if (node.isMap() && node["rows"].isInt() && node["cols"].isInt()) {
    count = static_cast<int>(node["rows"]) * static_cast<int>(node["cols"]);
  }
  if (count != 4 && count != 5) {
    throw Error(where + ": field '" + key +
                "' must have 5 (k1 k2 p1 p2 k3) or 4 coefficients, got " + std::to_string(count));
  }
  Eigen::Matrix<double, 5, 1> d = Eigen::Matrix<double, 5, 1>::Zero();
  d.head(count) = yaml::ReadMatrix(map, key, count, 1, where);
  return d;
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
  c.source = yaml::ReadStringOr(node, "source", "", where);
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
  if (!c.source.empty()) fs << "source" << c.source;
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
