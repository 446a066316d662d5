#pragma once

#include <Eigen/Core>
#include <opencv2/core/persistence.hpp>
#include <string>
#include <string_view>

// Reading and writing the project's YAML files (hand models, rigs, configs) with OpenCV's
// FileStorage, with errors that name the file and the field. `where` is the context prefix of every
// message, e.g. "config/rig.yaml: cameras[2]".
namespace handtrack::yaml {

// The whole file as text. Throws Error("<path>: cannot read (<reason>)").
std::string ReadFileText(const std::string& path);

// Writes `content` to a temporary file beside `path`, then renames it over `path`, so an existing
// file is never left half written. Throws Error naming the path.
void WriteFileAtomically(const std::string& path, std::string_view content);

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

// Writes a 3-vector as a flow sequence [x, y, z] under `key`.
void WriteVector3(cv::FileStorage& fs, const char* key, const Eigen::Vector3d& v);

}  // namespace handtrack::yaml
