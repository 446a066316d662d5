#include "model/hand_mesh.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "model/hand_model.h"
#include "model/kinematics.h"

namespace handtrack {
namespace {

// Resolution: 15 capsules of 12 x (2 + 4 + 2) + 2 = 98 vertices and a palm of 20 x 16 + 2 = 322
// give 1792 vertices, close to the paper's 1774.
constexpr int kCapsuleSegments = 12;
constexpr int kCapRings = 2;   // per hemispherical cap, besides its pole
constexpr int kBodyRings = 4;  // along the bone, from its proximal to its distal joint
constexpr int kPalmSegments = 20;
constexpr int kPalmRings = 16;
// Superellipsoid exponents of the palm: rounded rim (thickness) and a near-rectangular outline.
constexpr double kPalmRimExponent = 0.5;
constexpr double kPalmOutlineExponent = 0.35;
// Fraction of a finger bone, from its proximal joint, whose skin blends into the parent bone.
constexpr double kBlendFraction = 0.3;

// A closed genus-0 surface: a south pole, rings of equally many vertices ordered south to north,
// each counter-clockwise seen from the north pole, and a north pole. Vertices in the palm frame.
struct PoledSurface {
  std::vector<Eigen::Vector3d> vertices;  // south, rings..., north
  std::vector<HandMesh::Skin> skin;
  int rings = 0;
  int segments = 0;
};

// Triangulates a PoledSurface into `mesh`. With rings running counter-clockwise about the
// south-to-north axis, a quad (ring i, j), (i, j+1), (i+1, j+1), (i+1, j) has its normal
// d/dj x d/di pointing outward; the pole fans are the quads whose lower or upper ring collapses.
void Append(const PoledSurface& s, HandMesh* mesh) {
  const int base = static_cast<int>(mesh->rest_vertices.size());
  const int south = base;
  const int north = base + 1 + s.rings * s.segments;
  auto at = [&](int ring, int j) { return base + 1 + ring * s.segments + (j % s.segments); };
  for (int j = 0; j < s.segments; ++j) {
    mesh->triangles.emplace_back(south, at(0, j + 1), at(0, j));
    for (int i = 0; i + 1 < s.rings; ++i) {
      mesh->triangles.emplace_back(at(i, j), at(i, j + 1), at(i + 1, j + 1));
      mesh->triangles.emplace_back(at(i, j), at(i + 1, j + 1), at(i + 1, j));
    }
    mesh->triangles.emplace_back(at(s.rings - 1, j), at(s.rings - 1, j + 1), north);
  }
  for (const Eigen::Vector3d& v : s.vertices) mesh->rest_vertices.push_back(v.cast<float>());
  mesh->skin.insert(mesh->skin.end(), s.skin.begin(), s.skin.end());
}

// sgn(t)|t|^e, the signed power of the superquadric parametrisation.
double SignedPow(double t, double e) { return std::copysign(std::pow(std::abs(t), e), t); }

// The palm: a superellipsoid centred at palm_slab_centre, its poles along the palmar normal (z),
// rigidly attached to the palm bone.
PoledSurface PalmSlab(const HandModel& model) {
  const Eigen::Vector3d c = model.palm_slab_centre;
  const Eigen::Vector3d h = model.palm_half_extents;
  HandMesh::Skin rigid;
  rigid.bone = {0, -1};
  rigid.weight = {1.f, 0.f};

  PoledSurface s;
  s.rings = kPalmRings;
  s.segments = kPalmSegments;
  s.vertices.push_back(c - Eigen::Vector3d(0, 0, h.z()));
  for (int i = 0; i < kPalmRings; ++i) {
    const double lat = -std::numbers::pi / 2 + std::numbers::pi * (i + 1) / (kPalmRings + 1);
    const double rim = SignedPow(std::cos(lat), kPalmRimExponent);
    const double z = h.z() * SignedPow(std::sin(lat), kPalmRimExponent);
    for (int j = 0; j < kPalmSegments; ++j) {
      const double lon = 2 * std::numbers::pi * j / kPalmSegments;  // x toward y: ccw about z
      s.vertices.push_back(c + Eigen::Vector3d(h.x() * rim * SignedPow(std::cos(lon), kPalmOutlineExponent),
                                               h.y() * rim * SignedPow(std::sin(lon), kPalmOutlineExponent),
                                               z));
    }
  }
  s.vertices.push_back(c + Eigen::Vector3d(0, 0, h.z()));
  s.skin.assign(s.vertices.size(), rigid);
  return s;
}

// Skin weights of a finger-bone vertex at height y along the bone: rigid beyond the first
// kBlendFraction of the length; below it the weight of the own bone falls smoothly to 0.5 at the
// proximal joint, the rest going to the parent, so the skin stretches over a bent joint.
HandMesh::Skin CapsuleSkin(int bone, int parent, double y, double length) {
  const double s = std::clamp(y / (kBlendFraction * length), 0.0, 1.0);
  const double own = 0.5 + 0.5 * s * s * (3 - 2 * s);  // smoothstep
  HandMesh::Skin skin;
  if (own >= 1.0 || parent < 0) {
    skin.bone = {bone, -1};
    skin.weight = {1.f, 0.f};
  } else {
    skin.bone = {bone, parent};
    skin.weight = {static_cast<float>(own), static_cast<float>(1.0 - own)};
  }
  return skin;
}

// A finger bone: a tapered tube from radius_proximal to radius_distal along the bone's +y, closed
// by hemispheres about both joints, so neighbouring capsules overlap at every joint.
PoledSurface FingerCapsule(const HandModel& model, int b, const Eigen::Affine3d& rest_to_local) {
  const Bone& bone = model.bones[b];
  const double r0 = bone.radius_proximal;
  const double r1 = bone.radius_distal;
  // (height along +y, radius) of each ring, proximal to distal.
  std::vector<std::pair<double, double>> profile;
  for (int m = 1; m <= kCapRings; ++m) {
    const double phi = -std::numbers::pi / 2 + std::numbers::pi / 2 * m / (kCapRings + 1);
    profile.emplace_back(r0 * std::sin(phi), r0 * std::cos(phi));
  }
  for (int k = 0; k < kBodyRings; ++k) {
    const double u = static_cast<double>(k) / (kBodyRings - 1);
    profile.emplace_back(u * bone.length, r0 + u * (r1 - r0));
  }
  for (int m = 1; m <= kCapRings; ++m) {
    const double phi = std::numbers::pi / 2 * m / (kCapRings + 1);
    profile.emplace_back(bone.length + r1 * std::sin(phi), r1 * std::cos(phi));
  }

  PoledSurface s;
  s.rings = static_cast<int>(profile.size());
  s.segments = kCapsuleSegments;
  auto add = [&](const Eigen::Vector3d& in_bone) {
    s.vertices.push_back(rest_to_local * in_bone);
    s.skin.push_back(CapsuleSkin(b, bone.parent, in_bone.y(), bone.length));
  };
  add(Eigen::Vector3d(0, -r0, 0));
  for (const auto& [y, radius] : profile) {
    for (int j = 0; j < kCapsuleSegments; ++j) {
      // z toward x is counter-clockwise about +y (z x x = y).
      const double a = 2 * std::numbers::pi * j / kCapsuleSegments;
      add(Eigen::Vector3d(radius * std::sin(a), y, radius * std::cos(a)));
    }
  }
  add(Eigen::Vector3d(0, bone.length + r1, 0));
  return s;
}

// Smooth deterministic skin texture in [-1, 1]: a few sines of the rest position, with periods of
// about 10 to 40 mm, so the pattern moves with the skin.
float ColourVariation(const Eigen::Vector3f& v) {
  const double x = v.x(), y = v.y(), z = v.z();
  return static_cast<float>(0.5 * std::sin(0.21 * x + 0.13 * y + 0.7) +
                            0.3 * std::sin(0.17 * y - 0.29 * z + 1.9) +
                            0.2 * std::sin(0.61 * x + 0.43 * z + 4.1));
}

}  // namespace

double PalmSlabDistance(const HandModel& model, const Eigen::Vector3d& q) {
  // The slab's implicit form: F = (|x/a|^(2/e2) + |y/b|^(2/e2))^(e2/e1) + |z/c|^(2/e1) = 1, with
  // e1 the rim and e2 the outline exponent of PalmSlab's parametrisation; G = F^(e1/2).
  const double e1 = kPalmRimExponent, e2 = kPalmOutlineExponent;
  const Eigen::Vector3d& h = model.palm_half_extents;
  const Eigen::Vector3d u = (q - model.palm_slab_centre).cwiseQuotient(h);
  const Eigen::Vector3d a = u.cwiseAbs().cwiseMax(1e-12);
  const double px = std::pow(a.x(), 2 / e2), py = std::pow(a.y(), 2 / e2), pz = std::pow(a.z(), 2 / e1);
  const double s = px + py;
  const double outline = std::pow(s, e2 / e1);
  const double f = outline + pz;
  // ∂F/∂u per axis (the sign does not change |∇|), then through u = q / h.
  const double ds = (e2 / e1) * outline / s;  // ∂(s^(e2/e1))/∂s
  const Eigen::Vector3d df((ds * (2 / e2) * px / a.x()) / h.x(), (ds * (2 / e2) * py / a.y()) / h.y(),
                           ((2 / e1) * pz / a.z()) / h.z());
  const double g = std::pow(f, e1 / 2);
  const double dg = (e1 / 2) * g / f * df.norm();
  return dg > 1e-12 ? (g - 1.0) / dg : -h.minCoeff();
}

HandMesh BuildHandMesh(const HandModel& model) {
  HandMesh mesh;
  if (model.bones.empty()) return mesh;
  const std::vector<Eigen::Affine3d> rest = RestBoneToLocal(model);
  Append(PalmSlab(model), &mesh);
  for (size_t b = 1; b < model.bones.size(); ++b) {
    Append(FingerCapsule(model, static_cast<int>(b), rest[b]), &mesh);
  }
  if (model.handedness == Handedness::kLeft) {
    // The reflection M turns every triangle inside out; flip them so the posed mesh faces out.
    for (Eigen::Vector3i& t : mesh.triangles) std::swap(t[1], t[2]);
  }
  mesh.colour_variation.reserve(mesh.rest_vertices.size());
  for (const Eigen::Vector3f& v : mesh.rest_vertices) mesh.colour_variation.push_back(ColourVariation(v));
  return mesh;
}

}  // namespace handtrack
