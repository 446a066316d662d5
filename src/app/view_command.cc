// handtrack view: one mosaic per frame of every camera of a dataset plus its colourised depth, with
// the ground-truth skeleton and (optionally) an estimated one projected into every view.
#include <filesystem>
#include <map>
#include <iostream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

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

  std::filesystem::create_directories(o.out);
  cv::VideoWriter video;
  HandKinematics truth(model), estimate(model);
  const int last = o.count > 0 ? std::min(reader.frame_count(), o.first + o.count) : reader.frame_count();
  int written = 0;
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
    const std::string path = (std::filesystem::path(o.out) / FrameFileName(frame.index)).string();
    if (!cv::imwrite(path, mosaic)) throw Error(path + ": cannot write image");
    if (!o.video.empty()) {
      if (!video.isOpened() &&
          !video.open(o.video, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 25.0, mosaic.size())) {
        throw Error(o.video + ": cannot open a video writer (MJPG; use a .avi name)");
      }
      video.write(mosaic);
    }
    ++written;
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
  cmd->add_option("--out", o->out, "Directory for the mosaics (%06d.png)")->required();
  cmd->add_option("--detections", o->detections, "Detections file from `handtrack detect` to draw on the depth view (circles by finger)");
  cmd->add_option("--video", o->video, "Also write the mosaics as an MJPG video (e.g. view.avi)");
  cmd->add_option("--first", o->first, "First frame (position in the dataset)")->check(CLI::NonNegativeNumber);
  cmd->add_option("--count", o->count, "Number of frames (default: all)")->check(CLI::NonNegativeNumber);
  cmd->callback([run, o] { *run = [o] { return RunView(*o); }; });
}

}  // namespace handtrack::app
