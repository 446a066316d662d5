#include "io/dataset.h"

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "common/yaml.h"
#include "handtrack/error.h"
#include "model/model_io.h"

namespace handtrack {
namespace {

namespace fs = std::filesystem;

// Everything the dataset itself consists of: --force removes these and nothing else, so a README
// or a notes file someone put beside the data survives.
constexpr const char* kOwnEntries[] = {"rig.yaml", "hand_model.yaml", "rgb", "depth", "frames.csv",
                                       "annotations"};

fs::path RgbFolder(const fs::path& dir, const Camera& camera) { return dir / "rgb" / camera.name; }
fs::path DepthFolder(const fs::path& dir) { return dir / "depth"; }

std::string SizeText(int width, int height) { return std::to_string(width) + "x" + std::to_string(height); }

// "8-bit 3-channel", "16-bit 1-channel", "32-bit float 1-channel", for messages.
std::string TypeText(const cv::Mat& image) {
  static const char* depths[] = {"8-bit", "8-bit signed", "16-bit", "16-bit signed",
                                 "32-bit integer", "32-bit float", "64-bit float", "16-bit float"};
  return std::string(depths[image.depth()]) + " " + std::to_string(image.channels()) + "-channel";
}

std::vector<std::string> FramesCsvHeader(const Rig& rig) {
  std::vector<std::string> header = {"frame"};
  for (const Camera& camera : rig.cameras) header.push_back("t_" + camera.name);
  return header;
}

void CheckImage(const cv::Mat& image, const Camera& camera, int type, const char* what) {
  if (image.type() != type || image.cols != camera.width || image.rows != camera.height) {
    throw Error("dataset frame: camera '" + camera.name + "' image is " + SizeText(image.cols, image.rows) +
                " " + TypeText(image) + ", expected " + SizeText(camera.width, camera.height) + " " +
                what);
  }
}

// Empties `dir` of the dataset's own entries, or refuses a non-empty directory without force.
void PrepareDirectory(const fs::path& dir, bool force) {
  if (fs::exists(dir) && !fs::is_directory(dir)) {
    throw Error(dir.string() + ": exists and is not a directory");
  }
  if (fs::is_directory(dir) && !fs::is_empty(dir)) {
    if (!force) {
      throw Error(dir.string() + ": exists and is not empty (use --force to replace the dataset in it)");
    }
    for (const char* entry : kOwnEntries) {
      std::error_code ec;
      fs::remove_all(dir / entry, ec);
      if (ec) throw Error((dir / entry).string() + ": cannot remove (" + ec.message() + ")");
    }
  }
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw Error(dir.string() + ": cannot create (" + ec.message() + ")");
}

void CreateFolder(const fs::path& folder) {
  std::error_code ec;
  fs::create_directories(folder, ec);
  if (ec) throw Error(folder.string() + ": cannot create (" + ec.message() + ")");
}

// The number of *.png files in a folder, to notice images frames.csv does not list.
int CountPngs(const fs::path& folder) {
  int n = 0;
  for (const auto& entry : fs::directory_iterator(folder)) {
    if (entry.is_regular_file() && entry.path().extension() == ".png") ++n;
  }
  return n;
}

struct CsvRow {
  int frame;
  std::vector<double> timestamps;
};

// frames.csv: the header the rig implies, then "frame,t,t,..." rows with increasing frames.
std::vector<CsvRow> ParseFramesCsv(const fs::path& path, const Rig& rig) {
  const std::string source = path.string();
  std::istringstream in(yaml::ReadFileText(source));
  const std::vector<std::string> expected = FramesCsvHeader(rig);
  std::vector<CsvRow> rows;
  std::string line;
  bool header_seen = false;
  for (int n = 1; std::getline(in, line); ++n) {
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    const std::string at = source + ":" + std::to_string(n);
    const std::vector<std::string> cells = csv::SplitLine(line);
    if (!header_seen) {
      if (cells != expected) {
        std::string want;
        for (const std::string& c : expected) csv::AppendCell(&want, c);
        throw Error(at + ": header does not match rig.yaml's cameras; expected '" + want.substr(1) + "'");
      }
      header_seen = true;
      continue;
    }
    if (cells.size() != expected.size()) {
      throw Error(at + ": " + std::to_string(cells.size()) + " columns, expected " +
                  std::to_string(expected.size()));
    }
    CsvRow row;
    if (!csv::ParseFrameIndex(cells[0], &row.frame) || (!rows.empty() && row.frame <= rows.back().frame)) {
      throw Error(at + ": frame '" + Excerpt(cells[0]) + "' is not a non-negative integer above the previous one");
    }
    for (size_t c = 1; c < cells.size(); ++c) {
      double t = 0;
      if (!csv::ParseFiniteDouble(cells[c], &t)) {
        throw Error(at + ": column '" + expected[c] + "' is '" + Excerpt(cells[c]) + "', expected seconds");
      }
      row.timestamps.push_back(t);
    }
    rows.push_back(std::move(row));
  }
  if (!header_seen) throw Error(source + ": empty file (expected the header 'frame,t_<camera>,...')");
  if (rows.empty()) throw Error(source + ": no frames");
  return rows;
}

}  // namespace

void WritePng(const std::string& path, const cv::Mat& image) {
  std::vector<uint8_t> png;
  try {
    if (!cv::imencode(".png", image, png)) throw Error(path + ": cannot encode PNG");
  } catch (const cv::Exception& e) {
    throw Error(path + ": cannot encode PNG (" + e.err + ")");
  }
  yaml::WriteFileAtomically(path, std::string_view(reinterpret_cast<const char*>(png.data()), png.size()));
}

std::string FrameFileName(int index) {
  char name[32];
  std::snprintf(name, sizeof(name), "%06d.png", index);
  return name;
}

// ---------------------------------------------------------------------------------------------
// DatasetWriter

void DatasetWriter::Open(const std::string& dir, const Rig& rig, const HandModel* model, bool force) {
  dir_ = dir;
  rig_ = rig;
  frames_.clear();
  timestamps_.clear();
  sites_.clear();
  poses_.clear();
  PrepareDirectory(dir_, force);
  SaveRig(rig_, (dir_ / "rig.yaml").string());
  if (model != nullptr) SaveHandModel(*model, (dir_ / "hand_model.yaml").string());
  for (int c : rig_.RgbCameraIndices()) CreateFolder(RgbFolder(dir_, rig_.cameras[c]));
  if (rig_.DepthCameraIndex() >= 0) CreateFolder(DepthFolder(dir_));
  open_ = true;
}

void DatasetWriter::WriteFrame(int index, const std::vector<cv::Mat>& rgb, const cv::Mat& depth,
                               const std::vector<double>& timestamps) {
  if (!open_) throw Error("DatasetWriter: WriteFrame before Open");
  const std::vector<int> rgb_cameras = rig_.RgbCameraIndices();
  const std::string where = dir_.string() + ": frame " + std::to_string(index);
  if (index < 0 || (!frames_.empty() && index <= frames_.back())) {
    throw Error(where + ": frame indices must be non-negative and increase");
  }
  if (rgb.size() != rgb_cameras.size() || timestamps.size() != rig_.cameras.size()) {
    throw Error(where + ": got " + std::to_string(rgb.size()) + " RGB images and " +
                std::to_string(timestamps.size()) + " timestamps for a rig of " +
                std::to_string(rgb_cameras.size()) + " RGB cameras and " +
                std::to_string(rig_.cameras.size()) + " cameras in all");
  }
  for (size_t k = 0; k < rgb.size(); ++k) {
    const Camera& camera = rig_.cameras[rgb_cameras[k]];
    CheckImage(rgb[k], camera, CV_8UC3, "8-bit 3-channel");
    WritePng((RgbFolder(dir_, camera) / FrameFileName(index)).string(), rgb[k]);
  }
  if (rig_.DepthCameraIndex() >= 0) {
    CheckImage(depth, rig_.cameras[rig_.DepthCameraIndex()], CV_16UC1, "16-bit 1-channel");
    WritePng((DepthFolder(dir_) / FrameFileName(index)).string(), depth);
  }
  frames_.push_back(index);
  timestamps_.push_back(timestamps);
}

void DatasetWriter::WriteAnnotations(const std::vector<SiteFrame>& sites, const std::vector<Pose>& poses) {
  sites_ = sites;
  poses_ = poses;
}

void DatasetWriter::Finish() {
  if (!open_) throw Error("DatasetWriter: Finish before Open");
  const size_t n = frames_.size();
  if ((!sites_.empty() && sites_.size() != n) || (!poses_.empty() && poses_.size() != n)) {
    throw Error(dir_.string() + ": annotations for " + std::to_string(sites_.size()) + " (sites) and " +
                std::to_string(poses_.size()) + " (poses) frames, but " + std::to_string(n) +
                " frames were written");
  }
  std::string csv_text = "frame";
  for (const Camera& camera : rig_.cameras) csv::AppendCell(&csv_text, "t_" + camera.name);
  csv_text += "\n";
  for (size_t i = 0; i < n; ++i) {
    csv_text += std::to_string(frames_[i]);
    for (double t : timestamps_[i]) csv::AppendCell(&csv_text, csv::FormatDouble(t));
    csv_text += "\n";
  }
  if (!sites_.empty() || !poses_.empty()) CreateFolder(dir_ / "annotations");
  if (!sites_.empty()) WritePos3D((dir_ / "annotations" / "Pos3D.txt").string(), sites_);
  if (!poses_.empty()) {
    std::vector<FramePose> rows;
    for (size_t i = 0; i < n; ++i) rows.push_back({frames_[i], poses_[i]});
    WritePoseAnnotations((dir_ / "annotations" / "pose.csv").string(), rows);
  }
  // frames.csv last: its presence marks a complete dataset.
  yaml::WriteFileAtomically((dir_ / "frames.csv").string(), csv_text);
  open_ = false;
}

// ---------------------------------------------------------------------------------------------
// DatasetReader

void DatasetReader::Open(const std::string& dir, FrameSelection selection) {
  dir_ = dir;
  rows_.clear();
  warning_.clear();
  if (!fs::is_directory(dir_)) throw Error(dir + ": not a dataset directory (does not exist)");
  rig_ = LoadRig((dir_ / "rig.yaml").string());
  const std::vector<int> rgb_cameras = rig_.RgbCameraIndices();
  std::vector<fs::path> folders;  // one per camera that has images: the RGB ones, then depth
  for (int c : rgb_cameras) folders.push_back(RgbFolder(dir_, rig_.cameras[c]));
  if (has_depth()) folders.push_back(DepthFolder(dir_));
  for (size_t k = 0; k < folders.size(); ++k) {
    if (!fs::is_directory(folders[k])) {
      const std::string what = k < rgb_cameras.size()
                                   ? "RGB camera '" + rig_.cameras[rgb_cameras[k]].name + "'"
                                   : std::string("the depth camera");
      throw Error(folders[k].string() + ": missing folder for " + what + " of rig.yaml");
    }
  }

  // Which images of the listed frames exist, per folder.
  std::vector<int> present_count(folders.size(), 0);
  std::vector<Row> all;
  for (CsvRow& csv_row : ParseFramesCsv(dir_ / "frames.csv", rig_)) {
    Row row;
    row.frame = csv_row.frame;
    row.timestamps = std::move(csv_row.timestamps);
    for (size_t k = 0; k < folders.size(); ++k) {
      const bool present = fs::is_regular_file(folders[k] / FrameFileName(row.frame));
      present_count[k] += present;
      if (k < rgb_cameras.size()) row.rgb_present.push_back(present);
      else row.depth_present = present;
    }
    all.push_back(std::move(row));
  }

  // One warning for every camera whose images do not match frames.csv.
  std::string mismatch;
  for (size_t k = 0; k < folders.size(); ++k) {
    const int on_disk = CountPngs(folders[k]);
    if (present_count[k] == static_cast<int>(all.size()) && on_disk == present_count[k]) continue;
    const std::string name = k < rgb_cameras.size() ? rig_.cameras[rgb_cameras[k]].name : "depth";
    mismatch += (mismatch.empty() ? "" : "; ") + name + " has " + std::to_string(present_count[k]) + " of " +
                std::to_string(all.size()) + " frames (" + std::to_string(on_disk) + " PNGs in its folder)";
  }
  for (Row& row : all) {
    const bool complete = std::find(row.rgb_present.begin(), row.rgb_present.end(), false) ==
                              row.rgb_present.end() && (row.depth_present || !has_depth());
    if (complete || selection == FrameSelection::kAll) rows_.push_back(std::move(row));
  }
  if (!mismatch.empty()) {
    warning_ = dir + ": images do not match frames.csv: " + mismatch + "; using " +
               std::to_string(rows_.size()) +
               (selection == FrameSelection::kAll ? " frames, missing images empty"
                                                  : " frames that every camera has");
  }
  if (rows_.empty()) throw Error(dir + ": no frame has an image from every camera (" + mismatch + ")");
}

std::optional<std::string> DatasetReader::hand_model_path() const {
  const fs::path path = dir_ / "hand_model.yaml";
  if (!fs::is_regular_file(path)) return std::nullopt;
  return path.string();
}

namespace {

// A complete PNG ends with the 12-byte IEND chunk. Checking for it first names a truncated file
// (an interrupted copy or write) without libpng printing its own error on stderr.
bool EndsWithIend(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  char tail[12] = {};
  if (!in.seekg(-12, std::ios::end) || !in.read(tail, sizeof(tail))) return false;
  return std::string_view(tail + 4, 4) == "IEND";
}

void CheckSize(const cv::Mat& image, const Camera& camera, const fs::path& path) {
  if (image.cols != camera.width || image.rows != camera.height) {
    throw Error(path.string() + ": image is " + SizeText(image.cols, image.rows) + ", rig.yaml says camera '" +
                camera.name + "' is " + SizeText(camera.width, camera.height));
  }
}

// Checks the size a PNG's header (IHDR) declares against the camera's before anything is decoded:
// cv::imread allocates the whole image from the header first, so a 69-byte file that claims
// 30000x30000 pixels would cost 2.7 GB before libpng finds its data missing.
void CheckPngHeader(const fs::path& path, const Camera& camera) {
  static constexpr unsigned char kSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  unsigned char header[24] = {};
  std::ifstream in(path, std::ios::binary);
  if (!in.read(reinterpret_cast<char*>(header), sizeof(header)) ||
      std::memcmp(header, kSignature, sizeof(kSignature)) != 0 || std::memcmp(header + 12, "IHDR", 4) != 0) {
    throw Error(path.string() + ": cannot decode PNG (not a PNG file: no PNG signature and header)");
  }
  auto big_endian = [&](int at) {
    return static_cast<uint32_t>(header[at]) << 24 | static_cast<uint32_t>(header[at + 1]) << 16 |
           static_cast<uint32_t>(header[at + 2]) << 8 | static_cast<uint32_t>(header[at + 3]);
  };
  const uint32_t width = big_endian(16), height = big_endian(20);
  if (width != static_cast<uint32_t>(camera.width) || height != static_cast<uint32_t>(camera.height)) {
    throw Error(path.string() + ": image is " + std::to_string(width) + "x" + std::to_string(height) +
                ", rig.yaml says camera '" + camera.name + "' is " + SizeText(camera.width, camera.height));
  }
}

// A PNG of `camera`'s size, decoded as it is stored (`flags` IMREAD_UNCHANGED) or as colour.
cv::Mat ReadPng(const fs::path& path, const Camera& camera, int flags = cv::IMREAD_UNCHANGED) {
  if (!fs::is_regular_file(path)) throw Error(path.string() + ": missing image");
  if (!EndsWithIend(path)) throw Error(path.string() + ": cannot decode PNG (truncated: no IEND chunk at the end)");
  CheckPngHeader(path, camera);
  cv::Mat image;
  try {
    image = cv::imread(path.string(), flags);
  } catch (const cv::Exception& e) {
    throw Error(path.string() + ": cannot decode PNG (" + Excerpt(e.err, 200) + ")");
  }
  if (image.empty()) throw Error(path.string() + ": cannot decode PNG (truncated or corrupt)");
  CheckSize(image, camera, path);
  return image;
}

// An RGB image as CV_8UC3: grey and BGRA PNGs are converted, anything not 8-bit is refused.
cv::Mat ReadRgb(const fs::path& path, const Camera& camera) {
  cv::Mat image = ReadPng(path, camera);
  if (image.depth() != CV_8U || image.channels() == 2) {
    throw Error(path.string() + ": image is " + TypeText(image) + ", expected 8-bit colour");
  }
  if (image.channels() == 1) cv::cvtColor(image, image, cv::COLOR_GRAY2BGR);
  if (image.channels() == 4) cv::cvtColor(image, image, cv::COLOR_BGRA2BGR);
  return image;
}

cv::Mat ReadDepth(const fs::path& path, const Camera& camera) {
  cv::Mat image = ReadPng(path, camera);
  if (image.type() != CV_16UC1) {
    throw Error(path.string() + ": depth image is " + TypeText(image) +
                ", expected 16-bit 1-channel (millimetres)");
  }
  return image;
}

}  // namespace

FrameSet DatasetReader::ReadFrame(int i) const {
  if (i < 0 || i >= frame_count()) {
    throw Error(dir_.string() + ": frame " + std::to_string(i) + " out of range (dataset has " +
                std::to_string(frame_count()) + " frames)");
  }
  const Row& row = rows_[i];
  FrameSet frame;
  frame.index = row.frame;
  frame.timestamps = row.timestamps;
  frame.rgb_present = row.rgb_present;
  const std::vector<int> rgb_cameras = rig_.RgbCameraIndices();
  for (size_t k = 0; k < rgb_cameras.size(); ++k) {
    const Camera& camera = rig_.cameras[rgb_cameras[k]];
    frame.rgb.push_back(row.rgb_present[k] ? ReadRgb(RgbFolder(dir_, camera) / FrameFileName(row.frame), camera)
                                           : cv::Mat());
  }
  if (has_depth() && row.depth_present) {
    frame.depth = ReadDepth(DepthFolder(dir_) / FrameFileName(row.frame), rig_.cameras[rig_.DepthCameraIndex()]);
    frame.depth_present = true;
  }
  return frame;
}

bool DatasetReader::has_pos3d() const { return fs::is_regular_file(dir_ / "annotations" / "Pos3D.txt"); }

std::vector<SiteFrame> DatasetReader::ReadPos3DAnnotations() const {
  return ReadPos3D((dir_ / "annotations" / "Pos3D.txt").string());
}

bool DatasetReader::has_pose_annotations() const {
  return fs::is_regular_file(dir_ / "annotations" / "pose.csv");
}

std::vector<FramePose> DatasetReader::ReadPoseAnnotations() const {
  return handtrack::ReadPoseAnnotations((dir_ / "annotations" / "pose.csv").string());
}

std::vector<cv::Mat> ReadBackgrounds(const std::string& dir, const Rig& rig) {
  std::vector<cv::Mat> out;
  for (int c : rig.RgbCameraIndices()) {
    cv::Mat image;
    if (!dir.empty()) {
      const std::filesystem::path p = std::filesystem::path(dir) / "background" / (rig.cameras[c].name + ".png");
      if (std::filesystem::exists(p)) image = ReadPng(p, rig.cameras[c], cv::IMREAD_COLOR);
    }
    out.push_back(image);
  }
  return out;
}

}  // namespace handtrack
