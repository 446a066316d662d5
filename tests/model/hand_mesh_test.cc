// The procedural skinned mesh (hand_mesh.h): size, closed and outward-facing components, skin
// weights, fit to the bones, and linear blend skinning in HandKinematics::MeshVertices.

#include "model/hand_mesh.h"

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <numbers>
#include <numeric>
#include <random>

#include "model/kinematics.h"
#include "model/model_io.h"
#include "model_test_util.h"

namespace handtrack {
namespace {

// Connected components of the triangle graph, as lists of triangle indices.
std::vector<std::vector<int>> Components(const HandMesh& mesh) {
  std::vector<int> root(mesh.rest_vertices.size());
  std::iota(root.begin(), root.end(), 0);
  auto find = [&](int v) {
    while (root[v] != v) v = root[v] = root[root[v]];
    return v;
  };
  for (const Eigen::Vector3i& t : mesh.triangles) {
    root[find(t[1])] = find(t[0]);
    root[find(t[2])] = find(t[0]);
  }
  std::map<int, std::vector<int>> by_root;
  for (size_t i = 0; i < mesh.triangles.size(); ++i) {
    by_root[find(mesh.triangles[i][0])].push_back(static_cast<int>(i));
  }
  std::vector<std::vector<int>> out;
  for (auto& [r, tris] : by_root) out.push_back(std::move(tris));
  return out;
}

// Signed volume enclosed by a closed set of triangles (divergence theorem); > 0 when they face out.
double SignedVolume(const std::vector<Eigen::Vector3f>& vertices, const HandMesh& mesh,
                    const std::vector<int>& triangles) {
  double volume = 0.0;
  for (int i : triangles) {
    const Eigen::Vector3i& t = mesh.triangles[i];
    volume += vertices[t[0]].cast<double>().dot(
                  vertices[t[1]].cast<double>().cross(vertices[t[2]].cast<double>())) / 6.0;
  }
  return volume;
}

double DistanceToSegment(const Eigen::Vector3d& p, double length) {
  const double y = std::clamp(p.y(), 0.0, length);
  return (p - Eigen::Vector3d(0, y, 0)).norm();
}

TEST(HandMesh, HasAboutAsManyVerticesAsThePapersMesh) {
  const HandModel model = DefaultHandModel();
  const HandMesh& mesh = model.mesh;
  EXPECT_GE(mesh.rest_vertices.size(), 1500u);
  EXPECT_LE(mesh.rest_vertices.size(), 2000u);
  EXPECT_EQ(mesh.skin.size(), mesh.rest_vertices.size());
  ASSERT_EQ(mesh.colour_variation.size(), mesh.rest_vertices.size());
  for (float c : mesh.colour_variation) {
    EXPECT_GE(c, -1.f);
    EXPECT_LE(c, 1.f);
  }
  EXPECT_EQ(Components(mesh).size(), model.bones.size());  // the palm slab and 15 capsules
}

TEST(HandMesh, EveryEdgeIsSharedByExactlyTwoConsistentlyOrientedTriangles) {
  const HandMesh& mesh = DefaultHandModel().mesh;
  std::map<std::pair<int, int>, int> directed;
  for (const Eigen::Vector3i& t : mesh.triangles) {
    for (int k = 0; k < 3; ++k) {
      ASSERT_GE(t[k], 0);
      ASSERT_LT(t[k], static_cast<int>(mesh.rest_vertices.size()));
      ++directed[{t[k], t[(k + 1) % 3]}];
    }
    EXPECT_TRUE(t[0] != t[1] && t[1] != t[2] && t[2] != t[0]);
  }
  for (const auto& [edge, count] : directed) {
    // Once in each direction: two triangles per edge, wound the same way.
    EXPECT_EQ(count, 1) << edge.first << "-" << edge.second;
    const auto reverse = directed.find({edge.second, edge.first});
    ASSERT_NE(reverse, directed.end()) << "open edge " << edge.first << "-" << edge.second;
    EXPECT_EQ(reverse->second, 1);
  }
}

TEST(HandMesh, SkinWeightsSumToOneOverValidBones) {
  const HandModel model = DefaultHandModel();
  int blended = 0;
  for (const HandMesh::Skin& s : model.mesh.skin) {
    EXPECT_NEAR(s.weight[0] + s.weight[1], 1.f, 1e-6f);
    EXPECT_GE(s.weight[0], 0.5f);  // bone[0] is the vertex's own (primary) bone
    for (int k = 0; k < 2; ++k) {
      EXPECT_GE(s.weight[k], 0.f);
      if (s.weight[k] > 0.f) {
        EXPECT_GE(s.bone[k], 0);
        EXPECT_LT(s.bone[k], static_cast<int>(model.bones.size()));
      }
    }
    if (s.weight[1] > 0.f) {
      ++blended;
      EXPECT_EQ(s.bone[1], model.bones[s.bone[0]].parent);
    }
  }
  EXPECT_GT(blended, 100);
}

TEST(HandMesh, EveryComponentFacesOutwardForBothHands) {
  const HandModel right = DefaultHandModel();
  for (const auto& component : Components(right.mesh)) {
    EXPECT_GT(SignedVolume(right.mesh.rest_vertices, right.mesh, component), 100.0);
  }
  // The left hand is posed through a reflection; its posed mesh must face out too.
  const HandModel left = Mirrored(right);
  HandKinematics kin(left);
  std::mt19937 rng(31);
  kin.Update(test::RandomPose(left, rng));
  const std::vector<Eigen::Vector3f> posed = kin.MeshVertices();
  for (const auto& component : Components(left.mesh)) {
    EXPECT_GT(SignedVolume(posed, left.mesh, component), 100.0);
  }
}

TEST(HandMesh, FingerVerticesLieOnTheirBonesSkin) {
  const HandModel model = DefaultHandModel();
  const std::vector<Eigen::Affine3d> rest = RestBoneToLocal(model);
  for (size_t i = 0; i < model.mesh.rest_vertices.size(); ++i) {
    const int b = model.mesh.skin[i].bone[0];
    if (b == 0) continue;
    const Bone& bone = model.bones[b];
    const Eigen::Vector3d in_bone =
        rest[b].inverse(Eigen::Isometry) * model.mesh.rest_vertices[i].cast<double>();
    const double radius = std::max(bone.radius_proximal, bone.radius_distal);
    EXPECT_LE(DistanceToSegment(in_bone, bone.length), radius + 1e-3) << bone.name;
    EXPECT_GE(DistanceToSegment(in_bone, bone.length),
              std::min(bone.radius_proximal, bone.radius_distal) - 1e-3) << bone.name;
  }
}

TEST(HandMesh, PalmVerticesLieInsideThePalmSlab) {
  const HandModel model = DefaultHandModel();
  for (size_t i = 0; i < model.mesh.rest_vertices.size(); ++i) {
    if (model.mesh.skin[i].bone[0] != 0) continue;
    const Eigen::Vector3d d = model.mesh.rest_vertices[i].cast<double>() - model.palm_slab_centre;
    EXPECT_LE((d.cwiseAbs() - model.palm_half_extents).maxCoeff(), 1e-3);
  }
}

// PalmSlabDistance: zero on the palm's mesh vertices, exact on the slab's axes, and within a
// fraction of a millimetre of the true distance (to a dense sampling of the slab's surface) for
// points up to about 2 mm off it, the band a depth point's residual lives in.
TEST(HandMesh, PalmSlabDistanceIsTheDistanceToThePalmsSurface) {
  const HandModel model = DefaultHandModel();
  for (size_t i = 0; i < model.mesh.rest_vertices.size(); ++i) {
    if (model.mesh.skin[i].bone[0] != 0) continue;
    EXPECT_NEAR(PalmSlabDistance(model, model.mesh.rest_vertices[i].cast<double>()), 0.0, 1e-3) << "vertex " << i;
  }
  const Eigen::Vector3d c = model.palm_slab_centre, h = model.palm_half_extents;
  EXPECT_NEAR(PalmSlabDistance(model, c + Eigen::Vector3d(0, 0, h.z() + 5)), 5.0, 1e-9);
  EXPECT_NEAR(PalmSlabDistance(model, c - Eigen::Vector3d(0, 0, h.z() - 3)), -3.0, 1e-9);
  EXPECT_NEAR(PalmSlabDistance(model, c + Eigen::Vector3d(h.x() + 4, 0, 0)), 4.0, 1e-9);
  EXPECT_NEAR(PalmSlabDistance(model, c - Eigen::Vector3d(0, h.y() + 2, 0)), 2.0, 1e-9);

  // The slab's surface, densely: the parametrisation of BuildHandMesh at 400 x 400.
  auto signed_pow = [](double t, double e) { return std::copysign(std::pow(std::abs(t), e), t); };
  std::vector<Eigen::Vector3d> surface;
  for (int i = 1; i < 400; ++i) {
    for (int j = 0; j < 400; ++j) {
      const double lat = -std::numbers::pi / 2 + std::numbers::pi * i / 400, lon = 2 * std::numbers::pi * j / 400;
      const double rim = signed_pow(std::cos(lat), 0.5);
      surface.push_back(c + Eigen::Vector3d(h.x() * rim * signed_pow(std::cos(lon), 0.35),
                                            h.y() * rim * signed_pow(std::sin(lon), 0.35),
                                            h.z() * signed_pow(std::sin(lat), 0.5)));
    }
  }
  std::mt19937 rng(3);
  std::uniform_int_distribution<size_t> pick(0, surface.size() - 1);
  std::uniform_real_distribution<double> offset(-1.2, 1.2);
  double sum = 0, worst = 0;
  constexpr int kPoints = 200;
  for (int k = 0; k < kPoints; ++k) {
    const Eigen::Vector3d q = surface[pick(rng)] + Eigen::Vector3d(offset(rng), offset(rng), offset(rng));
    double nearest = 1e9;
    for (const Eigen::Vector3d& s : surface) nearest = std::min(nearest, (s - q).norm());
    const double d = PalmSlabDistance(model, q);
    const double error = std::abs(std::abs(d) - nearest);
    sum += error;
    worst = std::max(worst, error);
  }
  EXPECT_LE(sum / kPoints, 0.1);
  EXPECT_LE(worst, 1.0);
}

TEST(HandMesh, PosedAtRestItIsTheRestMeshMovedRigidly) {
  for (const HandModel& model : {DefaultHandModel(), Mirrored(DefaultHandModel())}) {
    HandKinematics kin(model);
    Pose pose = RestPose(model, Eigen::Vector3d(15, -30, 420));
    pose.segment<3>(kRx) = Eigen::Vector3d(0.4, -1.1, 2.5);
    kin.Update(pose);
    const Eigen::Matrix3d m = model.handedness == Handedness::kLeft
                                  ? Eigen::Matrix3d(Eigen::Vector3d(-1, 1, 1).asDiagonal())
                                  : Eigen::Matrix3d::Identity();
    const Eigen::Matrix3d rm = RotationZYX(pose.segment<3>(kRx)) * m;
    const std::vector<Eigen::Vector3f> posed = kin.MeshVertices();
    ASSERT_EQ(posed.size(), model.mesh.rest_vertices.size());
    for (size_t i = 0; i < posed.size(); ++i) {
      const Eigen::Vector3d expected =
          pose.segment<3>(kTx) + rm * model.mesh.rest_vertices[i].cast<double>();
      EXPECT_LT((posed[i].cast<double>() - expected).norm(), 1e-3);
    }
  }
}

TEST(HandMesh, RigidlySkinnedVerticesFollowTheirBone) {
  const HandModel model = DefaultHandModel();
  const std::vector<Eigen::Affine3d> rest = RestBoneToLocal(model);
  HandKinematics kin(model);
  std::mt19937 rng(32);
  kin.Update(test::RandomPose(model, rng));
  const std::vector<Eigen::Vector3f> posed = kin.MeshVertices();
  int rigid = 0;
  for (size_t i = 0; i < posed.size(); ++i) {
    const HandMesh::Skin& s = model.mesh.skin[i];
    if (s.weight[0] != 1.f) continue;
    ++rigid;
    const Eigen::Vector3d expected = kin.BoneToWorld(s.bone[0]) *
        (rest[s.bone[0]].inverse(Eigen::Isometry) * model.mesh.rest_vertices[i].cast<double>());
    EXPECT_LT((posed[i].cast<double>() - expected).norm(), 1e-3);
  }
  EXPECT_GT(rigid, 1000);
}

TEST(HandMesh, FollowsTheModelsBoneLengths) {
  HandModel model = DefaultHandModel();
  const int b = model.FindBone("middle_distal");
  model.bones[b].length += 10.0;
  const HandMesh longer = BuildHandMesh(model);
  auto max_y = [](const HandMesh& mesh) {
    float y = -1e9f;
    for (const Eigen::Vector3f& v : mesh.rest_vertices) y = std::max(y, v.y());
    return y;
  };
  EXPECT_NEAR(max_y(longer) - max_y(DefaultHandModel().mesh), 10.0f, 1e-3f);
}

}  // namespace
}  // namespace handtrack
