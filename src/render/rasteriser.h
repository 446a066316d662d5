#pragma once

// A small software z-buffer triangle rasteriser: the only place the renderer turns geometry into
// pixels. No OpenGL, so it runs the same on every machine and in CI, and its output is exactly
// reproducible.

#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

#include "rig/camera.h"

namespace handtrack::render {

// What one pixel of a RasterTarget shows.
enum Surface : std::uint8_t { kSurfaceNone = 0, kSurfaceBackground = 1, kSurfaceHand = 2,
                              kSurfaceForearm = 3 };

// A triangle mesh in world coordinates (mm) with one colour and one unit normal per vertex.
// Triangles are counter-clockwise seen from outside (the HandMesh convention).
struct RasterMesh {
  const std::vector<Eigen::Vector3f>* vertices = nullptr;
  const std::vector<Eigen::Vector3i>* triangles = nullptr;
  const std::vector<Eigen::Vector3f>* colours = nullptr;  // BGR, 8-bit levels as floats
  const std::vector<Eigen::Vector3f>* normals = nullptr;  // unit, world frame
  Surface surface = kSurfaceHand;
};

// The per-pixel buffers the rasteriser writes into. All have the camera's size, except that
// colour or facing may be empty: then they are not computed (an RGB camera needs no facing, a
// depth camera no colour).
struct RasterTarget {
  cv::Mat z;        // CV_32FC1 camera-frame z of the nearest surface, mm; 0 = nothing
  cv::Mat colour;   // CV_32FC3 BGR in 8-bit levels (unclipped floats), or empty
  cv::Mat facing;   // CV_32FC1 cos of the angle between surface normal and line of sight, [0, 1],
                    // or empty
  cv::Mat surface;  // CV_8UC1 Surface of the nearest surface

  // Allocates and clears (z = 0, surface = none, colour = 0, facing = 0); colour and facing only
  // when asked for.
  void Reset(int width, int height, bool with_colour = true, bool with_facing = true);
};

// Rasterises `mesh` into `target` with a depth test against what is already there (z = 0 counts
// as empty, so a target pre-filled with a background works). Vertices are projected with
// Camera::Project, lens distortion included; a triangle with a vertex not in front of the camera
// is skipped (never clipped: the hand is never that close to a lens). Pixels are sampled at
// integer coordinates (OpenCV's convention: the centre of pixel (u, v) is (u, v)). Depth and the
// attributes are interpolated perspective-correctly: 1/z and attribute/z are linear in the image.
// With `cull_back_faces`, triangles facing away from the camera are skipped (correct for closed
// meshes, and about twice as fast).
void Rasterise(const Camera& camera, const RasterMesh& mesh, bool cull_back_faces,
               RasterTarget* target);

// Unit per-vertex normals of a closed triangle mesh: the area-weighted mean of the normals of the
// triangles around each vertex (counter-clockwise from outside, so they point outward).
std::vector<Eigen::Vector3f> VertexNormals(const std::vector<Eigen::Vector3f>& vertices,
                                           const std::vector<Eigen::Vector3i>& triangles);

}  // namespace handtrack::render
