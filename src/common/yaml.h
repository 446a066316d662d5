#pragma once

#include <Eigen/Core>
#include <opencv2/core/persistence.hpp>
#include <fstream>
#include <initializer_list>
#include <string>
#include <string_view>
#include <vector>

// Reading and writing the project's YAML files (hand models, rigs, configs) with OpenCV's
// FileStorage, with errors that name the file and the field. `where` is the context prefix of every
// message, e.g. "config/rig.yaml: cameras[2]".
namespace handtrack::yaml {

// The whole file as text. Throws Error("<path>: cannot read (<reason>)").
std::string ReadFileText(const std::string& path);

// Writes `content` to a temporary file beside `path`, then renames it over `path`, so an existing
// file is never left half written. Throws Error naming the path and the reason (a full disk, a
// file size limit), and removes the temporary (AtomicFile).
void WriteFileAtomically(const std::string& path, std::string_view content);

// A file written through a temporary beside it, `<path>.tmp.<pid>`, renamed over `path` by
// Commit only: a reader never sees it half written, and a write that fails (a full disk, a file
// size limit) leaves `path` as it was. The temporary is created at construction, so an unwritable
// path is refused before any work; it is removed when the object goes without Commit.
class AtomicFile {
 public:
  // Throws Error("<path>: cannot write (<reason>)"); `flag` (e.g. "--out"), when given, is named
  // too.
  explicit AtomicFile(std::string path, const std::string& flag = "");
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  std::ostream& stream() { return out_; }
  const std::string& path() const { return path_; }
  // Throws as Flush does when a write so far failed, without writing out the buffer: to stop at
  // the first failed write, while errno still tells why.
  void Check();
  // Writes out what is buffered; throws Error naming the path and the reason (e.g. "File too
  // large") when any write so far failed, and removes the temporary. Lets several files be
  // checked before the first is renamed.
  void Flush();
  // Flush, then renames the temporary over `path`.
  void Commit();

 private:
  [[noreturn]] void Fail();

  std::string path_, tmp_;
  std::ofstream out_;
  bool done_ = false;
};

// Parses YAML text. Throws Error("<source>: not valid YAML (<parser message>)") on a truncated or
// malformed file, Error("<source>: empty file") on an empty one, and an Error when a document of
// it is not a map of fields (every file of the project is one).
cv::FileStorage OpenForRead(std::string_view text, const std::string& source);

// Required fields. Each throws Error("<where>: missing field '<key>'") when absent, and a message
// naming the field when it has the wrong type, size, or a non-finite value, or is a string with a
// control character in it (a quoted "\n").
double ReadDouble(const cv::FileNode& map, const char* key, const std::string& where);
int ReadInt(const cv::FileNode& map, const char* key, const std::string& where);
std::string ReadString(const cv::FileNode& map, const char* key, const std::string& where);
Eigen::Vector3d ReadVector3(const cv::FileNode& map, const char* key, const std::string& where);
// A rows x cols matrix, stored either as an OpenCV matrix (!!opencv-matrix) or as a flat sequence
// of rows*cols numbers in row-major order.
Eigen::MatrixXd ReadMatrix(const cv::FileNode& map, const char* key, int rows, int cols,
                           const std::string& where);

// Optional fields: `fallback` when absent (also when `map` itself is absent), the same checks as
// above when present; an Error when `map` is there but not a map.
double ReadDoubleOr(const cv::FileNode& map, const char* key, double fallback,
                    const std::string& where);
std::string ReadStringOr(const cv::FileNode& map, const char* key, const std::string& fallback,
                         const std::string& where);

// Refuses a key of `map` that the loader does not read, so that a typo is an error rather than a
// default used in silence. Throws Error("<where>: unknown key 'max_iteratons' (did you mean
// 'max_iterations'?)") with the nearest of `known` by edit distance, or the list of `known` when
// none is close. Does nothing when `map` is not a map (the loader reports that).
void CheckKeys(const cv::FileNode& map, const std::vector<std::string>& known, const std::string& where);
void CheckKeys(const cv::FileNode& map, std::initializer_list<std::string_view> known,
               const std::string& where);

// " (did you mean 'max_iterations'?)" for the nearest of `known` to `key` when it is close (a few
// edits), else "".
std::string DidYouMean(std::string_view key, const std::vector<std::string>& known);

// Writes a 3-vector as a flow sequence [x, y, z] under `key`.
void WriteVector3(cv::FileStorage& fs, const char* key, const Eigen::Vector3d& v);

}  // namespace handtrack::yaml
