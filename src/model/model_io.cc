#include "model/model_io.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <sstream>

#include <opencv2/core.hpp>

#include "common/yaml.h"
#include "handtrack/embedded/hand_model_yaml.h"
#include "handtrack/error.h"
#include "model/kinematics.h"

// Reading and writing hand_model.yaml. The layout is documented in config/hand_model.yaml itself.
// Every check names the file and the field, so that a person can fix the file from the message.
namespace handtrack {
namespace {

constexpr int kFormatVersion = 1;

// The skeleton every model has (hand_model.h); tip_bone refers to the distal bones.
constexpr std::array<std::string_view, 16> kBoneNames = {
    "palm",
    "thumb_metacarpal", "thumb_proximal", "thumb_distal",
    "index_proximal", "index_middle", "index_distal",
    "middle_proximal", "middle_middle", "middle_distal",
    "ring_proximal", "ring_middle", "ring_distal",
    "little_proximal", "little_middle", "little_distal",
};

double ToRadians(double degrees) { return degrees * std::numbers::pi / 180.0; }
double ToDegrees(double radians) { return radians * 180.0 / std::numbers::pi; }
// Degrees for the file, rounded to 1e-9 degree (2e-11 rad, far below any tolerance) so that the
// round numbers a person wrote come back round instead of as -14.999999999999998.
double ToFileDegrees(double radians) { return std::round(ToDegrees(radians) * 1e9) / 1e9; }
bool IsAngle(int param) { return param >= kRx; }

std::string Num(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

int ParamIndex(std::string_view name) {
  for (int k = 0; k < kNumParams; ++k) {
    if (kParamNames[k] == name) return k;
  }
  return -1;
}

template <size_t N>
bool Contains(const std::array<std::string_view, N>& names, std::string_view name) {
  return std::find(names.begin(), names.end(), name) != names.end();
}

// The sequence under `key`, or an Error naming it.
cv::FileNode RequiredSequence(const cv::FileNode& root, const char* key, const std::string& source) {
  cv::FileNode node = root[key];
  if (node.empty() || node.isNone()) throw Error(source + ": missing field '" + key + "'");
  if (!node.isSeq() || node.size() == 0) {
    throw Error(source + ": " + key + ": must be a non-empty sequence");
  }
  return node;
}

double ReadPositive(const cv::FileNode& map, const char* key, const std::string& where) {
  const double v = yaml::ReadDouble(map, key, where);
  if (!(v > 0)) throw Error(where + ": " + key + " must be > 0 (got " + Num(v) + ")");
  return v;
}

Eigen::Vector3d ReadColour(const cv::FileNode& map, const char* key, const std::string& where) {
  const Eigen::Vector3d c = yaml::ReadVector3(map, key, where);
  if (c.minCoeff() < 0 || c.maxCoeff() > 1) {
    throw Error(where + ": " + key + " must lie in [0, 1]");
  }
  return c;
}

// A joint-angle parameter name, "" for none (-1).
int ReadJointParam(const cv::FileNode& map, const char* key, const std::string& where) {
  const std::string name = yaml::ReadStringOr(map, key, "", where);
  if (name.empty()) return -1;
  const int k = ParamIndex(name);
  if (k < kNumGlobalParams) {
    throw Error(where + ": " + key + ": '" + name + "' is not a joint angle");
  }
  return k;
}

// One entry of `bones`, with its parent still a name.
struct NamedBone {
  Bone bone;
  std::string parent;
};

NamedBone ReadBone(const cv::FileNode& node, const std::string& where) {
  NamedBone out;
  Bone& b = out.bone;
  b.name = yaml::ReadString(node, "name", where);
  out.parent = yaml::ReadString(node, "parent", where);
  b.offset = yaml::ReadVector3(node, "offset", where);
  const Eigen::Vector3d rest_deg = yaml::ReadVector3(node, "rest_rotation_deg", where);
  b.rest_rotation = RotationZYX(rest_deg.unaryExpr(&ToRadians));
  b.length = ReadPositive(node, "length", where);
  b.flex_param = ReadJointParam(node, "flex_param", where);
  b.abd_param = ReadJointParam(node, "abd_param", where);
  b.radius_proximal = ReadPositive(node, "radius_proximal", where);
  b.radius_distal = ReadPositive(node, "radius_distal", where);
  yaml::CheckKeys(node,
                  {"name", "parent", "offset", "rest_rotation_deg", "length", "flex_param", "abd_param",
                   "radius_proximal", "radius_distal"},
                  where);
  return out;
}

// Parent indices from names, rejecting unknown parents, extra roots and cycles.
void ResolveParents(std::vector<NamedBone>& bones, const std::string& source) {
  auto find = [&](const std::string& name) {
    for (size_t i = 0; i < bones.size(); ++i) {
      if (bones[i].bone.name == name) return static_cast<int>(i);
    }
    return -1;
  };
  for (size_t i = 0; i < bones.size(); ++i) {
    NamedBone& nb = bones[i];
    const std::string where = source + ": bones[" + std::to_string(i) + "] (" + nb.bone.name + ")";
    const bool is_palm = nb.bone.name == kBoneNames[0];
    if (is_palm != nb.parent.empty()) {
      throw Error(where + ": parent: " +
                  (is_palm ? "the palm is the root and has parent \"\""
                           : "only the palm may have no parent"));
    }
    nb.bone.parent = is_palm ? -1 : find(nb.parent);
    if (!is_palm && nb.bone.parent < 0) throw Error(where + ": unknown parent '" + nb.parent + "'");
  }
  for (const NamedBone& nb : bones) {
    int b = nb.bone.parent;
    for (size_t steps = 0; b >= 0; ++steps, b = bones[b].bone.parent) {
      if (steps > bones.size()) throw Error(source + ": bones: cycle through '" + nb.bone.name + "'");
    }
  }
}

// Reorders the bones so that each follows its parent (forward kinematics runs in one pass),
// keeping the file's order where it already is so; Save then Load keeps the order.
std::vector<Bone> ParentsFirst(const std::vector<NamedBone>& bones) {
  std::vector<int> new_index(bones.size(), -1);
  std::vector<Bone> out;
  while (out.size() < bones.size()) {
    for (size_t i = 0; i < bones.size(); ++i) {
      const int parent = bones[i].bone.parent;
      if (new_index[i] >= 0 || (parent >= 0 && new_index[parent] < 0)) continue;
      new_index[i] = static_cast<int>(out.size());
      out.push_back(bones[i].bone);
      if (parent >= 0) out.back().parent = new_index[parent];
    }
  }
  return out;
}

void CheckParamsUsedOnce(const std::vector<Bone>& bones, const std::string& source) {
  std::array<std::string, kNumParams> user;
  for (const Bone& b : bones) {
    for (int k : {b.flex_param, b.abd_param}) {
      if (k < 0) continue;
      if (!user[k].empty()) {
        throw Error(source + ": bones: " + std::string(kParamNames[k]) + " drives both '" +
                    user[k] + "' and '" + b.name + "'");
      }
      user[k] = b.name;
    }
  }
}

std::vector<Bone> ReadBones(const cv::FileNode& root, const std::string& source) {
  const cv::FileNode seq = RequiredSequence(root, "bones", source);
  std::vector<NamedBone> named;
  for (size_t i = 0; i < seq.size(); ++i) {
    const std::string where = source + ": bones[" + std::to_string(i) + "]";
    NamedBone nb = ReadBone(seq[static_cast<int>(i)], where);
    if (!Contains(kBoneNames, nb.bone.name)) {
      throw Error(where + ": unknown bone '" + nb.bone.name + "'");
    }
    for (const NamedBone& other : named) {
      if (other.bone.name == nb.bone.name) {
        throw Error(where + ": duplicate bone '" + nb.bone.name + "'");
      }
    }
    named.push_back(std::move(nb));
  }
  for (std::string_view required : kBoneNames) {
    bool found = false;
    for (const NamedBone& nb : named) found = found || nb.bone.name == required;
    if (!found) throw Error(source + ": bones: missing bone '" + std::string(required) + "'");
  }
  ResolveParents(named, source);
  std::vector<Bone> bones = ParentsFirst(named);
  CheckParamsUsedOnce(bones, source);
  return bones;
}

// Joint limits in degrees (angles) or mm (translations); the 20 joint angles are required, the
// global parameters unbounded unless listed.
std::array<ParamLimit, kNumParams> ReadLimits(const cv::FileNode& root, const std::string& source) {
  const std::string where = source + ": joint_limits";
  const cv::FileNode map = root["joint_limits"];
  if (map.empty() || map.isNone()) throw Error(source + ": missing field 'joint_limits'");
  if (!map.isMap()) throw Error(where + ": must be a map of parameter name -> [lower, upper]");

  constexpr double kInf = std::numeric_limits<double>::infinity();
  std::array<ParamLimit, kNumParams> limits;
  limits.fill(ParamLimit{-kInf, kInf});
  std::array<bool, kNumParams> given{};
  for (const cv::FileNode& entry : map) {
    const std::string name = entry.name();
    const int k = ParamIndex(name);
    if (k < 0) {
      const std::vector<std::string> known(kParamNames.begin(), kParamNames.end());
      throw Error(where + ": unknown parameter '" + name + "'" + yaml::DidYouMean(name, known));
    }
    const Eigen::MatrixXd range = yaml::ReadMatrix(map, name.c_str(), 2, 1, where);
    if (range(0) > range(1)) {
      throw Error(where + ": " + name + ": lower (" + Num(range(0)) + ") > upper (" +
                  Num(range(1)) + ")");
    }
    limits[k] = IsAngle(k) ? ParamLimit{ToRadians(range(0)), ToRadians(range(1))}
                           : ParamLimit{range(0), range(1)};
    given[k] = true;
  }
  for (int k = kNumGlobalParams; k < kNumParams; ++k) {
    if (!given[k]) throw Error(where + ": missing '" + std::string(kParamNames[k]) + "'");
  }
  return limits;
}

std::vector<ModelGaussian> ReadGaussians(const cv::FileNode& root, const HandModel& model,
                                         const std::string& source) {
  const cv::FileNode seq = RequiredSequence(root, "gaussians", source);
  std::vector<ModelGaussian> out;
  for (size_t i = 0; i < seq.size(); ++i) {
    const cv::FileNode node = seq[static_cast<int>(i)];
    const std::string where = source + ": gaussians[" + std::to_string(i) + "]";
    ModelGaussian g;
    const std::string bone = yaml::ReadString(node, "bone", where);
    g.bone = model.FindBone(bone);
    if (g.bone < 0) throw Error(where + ": unknown bone '" + bone + "'");
    g.offset = yaml::ReadVector3(node, "offset", where);
    g.sigma = ReadPositive(node, "sigma", where);
    g.colour_rgb = ReadColour(node, "colour_rgb", where);
    g.weight = ReadPositive(node, "weight", where);
    yaml::CheckKeys(node, {"bone", "offset", "sigma", "colour_rgb", "weight"}, where);
    out.push_back(g);
  }
  // A bone without a Gaussian is invisible to the similarity energy, so its joints could not be
  // tracked; this also catches a file cut off at a line boundary inside the list.
  for (const Bone& b : model.bones) {
    const int index = model.FindBone(b.name);
    bool covered = false;
    for (const ModelGaussian& g : out) covered = covered || g.bone == index;
    if (!covered) throw Error(source + ": gaussians: none on bone '" + b.name + "'");
  }
  return out;
}

void ReadHeader(const cv::FileNode& root, const std::string& source, HandModel* model) {
  const int version = yaml::ReadInt(root, "format_version", source);
  if (version != kFormatVersion) {
    throw Error(source + ": format_version: expected " + std::to_string(kFormatVersion) + ", got " +
                std::to_string(version));
  }
  model->name = yaml::ReadStringOr(root, "name", "", source);
  const std::string handedness = yaml::ReadString(root, "handedness", source);
  if (handedness != "right" && handedness != "left") {
    throw Error(source + ": handedness: must be right or left (got '" + handedness + "')");
  }
  model->handedness = handedness == "right" ? Handedness::kRight : Handedness::kLeft;
  const std::string units = yaml::ReadStringOr(root, "units", "mm", source);
  if (units != "mm") throw Error(source + ": units: must be mm (got '" + units + "')");
}

void ReadPalm(const cv::FileNode& root, const std::string& source, HandModel* model) {
  model->palm_centre = yaml::ReadVector3(root, "palm_centre", source);
  model->palm_slab_centre = root["palm_slab_centre"].empty()
                                ? model->palm_centre
                                : yaml::ReadVector3(root, "palm_slab_centre", source);
  model->palm_half_extents = yaml::ReadVector3(root, "palm_half_extents", source);
  if (model->palm_half_extents.minCoeff() <= 0) {
    throw Error(source + ": palm_half_extents: must be > 0");
  }
  if (!root["skin_rgb"].empty()) model->skin_rgb = ReadColour(root, "skin_rgb", source);
}

HandModel ParseRoot(const cv::FileNode& root, const std::string& source) {
  if (!root.isMap()) throw Error(source + ": expected a map at the top level");
  HandModel model;
  model.source = source;
  ReadHeader(root, source, &model);
  ReadPalm(root, source, &model);
  model.bones = ReadBones(root, source);
  for (int f = 0; f < kNumFingers; ++f) {
    model.tip_bone[f] = model.FindBone(std::string(kFingerNames[f]) + "_distal");
  }
  model.limits = ReadLimits(root, source);
  model.gaussians = ReadGaussians(root, model, source);
  yaml::CheckKeys(root,
                  {"format_version", "name", "handedness", "units", "palm_centre", "palm_slab_centre",
                   "palm_half_extents", "skin_rgb", "bones", "joint_limits", "gaussians"},
                  source);
  model.mesh = BuildHandMesh(model);
  return model;
}

// --- writing -------------------------------------------------------------------------------

std::string ParamName(int k) { return k < 0 ? std::string() : std::string(kParamNames[k]); }

void WriteBones(cv::FileStorage& fs, const HandModel& model) {
  fs << "bones" << "[";
  for (const Bone& b : model.bones) {
    fs << "{" << "name" << b.name
       << "parent" << (b.parent < 0 ? std::string() : model.bones[b.parent].name);
    yaml::WriteVector3(fs, "offset", b.offset);
    yaml::WriteVector3(fs, "rest_rotation_deg", EulerZYX(b.rest_rotation).unaryExpr(&ToFileDegrees));
    fs << "length" << b.length << "flex_param" << ParamName(b.flex_param)
       << "abd_param" << ParamName(b.abd_param) << "radius_proximal" << b.radius_proximal
       << "radius_distal" << b.radius_distal << "}";
  }
  fs << "]";
}

// Unbounded parameters are left out; a file cannot say "no upper limit", so a half-open limit
// is refused rather than silently changed.
void WriteLimits(cv::FileStorage& fs, const HandModel& model, const std::string& path) {
  fs << "joint_limits" << "{";
  for (int k = 0; k < kNumParams; ++k) {
    const ParamLimit& l = model.limits[k];
    const bool lower = std::isfinite(l.lower), upper = std::isfinite(l.upper);
    if (!lower && !upper) continue;
    if (lower != upper) {
      throw Error(path + ": joint_limits: " + ParamName(k) + ": a half-open limit cannot be saved");
    }
    fs << ParamName(k) << "[:" << (IsAngle(k) ? ToFileDegrees(l.lower) : l.lower)
       << (IsAngle(k) ? ToFileDegrees(l.upper) : l.upper) << "]";
  }
  fs << "}";
}

void WriteGaussians(cv::FileStorage& fs, const HandModel& model) {
  fs << "gaussians" << "[";
  for (const ModelGaussian& g : model.gaussians) {
    fs << "{" << "bone" << model.bones[g.bone].name;
    yaml::WriteVector3(fs, "offset", g.offset);
    fs << "sigma" << g.sigma;
    yaml::WriteVector3(fs, "colour_rgb", g.colour_rgb);
    fs << "weight" << g.weight << "}";
  }
  fs << "]";
}

}  // namespace

HandModel ParseHandModel(std::string_view yaml, const std::string& source) {
  cv::FileStorage fs = yaml::OpenForRead(yaml, source);
  try {
    return ParseRoot(fs.root(), source);
  } catch (const cv::Exception& e) {
    // OpenCV throws on some malformed nodes that the checks above do not anticipate.
    throw Error(source + ": not a valid hand model (" + e.err + ")");
  }
}

HandModel LoadHandModel(const std::string& path) {
  return ParseHandModel(yaml::ReadFileText(path), path);
}

HandModel DefaultHandModel() {
  // Parsed once: the mesh build is the costly part and the text never changes.
  static const HandModel model =
      ParseHandModel(embedded::hand_model_yaml, "hand_model.yaml (built in)");
  return model;
}

void SaveHandModel(const HandModel& model, const std::string& path) {
  cv::FileStorage fs(".yaml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY |
                                  cv::FileStorage::FORMAT_YAML);
  fs.writeComment("handtrack hand model; the layout is described in config/hand_model.yaml.");
  fs.writeComment("Lengths in mm, angles in degrees.");
  fs << "format_version" << kFormatVersion << "name" << model.name << "handedness"
     << (model.handedness == Handedness::kRight ? "right" : "left") << "units" << "mm";
  yaml::WriteVector3(fs, "palm_centre", model.palm_centre);
  yaml::WriteVector3(fs, "palm_slab_centre", model.palm_slab_centre);
  yaml::WriteVector3(fs, "palm_half_extents", model.palm_half_extents);
  yaml::WriteVector3(fs, "skin_rgb", model.skin_rgb);
  WriteBones(fs, model);
  WriteLimits(fs, model, path);
  WriteGaussians(fs, model);
  yaml::WriteFileAtomically(path, fs.releaseAndGetString());
}

HandModel Mirrored(const HandModel& model) {
  HandModel out = model;
  out.handedness =
      model.handedness == Handedness::kRight ? Handedness::kLeft : Handedness::kRight;
  out.mesh = BuildHandMesh(out);  // the winding follows the handedness (hand_mesh.h)
  return out;
}

}  // namespace handtrack
