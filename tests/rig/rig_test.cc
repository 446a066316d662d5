// Rig files: the default rig's geometry, the save/load round trip, and one test per kind of bad
// input, each checking that the message is one line naming the file, the camera and the field.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <filesystem>
#include <cmath>
#include <initializer_list>
#include <limits>
#include <opencv2/core.hpp>
#include <string>
#include <unistd.h>
#include <vector>

#include "common/yaml.h"
#include "handtrack/error.h"
#include "rig/rig.h"

namespace handtrack {
namespace {

const Eigen::Vector3d kWorkspaceCentre(0, 0, 375);

// A fresh scratch directory per test, removed at the end.
class ScratchDir {
 public:
  ScratchDir() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    path_ = std::filesystem::temp_directory_path() /
            ("handtrack_rig_test_" + std::to_string(::getpid()) + "_" + info->name());
    std::filesystem::create_directories(path_);
  }
  ~ScratchDir() { std::filesystem::remove_all(path_); }
  std::string File(const std::string& name) const { return (path_ / name).string(); }

 private:
  std::filesystem::path path_;
};

// ---------------------------------------------------------------------------------------------
// The default rig

TEST(RigTest, DefaultRigHasFiveRgbCamerasAndOneDepthCameraAtTheOrigin) {
  const Rig rig = DefaultRig();
  ASSERT_EQ(rig.cameras.size(), 6u);
  EXPECT_EQ(rig.source, "config/rig_default.yaml");
  EXPECT_EQ(rig.RgbCameraIndices(), (std::vector<int>{0, 1, 2, 3, 4}));
  for (int i = 0; i < 5; ++i) EXPECT_EQ(rig.Find("rgb" + std::to_string(i)), i);
  EXPECT_EQ(rig.Find("nope"), -1);

  const int d = rig.DepthCameraIndex();
  ASSERT_EQ(d, 5);
  EXPECT_EQ(rig.Find("depth"), d);
  const Camera& depth = rig.cameras[d];
  EXPECT_EQ(depth.R, Eigen::Matrix3d::Identity());
  EXPECT_EQ(depth.t, Eigen::Vector3d::Zero());
  EXPECT_DOUBLE_EQ(depth.K(0, 0), 224.5);
  EXPECT_DOUBLE_EQ(depth.K(1, 1), 224.5);
  EXPECT_DOUBLE_EQ(depth.depth_unit_mm, 1.0);
  for (const Camera& c : rig.cameras) {
    EXPECT_EQ(c.width, 320) << c.name;
    EXPECT_EQ(c.height, 240) << c.name;
  }
}

TEST(RigTest, DefaultRigEmbeddedEqualsConfigFileOnDisk) {
  const Rig embedded = DefaultRig();
  const Rig disk = LoadRig(std::string(HANDTRACK_SOURCE_DIR) + "/config/rig_default.yaml");
  ASSERT_EQ(disk.cameras.size(), embedded.cameras.size());
  for (size_t i = 0; i < disk.cameras.size(); ++i) {
    EXPECT_EQ(disk.cameras[i].K, embedded.cameras[i].K);
    EXPECT_EQ(disk.cameras[i].R, embedded.cameras[i].R);
    EXPECT_EQ(disk.cameras[i].t, embedded.cameras[i].t);
  }
}

TEST(RigTest, DefaultRigSeesTheWholeWorkspaceInEveryCamera) {
  constexpr double kMarginPx = 20.0;  // the promise in config/rig_default.yaml
  for (const Camera& c : DefaultRig().cameras) {
    for (double x : {-100.0, 100.0})
      for (double y : {-100.0, 100.0})
        for (double z : {300.0, 450.0}) {
          const Eigen::Vector3d corner(x, y, z);
          Eigen::Vector2d px;
          ASSERT_TRUE(c.Project(corner, &px)) << c.name;
          EXPECT_GE(px.x(), kMarginPx) << c.name << " corner " << corner.transpose();
          EXPECT_GE(px.y(), kMarginPx) << c.name << " corner " << corner.transpose();
          EXPECT_LE(px.x(), c.width - kMarginPx) << c.name << " corner " << corner.transpose();
          EXPECT_LE(px.y(), c.height - kMarginPx) << c.name << " corner " << corner.transpose();
        }
  }
}

TEST(RigTest, DefaultRigOpticalAxesPassThroughTheWorkspaceCentre) {
  for (const Camera& c : DefaultRig().cameras) {
    const Eigen::Vector3d axis = c.R.row(2).transpose();  // camera +z in world coordinates
    const Eigen::Vector3d to_centre = kWorkspaceCentre - c.Centre();
    EXPECT_GT(axis.dot(to_centre), 0.0) << c.name << " looks away from the workspace";
    EXPECT_LT(to_centre.cross(axis).norm(), 30.0) << c.name << ": distance of the axis to W, mm";
  }
}

TEST(RigTest, DefaultRigRgbCamerasAreOnTheNearHemisphereWithImageDownNearWorldDown) {
  const Rig rig = DefaultRig();
  for (int i : rig.RgbCameraIndices()) {
    const Camera& c = rig.cameras[i];
    EXPECT_LT(c.Centre().z(), kWorkspaceCentre.z()) << c.name;
    EXPECT_NEAR((c.Centre() - kWorkspaceCentre).norm(), 500.0, 1.0) << c.name;
    EXPECT_GT(c.R.row(1).dot(Eigen::Vector3d::UnitY()), 0.85) << c.name << ": image down vs +y";
    EXPECT_NEAR(c.R.row(0).y(), 0.0, 1e-12) << c.name << ": image rows should be level";
  }
}

// ---------------------------------------------------------------------------------------------
// Save and load

// The default rig with every field made non-trivial, so the round trip checks all of them.
Rig RichRig() {
  Rig rig = DefaultRig();
  for (size_t i = 0; i < rig.cameras.size(); ++i) {
    Camera& c = rig.cameras[i];
    c.K(0, 0) += 1.0 / 3.0 + static_cast<double>(i);
    c.K(0, 1) = 0.125;
    c.distortion << -0.2 / 3.0, 0.01 * std::sqrt(2.0), 1e-3 / 7.0, -2e-4, 0.003;
    c.t += Eigen::Vector3d(1.0 / 7.0, -2.0 / 9.0, std::sqrt(3.0));
    c.source = "GigE:camera-" + std::to_string(i);
  }
  rig.cameras.back().depth_unit_mm = 0.125;
  return rig;
}

TEST(RigTest, SaveLoadRoundTripKeepsEveryField) {
  ScratchDir dir;
  const Rig saved = RichRig();
  SaveRig(saved, dir.File("rig.yaml"));
  const Rig loaded = LoadRig(dir.File("rig.yaml"));
  EXPECT_EQ(loaded.source, dir.File("rig.yaml"));
  ASSERT_EQ(loaded.cameras.size(), saved.cameras.size());
  for (size_t i = 0; i < saved.cameras.size(); ++i) {
    const Camera& a = saved.cameras[i];
    const Camera& b = loaded.cameras[i];
    EXPECT_EQ(a.name, b.name);
    EXPECT_EQ(a.kind, b.kind);
    EXPECT_EQ(a.source, b.source);
    EXPECT_EQ(a.width, b.width);
    EXPECT_EQ(a.height, b.height);
    EXPECT_LE((a.K - b.K).cwiseAbs().maxCoeff(), 1e-12) << a.name;
    EXPECT_LE((a.distortion - b.distortion).cwiseAbs().maxCoeff(), 1e-12) << a.name;
    EXPECT_LE((a.R - b.R).cwiseAbs().maxCoeff(), 1e-12) << a.name;
    EXPECT_LE((a.t - b.t).cwiseAbs().maxCoeff(), 1e-12) << a.name;
    EXPECT_NEAR(a.depth_unit_mm, b.depth_unit_mm, 1e-12) << a.name;
  }
}

TEST(RigTest, SavedFileUsesOpenCvCalibrationKeys) {
  ScratchDir dir;
  const Rig rig = RichRig();
  SaveRig(rig, dir.File("rig.yaml"));
  cv::FileStorage fs(dir.File("rig.yaml"), cv::FileStorage::READ);
  ASSERT_TRUE(fs.isOpened());
  const cv::FileNode first = fs["cameras"][0];
  cv::Mat K, dist;
  first["camera_matrix"] >> K;
  first["distortion_coefficients"] >> dist;
  ASSERT_EQ(K.rows, 3);
  ASSERT_EQ(K.cols, 3);
  ASSERT_EQ(K.type(), CV_64F);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) EXPECT_EQ(K.at<double>(r, c), rig.cameras[0].K(r, c));
  ASSERT_EQ(dist.total(), 5u);
  for (int i = 0; i < 5; ++i) EXPECT_EQ(dist.at<double>(i), rig.cameras[0].distortion(i));
  EXPECT_EQ(static_cast<int>(first["image_width"]), 320);
  EXPECT_EQ(static_cast<int>(first["image_height"]), 240);
}

