#include "render/renderer.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <functional>
#include <memory>
#include <mutex>
#include <sstream>
#include <string>
#include <thread>

#include "handtrack/error.h"
#include "model/kinematics.h"
#include "render/scene.h"
#include "render/sensor_model.h"

namespace handtrack {
namespace {

using render::RasterTarget;

// ---- Validation --------------------------------------------------------------------------------

void Require(bool ok, const std::string& field, const std::string& rule, double value) {
  if (ok) return;
  std::ostringstream message;
  message << "RenderOptions: " << field << " must be " << rule << " (got " << value << ")";
  throw Error(message.str());
}

void ValidateOptions(const RenderOptions& o) {
  auto non_negative = [](double x) { return x >= 0.0; };  // also rejects NaN
  auto probability = [](double x) { return x >= 0.0 && x <= 1.0; };
  Require(non_negative(o.rgb_noise_sigma), "rgb_noise_sigma", ">= 0", o.rgb_noise_sigma);
  Require(non_negative(o.rgb_blur_sigma), "rgb_blur_sigma", ">= 0", o.rgb_blur_sigma);
  Require(non_negative(o.depth_noise_a_mm), "depth_noise_a_mm", ">= 0", o.depth_noise_a_mm);
  Require(non_negative(o.depth_noise_b_per_mm), "depth_noise_b_per_mm", ">= 0",
          o.depth_noise_b_per_mm);
  Require(o.depth_edge_threshold_mm > 0.0, "depth_edge_threshold_mm", "> 0",
          o.depth_edge_threshold_mm);
  Require(probability(o.flying_pixel_probability), "flying_pixel_probability", "in [0, 1]",
          o.flying_pixel_probability);
  Require(probability(o.edge_dropout_probability), "edge_dropout_probability", "in [0, 1]",
          o.edge_dropout_probability);
  Require(probability(o.dropout_fraction), "dropout_fraction", "in [0, 1]", o.dropout_fraction);
  Require(probability(o.grazing_dropout), "grazing_dropout", "in [0, 1]", o.grazing_dropout);
  Require(non_negative(o.depth_min_range_mm), "depth_min_range_mm", ">= 0",
          o.depth_min_range_mm);
  Require(o.depth_max_range_mm > o.depth_min_range_mm, "depth_max_range_mm",
          "> depth_min_range_mm", o.depth_max_range_mm);
  Require(o.motion_blur_subframes >= 1, "motion_blur_subframes", ">= 1",
          o.motion_blur_subframes);
  Require(o.forearm_length_mm > 0.0, "forearm_length_mm", "> 0", o.forearm_length_mm);
  Require(std::isfinite(o.wall_z_mm), "wall_z_mm", "finite", o.wall_z_mm);
  Require(std::isfinite(o.table_y_mm), "table_y_mm", "finite", o.table_y_mm);
  Require(non_negative(o.skin_brightness_variation), "skin_brightness_variation", ">= 0",
          o.skin_brightness_variation);
  Require(non_negative(o.skin_hue_variation), "skin_hue_variation", ">= 0",
          o.skin_hue_variation);
  Require(o.light_direction.allFinite() && o.light_direction.norm() > 0.0, "light_direction",
          "finite and non-zero", o.light_direction.norm());
  Require(non_negative(o.ambient), "ambient", ">= 0", o.ambient);
  Require(non_negative(o.diffuse), "diffuse", ">= 0", o.diffuse);
  Require(o.num_threads >= 0, "num_threads", ">= 0", o.num_threads);
}

void CheckFinite(const Pose& pose, const std::string& what) {
  for (int k = 0; k < kNumParams; ++k) {
    if (!std::isfinite(pose[k])) {
      throw Error("Renderer::Render: " + what + " parameter " + std::string(kParamNames[k]) +
                  " is not finite");
    }
  }
}

// ---- Colour ------------------------------------------------------------------------------------

// RGB in [0, 1] -> BGR in 8-bit levels, the layout of the images.
Eigen::Vector3f ToBgrLevels(const Eigen::Vector3d& rgb) {
  return (255.0 * Eigen::Vector3d(rgb.z(), rgb.y(), rgb.x())).cast<float>();
}

// The albedo of skin with variation v in [-1, 1]: brighter or darker, and a little redder or
// yellower, like the blotches and creases of real skin.
Eigen::Vector3f SkinAlbedo(const Eigen::Vector3d& base_rgb, double v, const RenderOptions& o) {
  Eigen::Vector3d rgb = base_rgb * (1.0 + o.skin_brightness_variation * v);
  rgb.x() *= 1.0 + o.skin_hue_variation * v;
  rgb.z() *= 1.0 - o.skin_hue_variation * v;
  return ToBgrLevels(rgb);
}

// Lambert + ambient shading under one distant light: albedo (ambient + diffuse max(0, n . l)).
std::vector<Eigen::Vector3f> Shade(const std::vector<Eigen::Vector3f>& albedo,
                                   const std::vector<Eigen::Vector3f>& normals,
                                   const RenderOptions& o) {
  const Eigen::Vector3f light = o.light_direction.normalized().cast<float>();
  std::vector<Eigen::Vector3f> colours(albedo.size());
  for (size_t i = 0; i < albedo.size(); ++i) {
    const float shade = static_cast<float>(o.ambient) +
                        static_cast<float>(o.diffuse) * std::max(0.0f, normals[i].dot(light));
    colours[i] = albedo[i] * shade;
  }
  return colours;
}

// ---- Execution ---------------------------------------------------------------------------------

// Runs fn(0) .. fn(n - 1) on up to `threads` threads (the caller's included).
void ParallelFor(int n, int threads, const std::function<void(int)>& fn) {
  const int hardware = std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  const int workers = std::clamp(threads > 0 ? threads : hardware, 1, std::max(1, n));
  std::atomic<int> next{0};
  auto work = [&] {
    for (int i = next++; i < n; i = next++) fn(i);
  };
  std::vector<std::thread> pool;
  for (int w = 1; w < workers; ++w) pool.emplace_back(work);
  work();
  for (std::thread& t : pool) t.join();
}

// A deep copy into `out`'s own pixels, reusing them when the sizes match.
void CopyInto(const RasterTarget& t, RasterTarget* out) {
  t.z.copyTo(out->z);
  t.colour.copyTo(out->colour);
  t.facing.copyTo(out->facing);
  t.surface.copyTo(out->surface);
}

}  // namespace

RenderOptions NoNoise() {
  RenderOptions o;
  o.rgb_noise_sigma = 0.0;
  o.rgb_blur_sigma = 0.0;
  o.depth_noise_a_mm = 0.0;
  o.depth_noise_b_per_mm = 0.0;
  o.flying_pixel_probability = 0.0;
  o.edge_dropout_probability = 0.0;
  o.dropout_fraction = 0.0;
  o.grazing_dropout = 0.0;
  return o;
}

// The scene at one pose, ready to rasterise: world-space vertices with normals and shaded colours.
struct Renderer::PosedScene {
  std::vector<Eigen::Vector3f> hand_vertices, hand_normals, hand_colours;
  std::vector<Eigen::Vector3f> forearm_vertices, forearm_normals, forearm_colours;
};

// The working images of one camera's render. Every field is overwritten before it is read.
struct Renderer::Scratch {
  RasterTarget target, subframe;
  cv::Mat exposure;
  render::SensorScratch sensor;
};

// Scratch buffers handed to whichever thread renders a camera, and taken back afterwards.
class Renderer::ScratchPool {
 public:
  std::unique_ptr<Scratch> Acquire() {
    std::lock_guard<std::mutex> lock(mutex_);
    if (free_.empty()) return std::make_unique<Scratch>();
    std::unique_ptr<Scratch> s = std::move(free_.back());
    free_.pop_back();
    return s;
  }
  void Release(std::unique_ptr<Scratch> s) {
    std::lock_guard<std::mutex> lock(mutex_);
    free_.push_back(std::move(s));
  }

