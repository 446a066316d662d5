#include "discriminative/finger_database.h"

#include <algorithm>
#include <cstdio>

#include <flann/flann.hpp>

#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <mutex>
#include <sstream>

#include "common/yaml.h"
#include "handtrack/error.h"
#include "model/kinematics.h"

namespace handtrack {

struct FingerDatabase::Index {
  std::vector<float> data;  // tips, row-major n x 3 (FLANN keeps a pointer into it)
  flann::Index<flann::L2_Simple<float>> tree;
  explicit Index(std::vector<float> d)
      : data(std::move(d)),
        tree(flann::Matrix<float>(data.data(), data.size() / 3, 3),
             flann::KDTreeSingleIndexParams(/*leaf_max_size=*/10)) {
    tree.buildIndex();
  }
};

FingerDatabase::FingerDatabase(Finger finger, std::vector<Eigen::Vector4d> poses,
                               std::vector<Eigen::Vector3f> tips)
    : finger_(finger), poses_(std::move(poses)), tips_(std::move(tips)) {
  std::vector<float> data;
  data.reserve(tips_.size() * 3);
  for (const Eigen::Vector3f& t : tips_) data.insert(data.end(), {t.x(), t.y(), t.z()});
  index_ = std::make_unique<Index>(std::move(data));
}

FingerDatabase::~FingerDatabase() = default;
FingerDatabase::FingerDatabase(FingerDatabase&&) noexcept = default;
FingerDatabase& FingerDatabase::operator=(FingerDatabase&&) noexcept = default;

FingerDatabase::Match FingerDatabase::Nearest(const Eigen::Vector3d& tip_in_palm) const {
  float query[3] = {static_cast<float>(tip_in_palm.x()), static_cast<float>(tip_in_palm.y()),
                    static_cast<float>(tip_in_palm.z())};
  size_t index = 0;
  float dist_sq = 0;
  flann::Matrix<float> q(query, 1, 3);
  flann::Matrix<size_t> idx(&index, 1, 1);
  flann::Matrix<float> dist(&dist_sq, 1, 1);
  index_->tree.knnSearch(q, idx, dist, 1, flann::SearchParams(flann::FLANN_CHECKS_UNLIMITED));
  return {static_cast<int>(index), std::sqrt(static_cast<double>(dist_sq))};
}

namespace {

constexpr char kMagic[8] = {'H', 'T', 'F', 'I', 'N', 'G', 'D', 'B'};
// One cache file per hand model, "finger_databases_<model hash>.bin", so that switching between
// models (a fitted one, the datasets' own) does not rebuild each time; at most kMaxCacheFiles are
// kept, the least recently written removed first.
constexpr char kCachePrefix[] = "finger_databases_";
constexpr int kMaxCacheFiles = 16;

void PruneCache(const std::filesystem::path& dir) {
  std::vector<std::pair<std::filesystem::file_time_type, std::filesystem::path>> files;
  std::error_code ec;
  for (const auto& entry : std::filesystem::directory_iterator(dir, ec)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind(kCachePrefix, 0) == 0 && entry.path().extension() == ".bin") {
      files.push_back({entry.last_write_time(ec), entry.path()});
    }
  }
  if (static_cast<int>(files.size()) <= kMaxCacheFiles) return;
  std::sort(files.begin(), files.end());
  for (size_t i = 0; i + kMaxCacheFiles < files.size(); ++i) std::filesystem::remove(files[i].second, ec);
}

void HashBytes(uint64_t* h, const void* data, size_t n) {
  const auto* p = static_cast<const unsigned char*>(data);
  for (size_t i = 0; i < n; ++i) {
    *h ^= p[i];
    *h *= 1099511628211ull;
  }
}
void HashDouble(uint64_t* h, double v) {
  if (v == 0.0) v = 0.0;  // -0 and +0 hash alike
  HashBytes(h, &v, sizeof v);
}
void HashInt(uint64_t* h, int64_t v) { HashBytes(h, &v, sizeof v); }

// Every pose of one finger: levels^4 combinations, the first angle varying slowest.
FingerDatabase BuildFinger(const HandModel& model, Finger finger, int levels) {
  const int first = FingerParam(finger);
  std::array<std::vector<double>, kParamsPerFinger> values;
  for (int k = 0; k < kParamsPerFinger; ++k) {
    const ParamLimit& lim = model.limits[first + k];
    for (int i = 0; i < levels; ++i) {
      values[k].push_back(lim.lower + (lim.upper - lim.lower) * i / (levels - 1));
    }
  }
  HandKinematics kin(model);
  // Global parameters zero: the world is the palm frame, mirrored for a left hand; M undoes it.
  const Eigen::Matrix3d mirror = model.Mirror();
  const int tip_bone = model.tip_bone[static_cast<int>(finger)];
  const Eigen::Vector3d tip_local(0, model.bones[tip_bone].length, 0);
  const int n = levels * levels * levels * levels;
  std::vector<Eigen::Vector4d> poses;
  std::vector<Eigen::Vector3f> tips;
  poses.reserve(n);
  tips.reserve(n);
  Pose pose = Pose::Zero();
  for (int i = 0; i < n; ++i) {
    Eigen::Vector4d angles;
    for (int k = 0, rest = i; k < kParamsPerFinger; ++k) {
      const int stride = static_cast<int>(std::pow(levels, kParamsPerFinger - 1 - k));
      angles[k] = values[k][rest / stride];
      rest %= stride;
    }
    pose.segment<4>(first) = angles;
    kin.Update(pose);
    poses.push_back(angles);
    tips.push_back((mirror * kin.PointOnBone(tip_bone, tip_local)).cast<float>());
  }
  return FingerDatabase(finger, std::move(poses), std::move(tips));
}

std::string EnvOrEmpty(const char* name) {
  const char* v = std::getenv(name);
  return v ? std::string(v) : std::string();
}

struct CacheHeader {
  char magic[8];
  uint32_t version;
  uint32_t levels;
  uint64_t model_hash;
  uint32_t fingers;
  uint32_t entries;  // per finger
};

std::string Serialise(const FingerDatabases& dbs) {
  std::ostringstream out(std::ios::binary);
  CacheHeader h{};
  std::memcpy(h.magic, kMagic, sizeof kMagic);
  h.version = kFingerDatabaseFormatVersion;
  h.levels = static_cast<uint32_t>(dbs.levels());
  h.model_hash = dbs.model_hash();
  h.fingers = kNumFingers;
  h.entries = static_cast<uint32_t>(dbs.finger(0).poses().size());
  out.write(reinterpret_cast<const char*>(&h), sizeof h);
  for (int f = 0; f < kNumFingers; ++f) {
    const FingerDatabase& db = dbs.finger(f);
    for (size_t i = 0; i < db.poses().size(); ++i) {
      out.write(reinterpret_cast<const char*>(db.poses()[i].data()), 4 * sizeof(double));
      out.write(reinterpret_cast<const char*>(db.tips()[i].data()), 3 * sizeof(float));
    }
  }
  return out.str();
}

enum class ReadStatus { kOk, kMissing, kStale, kCorrupt };

ReadStatus ReadCache(const std::string& path, uint64_t hash, int levels,
                     std::array<std::shared_ptr<const FingerDatabase>, kNumFingers>* out) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) return ReadStatus::kMissing;
  std::ifstream in(path, std::ios::binary);
  if (!in) return ReadStatus::kCorrupt;
  CacheHeader h{};
  if (!in.read(reinterpret_cast<char*>(&h), sizeof h)) return ReadStatus::kCorrupt;
  if (std::memcmp(h.magic, kMagic, sizeof kMagic) != 0) return ReadStatus::kCorrupt;
  const uint32_t expected_entries = static_cast<uint32_t>(levels * levels * levels * levels);
  if (h.version != kFingerDatabaseFormatVersion || h.model_hash != hash ||
      h.levels != static_cast<uint32_t>(levels)) {
    return ReadStatus::kStale;
  }
  if (h.fingers != kNumFingers || h.entries != expected_entries) return ReadStatus::kCorrupt;
  for (int f = 0; f < kNumFingers; ++f) {
    std::vector<Eigen::Vector4d> poses(h.entries);
    std::vector<Eigen::Vector3f> tips(h.entries);
    for (uint32_t i = 0; i < h.entries; ++i) {
      in.read(reinterpret_cast<char*>(poses[i].data()), 4 * sizeof(double));
      in.read(reinterpret_cast<char*>(tips[i].data()), 3 * sizeof(float));
      if (!in) return ReadStatus::kCorrupt;
      if (!poses[i].allFinite() || !tips[i].allFinite()) return ReadStatus::kCorrupt;
    }
    (*out)[f] = std::make_shared<FingerDatabase>(static_cast<Finger>(f), std::move(poses),
                                                 std::move(tips));
  }
  if (in.peek() != std::char_traits<char>::eof()) return ReadStatus::kCorrupt;  // trailing bytes
  return ReadStatus::kOk;
}

