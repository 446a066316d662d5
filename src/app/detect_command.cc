// handtrack detect: the discriminative stage (paper Section 5) on a dataset's depth images or on
// one depth PNG of any depth camera. Writes one row per fingertip candidate and, beside it, the
// palm frame of every frame.
#include <cmath>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <memory>
#include <sstream>
#include <opencv2/imgcodecs.hpp>

#include "app/commands.h"
#include "common/yaml.h"
#include "discriminative/discriminative_config.h"
#include "discriminative/discriminative_estimator.h"
#include "gpu/backend.h"
#include "gpu/context.h"
#include "handtrack/error.h"
#include "io/dataset.h"
#include "model/model_io.h"

namespace handtrack::app {
namespace {

struct DetectOptions {
  std::string dir;
  std::string depth_png;
  double fx = 0, fy = 0, cx = NAN, cy = NAN;
  double depth_scale = 1.0;
  std::vector<double> box;
  std::string out;
  std::string palm_out;
  std::string model;
  std::string detector;
  std::string config;
  std::string backend = "cpu";
  int frames = 0;
};

std::string DefaultPalmPath(const std::string& out) {
  std::filesystem::path p(out);
  const std::string stem = p.extension() == ".csv" ? p.stem().string() : p.filename().string();
  return (p.parent_path() / (stem + ".palm.csv")).string();
}

Camera SingleImageCamera(const DetectOptions& o, const cv::Mat& depth) {
  const auto bad = [](double v) { return !std::isfinite(v); };
  if (bad(o.fx) || bad(o.fy) || o.fx <= 0 || o.fy <= 0) {
    throw Error("--fx/--fy: focal lengths must be positive pixels (got " + std::to_string(o.fx) +
                ", " + std::to_string(o.fy) + ")");
  }
  if (bad(o.cx) || bad(o.cy)) throw Error("--cx/--cy: the principal point is required (pixels)");
  if (bad(o.depth_scale) || o.depth_scale <= 0) {
    throw Error("--depth-scale: must be positive millimetres per depth unit");
  }
  Camera camera = PinholeDepthCamera("depth", depth.cols, depth.rows, o.fx, o.fy, o.cx, o.cy);
  camera.depth_unit_mm = o.depth_scale;
  return camera;
}

std::string DescribeImage(const cv::Mat& image) {
  const int bits = image.depth() == CV_8U ? 8 : image.depth() == CV_16U ? 16 : 32;
  return std::to_string(bits) + "-bit " + std::to_string(image.channels()) + "-channel";
}

cv::Mat ReadDepthPng(const std::string& path) {
  if (!std::filesystem::exists(path)) throw Error(path + ": no such file (--depth)");
  const cv::Mat image = cv::imread(path, cv::IMREAD_UNCHANGED);
  if (image.empty()) throw Error(path + ": cannot decode the image (--depth expects a 16-bit PNG)");
  if (image.type() != CV_16UC1) {
    throw Error(path + ": expected a 16-bit single-channel depth PNG, got " + DescribeImage(image));
  }
  return image;
}

// Both files are written to temporaries and renamed over --out and --palm-out by Close, after
// every frame: a failure on the way (a frame that does not decode, a full disk) leaves neither
// half written, and files from an earlier run as they were.
class Writers {
 public:
  Writers(const std::string& out, const std::string& palm_out)
      : det_file_(out, "--out"), palm_file_(palm_out, "--palm-out"), det_(det_file_.stream()),
        palm_(palm_file_.stream()) {
    det_ << "frame,u,v,x_mm,y_mm,z_mm,score,finger\n";
    palm_ << "frame,hand,x_mm,y_mm,z_mm,finger_axis_x,finger_axis_y,finger_axis_z,"
             "normal_x,normal_y,normal_z,confidence,retrieval_distance_mm,fixed_fingers\n";
    det_ << std::setprecision(6);
    palm_ << std::setprecision(6);
  }
  void Write(int frame, const DiscriminativeResult& r) {
    for (size_t i = 0; i < r.candidates.size(); ++i) {
      const FingertipCandidate& c = r.candidates[i];
      const int label = i < r.labels.size() ? r.labels[i] : -1;
      det_ << frame << ',' << c.pixel.x << ',' << c.pixel.y << ',' << c.position_mm.x() << ','
           << c.position_mm.y() << ',' << c.position_mm.z() << ',' << c.score << ',' << label << '\n';
    }
    palm_ << frame << ',' << (r.palm ? 1 : 0);
    if (r.palm) {
      const PalmFrame& p = *r.palm;
      std::string fixed;
      for (int f = 0; f < kNumFingers; ++f) {
        if (r.retrieval.fixed[f]) fixed += (fixed.empty() ? "" : ";") + std::string(kFingerNames[f]);
      }
      palm_ << ',' << p.origin.x() << ',' << p.origin.y() << ',' << p.origin.z() << ','
            << p.finger_axis().x() << ',' << p.finger_axis().y() << ',' << p.finger_axis().z() << ','
            << p.normal().x() << ',' << p.normal().y() << ',' << p.normal().z() << ',' << p.confidence
            << ',' << (r.retrieval.valid ? r.retrieval.distance : -1.0) << ',' << fixed << '\n';
    } else {
      palm_ << ",,,,,,,,,,,,\n";
    }
    // A full disk stops the run at once, not after the last frame.
    det_file_.Check();
    palm_file_.Check();
  }
  // Both are checked before either is renamed.
  void Close() {
    det_file_.Flush();
    palm_file_.Flush();
    det_file_.Commit();
    palm_file_.Commit();
  }

