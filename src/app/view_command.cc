// handtrack view: one mosaic per frame of every camera of a dataset plus its colourised depth, with
// the ground-truth skeleton and (optionally) an estimated one projected into every view.
#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <map>
#include <opencv2/core/utils/logger.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <unistd.h>

#include "app/commands.h"
#include "app/detections_overlay.h"
#include "app/overlay.h"
#include "app/view.h"
#include "handtrack/error.h"
#include "io/dataset.h"
#include "io/poses_csv.h"
#include "model/kinematics.h"
#include "model/model_io.h"

namespace handtrack::app {
namespace {


const cv::Scalar kTruthColour(40, 255, 40);     // green: ground truth
const cv::Scalar kEstimateColour(255, 120, 0);  // blue: the tracker's estimate

void DrawSites(const SiteFrame& sites, const Camera& camera, const cv::Scalar& colour, cv::Mat* image) {
  for (int s = 0; s < kNumSites; ++s) {
    Eigen::Vector2d p;
    if (sites.valid[s] && camera.Project(sites.position[s], &p)) {
      cv::drawMarker(*image, cv::Point(cvRound(p.x()), cvRound(p.y())), colour, cv::MARKER_CROSS, 8, 2);
    }
  }
}

namespace fs = std::filesystem;

// OpenCV's video back-ends report a failure each in their own words on stderr (GStreamer in
// several lines, FFmpeg through its own log) unless their logging is off; the command says what
// failed itself.
class QuietOpenCvLog {
 public:
  QuietOpenCvLog() : level_(cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_SILENT)) {
    // Read once, when OpenCV first loads FFmpeg; -8 is AV_LOG_QUIET. A value the user set stays.
    ::setenv("OPENCV_FFMPEG_LOGLEVEL", "-8", 0);
  }
  ~QuietOpenCvLog() { cv::utils::logging::setLogLevel(level_); }

 private:
  cv::utils::logging::LogLevel level_;
};

// --out: created when missing, refused when it is (or lies under) something that is not a folder.
void PrepareOutFolder(const std::string& out) {
  std::error_code ec;
  if (fs::exists(out, ec) && !fs::is_directory(out, ec)) {
    throw Error(out + ": exists and is not a directory (--out)");
  }
  fs::create_directories(out, ec);
  if (ec) throw Error(out + ": cannot create the folder (" + ec.message() + ") (--out)");
}

// The MJPG video of the mosaics, written to a temporary beside --video (same extension: it picks
// the container) and renamed over it by Finish once every frame is in and reads back.
class Video {
 public:
  explicit Video(std::string path) : path_(std::move(path)) {
    if (path_.empty()) return;
    const fs::path p(path_);
    const fs::path folder = p.parent_path().empty() ? fs::path(".") : p.parent_path();
    std::error_code ec;
    if (!fs::is_directory(folder, ec)) {
      throw Error(path_ + ": the folder " + folder.string() + " does not exist (--video)");
    }
    if (fs::is_directory(p, ec)) throw Error(path_ + ": is a directory (--video)");
    tmp_ = (folder / (p.stem().string() + ".tmp." + std::to_string(::getpid()) + p.extension().string())).string();
  }
  ~Video() {
    if (tmp_.empty()) return;
    if (writer_.isOpened()) writer_.release();
    std::error_code ec;
    fs::remove(tmp_, ec);
  }
  void Write(const cv::Mat& mosaic) {
    if (tmp_.empty()) return;
    if (!writer_.isOpened()) {
      QuietOpenCvLog quiet;
      if (!writer_.open(tmp_, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 25.0, mosaic.size())) {
        throw Error(path_ + ": cannot open a video writer (MJPG; use a .avi name) (--video)");
      }
    }
    writer_.write(mosaic);
    ++frames_;
  }
  // The writers do not report a failed write (a full disk): the video counts as written when it
  // reads back with every frame.
  void Finish() {
    if (tmp_.empty()) return;
    writer_.release();
    int read = 0;
    {
      QuietOpenCvLog quiet;
      cv::VideoCapture check(tmp_);
      while (check.isOpened() && read <= frames_ && check.grab()) ++read;
    }
    if (read != frames_) {
      throw Error(path_ + ": the video is incomplete (" + std::to_string(read) + " of " + std::to_string(frames_) +
                  " frames read back; disk full?); not written (--video)");
    }
    std::error_code ec;
    fs::rename(tmp_, path_, ec);
    if (ec) throw Error(path_ + ": cannot write (" + ec.message() + ") (--video)");
    tmp_.clear();
  }

 private:
  std::string path_, tmp_;
  cv::VideoWriter writer_;
  int frames_ = 0;
};

}  // namespace