// Each kind of cache news is said once per process, not once per estimator or per test.
enum class News { kRebuilt, kWriteFailed };
void SayOnce(News kind, const std::string& message) {
  static std::once_flag once[2];
  std::call_once(once[static_cast<int>(kind)], [&] { std::cerr << "handtrack: " << message << "\n"; });
}

}  // namespace

uint64_t FingerDatabaseModelHash(const HandModel& model) {
  uint64_t h = 1469598103934665603ull;
  HashInt(&h, model.handedness == Handedness::kLeft ? 1 : 0);
  HashInt(&h, static_cast<int64_t>(model.bones.size()));
  for (const Bone& b : model.bones) {
    HashInt(&h, b.parent);
    for (int i = 0; i < 3; ++i) HashDouble(&h, b.offset[i]);
    for (int i = 0; i < 9; ++i) HashDouble(&h, b.rest_rotation.data()[i]);
    HashDouble(&h, b.length);
    HashInt(&h, b.flex_param);
    HashInt(&h, b.abd_param);
  }
  for (int p = kNumGlobalParams; p < kNumParams; ++p) {
    HashDouble(&h, model.limits[p].lower);
    HashDouble(&h, model.limits[p].upper);
  }
  for (int t : model.tip_bone) HashInt(&h, t);
  return h;
}