TEST(RigTest, SaveRefusesAnInvalidRigAndLeavesNoFile) {
  ScratchDir dir;
  Rig rig = DefaultRig();
  rig.cameras[1].name = "rgb0";
  EXPECT_THROW(SaveRig(rig, dir.File("rig.yaml")), Error);
  EXPECT_FALSE(std::filesystem::exists(dir.File("rig.yaml")));
}

// ---------------------------------------------------------------------------------------------
// Parsing: accepted variants and rejected input

// One camera of a hand-written rig; a field left empty is omitted from the text.
struct CameraText {
  std::string name = "rgb0";
  std::string kind = "rgb";
  std::string width = "320";
  std::string height = "240";
  std::string K = "[300, 0, 159.5, 0, 300, 119.5, 0, 0, 1]";
  std::string dist = "[0, 0, 0, 0, 0]";
  std::string R = "[1, 0, 0, 0, 1, 0, 0, 0, 1]";
  std::string t = "[0, 0, 0]";
  std::string extra;  // more "    key: value\n" lines
};

std::string RigText(const std::vector<CameraText>& cameras) {
  std::string s = "cameras:\n";
  for (const CameraText& c : cameras) {
    s += "  -\n";
    auto field = [&s](const char* key, const std::string& value) {
      if (!value.empty()) s += std::string("    ") + key + ": " + value + "\n";
    };
    field("name", c.name);
    field("kind", c.kind);
    field("image_width", c.width);
    field("image_height", c.height);
    field("camera_matrix", c.K);
    field("distortion_coefficients", c.dist);
    field("rotation", c.R);
    field("translation", c.t);
    s += c.extra;
  }
  return s;
}

