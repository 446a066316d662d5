#pragma once

// The static parts of a synthetic scene: the forearm's mesh and the textured wall and table
// behind the hand. Internal to the renderer (render/renderer.h).

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "model/hand_model.h"
#include "render/rasteriser.h"
#include "rig/camera.h"

namespace handtrack::render {

// A closed triangle mesh in the palm frame, counter-clockwise from outside.
struct ForearmMesh {
  std::vector<Eigen::Vector3f> vertices;
  std::vector<Eigen::Vector3i> triangles;
  std::vector<float> colour_variation;  // per vertex, in [-1, 1]
};

// A tapered elliptic cylinder with flat caps from just inside the palm (y = +8 mm) to
// y = -length along the palm frame's -y axis, its cross-section sized from the palm.
ForearmMesh BuildForearm(const HandModel& model, double length_mm);

// The planes behind the hand, in world coordinates.
struct BackgroundScene {
  double wall_z_mm = 950.0;   // the plane z = wall_z_mm, facing the cameras (normal -z)
  double table_y_mm = 300.0;  // the plane y = table_y_mm, facing up (normal -y)
  std::uint64_t seed = 0;     // picks the texture
  Eigen::Vector3d light_direction = Eigen::Vector3d(0, 0, -1);  // unit, toward the light
  double ambient = 0.45;
  double diffuse = 0.55;
};

// Ray-casts `scene` through every pixel of `camera` (lens distortion inverted) into `target`,
// which Reset has cleared: z, surface = kSurfaceBackground where a plane is hit, and the shaded
// colour and the facing where the target has them.
void RenderBackground(const Camera& camera, const BackgroundScene& scene, RasterTarget* target);

// A deterministic 64-bit mix of several values (SplitMix64 steps): seeds for per-frame,
// per-camera random streams and for the texture's lattice.
std::uint64_t HashSeed(std::uint64_t a, std::uint64_t b = 0, std::uint64_t c = 0,
                       std::uint64_t d = 0);

}  // namespace handtrack::render
