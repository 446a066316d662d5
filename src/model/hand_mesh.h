#pragma once

#include <Eigen/Core>
#include <array>
#include <vector>

namespace handtrack {

struct HandModel;

// The skinned surface of the hand, used for display and for rendering synthetic data (never by the
// tracker's energy). Vertices are stored in the rest pose, in the hand's local (palm) frame, and are
// posed by linear blend skinning with at most two bones per vertex.
struct HandMesh {
  struct Skin {
    std::array<int, 2> bone{-1, -1};
    std::array<float, 2> weight{0.f, 0.f};              // sum to 1
  };
  std::vector<Eigen::Vector3f> rest_vertices;           // local frame, rest pose, mm
  // Counter-clockwise seen from outside the posed (world) mesh. A left hand is posed through the
  // reflection M (kinematics.h), so its triangles are stored with the opposite winding.
  std::vector<Eigen::Vector3i> triangles;
  std::vector<Skin> skin;                               // one per vertex
  std::vector<float> colour_variation;                  // per vertex, ~[-1, 1], for skin texture
};

// Builds the procedural mesh of `model` (roughly 1500-2000 vertices): a closed rounded slab for the
// palm (a superellipsoid centred at palm_slab_centre with palm_half_extents) and a closed capsule per
// finger bone, blended into the parent bone near each joint. It follows the model's bone lengths
// and radii, so a fitted model gets a fitted mesh. Each part is a separate closed surface.
HandMesh BuildHandMesh(const HandModel& model);

// Signed distance (mm, negative inside) of a point in the palm frame to the mesh's palm slab, to
// first order: (G(q) − 1) / |∇G(q)| with G the superellipsoid's inside-outside function taken to
// the power that makes it homogeneous of degree 1 about the slab's centre. Exact on the surface
// and on the slab's axes; within 2 mm of the surface off by 0.04 mm on average, 0.7 mm at worst.
double PalmSlabDistance(const HandModel& model, const Eigen::Vector3d& q);

}  // namespace handtrack