CameraText DepthText() {
  CameraText c;
  c.name = "depth";
  c.kind = "depth";
  return c;
}

// ParseRig(text) must throw one Error whose single-line message names the file and every needle.
void ExpectRigError(const std::string& text, std::initializer_list<const char*> needles) {
  const std::string source = "bad_rig.yaml";
  try {
    ParseRig(text, source);
    ADD_FAILURE() << "accepted:\n" << text;
  } catch (const Error& e) {
    const std::string message = e.what();
    EXPECT_EQ(message.find('\n'), std::string::npos) << message;
    EXPECT_EQ(message.rfind(source, 0), 0u) << message;
    for (const char* needle : needles) {
      EXPECT_NE(message.find(needle), std::string::npos) << "'" << needle << "' in: " << message;
    }
  }
}

TEST(RigTest, AcceptsFlatSequencesRowVectorsAndFourDistortionCoefficients) {
  CameraText flat;
  flat.dist = "[0.1, -0.05, 0.001, 0.002]";
  CameraText row_vector;
  row_vector.name = "rgb1";
  row_vector.dist = "!!opencv-matrix { rows: 1, cols: 5, dt: d, data: [0.1, 0.2, 0.3, 0.4, 0.5] }";
  row_vector.extra = "    source: \"192.168.1.20\"\n";
  const Rig rig = ParseRig(RigText({flat, row_vector, DepthText()}), "ok.yaml");
  ASSERT_EQ(rig.cameras.size(), 3u);
  using Coefficients = Eigen::Matrix<double, 5, 1>;
  EXPECT_EQ(rig.cameras[0].distortion, (Coefficients() << 0.1, -0.05, 0.001, 0.002, 0).finished());
  EXPECT_EQ(rig.cameras[1].distortion, (Coefficients() << 0.1, 0.2, 0.3, 0.4, 0.5).finished());
  EXPECT_EQ(rig.cameras[1].source, "192.168.1.20");
  EXPECT_DOUBLE_EQ(rig.cameras[2].depth_unit_mm, 1.0);
}