 private:
  yaml::AtomicFile det_file_, palm_file_;
  std::ostream& det_;
  std::ostream& palm_;
};

Backend OpenBackend(const std::string& name, std::unique_ptr<gpu::Context>* context) {
  const Backend wanted = ParseBackend(name);
  if (wanted == Backend::kCpu) return Backend::kCpu;
  try {
    *context = std::make_unique<gpu::Context>(gpu::ContextOptions::FromEnvironment());
  } catch (const Error&) {
    if (wanted == Backend::kVulkan) throw;
    return Backend::kCpu;
  }
  if (wanted == Backend::kAuto && (*context)->info().type == "cpu") {
    context->reset();
    return Backend::kCpu;
  }
  return Backend::kVulkan;
}

int RunDetect(const DetectOptions& o) {
  if (o.out.empty()) throw Error("--out: the detections file is required");
  const std::string palm_out = o.palm_out.empty() ? DefaultPalmPath(o.out) : o.palm_out;
  if (std::filesystem::path(palm_out).lexically_normal() == std::filesystem::path(o.out).lexically_normal()) {
    throw Error("--palm-out: " + palm_out + " is the --out file too; give the palm frames a file of their own");
  }
  if (o.dir.empty() == o.depth_png.empty()) {
    throw Error("give either a dataset DIR or --depth PNG (with --fx --fy --cx --cy)");
  }
  if (o.frames < 0) throw Error("--frames: must be >= 0");
  DiscriminativeOptions options;
  if (!o.box.empty()) options.segmentation.box = ParseWorkspaceBox(o.box, "--box");
  // Check the input before the (slower) databases and detector are set up.
  cv::Mat single;
  Camera single_camera;
  DatasetReader reader;
  if (!o.depth_png.empty()) {
    single = ReadDepthPng(o.depth_png);
    single_camera = SingleImageCamera(o, single);
  } else {
    reader.Open(o.dir, FrameSelection::kAll);
    if (!reader.has_depth()) throw Error(o.dir + "/rig.yaml: the rig has no depth camera");
  }
  const DetectorModel detector = o.detector.empty() ? DefaultDetectorModel() : LoadDetectorModel(o.detector);
  const DiscriminativeOptions defaults = o.config.empty() ? DefaultDiscriminativeConfig()
                                                          : LoadDiscriminativeConfig(o.config);
  const std::optional<WorkspaceBox> box = options.segmentation.box;
  options = defaults;
  if (box) options.segmentation.box = box;
  HandModel model;
  if (!o.model.empty()) model = LoadHandModel(o.model);
  else if (!o.dir.empty() && reader.hand_model_path()) model = LoadHandModel(*reader.hand_model_path());
  else model = DefaultHandModel();
  std::unique_ptr<gpu::Context> context;
  const Backend backend = OpenBackend(o.backend, &context);
  DiscriminativeEstimator estimator(model, detector, options, backend, context.get());

  Writers writers(o.out, palm_out);
  int frames = 0, hands = 0, candidates = 0;
  double total_ms = 0;
  const auto record = [&](int index, const DiscriminativeResult& r) {
    writers.Write(index, r);
    ++frames;
    hands += r.palm.has_value();
    candidates += static_cast<int>(r.candidates.size());
    total_ms += r.times.total_ms;
  };
  if (!single.empty()) {
    record(0, estimator.Estimate(single, single_camera));
  } else {
    const Camera& camera = reader.rig().cameras[reader.rig().DepthCameraIndex()];
    const int n = o.frames > 0 ? std::min(o.frames, reader.frame_count()) : reader.frame_count();
    for (int i = 0; i < n; ++i) {
      const FrameSet set = reader.ReadFrame(i);
      if (!set.depth_present) {
        record(reader.frame_index(i), DiscriminativeResult());
        continue;
      }
      record(reader.frame_index(i), estimator.Estimate(set.depth, camera));
    }
  }
  writers.Close();
  std::cout << "detect: " << frames << " frame(s), hand in " << hands << ", " << candidates
            << " fingertip candidate(s); " << std::fixed << std::setprecision(2)
            << (frames ? total_ms / frames : 0.0) << " ms per frame (" << BackendName(backend)
            << "); wrote " << o.out << " and " << palm_out << "\n";
  return 0;
}

}  // namespace

void AddDetectCommand(CLI::App& app, Run* run) {
  auto o = std::make_shared<DetectOptions>();
  CLI::App* cmd = app.add_subcommand(
      "detect",
      "the discriminative stage on depth: hand segmentation, palm frame, fingertip candidates, "
      "finger labels from the per-finger pose databases. Writes DETECTIONS.csv with the header "
      "frame,u,v,x_mm,y_mm,z_mm,score,finger (one row per candidate; score: the detector's, the "
      "log-odds of its second stage that the candidate is a fingertip, or the SVM score for a model "
      "without one; finger 0 = thumb .. 4 = little, -1 = unlabelled; x,y,z in the depth camera's "
      "frame, mm) and PALM.csv with one row "
      "per frame: frame,hand,x_mm,y_mm,z_mm (palm centre), finger axis, palm normal (toward the "
      "camera), confidence, retrieval distance (mm, -1 = none), the fixed fingers");
  cmd->add_option("dir", o->dir, "dataset directory (docs/formats.md layout); or use --depth");
  cmd->add_option("--depth", o->depth_png,
                  "one 16-bit depth PNG of any size (frame 0); needs --fx --fy --cx --cy");
  cmd->add_option("--fx", o->fx, "single image: focal length x, pixels");
  cmd->add_option("--fy", o->fy, "single image: focal length y, pixels");
  cmd->add_option("--cx", o->cx, "single image: principal point x, pixels");
  cmd->add_option("--cy", o->cy, "single image: principal point y, pixels");
  cmd->add_option("--depth-scale", o->depth_scale, "single image: millimetres per depth unit")
      ->default_val(1.0);
  cmd->add_option("--box", o->box,
                  "workspace box xmin ymin zmin xmax ymax zmax in the depth camera's frame, mm "
                  "(overrides --config); default: the hand is the nearest blob in depth")
      ->expected(6);
  cmd->add_option("--out", o->out, "DETECTIONS.csv to write")->required();
  cmd->add_option("--palm-out", o->palm_out, "palm frames CSV (default: DETECTIONS.palm.csv)");
  cmd->add_option("--detector", o->detector,
                  "fingertip detector model (train-detector --out; default: the shipped one)");
  cmd->add_option("--config", o->config,
                  "parameters of the stage (layout: config/discriminative.yaml; default: built in)");
  cmd->add_option("--model", o->model,
                  "hand model for the finger databases (default: the dataset's hand_model.yaml, "
                  "else the built-in model)");
  cmd->add_option("--backend", o->backend, "HOG + SVM on auto | cpu | vulkan")->default_val("cpu");
  cmd->add_option("--frames", o->frames, "dataset: at most this many frames (0 = all)");
  cmd->callback([o, run] { *run = [o] { return RunDetect(*o); }; });
}

}  // namespace handtrack::app
