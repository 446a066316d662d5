#include "render/scene.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numbers>

namespace handtrack::render {
namespace {

// ---- Forearm -----------------------------------------------------------------------------------

constexpr int kForearmSegments = 24;  // around
constexpr int kForearmRings = 9;      // along, both ends included
constexpr double kForearmTopY = 8.0;  // starts inside the palm, so no gap shows at the wrist
constexpr double kForearmTaper = 1.25;

// Makes every triangle of a convex closed mesh counter-clockwise from outside: its normal must
// point away from an interior point (the mean of the vertices).
void OrientOutward(ForearmMesh* mesh) {
  Eigen::Vector3f interior = Eigen::Vector3f::Zero();
  for (const Eigen::Vector3f& v : mesh->vertices) interior += v;
  interior /= static_cast<float>(mesh->vertices.size());
  for (Eigen::Vector3i& t : mesh->triangles) {
    const Eigen::Vector3f& a = mesh->vertices[t.x()];
    const Eigen::Vector3f n = (mesh->vertices[t.y()] - a).cross(mesh->vertices[t.z()] - a);
    const Eigen::Vector3f centroid =
        (a + mesh->vertices[t.y()] + mesh->vertices[t.z()]) / 3.0f;
    if (n.dot(centroid - interior) < 0.0f) std::swap(t.y(), t.z());
  }
}

// ---- Background texture ------------------------------------------------------------------------

// Uniform in [0, 1) from a lattice point and a stream: the values of the value-noise lattice.
double LatticeValue(std::int64_t ix, std::int64_t iy, std::uint64_t stream) {
  const std::uint64_t h =
      HashSeed(stream, static_cast<std::uint64_t>(ix), static_cast<std::uint64_t>(iy));
  return static_cast<double>(h >> 11) * (1.0 / 9007199254740992.0);  // 53 bits
}

// Value noise: the lattice values at the four corners of the unit cell around (x, y), blended
// with smoothstep weights, so it is continuous with a continuous gradient. In [0, 1].
double ValueNoise(double x, double y, std::uint64_t stream) {
  const double fx = std::floor(x), fy = std::floor(y);
  const auto ix = static_cast<std::int64_t>(fx), iy = static_cast<std::int64_t>(fy);
  auto smooth = [](double t) { return t * t * (3.0 - 2.0 * t); };
  const double sx = smooth(x - fx), sy = smooth(y - fy);
  const double v00 = LatticeValue(ix, iy, stream), v10 = LatticeValue(ix + 1, iy, stream);
  const double v01 = LatticeValue(ix, iy + 1, stream), v11 = LatticeValue(ix + 1, iy + 1, stream);
  return (v00 * (1 - sx) + v10 * sx) * (1 - sy) + (v01 * (1 - sx) + v11 * sx) * sy;
}

// Fractal (multi-scale) noise: octaves of value noise, each at half the scale and half the
// amplitude of the one before, starting at `scale_mm`. Normalised to [0, 1].
double MultiScaleNoise(double x_mm, double y_mm, double scale_mm, int octaves,
                       std::uint64_t stream) {
  double sum = 0.0, amplitude = 1.0, total = 0.0, scale = scale_mm;
  for (int o = 0; o < octaves; ++o) {
    sum += amplitude * ValueNoise(x_mm / scale, y_mm / scale, HashSeed(stream, o));
    total += amplitude;
    amplitude *= 0.5;
    scale *= 0.5;
  }
  return sum / total;
}

// HSV (hue in degrees, saturation and value in [0, 1]) to BGR in 8-bit levels.
Eigen::Vector3d HsvToBgr(double hue, double saturation, double value) {
  const double c = value * saturation;
  const double h = std::fmod(hue, 360.0) / 60.0;
  const double x = c * (1.0 - std::abs(std::fmod(h, 2.0) - 1.0));
  double r = 0, g = 0, b = 0;
  if (h < 1) { r = c; g = x; } else if (h < 2) { r = x; g = c; } else if (h < 3) { g = c; b = x; }
  else if (h < 4) { g = x; b = c; } else if (h < 5) { r = x; b = c; } else { r = c; b = x; }
  const double m = value - c;
  return 255.0 * Eigen::Vector3d(b + m, g + m, r + m);
}

// Albedo of the wall at world (x, y): a blue-green-grey surface whose hue drifts slowly (hues
// 110-230 degrees, far from skin's 0-50), with mottling at scales from 20 cm down to a few mm.
Eigen::Vector3d WallAlbedo(double x, double y, std::uint64_t seed) {
  const double hue = 110.0 + 120.0 * MultiScaleNoise(x, y, 400.0, 3, HashSeed(seed, 1));
  const double saturation = 0.2 + 0.35 * MultiScaleNoise(x, y, 150.0, 3, HashSeed(seed, 2));
  const double value = 0.35 + 0.55 * MultiScaleNoise(x, y, 120.0, 5, HashSeed(seed, 3));
  return HsvToBgr(hue, saturation, value);
}

// Albedo of the table at world (x, z): a grey-green desk mat with fine grain.
Eigen::Vector3d TableAlbedo(double x, double z, std::uint64_t seed) {
  const double hue = 150.0 + 50.0 * MultiScaleNoise(x, z, 300.0, 2, HashSeed(seed, 4));
  const double saturation = 0.12 + 0.18 * MultiScaleNoise(x, z, 100.0, 2, HashSeed(seed, 5));
  const double value = 0.3 + 0.4 * MultiScaleNoise(x, z, 60.0, 5, HashSeed(seed, 6));
  return HsvToBgr(hue, saturation, value);
}

// The normalised image coordinates (x/z, y/z) whose distorted projection is pixel (u, v): the
// inverse of OpenCV's distortion (rig/camera.h) by fixed-point iteration, as cv::undistortPoints
// does; exact after one step without distortion.
Eigen::Vector2d UndistortPixel(const Camera& camera, double u, double v) {
  const Eigen::Vector3d xd3 = camera.K.inverse() * Eigen::Vector3d(u, v, 1.0);
  const Eigen::Vector2d xd(xd3.x() / xd3.z(), xd3.y() / xd3.z());
  const auto& d = camera.distortion;
  Eigen::Vector2d x = xd;
  for (int i = 0; i < 20; ++i) {
    const double r2 = x.squaredNorm();
    const double radial = 1.0 + r2 * (d(0) + r2 * (d(1) + r2 * d(4)));
    const Eigen::Vector2d tangential(2.0 * d(2) * x.x() * x.y() + d(3) * (r2 + 2.0 * x.x() * x.x()),
                                     d(2) * (r2 + 2.0 * x.y() * x.y()) + 2.0 * d(3) * x.x() * x.y());
    x = (xd - tangential) / radial;
  }
  return x;
}

}  // namespace

std::uint64_t HashSeed(std::uint64_t a, std::uint64_t b, std::uint64_t c, std::uint64_t d) {
  auto mix = [](std::uint64_t z) {
    z += 0x9e3779b97f4a7c15ULL;
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  };
  return mix(mix(mix(mix(a) ^ b) ^ c) ^ d);
}

ForearmMesh BuildForearm(const HandModel& model, double length_mm) {
  const double half_width = 0.72 * model.palm_half_extents.x();
  const double half_thickness = 1.35 * model.palm_half_extents.z();
  const double centre_x = model.palm_centre.x();
  ForearmMesh mesh;
  for (int ring = 0; ring < kForearmRings; ++ring) {
    const double s = static_cast<double>(ring) / (kForearmRings - 1);  // 0 wrist .. 1 elbow
    const double y = kForearmTopY - s * (kForearmTopY + length_mm);
    const double grow = 1.0 + (kForearmTaper - 1.0) * s;
    for (int j = 0; j < kForearmSegments; ++j) {
      const double theta = 2.0 * std::numbers::pi * j / kForearmSegments;
      mesh.vertices.emplace_back(static_cast<float>(centre_x + grow * half_width * std::cos(theta)),
                                 static_cast<float>(y),
                                 static_cast<float>(grow * half_thickness * std::sin(theta)));
      // A smooth, blotchy variation of the skin (veins, freckles at the scale of centimetres).
      mesh.colour_variation.push_back(
          static_cast<float>(0.6 * std::sin(0.11 * y + 2.0 * theta) * std::cos(3.0 * theta)));
    }
  }
  auto at = [](int ring, int j) { return ring * kForearmSegments + (j % kForearmSegments); };
  for (int ring = 0; ring + 1 < kForearmRings; ++ring) {
    for (int j = 0; j < kForearmSegments; ++j) {
      mesh.triangles.emplace_back(at(ring, j), at(ring, j + 1), at(ring + 1, j + 1));
      mesh.triangles.emplace_back(at(ring, j), at(ring + 1, j + 1), at(ring + 1, j));
    }
  }
  // Flat caps: a centre vertex at each end, fanned to its ring.
  for (int end = 0; end < 2; ++end) {
    const int ring = end == 0 ? 0 : kForearmRings - 1;
    const int centre = static_cast<int>(mesh.vertices.size());
    mesh.vertices.emplace_back(static_cast<float>(centre_x), mesh.vertices[at(ring, 0)].y(), 0.0f);
    mesh.colour_variation.push_back(0.0f);
    for (int j = 0; j < kForearmSegments; ++j) {
      mesh.triangles.emplace_back(centre, at(ring, j), at(ring, j + 1));
    }
  }
  OrientOutward(&mesh);
  return mesh;
}

void RenderBackground(const Camera& camera, const BackgroundScene& scene, RasterTarget* target) {
  const Eigen::Vector3d centre = camera.Centre();
  const Eigen::Matrix3d camera_to_world = camera.R.transpose();
  const Eigen::Vector3d wall_normal(0, 0, -1), table_normal(0, -1, 0);
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      const Eigen::Vector2d xn = UndistortPixel(camera, u, v);
      // World ray centre + s * dir; the camera-frame z of the point at parameter s is s.
      const Eigen::Vector3d dir = camera_to_world * Eigen::Vector3d(xn.x(), xn.y(), 1.0);
      const double s_wall = dir.z() > 1e-9 ? (scene.wall_z_mm - centre.z()) / dir.z() : -1.0;
      const double s_table = dir.y() > 1e-9 ? (scene.table_y_mm - centre.y()) / dir.y() : -1.0;
      const bool wall = s_wall > 0.0 && (s_table <= 0.0 || s_wall <= s_table);
      const bool table = !wall && s_table > 0.0;
      if (!wall && !table) continue;
      const double s = wall ? s_wall : s_table;
      const Eigen::Vector3d p = centre + s * dir;
      const Eigen::Vector3d& normal = wall ? wall_normal : table_normal;
      target->z.at<float>(v, u) = static_cast<float>(s);
      target->surface.at<std::uint8_t>(v, u) = kSurfaceBackground;
      if (!target->colour.empty()) {
        const Eigen::Vector3d albedo =
            wall ? WallAlbedo(p.x(), p.y(), scene.seed) : TableAlbedo(p.x(), p.z(), scene.seed);
        const double shade =
            scene.ambient + scene.diffuse * std::max(0.0, normal.dot(scene.light_direction));
        const Eigen::Vector3d colour = albedo * shade;
        target->colour.at<cv::Vec3f>(v, u) =
            cv::Vec3f(static_cast<float>(colour.x()), static_cast<float>(colour.y()),
                      static_cast<float>(colour.z()));
      }
      if (!target->facing.empty()) {
        target->facing.at<float>(v, u) = static_cast<float>(-normal.dot(dir.normalized()));
      }
    }
  }
}

}  // namespace handtrack::render