// A key the loader does not read is a typo until shown otherwise: left alone, the default would be
// used in silence (a depth camera's scale of 1 mm, say).
TEST(RigTest, RejectsUnknownKeysWithTheNearestKnownOne) {
  CameraText depth = DepthText();
  depth.extra = "    depth_unit_m: 0.1\n";
  ExpectRigError(RigText({CameraText(), depth}),
                 {"bad_rig.yaml: cameras[1] 'depth': unknown key 'depth_unit_m'", "did you mean 'depth_unit_mm'"});
  CameraText rgb;
  rgb.extra = "    rotaton: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n";
  ExpectRigError(RigText({rgb}), {"cameras[0] 'rgb0': unknown key 'rotaton'", "did you mean 'rotation'"});
  ExpectRigError(RigText({CameraText()}) + "camera: []\n", {"bad_rig.yaml: unknown key 'camera'",
                                                             "did you mean 'cameras'"});
  // Far from every key: the known ones are listed instead.
  rgb.extra = "    colour: red\n";
  ExpectRigError(RigText({rgb}), {"unknown key 'colour'", "known keys: name, kind"});
}

TEST(RigTest, RejectsCameraMatrixWithZeroFocalLength) {
  CameraText c;
  c.K = "[0, 0, 159.5, 0, 300, 119.5, 0, 0, 1]";
  ExpectRigError(RigText({c}), {"cameras[0] 'rgb0'", "camera_matrix", "singular"});
}

TEST(RigTest, RejectsCameraMatrixWithNegativeFocalLength) {
  CameraText c;
  c.K = "[300, 0, 159.5, 0, -300, 119.5, 0, 0, 1]";
  ExpectRigError(RigText({c}), {"cameras[0] 'rgb0'", "camera_matrix", "singular"});
}

TEST(RigTest, RejectsCameraMatrixWithTinyDeterminant) {
  CameraText c;
  c.K = "[1e-6, 0, 159.5, 0, 1e-6, 119.5, 0, 0, 1]";
  ExpectRigError(RigText({c}), {"cameras[0] 'rgb0'", "camera_matrix", "singular"});
}

TEST(RigTest, RejectsCameraMatrixWithoutUnitLastRow) {
  CameraText c;
  c.K = "[300, 0, 159.5, 0, 300, 119.5, 0, 0, 2]";
  ExpectRigError(RigText({c}), {"cameras[0] 'rgb0'", "camera_matrix", "0 0 1"});
}

TEST(RigTest, RejectsNonOrthonormalRotation) {
  CameraText c;
  c.R = "[1, 0, 0, 0, 1, 0, 0, 0, 1.001]";
  ExpectRigError(RigText({c}), {"cameras[0] 'rgb0'", "rotation", "orthonormal"});
}

TEST(RigTest, RejectsReflection) {
  CameraText c;
  c.R = "[1, 0, 0, 0, 1, 0, 0, 0, -1]";
  ExpectRigError(RigText({c}), {"cameras[0] 'rgb0'", "rotation", "reflection"});
}

TEST(RigTest, RejectsZeroOrNegativeImageSize) {
  CameraText zero;
  zero.width = "0";
  ExpectRigError(RigText({zero}), {"cameras[0] 'rgb0'", "image_width"});
  CameraText negative;
  negative.height = "-240";
  ExpectRigError(RigText({negative}), {"cameras[0] 'rgb0'", "image_height"});
}

TEST(RigTest, AcceptsPrincipalPointOutsideTheImage) {
  CameraText c;
  c.K = "[300, 0, 5000, 0, 300, -900, 0, 0, 1]";  // legal: a crop of a larger sensor
  EXPECT_NO_THROW(ParseRig(RigText({c}), "ok.yaml"));
}

