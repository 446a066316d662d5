#include "render/rasteriser.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

namespace handtrack::render {
namespace {

// One vertex after projection: its pixel, 1/z, and its attributes divided by z, the quantities
// that are linear in the image under perspective projection.
struct ScreenVertex {
  bool valid = false;
  double u = 0.0, v = 0.0;
  double inv_z = 0.0;
  Eigen::Vector3d colour_over_z = Eigen::Vector3d::Zero();
  double facing_over_z = 0.0;
};

ScreenVertex ProjectVertex(const Camera& camera, const Eigen::Vector3d& centre,
                           const Eigen::Vector3f& world, const Eigen::Vector3f& colour,
                           const Eigen::Vector3f& normal) {
  ScreenVertex s;
  const Eigen::Vector3d p = world.cast<double>();
  Eigen::Vector2d pixel;
  if (!camera.Project(p, &pixel)) return s;
  const double z = camera.R.row(2).dot(p) + camera.t.z();
  // Lambert's cosine between the normal and the direction back to the camera: the foreshortening
  // that the depth sensor model turns into noise and dropout at grazing angles.
  const Eigen::Vector3d to_camera = (centre - p).normalized();
  const double facing = std::max(0.0, normal.cast<double>().dot(to_camera));
  s.valid = true;
  s.u = pixel.x();
  s.v = pixel.y();
  s.inv_z = 1.0 / z;
  s.colour_over_z = colour.cast<double>() * s.inv_z;
  s.facing_over_z = facing * s.inv_z;
  return s;
}

// Twice the signed area of triangle (a, b, p) in pixel coordinates (the edge function).
double Edge(const ScreenVertex& a, const ScreenVertex& b, double u, double v) {
  return (b.u - a.u) * (v - a.v) - (b.v - a.v) * (u - a.u);
}

void RasteriseTriangle(const ScreenVertex& a, const ScreenVertex& b, const ScreenVertex& c,
                       Surface surface, RasterTarget* t) {
  const double area = Edge(a, b, c.u, c.v);
  if (std::abs(area) < 1e-12) return;  // degenerate: seen edge-on
  const double inv_area = 1.0 / area;
  const int width = t->z.cols, height = t->z.rows;
  const int u0 = std::max(0, static_cast<int>(std::ceil(std::min({a.u, b.u, c.u}))));
  const int u1 = std::min(width - 1, static_cast<int>(std::floor(std::max({a.u, b.u, c.u}))));
  const int v0 = std::max(0, static_cast<int>(std::ceil(std::min({a.v, b.v, c.v}))));
  const int v1 = std::min(height - 1, static_cast<int>(std::floor(std::max({a.v, b.v, c.v}))));
  for (int v = v0; v <= v1; ++v) {
    float* z_row = t->z.ptr<float>(v);
    cv::Vec3f* colour_row = t->colour.empty() ? nullptr : t->colour.ptr<cv::Vec3f>(v);
    float* facing_row = t->facing.empty() ? nullptr : t->facing.ptr<float>(v);
    std::uint8_t* surface_row = t->surface.ptr<std::uint8_t>(v);
    for (int u = u0; u <= u1; ++u) {
      // Barycentric coordinates; a pixel on an edge belongs to both triangles (harmless with a
      // depth test, and it leaves no cracks between neighbours).
      const double la = Edge(b, c, u, v) * inv_area;
      const double lb = Edge(c, a, u, v) * inv_area;
      const double lc = 1.0 - la - lb;
      if (la < 0.0 || lb < 0.0 || lc < 0.0) continue;
      const double inv_z = la * a.inv_z + lb * b.inv_z + lc * c.inv_z;
      const double z = 1.0 / inv_z;
      if (z_row[u] != 0.0f && !(z < z_row[u])) continue;
      z_row[u] = static_cast<float>(z);
      surface_row[u] = surface;
      if (colour_row != nullptr) {
        const Eigen::Vector3d colour =
            (la * a.colour_over_z + lb * b.colour_over_z + lc * c.colour_over_z) * z;
        colour_row[u] = cv::Vec3f(static_cast<float>(colour.x()), static_cast<float>(colour.y()),
                                  static_cast<float>(colour.z()));
      }
      if (facing_row != nullptr) {
        facing_row[u] = static_cast<float>(std::min(
            1.0, (la * a.facing_over_z + lb * b.facing_over_z + lc * c.facing_over_z) * z));
      }
    }
  }
}

}  // namespace

void RasterTarget::Reset(int width, int height, bool with_colour, bool with_facing) {
  z = cv::Mat::zeros(height, width, CV_32FC1);
  colour = with_colour ? cv::Mat::zeros(height, width, CV_32FC3) : cv::Mat();
  facing = with_facing ? cv::Mat::zeros(height, width, CV_32FC1) : cv::Mat();
  surface = cv::Mat(height, width, CV_8UC1, cv::Scalar(kSurfaceNone));
}

void Rasterise(const Camera& camera, const RasterMesh& mesh, bool cull_back_faces,
               RasterTarget* target) {
  const std::vector<Eigen::Vector3f>& vertices = *mesh.vertices;
  const Eigen::Vector3d centre = camera.Centre();
  std::vector<ScreenVertex> screen(vertices.size());
  for (size_t i = 0; i < vertices.size(); ++i) {
    screen[i] = ProjectVertex(camera, centre, vertices[i], (*mesh.colours)[i], (*mesh.normals)[i]);
  }
  for (const Eigen::Vector3i& tri : *mesh.triangles) {
    const ScreenVertex& a = screen[tri.x()];
    const ScreenVertex& b = screen[tri.y()];
    const ScreenVertex& c = screen[tri.z()];
    if (!a.valid || !b.valid || !c.valid) continue;
    // Counter-clockwise from outside in a right-handed camera frame with y down shows up as a
    // negative edge function in pixel coordinates: a positive one faces away from the camera.
    if (cull_back_faces && Edge(a, b, c.u, c.v) > 0.0) continue;
    RasteriseTriangle(a, b, c, mesh.surface, target);
  }
}

std::vector<Eigen::Vector3f> VertexNormals(const std::vector<Eigen::Vector3f>& vertices,
                                           const std::vector<Eigen::Vector3i>& triangles) {
  std::vector<Eigen::Vector3f> normals(vertices.size(), Eigen::Vector3f::Zero());
  for (const Eigen::Vector3i& t : triangles) {
    // The cross product's length is twice the area: the sum weights each triangle by its area.
    const Eigen::Vector3f n =
        (vertices[t.y()] - vertices[t.x()]).cross(vertices[t.z()] - vertices[t.x()]);
    for (int k = 0; k < 3; ++k) normals[t[k]] += n;
  }
  for (Eigen::Vector3f& n : normals) {
    const float length = n.norm();
    n = length > 0.0f ? Eigen::Vector3f(n / length) : Eigen::Vector3f(0.0f, 0.0f, -1.0f);
  }
  return normals;
}

}  // namespace handtrack::render