 private:
  std::mutex mutex_;
  std::vector<std::unique_ptr<Scratch>> free_;
};

Renderer::Renderer(const HandModel& model, const Rig& rig, const RenderOptions& options,
                   std::uint64_t seed)
    : model_(model), rig_(rig), options_(options), seed_(seed),
      scratch_(std::make_shared<ScratchPool>()) {
  ValidateOptions(options_);
  if (model_.mesh.rest_vertices.empty() || model_.mesh.triangles.empty() ||
      model_.mesh.colour_variation.size() != model_.mesh.rest_vertices.size()) {
    throw Error("Renderer: hand model '" + model_.name + "' has no complete mesh");
  }
  for (const Camera& camera : rig_.cameras) {
    if (camera.width <= 0 || camera.height <= 0) {
      throw Error("Renderer: camera '" + camera.name + "' has a non-positive image size");
    }
  }

  for (float v : model_.mesh.colour_variation) {
    skin_albedo_.push_back(SkinAlbedo(model_.skin_rgb, v, options_));
  }

  if (options_.forearm) {
    render::ForearmMesh forearm = render::BuildForearm(model_, options_.forearm_length_mm);
    // A left hand is posed through a reflection (kinematics.h), which turns the winding over.
    if (model_.handedness == Handedness::kLeft) {
      for (Eigen::Vector3i& t : forearm.triangles) std::swap(t.y(), t.z());
    }
    // A bare forearm: the hand's skin, slightly darker and redder.
    const Eigen::Vector3d base = options_.forearm_rgb.value_or(
        model_.skin_rgb.cwiseProduct(Eigen::Vector3d(0.94, 0.86, 0.84)));
    for (float v : forearm.colour_variation) forearm_albedo_.push_back(SkinAlbedo(base, v, options_));
    forearm_rest_ = std::move(forearm.vertices);
    forearm_triangles_ = std::move(forearm.triangles);
  }

  render::BackgroundScene scene;
  scene.wall_z_mm = options_.wall_z_mm;
  scene.table_y_mm = options_.table_y_mm;
  scene.seed = render::HashSeed(seed_, 0x6261636bULL);  // "back": its own stream
  scene.light_direction = options_.light_direction.normalized();
  scene.ambient = options_.ambient;
  scene.diffuse = options_.diffuse;
  const int n = static_cast<int>(rig_.cameras.size());
  background_.resize(n);
  background_bgr_.resize(n);
  ParallelFor(n, options_.num_threads, [&](int i) {
    const Camera& camera = rig_.cameras[i];
    const bool depth = camera.kind == CameraKind::kDepth;
    // Colour is only seen by RGB cameras; the facing only matters to the depth sensor model.
    background_[i].Reset(camera.width, camera.height, /*with_colour=*/!depth,
                         /*with_facing=*/depth);
    if (options_.background) render::RenderBackground(camera, scene, &background_[i]);
    if (camera.kind == CameraKind::kRgb) background_[i].colour.convertTo(background_bgr_[i], CV_8UC3);
  });
}

const cv::Mat& Renderer::Background(int camera_index) const {
  if (camera_index < 0 || camera_index >= static_cast<int>(rig_.cameras.size())) {
    throw Error("Renderer::Background: no camera " + std::to_string(camera_index) + " in the rig");
  }
  return background_bgr_[camera_index];
}

Renderer::PosedScene Renderer::PoseScene(const Pose& pose) const {
  HandKinematics kinematics(model_);
  kinematics.Update(pose);
  PosedScene scene;
  scene.hand_vertices = kinematics.MeshVertices();
  scene.hand_normals = render::VertexNormals(scene.hand_vertices, model_.mesh.triangles);
  scene.hand_colours = Shade(skin_albedo_, scene.hand_normals, options_);
  if (options_.forearm) {
    // Rigidly attached to the palm bone.
    const Eigen::Affine3f palm_to_world = kinematics.BoneToWorld(0).cast<float>();
    scene.forearm_vertices.reserve(forearm_rest_.size());
    for (const Eigen::Vector3f& v : forearm_rest_) scene.forearm_vertices.push_back(palm_to_world * v);
    scene.forearm_normals = render::VertexNormals(scene.forearm_vertices, forearm_triangles_);
    scene.forearm_colours = Shade(forearm_albedo_, scene.forearm_normals, options_);
  }
  return scene;
}

void Renderer::RasteriseScene(int camera_index, const PosedScene& scene,
                              RasterTarget* target) const {
  const Camera& camera = rig_.cameras[camera_index];
  render::RasterMesh hand{&scene.hand_vertices, &model_.mesh.triangles, &scene.hand_colours,
                          &scene.hand_normals, render::kSurfaceHand};
  render::Rasterise(camera, hand, options_.cull_back_faces, target);
  if (options_.forearm) {
    render::RasterMesh forearm{&scene.forearm_vertices, &forearm_triangles_,
                               &scene.forearm_colours, &scene.forearm_normals,
                               render::kSurfaceForearm};
    render::Rasterise(camera, forearm, options_.cull_back_faces, target);
  }
}

void Renderer::RenderCamera(int camera_index, const std::vector<PosedScene>& subframes,
                            int frame_index, Scratch* scratch, RenderedFrame* out) const {
  const Camera& camera = rig_.cameras[camera_index];
  // The current pose is the last sub-frame; it alone gives the ground truth and the depth.
  RasterTarget& target = scratch->target;
  CopyInto(background_[camera_index], &target);
  RasteriseScene(camera_index, subframes.back(), &target);
  out->zbuffer[camera_index] = target.z.clone();
  out->hand_mask[camera_index] = target.surface == render::kSurfaceHand;  // 255 / 0

  // Independent noise per (seed, frame, camera), from its own generator: no shared state.
  cv::RNG rng(render::HashSeed(seed_, static_cast<std::uint64_t>(frame_index),
                               static_cast<std::uint64_t>(camera_index)));
  if (camera.kind == CameraKind::kDepth) {
    out->depth = render::SimulateDepthSensor(target, options_, camera.depth_unit_mm, rng,
                                             &scratch->sensor);
    return;
  }
  cv::Mat radiance = target.colour;
  if (subframes.size() > 1) {
    // Motion blur: the sensor integrates the light of the whole exposure.
    cv::Mat& sum = scratch->exposure;
    target.colour.copyTo(sum);
    for (size_t k = 0; k + 1 < subframes.size(); ++k) {
      CopyInto(background_[camera_index], &scratch->subframe);
      RasteriseScene(camera_index, subframes[k], &scratch->subframe);
      sum += scratch->subframe.colour;
    }
    sum *= 1.0 / static_cast<double>(subframes.size());
    radiance = sum;
  }
  out->rgb[camera_index] =
      render::SimulateRgbSensor(radiance, options_, rng, &scratch->sensor);
}

RenderedFrame Renderer::Render(const Pose& pose, int frame_index, const Pose* previous) const {
  CheckFinite(pose, "pose");
  if (previous != nullptr) CheckFinite(*previous, "previous pose");

  // Sub-frame poses from the previous pose (s = 0) to the current one (s = 1), both included.
  const int n = previous != nullptr ? options_.motion_blur_subframes : 1;
  std::vector<PosedScene> subframes;
  for (int k = 0; k < n; ++k) {
    const double s = n == 1 ? 1.0 : static_cast<double>(k) / (n - 1);
    subframes.push_back(PoseScene(n == 1 ? pose : Pose((1.0 - s) * *previous + s * pose)));
  }

  const int cameras = static_cast<int>(rig_.cameras.size());
  RenderedFrame frame;
  frame.rgb.resize(cameras);
  frame.hand_mask.resize(cameras);
  frame.zbuffer.resize(cameras);
  ParallelFor(cameras, options_.num_threads, [&](int i) {
    std::unique_ptr<Scratch> scratch = scratch_->Acquire();
    RenderCamera(i, subframes, frame_index, scratch.get(), &frame);
    scratch_->Release(std::move(scratch));
  });
  return frame;
}

}  // namespace handtrack
