#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "io/pos3d.h"
#include "io/poses_csv.h"
#include "model/hand_model.h"
#include "rig/rig.h"

// A dataset directory (docs/design.md, "Dataset directory"): what `synth` and `record` write and
// `track` reads.
//
//   DIR/rig.yaml                  the cameras (LoadRig / SaveRig)
//   DIR/hand_model.yaml           synthetic data only: the hand model that was rendered
//   DIR/rgb/<camera>/%06d.png     8-bit colour (BGR in memory, as OpenCV has it), one folder per
//                                 RGB camera of the rig, named by the camera
//   DIR/depth/%06d.png            16-bit depth, one unit = the depth camera's depth_unit_mm
//                                 (1 mm by default), 0 = no measurement
//   DIR/frames.csv                header "frame,t_<camera>,..." with one column per camera of the
//                                 rig in rig.yaml order (RGB and depth alike); a row per frame:
//                                 the frame index (the %06d of the file names) and the time each
//                                 camera's image was taken, in SECONDS (any origin; full double
//                                 precision, so nanosecond clocks survive)
//   DIR/annotations/Pos3D.txt     ground truth where known, Dexter 1 layout (WritePos3D), one block
//                                 per frames.csv row in the same order
//   DIR/annotations/pose.csv      ground-truth parameters where known: "frame" + the 26 kParamNames
namespace handtrack {

// The images of one frame.
struct FrameSet {
  int index = 0;                   // the frame index of frames.csv (and of the file names)
  // One entry per RGB camera, in Rig::RgbCameraIndices() order; CV_8UC3 (BGR). An image that is not
  // on disk (only when the reader was opened with FrameSelection::kAll) is empty, with
  // rgb_present false.
  std::vector<cv::Mat> rgb;
  std::vector<bool> rgb_present;
  cv::Mat depth;                   // CV_16UC1; empty when the rig has no depth camera or it is missing
  bool depth_present = false;
  std::vector<double> timestamps;  // seconds, one per rig camera in rig.yaml order
};

// Writes a dataset. Use: Open, WriteFrame for each frame, optionally WriteAnnotations, Finish.
// frames.csv and the annotations are written by Finish (atomically), so a dataset whose writing was
// interrupted has no frames.csv and is refused by the reader rather than read half.
class DatasetWriter {
 public:
  // Prepares `dir`: refuses (handtrack::Error) a path that exists and is not an empty directory,
  // unless `force`; with `force` it removes only the dataset's own entries (rig.yaml,
  // hand_model.yaml, rgb/, depth/, frames.csv, annotations/) and leaves any other file alone.
  // Writes rig.yaml and, when `model` is given, hand_model.yaml; creates the image folders.
  void Open(const std::string& dir, const Rig& rig, const HandModel* model, bool force);

  // Writes one frame's images: `rgb` has one CV_8UC3 image per RGB camera (RgbCameraIndices()
  // order) of that camera's size; `depth` is CV_16UC1 of the depth camera's size (ignored, and may
  // be empty, when the rig has none); `timestamps` has one value (seconds) per rig camera.
  // Frame indices must increase. Throws handtrack::Error naming the camera or the file (a PNG that
  // could not be written, e.g. a full disk).
  void WriteFrame(int index, const std::vector<cv::Mat>& rgb, const cv::Mat& depth,
                  const std::vector<double>& timestamps);

  // Ground truth, one entry per written frame in the same order; either may be empty (not
  // written). Written by Finish.
  void WriteAnnotations(const std::vector<SiteFrame>& sites, const std::vector<Pose>& poses);

  // Writes frames.csv and the annotations. Throws when the annotations do not match the frames.
  void Finish();

  const std::filesystem::path& dir() const { return dir_; }

 private:
  std::filesystem::path dir_;
  Rig rig_;
  std::vector<int> frames_;
  std::vector<std::vector<double>> timestamps_;
  std::vector<SiteFrame> sites_;
  std::vector<Pose> poses_;
  bool open_ = false;
};

enum class FrameSelection {
  kCommon,  // only the frames.csv rows for which every camera's image exists (what `track` wants)
  kAll,     // every frames.csv row; missing images are flagged in the FrameSet
};

// DIR/background/<camera>.png for every RGB camera of `rig` (RgbCameraIndices order), the static
// background the image SoG removes; an empty Mat where there is none or `dir` is empty. Throws
// handtrack::Error naming a file that exists but is not a PNG of its camera's size or does not
// decode.
std::vector<cv::Mat> ReadBackgrounds(const std::string& dir, const Rig& rig);

// Reads a dataset.
class DatasetReader {
 public:
  // Validates the directory: rig.yaml loads; every RGB camera's folder rgb/<name>/ exists (and
  // depth/ when the rig has a depth camera); frames.csv parses, with the header the rig implies.
  // When some camera lacks images that frames.csv lists (or has images it does not list), the
  // reader keeps the frames every camera has (kCommon) and warning() says so, for the caller to
  // print once. Throws handtrack::Error naming the file or folder.
  void Open(const std::string& dir, FrameSelection selection = FrameSelection::kCommon);

  const Rig& rig() const { return rig_; }
  const std::filesystem::path& dir() const { return dir_; }
  bool has_depth() const { return rig_.DepthCameraIndex() >= 0; }
  int frame_count() const { return static_cast<int>(rows_.size()); }
  int frame_index(int i) const { return rows_[i].frame; }  // the frames.csv index of the i-th frame
  const std::string& warning() const { return warning_; }  // empty when every camera has every frame

  // DIR/hand_model.yaml when it exists (synthetic data), else nullopt.
  std::optional<std::string> hand_model_path() const;

  // The i-th frame (0 <= i < frame_count()). Throws handtrack::Error naming the file for an image
  // that cannot be decoded (truncated, corrupt), whose size differs from rig.yaml (both sizes in
  // the message), or a depth image that is not 16-bit single-channel (what it is instead).
  FrameSet ReadFrame(int i) const;

  // Ground truth, when the dataset has it.
  bool has_pos3d() const;
  std::vector<SiteFrame> ReadPos3DAnnotations() const;
  bool has_pose_annotations() const;
  std::vector<FramePose> ReadPoseAnnotations() const;

 private:
  struct Row {
    int frame = 0;
    std::vector<double> timestamps;
    std::vector<bool> rgb_present;
    bool depth_present = false;
  };
  std::filesystem::path dir_;
  Rig rig_;
  std::vector<Row> rows_;
  std::string warning_;
};

// Encodes `image` as PNG in memory and writes it through a temporary file renamed over `path`, so
// that a PNG on disk is whole or absent (a full disk or a file size limit leaves no truncated
// one). Throws handtrack::Error naming the path and the reason.
void WritePng(const std::string& path, const cv::Mat& image);

// The file name of frame `index`: "%06d.png".
std::string FrameFileName(int index);

}  // namespace handtrack
