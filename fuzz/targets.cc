#include "targets.h"

#include <cxxabi.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <stdexcept>
#include <system_error>
#include <typeinfo>

#include "common/yaml.h"
#include "discriminative/discriminative_config.h"
#include "discriminative/fingertip_detector.h"
#include "generative/tracker_config.h"
#include "handtrack/error.h"
#include "io/dataset.h"
#include "io/pos3d.h"
#include "io/poses_csv.h"
#include "model/model_io.h"
#include "rig/rig.h"

namespace handtrack::fuzz {
namespace {

namespace fs = std::filesystem;

// The source name the in-memory parsers get: what their messages must name.
const std::string kSource = "fuzz-input";

std::string Source() { return kSource; }

// Where the path-based parsers read their files: one directory per process, removed at exit.
class Scratch {
 public:
  Scratch() : root_(fs::temp_directory_path() / ("handtrack_fuzz_" + std::to_string(::getpid()))) {
    fs::remove_all(root_);
    fs::create_directories(root_);
  }
  ~Scratch() {
    std::error_code ec;
    fs::remove_all(root_, ec);
  }
  const fs::path& root() const { return root_; }

 private:
  fs::path root_;
};

const fs::path& ScratchRoot() {
  static const Scratch scratch;
  return scratch.root();
}

// A fixture that cannot be set up is a broken harness, not a finding: stop with the reason.
[[noreturn]] void FixtureFailed(const std::string& what) {
  std::fprintf(stderr, "fuzz fixture: %s\n", what.c_str());
  std::abort();
}

void WriteFile(const fs::path& path, std::string_view bytes) {
  fs::create_directories(path.parent_path());
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  out.close();
  if (!out) FixtureFailed("cannot write " + path.string());
}

void WritePng(const fs::path& path, const cv::Mat& image) {
  fs::create_directories(path.parent_path());
  if (!cv::imwrite(path.string(), image)) FixtureFailed("cannot write " + path.string());
}

// The fixtures' cameras: 8x6 images, a valid calibration.
constexpr int kWidth = 8;
constexpr int kHeight = 6;

std::string CameraYaml(const std::string& name, const std::string& kind) {
  return "  - name: " + name + "\n    kind: " + kind + "\n    image_width: " + std::to_string(kWidth) +
         "\n    image_height: " + std::to_string(kHeight) +
         "\n    camera_matrix: [10, 0, 4, 0, 10, 3, 0, 0, 1]\n"
         "    distortion_coefficients: [0, 0, 0, 0, 0]\n"
         "    rotation: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n"
         "    translation: [0, 0, 0]\n";
}

cv::Mat RgbImage() { return cv::Mat(kHeight, kWidth, CV_8UC3, cv::Scalar(10, 20, 30)); }
cv::Mat DepthImage() { return cv::Mat(kHeight, kWidth, CV_16UC1, cv::Scalar(400)); }

// --- frames.csv: a dataset of two RGB cameras and a depth camera whose frames.csv is the input.
// Frame 0 has every image, frame 1 only c0's, so that both selections have work to do.

const fs::path& FramesDataset() {
  static const fs::path dir = [] {
    const fs::path d = ScratchRoot() / "frames_dataset";
    WriteFile(d / "rig.yaml", "cameras:\n" + CameraYaml("c0", "rgb") + CameraYaml("c1", "rgb") +
                                  CameraYaml("d", "depth"));
    WritePng(d / "rgb" / "c0" / FrameFileName(0), RgbImage());
    WritePng(d / "rgb" / "c0" / FrameFileName(1), RgbImage());
    WritePng(d / "rgb" / "c1" / FrameFileName(0), RgbImage());
    WritePng(d / "depth" / FrameFileName(0), DepthImage());
    return d;
  }();
  return dir;
}

std::string FramesSubject() { return FramesDataset().string(); }

// Opens the dataset with the input as its frames.csv and reads its first frames.
void OpenFrames(std::string_view input, FrameSelection selection) {
  WriteFile(FramesDataset() / "frames.csv", input);
  DatasetReader reader;
  reader.Open(FramesDataset().string(), selection);
  for (int i = 0; i < std::min(reader.frame_count(), 4); ++i) reader.ReadFrame(i);
}

// --- Images: a dataset with one RGB camera and one with one depth camera, each with a frame 0
// whose image file is the input; the RGB one also has a background image that is the input.

struct ImageDataset {
  fs::path image;  // the frame-0 image that each input replaces
  DatasetReader reader;
};

std::unique_ptr<ImageDataset> MakeImageDataset(const std::string& name, bool depth) {
  auto out = std::make_unique<ImageDataset>();
  const fs::path d = ScratchRoot() / name;
  WriteFile(d / "rig.yaml", "cameras:\n" + CameraYaml("c", depth ? "depth" : "rgb"));
  WriteFile(d / "frames.csv", "frame,t_c\n0,0\n");
  out->image = depth ? d / "depth" / FrameFileName(0) : d / "rgb" / "c" / FrameFileName(0);
  WritePng(out->image, depth ? DepthImage() : RgbImage());
  try {
    out->reader.Open(d.string());
  } catch (const Error& e) {
    FixtureFailed(e.what());
  }
  return out;
}

ImageDataset& RgbDataset() {
  static const std::unique_ptr<ImageDataset> d = MakeImageDataset("rgb_dataset", false);
  return *d;
}

ImageDataset& DepthDataset() {
  static const std::unique_ptr<ImageDataset> d = MakeImageDataset("depth_dataset", true);
  return *d;
}

fs::path BackgroundPath() { return RgbDataset().reader.dir() / "background" / "c.png"; }

void ReadRgbFrame(std::string_view input) {
  WriteFile(RgbDataset().image, input);
  RgbDataset().reader.ReadFrame(0);
}

void ReadDepthFrame(std::string_view input) {
  WriteFile(DepthDataset().image, input);
  DepthDataset().reader.ReadFrame(0);
}

void ReadBackground(std::string_view input) {
  WriteFile(BackgroundPath(), input);
  ReadBackgrounds(RgbDataset().reader.dir().string(), RgbDataset().reader.rig());
}

// --- pose.csv (ReadPoseAnnotations reads a path only).

fs::path PoseAnnotationsPath() { return ScratchRoot() / "annotations" / "pose.csv"; }

// A refusal that breaks the contract of handtrack::Error (error.h).
class BadRejection : public std::logic_error {
 public:
  using std::logic_error::logic_error;
};

// --- The YAML helpers on every top-level field of any YAML file: each helper either reads the
// field or refuses it with a proper Error (checked here, since the helpers are tried in turn).

void CheckMessage(const Error& e, const std::string& subject);

void YamlHelpers(std::string_view input) {
  const cv::FileStorage fs = yaml::OpenForRead(input, kSource);
  const cv::FileNode root = fs.root();
  std::vector<std::string> keys;
  if (root.isMap()) {
    for (const cv::FileNode& n : root) {
      keys.push_back(n.name());
      if (keys.size() == 64) break;
    }
  } else {
    keys.push_back("x");  // not a map: every helper must say so
  }
  auto attempt = [](auto&& read) {
    try {
      read();
    } catch (const Error& e) {
      CheckMessage(e, kSource);
    }
  };
  for (const std::string& key : keys) {
    const char* k = key.c_str();
    attempt([&] { yaml::ReadDouble(root, k, kSource); });
    attempt([&] { yaml::ReadInt(root, k, kSource); });
    attempt([&] { yaml::ReadString(root, k, kSource); });
    attempt([&] { yaml::ReadVector3(root, k, kSource); });
    attempt([&] { yaml::ReadMatrix(root, k, 2, 3, kSource); });
    attempt([&] { yaml::ReadDoubleOr(root, k, 0.0, kSource); });
    attempt([&] { yaml::ReadStringOr(root, k, "", kSource); });
  }
}

// A refusal must be one line that names the file (the CLI prints what() as it is).
void CheckMessage(const Error& e, const std::string& subject) {
  const std::string message = e.what();
  if (message.find_first_of("\r\n") != std::string::npos) {
    throw BadRejection("handtrack::Error message spans several lines: \"" + message + "\"");
  }
  if (message.find(subject) == std::string::npos) {
    throw BadRejection("handtrack::Error message does not name '" + subject + "': \"" + message + "\"");
  }
}

std::vector<Target> MakeTargets() {
  return {
      {"yaml", {{"yaml::OpenForRead + Read*", &YamlHelpers, &Source}}},
      {"rig", {{"ParseRig", [](std::string_view in) { ParseRig(in, kSource); }, &Source}}},
      {"hand_model",
       {{"ParseHandModel", [](std::string_view in) { ParseHandModel(in, kSource); }, &Source}}},
      {"tracker_config",
       {{"ParseTrackerConfig", [](std::string_view in) { ParseTrackerConfig(in, kSource); }, &Source}}},
      {"discriminative_config",
       {{"ParseDiscriminativeConfig", [](std::string_view in) { ParseDiscriminativeConfig(in, kSource); },
         &Source}}},
      {"detector_model",
       {{"ParseDetectorModel", [](std::string_view in) { ParseDetectorModel(std::string(in), kSource); },
         &Source}}},
      {"poses_csv",
       {{"ParsePosesCsv", [](std::string_view in) { ParsePosesCsv(std::string(in), kSource); }, &Source},
        {"ParsePoseSites", [](std::string_view in) { ParsePoseSites(std::string(in), kSource); }, &Source},
        {"ReadPoseAnnotations",
         [](std::string_view in) {
           WriteFile(PoseAnnotationsPath(), in);
           ReadPoseAnnotations(PoseAnnotationsPath().string());
         },
         [] { return PoseAnnotationsPath().string(); }}}},
      {"pos3d", {{"ParsePos3D", [](std::string_view in) { ParsePos3D(std::string(in), kSource); }, &Source}}},
      {"frames_csv",
       {{"DatasetReader::Open (all frames)", [](std::string_view in) { OpenFrames(in, FrameSelection::kAll); },
         &FramesSubject},
        {"DatasetReader::Open (common frames)",
         [](std::string_view in) { OpenFrames(in, FrameSelection::kCommon); }, &FramesSubject}}},
      {"image",
       {{"DatasetReader::ReadFrame (RGB)", &ReadRgbFrame, [] { return RgbDataset().image.string(); }},
        {"DatasetReader::ReadFrame (depth)", &ReadDepthFrame, [] { return DepthDataset().image.string(); }},
        {"ReadBackgrounds", &ReadBackground, [] { return BackgroundPath().string(); }}}},
  };
}

// "cv::Exception" rather than "N2cv9ExceptionE".
std::string TypeName(const std::type_info& type) {
  int status = 0;
  std::unique_ptr<char, decltype(&std::free)> name(abi::__cxa_demangle(type.name(), nullptr, nullptr, &status),
                                                   &std::free);
  return status == 0 && name ? name.get() : type.name();
}

}  // namespace

const std::vector<Target>& Targets() {
  static const std::vector<Target> targets = MakeTargets();
  return targets;
}

const Target* FindTarget(std::string_view name) {
  for (const Target& t : Targets()) {
    if (t.name == name) return &t;
  }
  return nullptr;
}

Outcome CheckInput(const Target& target, std::string_view input) {
  Outcome out;
  for (const Entry& entry : target.entries) {
    const std::string where = std::string(target.name) + ": " + std::string(entry.name) + ": ";
    try {
      try {
        entry.parse(input);
        ++out.accepted;
      } catch (const Error& e) {
        CheckMessage(e, entry.subject());
        out.refusals.push_back(where + e.what());
      }
    } catch (const BadRejection& e) {
      out.problem = where + e.what();
    } catch (const std::exception& e) {
      out.problem = where + TypeName(typeid(e)) + " escaped: " + e.what();
    } catch (...) {
      out.problem = where + "an exception that is not a std::exception escaped";
    }
    if (!out.problem.empty()) break;
  }
  return out;
}

}  // namespace handtrack::fuzz
