// Reading, validating and writing hand_model.yaml (model_io.h): the default model, the round
// trip, and one-line errors naming the file and the field for every kind of bad input.

#include "model/model_io.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <random>

#include "common/yaml.h"
#include "handtrack/error.h"
#include "model/kinematics.h"
#include "model_test_util.h"

namespace handtrack {
namespace {

std::string DefaultText() {
  return yaml::ReadFileText(test::SourceFile("config/hand_model.yaml"));
}

// `text` with the first occurrence of `from` replaced by `to`; fails the test if absent.
std::string Replace(std::string text, const std::string& from, const std::string& to) {
  const size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << "'" << from << "' not in the default model";
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

// The message of the Error that parsing `text` throws, "" when it throws none.
std::string ParseError(const std::string& text, const std::string& source = "bad_model.yaml") {
  try {
    ParseHandModel(text, source);
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos) << "not one line: " << e.what();
    return e.what();
  }
  return "";
}

void ExpectModelsEqual(const HandModel& a, const HandModel& b, double tol) {
  EXPECT_EQ(a.name, b.name);
  EXPECT_EQ(a.handedness, b.handedness);
  ASSERT_EQ(a.bones.size(), b.bones.size());
  for (size_t i = 0; i < a.bones.size(); ++i) {
    const Bone &x = a.bones[i], &y = b.bones[i];
    EXPECT_EQ(x.name, y.name);
    EXPECT_EQ(x.parent, y.parent) << x.name;
    EXPECT_LE((x.offset - y.offset).norm(), tol) << x.name;
    EXPECT_LE((x.rest_rotation - y.rest_rotation).norm(), tol) << x.name;
    EXPECT_NEAR(x.length, y.length, tol) << x.name;
    EXPECT_EQ(x.flex_param, y.flex_param) << x.name;
    EXPECT_EQ(x.abd_param, y.abd_param) << x.name;
    EXPECT_NEAR(x.radius_proximal, y.radius_proximal, tol) << x.name;
    EXPECT_NEAR(x.radius_distal, y.radius_distal, tol) << x.name;
  }
  for (int k = 0; k < kNumParams; ++k) {
    EXPECT_EQ(std::isinf(a.limits[k].lower), std::isinf(b.limits[k].lower)) << kParamNames[k];
    EXPECT_EQ(std::isinf(a.limits[k].upper), std::isinf(b.limits[k].upper)) << kParamNames[k];
    if (std::isfinite(a.limits[k].lower)) {
      EXPECT_NEAR(a.limits[k].lower, b.limits[k].lower, tol);
    }
    if (std::isfinite(a.limits[k].upper)) {
      EXPECT_NEAR(a.limits[k].upper, b.limits[k].upper, tol);
    }
  }
  ASSERT_EQ(a.gaussians.size(), b.gaussians.size());
  for (size_t i = 0; i < a.gaussians.size(); ++i) {
    const ModelGaussian &x = a.gaussians[i], &y = b.gaussians[i];
    EXPECT_EQ(x.bone, y.bone) << i;
    EXPECT_LE((x.offset - y.offset).norm(), tol) << i;
    EXPECT_NEAR(x.sigma, y.sigma, tol) << i;
    EXPECT_LE((x.colour_rgb - y.colour_rgb).norm(), tol) << i;
    EXPECT_NEAR(x.weight, y.weight, tol) << i;
  }
  EXPECT_LE((a.palm_centre - b.palm_centre).norm(), tol);
  EXPECT_LE((a.palm_slab_centre - b.palm_slab_centre).norm(), tol);
  EXPECT_LE((a.palm_half_extents - b.palm_half_extents).norm(), tol);
  EXPECT_LE((a.skin_rgb - b.skin_rgb).norm(), tol);
  EXPECT_EQ(a.tip_bone, b.tip_bone);
  ASSERT_EQ(a.mesh.rest_vertices.size(), b.mesh.rest_vertices.size());
  for (size_t i = 0; i < a.mesh.rest_vertices.size(); ++i) {
    EXPECT_LT((a.mesh.rest_vertices[i] - b.mesh.rest_vertices[i]).norm(), 1e-4f);
  }
}

std::string TempPath(const std::string& name) {
  return (std::filesystem::path(::testing::TempDir()) / name).string();
}

TEST(ModelIo, DefaultModelHasTheSkeletonAndGaussiansOfThePaper) {
  const HandModel model = DefaultHandModel();
  EXPECT_EQ(model.bones.size(), 16u);
  EXPECT_EQ(model.gaussians.size(), 30u);
  EXPECT_EQ(model.limits.size(), 26u);
  EXPECT_EQ(model.handedness, Handedness::kRight);
  EXPECT_EQ(model.bones[0].name, "palm");
  EXPECT_EQ(model.bones[0].parent, -1);
  for (size_t b = 1; b < model.bones.size(); ++b) {
    EXPECT_GE(model.bones[b].parent, 0);
    EXPECT_LT(model.bones[b].parent, static_cast<int>(b));
  }
  for (const ParamLimit& l : model.limits) EXPECT_LE(l.lower, l.upper);
  for (int f = 0; f < kNumFingers; ++f) {
    EXPECT_EQ(model.bones[model.tip_bone[f]].name, std::string(kFingerNames[f]) + "_distal");
  }
  const Bone& index = model.bones[model.FindBone("index_proximal")];
  EXPECT_EQ(index.flex_param, kIndexMcpFlex);
  EXPECT_EQ(index.abd_param, kIndexMcpAbd);
  EXPECT_EQ(model.bones[model.FindBone("thumb_distal")].flex_param, kThumbIpFlex);
  EXPECT_EQ(model.FindBone("no_such_bone"), -1);
  // Adult size (config/hand_model.yaml): wrist to middle MCP 92 mm, middle phalanges 45/28/22.
  EXPECT_EQ(model.bones[model.FindBone("middle_proximal")].offset.y(), 92.0);
  EXPECT_EQ(model.bones[model.FindBone("middle_middle")].length, 28.0);
}

TEST(ModelIo, ConfigFileOnDiskEqualsTheEmbeddedDefault) {
  const HandModel from_disk = LoadHandModel(test::SourceFile("config/hand_model.yaml"));
  EXPECT_NE(from_disk.source.find("hand_model.yaml"), std::string::npos);
  ExpectModelsEqual(from_disk, DefaultHandModel(), 0.0);
}

TEST(ModelIo, SaveThenLoadGivesTheSameModel) {
  HandModel model = DefaultHandModel();
  // Numbers that are not round in decimal, a left hand and an unusual rest rotation, so that the
  // writer's precision and the degree/Euler conversions are exercised.
  std::mt19937 rng(41);
  std::uniform_real_distribution<double> jitter(-0.5, 0.5);
  model.name = "fitted: person 7";
  model.handedness = Handedness::kLeft;
  for (Bone& b : model.bones) {
    b.offset += Eigen::Vector3d(jitter(rng), jitter(rng), jitter(rng)) / 3.0;
    b.length += jitter(rng) / 7.0;
  }
  model.bones[1].rest_rotation = RotationZYX(Eigen::Vector3d(0.123456789, -1.2345678, 2.9876543));
  model.limits[kIndexPipFlex].upper = 1.9012345678901234;
  model.limits[kTz] = {100.0 / 3.0, 900.0};
  model.gaussians[3].sigma = 16.0 / 3.0;
  model.gaussians[3].colour_rgb = Eigen::Vector3d(0.1, 0.2, 1.0 / 3.0);
  model.mesh = BuildHandMesh(model);
  const std::string path = TempPath("round_trip_hand_model.yaml");
  SaveHandModel(model, path);
  const HandModel loaded = LoadHandModel(path);
  ExpectModelsEqual(loaded, model, 1e-9);
  std::filesystem::remove(path);
}

TEST(ModelIo, SaveIntoAMissingDirectoryThrowsNamingThePath) {
  const std::string path = TempPath("no_such_directory/hand_model.yaml");
  try {
    SaveHandModel(DefaultHandModel(), path);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
}

TEST(ModelIo, SaveRefusesAHalfOpenLimit) {
  HandModel model = DefaultHandModel();
  model.limits[kTx].lower = -100.0;  // upper stays +inf
  const std::string path = TempPath("half_open.yaml");
  EXPECT_THROW(SaveHandModel(model, path), Error);
  EXPECT_FALSE(std::filesystem::exists(path));
}

TEST(ModelIo, MirroredFlipsOnlyTheHandedness) {
  const HandModel right = DefaultHandModel();
  const HandModel left = Mirrored(right);
  EXPECT_EQ(left.handedness, Handedness::kLeft);
  HandModel back = Mirrored(left);
  ExpectModelsEqual(back, right, 0.0);
  EXPECT_EQ(back.mesh.triangles, right.mesh.triangles);
  EXPECT_NE(left.mesh.triangles, right.mesh.triangles);  // the winding follows the reflection
}

TEST(ModelIoErrors, MissingBone) {
  std::string text = DefaultText();
  const size_t begin = text.find("  - { name: ring_middle");
  const size_t end = text.find("  - { name: ring_distal");
  ASSERT_TRUE(begin != std::string::npos && end != std::string::npos);
  text.erase(begin, end - begin);
  EXPECT_EQ(ParseError(text), "bad_model.yaml: bones: missing bone 'ring_middle'");
}

TEST(ModelIoErrors, NegativeSigma) {
  const std::string text = Replace(DefaultText(), "offset: [ 0., 12., 0. ], sigma: 8.5",
                                   "offset: [ 0., 12., 0. ], sigma: -3.");
  EXPECT_EQ(ParseError(text), "bad_model.yaml: gaussians[16]: sigma must be > 0 (got -3)");
}

TEST(ModelIoErrors, LowerLimitAboveUpper) {
  const std::string text =
      Replace(DefaultText(), "index_pip_flex: [ 0., 110. ]", "index_pip_flex: [ 100., 10. ]");
  EXPECT_EQ(ParseError(text),
            "bad_model.yaml: joint_limits: index_pip_flex: lower (100) > upper (10)");
}

TEST(ModelIoErrors, TruncatedYaml) {
  const std::string text = DefaultText();
  // Cut in the middle of the line that holds the middle of the file.
  const size_t line = text.rfind('\n', text.size() / 2) + 1;
  const size_t cut = line + (text.find('\n', line) - line) / 2;
  const std::string message = ParseError(text.substr(0, cut), "truncated.yaml");
  EXPECT_EQ(message.rfind("truncated.yaml: ", 0), 0u) << message;
  EXPECT_NE(message.find("not valid YAML"), std::string::npos) << message;
}

TEST(ModelIoErrors, TruncatedAnywhereNeverCrashes) {
  const std::string text = DefaultText();
  for (size_t cut = 0; cut < text.size(); cut += 37) {
    const std::string message = ParseError(text.substr(0, cut), "cut.yaml");
    EXPECT_EQ(message.rfind("cut.yaml: ", 0), 0u) << "cut at " << cut << ": " << message;
  }
}

TEST(ModelIoErrors, MissingFile) {
  const std::string path = TempPath("does_not_exist/hand_model.yaml");
  try {
    LoadHandModel(path);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()).rfind(path + ": cannot read", 0), 0u) << e.what();
  }
}

TEST(ModelIoErrors, NanInAnOffset) {
  const std::string text =
      Replace(DefaultText(), "offset: [ 27., 88., 0. ]", "offset: [ .nan, 88., 0. ]");
  const std::string message = ParseError(text);
  EXPECT_EQ(message.rfind("bad_model.yaml: bones[4]: field 'offset'", 0), 0u) << message;
  EXPECT_NE(message.find("not finite"), std::string::npos) << message;
}

TEST(ModelIoErrors, UnknownParent) {
  const std::string text =
      Replace(DefaultText(), "parent: index_proximal", "parent: index_proxmal");
  EXPECT_EQ(ParseError(text),
            "bad_model.yaml: bones[5] (index_middle): unknown parent 'index_proxmal'");
}

TEST(ModelIoErrors, GaussianOnUnknownBone) {
  const std::string text = Replace(DefaultText(), "bone: little_distal", "bone: little_tip");
  EXPECT_EQ(ParseError(text), "bad_model.yaml: gaussians[29]: unknown bone 'little_tip'");
}

TEST(ModelIoErrors, BoneWithoutGaussian) {
  const std::string text = Replace(DefaultText(), "bone: thumb_distal", "bone: thumb_proximal");
  EXPECT_EQ(ParseError(text), "bad_model.yaml: gaussians: none on bone 'thumb_distal'");
}

TEST(ModelIoErrors, UnknownBoneName) {
  const std::string text = Replace(DefaultText(), "name: little_distal", "name: pinky_distal");
  EXPECT_EQ(ParseError(text), "bad_model.yaml: bones[15]: unknown bone 'pinky_distal'");
}

TEST(ModelIoErrors, DuplicateBone) {
  const std::string text = Replace(DefaultText(), "name: ring_distal", "name: ring_middle");
  EXPECT_EQ(ParseError(text), "bad_model.yaml: bones[12]: duplicate bone 'ring_middle'");
}

TEST(ModelIoErrors, CycleOfParents) {
  const std::string text = Replace(DefaultText(), "{ name: index_proximal, parent: palm",
                                   "{ name: index_proximal, parent: index_distal");
  EXPECT_EQ(ParseError(text), "bad_model.yaml: bones: cycle through 'index_proximal'");
}

TEST(ModelIoErrors, WrongFormatVersion) {
  const std::string text = Replace(DefaultText(), "format_version: 1", "format_version: 2");
  EXPECT_EQ(ParseError(text), "bad_model.yaml: format_version: expected 1, got 2");
}

TEST(ModelIoErrors, BadHandedness) {
  const std::string text = Replace(DefaultText(), "handedness: right", "handedness: both");
  EXPECT_EQ(ParseError(text), "bad_model.yaml: handedness: must be right or left (got 'both')");
}

TEST(ModelIoErrors, NonPositiveLengthAndRadius) {
  EXPECT_EQ(ParseError(Replace(DefaultText(), "length: 24.", "length: 0.")),
            "bad_model.yaml: bones[5]: length must be > 0 (got 0)");
  EXPECT_EQ(ParseError(Replace(DefaultText(), "radius_proximal: 8.5,", "radius_proximal: -1.,")),
            "bad_model.yaml: bones[9]: radius_proximal must be > 0 (got -1)");
}

TEST(ModelIoErrors, MissingOrUnknownJointLimit) {
  EXPECT_EQ(ParseError(Replace(DefaultText(), "  ring_dip_flex: [ 0., 90. ]\n", "")),
            "bad_model.yaml: joint_limits: missing 'ring_dip_flex'");
  EXPECT_EQ(ParseError(Replace(DefaultText(), "ring_dip_flex: [", "ring_dop_flex: [")),
            "bad_model.yaml: joint_limits: unknown parameter 'ring_dop_flex' (did you mean 'ring_dip_flex'?)");
}

// A key the loader does not read is refused, naming the nearest known key: a misspelt optional
// field (palm_slab_centre, skin_rgb) would otherwise leave its default in force in silence.
TEST(ModelIoErrors, UnknownKeysNameTheNearestKnownOne) {
  EXPECT_EQ(ParseError(Replace(DefaultText(), "skin_rgb: [", "skin_rbg: [")),
            "bad_model.yaml: unknown key 'skin_rbg' (did you mean 'skin_rgb'?)");
  EXPECT_EQ(ParseError(Replace(DefaultText(), "radius_proximal: 14., radius_distal: 14. }",
                               "radius_proximal: 14., radius_distl: 14., radius_distal: 14. }")),
            "bad_model.yaml: bones[0]: unknown key 'radius_distl' (did you mean 'radius_distal'?)");
  const std::string text = DefaultText();
  const size_t gaussians = text.find("\ngaussians:");
  ASSERT_NE(gaussians, std::string::npos);
  std::string in_gaussian = text;
  const size_t weight = in_gaussian.find("weight:", gaussians);
  ASSERT_NE(weight, std::string::npos);
  in_gaussian.insert(weight, "wieght: 2., ");
  const std::string message = ParseError(in_gaussian);
  EXPECT_NE(message.find("bad_model.yaml: gaussians[0]: unknown key 'wieght' (did you mean 'weight'?)"),
            std::string::npos)
      << message;
}

TEST(ModelIoErrors, FlexParamMustBeAJointAngle) {
  const std::string text =
      Replace(DefaultText(), "flex_param: index_dip_flex", "flex_param: tx");
  EXPECT_EQ(ParseError(text), "bad_model.yaml: bones[6]: flex_param: 'tx' is not a joint angle");
}

TEST(ModelIoErrors, EmptyAndNonMapInput) {
  EXPECT_EQ(ParseError(""), "bad_model.yaml: empty file");
  EXPECT_EQ(ParseError("- just\n- a list\n").rfind("bad_model.yaml: ", 0), 0u);
  EXPECT_EQ(ParseError("hello: world\n"), "bad_model.yaml: missing field 'format_version'");
}

}  // namespace
}  // namespace handtrack