TEST(RigTest, RejectsNonFiniteNumbers) {
  CameraText k;
  k.K = "[300, 0, .nan, 0, 300, 119.5, 0, 0, 1]";
  ExpectRigError(RigText({k}), {"cameras[0] 'rgb0'", "camera_matrix", "finite"});
  CameraText t;
  t.t = "[0, .inf, 0]";
  ExpectRigError(RigText({t}), {"cameras[0] 'rgb0'", "translation", "finite"});
  CameraText r;
  r.R = "!!opencv-matrix { rows: 3, cols: 3, dt: d, data: [1, 0, 0, 0, 1, 0, 0, 0, .nan] }";
  ExpectRigError(RigText({r}), {"cameras[0] 'rgb0'", "rotation", "finite"});
  CameraText d = DepthText();
  d.extra = "    depth_unit_mm: .nan\n";
  ExpectRigError(RigText({d}), {"cameras[0] 'depth'", "depth_unit_mm"});
}

TEST(RigTest, RejectsUnknownKind) {
  CameraText c;
  c.kind = "infrared";
  ExpectRigError(RigText({c}), {"cameras[0] 'rgb0'", "kind", "infrared"});
}

TEST(RigTest, RejectsDuplicateCameraNames) {
  ExpectRigError(RigText({CameraText{}, CameraText{}}), {"cameras[1] 'rgb0'", "name"});
}

TEST(RigTest, RejectsMoreThanOneDepthCamera) {
  CameraText second = DepthText();
  second.name = "depth2";
  ExpectRigError(RigText({DepthText(), second}), {"cameras[1] 'depth2'", "kind", "depth"});
}

TEST(RigTest, RejectsEmptyOrMissingCameraList) {
  ExpectRigError("cameras: []\n", {"cameras", "empty"});
  ExpectRigError("lenses: []\n", {"missing field 'cameras'"});
  ExpectRigError("cameras: 3\n", {"cameras"});
}

TEST(RigTest, RejectsMissingField) {
  CameraText c;
  c.R = "";
  ExpectRigError(RigText({c}), {"cameras[0] 'rgb0'", "missing field 'rotation'"});
}

TEST(RigTest, RejectsUnsupportedDistortionModel) {
  CameraText c;
  c.dist = "[0, 0, 0, 0, 0, 0, 0, 0]";
  ExpectRigError(RigText({c}), {"cameras[0] 'rgb0'", "distortion_coefficients", "got 8"});
}

TEST(RigTest, RejectsNonPositiveDepthUnit) {
  for (const char* value : {"0", "-1.5"}) {
    CameraText d = DepthText();
    d.extra = std::string("    depth_unit_mm: ") + value + "\n";
    ExpectRigError(RigText({d}), {"cameras[0] 'depth'", "depth_unit_mm"});
  }
}

TEST(RigTest, RejectsMissingFile) {
  ScratchDir dir;
  const std::string path = dir.File("no_such_rig.yaml");
  try {
    LoadRig(path);
    ADD_FAILURE() << "loaded a missing file";
  } catch (const Error& e) {
    const std::string message = e.what();
    EXPECT_EQ(message.rfind(path, 0), 0u) << message;
    EXPECT_EQ(message.find('\n'), std::string::npos) << message;
  }
}

TEST(RigTest, RejectsTruncatedDefaultFile) {
  const std::string full =
      yaml::ReadFileText(std::string(HANDTRACK_SOURCE_DIR) + "/config/rig_default.yaml");
  // Cut inside the camera list, not in the long comment block above it.
  const size_t start = full.find("\ncameras:");
  ASSERT_NE(start, std::string::npos);
  for (double fraction : {0.5, 0.1, 0.3, 0.62, 0.9}) {
    const size_t end =
        start + static_cast<size_t>(fraction * static_cast<double>(full.size() - start));
    ExpectRigError(full.substr(0, end), {});
  }
}

TEST(RigTest, ValidateCameraNamesTheCameraAndField) {
  Camera c = DefaultRig().cameras[2];
  c.distortion(1) = std::numeric_limits<double>::quiet_NaN();
  try {
    ValidateCamera(c, "in-memory rig");
    ADD_FAILURE() << "accepted a NaN distortion coefficient";
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "in-memory rig: camera 'rgb2': field 'distortion_coefficients' has a "
                           "non-finite entry");
  }
  EXPECT_NO_THROW(ValidateCamera(DefaultRig().cameras[2], "in-memory rig"));
}

}  // namespace
}  // namespace handtrack