int RunView(const ViewOptions& o) {
  DatasetReader reader;
  reader.Open(o.dir);
  if (!reader.warning().empty()) std::cerr << "handtrack: warning: " << reader.warning() << "\n";
  const Rig& rig = reader.rig();
  const std::optional<std::string> dataset_model = reader.hand_model_path();
  const HandModel model = !o.model.empty() ? LoadHandModel(o.model)
                          : dataset_model ? LoadHandModel(*dataset_model)
                                          : DefaultHandModel();
  std::vector<FramePose> truth_poses;
  std::vector<SiteFrame> truth_sites;
  if (reader.has_pose_annotations()) truth_poses = reader.ReadPoseAnnotations();
  if (reader.has_pos3d()) truth_sites = reader.ReadPos3DAnnotations();
  std::vector<PoseRecord> estimates;
  if (!o.poses.empty()) estimates = ReadPosesCsv(o.poses);
  std::map<int, const PoseRecord*> estimate_of;
  for (const PoseRecord& r : estimates) estimate_of[r.frame] = &r;
  const auto detections = o.detections.empty() ? std::map<int, std::vector<Detection>>() : ReadDetectionsCsv(o.detections);

  PrepareOutFolder(o.out);
  Video video(o.video);
  HandKinematics truth(model), estimate(model);
  const int last = o.count > 0 ? std::min(reader.frame_count(), o.first + o.count) : reader.frame_count();
  int written = 0;
  try {
    for (int i = o.first; i < last; ++i) {
      const FrameSet frame = reader.ReadFrame(i);
      const bool has_truth = i < static_cast<int>(truth_poses.size());
      if (has_truth) truth.Update(truth_poses[i].pose);
      const auto it = estimate_of.find(frame.index);
      if (it != estimate_of.end()) estimate.Update(it->second->pose);
      std::vector<const Camera*> cameras;
      std::vector<cv::Mat> views = FrameViews(frame, rig, &cameras);
      for (size_t k = 0; k < views.size(); ++k) {
        const Camera& camera = *cameras[k];
        if (has_truth) {
          DrawModelOverlay(truth, camera, &views[k], /*draw_gaussians=*/false, kTruthColour);
        } else if (i < static_cast<int>(truth_sites.size())) {
          DrawSites(truth_sites[i], camera, kTruthColour, &views[k]);
        }
        if (it != estimate_of.end()) DrawModelOverlay(estimate, camera, &views[k], false, kEstimateColour);
        if (camera.kind == CameraKind::kDepth && detections.count(frame.index)) DrawDetections(detections.at(frame.index), &views[k]);
      }
      const cv::Mat mosaic = Mosaic(views);
      WritePng((fs::path(o.out) / FrameFileName(frame.index)).string(), mosaic);
      ++written;
      video.Write(mosaic);
    }
    video.Finish();
  } catch (const Error& e) {
    // Each mosaic on disk is whole (WritePng); the run is complete only when it exits 0.
    throw Error(std::string(e.what()) + "; " + std::to_string(written) + " of " + std::to_string(std::max(0, last - o.first)) +
                " mosaics written to " + o.out + (o.video.empty() ? "" : ", no video") + " (incomplete)");
  }
  std::cout << "wrote " << written << " mosaics to " << o.out << (o.video.empty() ? "" : " and " + o.video)
            << " (green: ground truth" << (estimates.empty() ? "" : ", blue: " + o.poses) << ")\n";
  return 0;
}

void AddViewCommand(CLI::App& app, Run* run) {
  auto o = std::make_shared<ViewOptions>();
  CLI::App* cmd = app.add_subcommand(
      "view", "Write one mosaic per frame of a dataset's cameras and colourised depth, with the "
              "ground-truth (green) and estimated (blue) skeletons drawn in");
  cmd->add_option("DIR", o->dir, "Dataset directory")->required();
  cmd->add_option("--poses", o->poses, "Poses file from `handtrack track` to overlay");
  cmd->add_option("--model", o->model, "Hand model for the skeletons (default: DIR/hand_model.yaml, else the built-in one)");
  cmd->add_option("--out", o->out,
                  "Directory for the mosaics (%06d.png, each written whole; the set is complete when "
                  "view exits 0, and a failed run says how many it wrote)")
      ->required();
  cmd->add_option("--detections", o->detections, "Detections file from `handtrack detect` to draw on the depth view (circles by finger)");
  cmd->add_option("--video", o->video,
                  "Also write the mosaics as an MJPG video (e.g. view.avi; written only when every frame "
                  "is in, through a temporary file)");
  cmd->add_option("--first", o->first, "First frame (position in the dataset)")->check(CLI::NonNegativeNumber);
  cmd->add_option("--count", o->count, "Number of frames (default: all)")->check(CLI::NonNegativeNumber);
  cmd->callback([run, o] { *run = [o] { return RunView(*o); }; });
}

}  // namespace handtrack::app
