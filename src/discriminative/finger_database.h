#pragma once

// Per-finger pose databases of the part-based pose retrieval (paper Section 5.1).
//
// For each finger the four angles of pose.h (base flexion, base abduction, middle and distal
// flexion; for the thumb CMC flexion + abduction, MCP and IP flexion) are discretised into
// `levels` evenly spaced values each, end points included, inside the hand model's joint limits:
// levels^4 poses (8^4 = 4096 by default). Each pose is indexed by the finger's tip in the hand
// model's own palm frame (HandKinematics with all global parameters zero, before the left-hand
// mirror: +x toward the thumb side, +y wrist -> fingers, +z palmar normal, origin at the wrist, mm)
// in a FLANN k-d tree, so a fingertip seen in the palm frame finds its nearest finger pose.
//
// The tables depend only on the hand model, so they are cached on disk (FingerDatabaseCache):
// a binary file with a format version and a hash of everything in the model that moves a
// fingertip. A missing, unreadable, truncated or stale file (another model, another version,
// another level count) is rebuilt and rewritten atomically, never trusted.

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "handtrack/pose.h"
#include "model/hand_model.h"

namespace handtrack {

struct FingerDatabaseOptions {
  // Discretisation levels per degree of freedom (paper: 8). >= 2.
  int levels = 8;
  // Folder of the cache files (one per model). Empty: $HANDTRACK_CACHE_DIR, else $XDG_CACHE_HOME/handtrack, else
  // $HOME/.cache/handtrack. When no folder can be used the databases are built in memory.
  std::string cache_dir;
  // false: always build, never read or write a cache file.
  bool use_cache = true;
};

// One finger's table: poses[i] (the finger's four angles, radians, in pose.h order) has its tip at
// tips[i] in the palm frame.
class FingerDatabase {
 public:
  FingerDatabase(Finger finger, std::vector<Eigen::Vector4d> poses, std::vector<Eigen::Vector3f> tips);
  ~FingerDatabase();
  FingerDatabase(FingerDatabase&&) noexcept;
  FingerDatabase& operator=(FingerDatabase&&) noexcept;

  struct Match {
    int index = -1;          // into poses() / tips()
    double distance_mm = 0;  // Euclidean distance from the query to tips()[index]
  };
  // Nearest entry to a fingertip given in the palm frame (exact search: a single k-d tree, which
  // in 3D is exact and faster than randomised forests).
  Match Nearest(const Eigen::Vector3d& tip_in_palm) const;

  Finger finger() const { return finger_; }
  const std::vector<Eigen::Vector4d>& poses() const { return poses_; }
  const std::vector<Eigen::Vector3f>& tips() const { return tips_; }

 private:
  struct Index;
  Finger finger_;
  std::vector<Eigen::Vector4d> poses_;
  std::vector<Eigen::Vector3f> tips_;
  std::unique_ptr<Index> index_;
};

// How FingerDatabases::ForModel obtained its tables.
enum class DatabaseSource {
  kBuilt,            // built in memory (no cache in use)
  kLoadedFromCache,  // read from a valid cache file
  kBuiltNoCache,     // the cache file was missing: built and written
  kRebuiltStale,     // the cache file was for another model / version / level count: rebuilt
  kRebuiltCorrupt,   // the cache file was unreadable or truncated: rebuilt
};

class FingerDatabases {
 public:
  // Builds the five tables from `model` (no cache).
  static FingerDatabases Build(const HandModel& model, int levels = 8);
  // The tables for `model`, from the cache when it is valid, else built (and the cache written).
  // A rebuild of an existing cache file is said once per process on stderr. Never throws for a
  // bad cache file; throws handtrack::Error only for invalid options (levels < 2).
  static FingerDatabases ForModel(const HandModel& model, const FingerDatabaseOptions& options = {});

  const FingerDatabase& operator[](Finger f) const { return *fingers_[static_cast<int>(f)]; }
  const FingerDatabase& finger(int f) const { return *fingers_[f]; }
  int levels() const { return levels_; }
  uint64_t model_hash() const { return model_hash_; }
  DatabaseSource source() const { return source_; }
  const std::string& cache_path() const { return cache_path_; }  // empty when no cache was used

 private:
  std::array<std::shared_ptr<const FingerDatabase>, kNumFingers> fingers_;
  int levels_ = 0;
  uint64_t model_hash_ = 0;
  DatabaseSource source_ = DatabaseSource::kBuilt;
  std::string cache_path_;
};

// FNV-1a hash of everything in `model` that moves a fingertip in the palm frame: handedness,
// every bone's parent, offset, rest rotation, length and parameters, the finger joint limits and
// the tip bones. Two models with the same hash have the same databases.
uint64_t FingerDatabaseModelHash(const HandModel& model);

// The palm frame -> world transform of the model's palm frame for a pose: world = t + R M local
// (kinematics.h). PalmToWorld(pose).inverse() maps a world fingertip into the databases' frame.
Eigen::Affine3d ModelPalmToWorld(const HandModel& model, const Pose& pose);

// The cache file FingerDatabases::ForModel uses for `options` and the model of `model_hash`
// (FingerDatabaseModelHash): one file per model; empty when no folder is usable.
std::string FingerDatabaseCachePath(const FingerDatabaseOptions& options, uint64_t model_hash);

// Version of the cache file layout; bump when the layout or the table contents change.
inline constexpr uint32_t kFingerDatabaseFormatVersion = 1;

}  // namespace handtrack