Eigen::Affine3d ModelPalmToWorld(const HandModel& model, const Pose& pose) {
  Eigen::Affine3d t = Eigen::Affine3d::Identity();
  t.linear() = RotationZYX(pose.segment<3>(kRx)) * model.Mirror();
  t.translation() = pose.segment<3>(kTx);
  return t;
}

std::string FingerDatabaseCachePath(const FingerDatabaseOptions& options, uint64_t model_hash) {
  std::filesystem::path dir;
  if (!options.cache_dir.empty()) {
    dir = options.cache_dir;
  } else if (const std::string env = EnvOrEmpty("HANDTRACK_CACHE_DIR"); !env.empty()) {
    dir = env;
  } else if (const std::string xdg = EnvOrEmpty("XDG_CACHE_HOME"); !xdg.empty()) {
    dir = std::filesystem::path(xdg) / "handtrack";
  } else if (const std::string home = EnvOrEmpty("HOME"); !home.empty()) {
    dir = std::filesystem::path(home) / ".cache" / "handtrack";
  } else {
    return {};
  }
  char name[64];
  std::snprintf(name, sizeof(name), "%s%016llx.bin", kCachePrefix, static_cast<unsigned long long>(model_hash));
  return (dir / name).string();
}

FingerDatabases FingerDatabases::Build(const HandModel& model, int levels) {
  if (levels < 2) {
    throw Error("finger databases: levels must be >= 2 (got " + std::to_string(levels) + ")");
  }
  FingerDatabases dbs;
  for (int f = 0; f < kNumFingers; ++f) {
    dbs.fingers_[f] = std::make_shared<FingerDatabase>(BuildFinger(model, static_cast<Finger>(f), levels));
  }
  dbs.levels_ = levels;
  dbs.model_hash_ = FingerDatabaseModelHash(model);
  return dbs;
}

FingerDatabases FingerDatabases::ForModel(const HandModel& model, const FingerDatabaseOptions& options) {
  if (!options.use_cache) return Build(model, options.levels);
  if (options.levels < 2) return Build(model, options.levels);  // throws the options error
  const uint64_t hash = FingerDatabaseModelHash(model);
  const std::string path = FingerDatabaseCachePath(options, hash);
  if (path.empty()) return Build(model, options.levels);

  FingerDatabases dbs;
  const ReadStatus status = ReadCache(path, hash, options.levels, &dbs.fingers_);
  if (status == ReadStatus::kOk) {
    dbs.levels_ = options.levels;
    dbs.model_hash_ = hash;
    dbs.source_ = DatabaseSource::kLoadedFromCache;
    dbs.cache_path_ = path;
    return dbs;
  }
  dbs = Build(model, options.levels);
  dbs.cache_path_ = path;
  dbs.source_ = status == ReadStatus::kMissing ? DatabaseSource::kBuiltNoCache
                : status == ReadStatus::kStale ? DatabaseSource::kRebuiltStale
                                               : DatabaseSource::kRebuiltCorrupt;
  std::string write_error;
  try {
    std::filesystem::create_directories(std::filesystem::path(path).parent_path());
    yaml::WriteFileAtomically(path, Serialise(dbs));
    PruneCache(std::filesystem::path(path).parent_path());
  } catch (const std::exception& e) {
    write_error = e.what();
  }
  if (status == ReadStatus::kStale) {
    SayOnce(News::kRebuilt, "finger databases: cache " + path +
                                " was built for another hand model or format version; rebuilt");
  } else if (status == ReadStatus::kCorrupt) {
    SayOnce(News::kRebuilt, "finger databases: cache " + path + " was unreadable or truncated; rebuilt");
  }
  if (!write_error.empty()) {
    SayOnce(News::kWriteFailed, "finger databases: could not write the cache (" + write_error +
                                    "); they are rebuilt on every start");
  }
  return dbs;
}

}  // namespace handtrack
