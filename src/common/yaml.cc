#include "common/yaml.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>
#include <unistd.h>

#include <opencv2/core.hpp>

#include "handtrack/error.h"

namespace handtrack::yaml {
namespace {

std::string FirstLine(const std::string& s) {
  std::string line = s.substr(0, s.find('\n'));
  while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.pop_back();
  return line;
}

cv::FileNode Required(const cv::FileNode& map, const char* key, const std::string& where) {
  if (!map.isMap()) throw Error(where + ": expected a map");
  cv::FileNode node = map[key];
  if (node.empty() || node.isNone()) throw Error(where + ": missing field '" + key + "'");
  return node;
}

// The node under `key` of an optional field: none when `map` itself is absent, an Error when it
// is not a map (cv::FileNode::operator[] asserts isMap() and would throw cv::Exception).
cv::FileNode Optional(const cv::FileNode& map, const char* key, const std::string& where) {
  if (map.empty() || map.isNone()) return cv::FileNode();
  if (!map.isMap()) throw Error(where + ": expected a map");
  return map[key];
}

// A string field's value. Quoted YAML strings may hold escapes such as "\n": a name or a setting
// with a control character in it would break every message that quotes it, and is a typo.
std::string Text(const cv::FileNode& node, const std::string& what) {
  const std::string value = static_cast<std::string>(node);
  for (const char c : value) {
    if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) {
      throw Error(what + " must be one line of printable text, got '" + Excerpt(value) + "'");
    }
  }
  return value;
}

double FiniteNumber(const cv::FileNode& node, const std::string& what) {
  if (!node.isReal() && !node.isInt()) throw Error(what + " must be a number");
  double v = static_cast<double>(node);
  if (!std::isfinite(v)) throw Error(what + " is not finite");
  return v;
}

// The project's YAML files are one block map each: a first field name at the start of a line,
// after nothing but comments, directives and one '---'. Checked before OpenCV parses the text
// because its parser (4.6, YAMLParser::parse) loops forever on some streams of several
// documents: after a '...' line, or after a first map indented on its first line and a '---',
// a next document that starts with '-' is never moved past. It also reads a NUL byte as the end
// of the text, and would silently drop the rest.
void CheckSingleMap(const std::string& body, int added_lines, const std::string& source) {
  if (body.find('\0') != std::string::npos) throw Error(source + ": contains a NUL byte (not a text file)");
  bool marker_seen = false, content_seen = false;
  size_t pos = 0;
  for (int n = 1 - added_lines; pos < body.size(); ++n) {
    const size_t end = std::min(body.find('\n', pos), body.size());
    const std::string_view line(body.data() + pos, end - pos);
    pos = end + 1;
    const std::string at = source + ": line " + std::to_string(n);
    if (content_seen) {
      if (line.rfind("---", 0) == 0 || line.rfind("...", 0) == 0) {
        throw Error(at + ": a second YAML document ('" + std::string(line.substr(0, 3)) +
                    "') is not supported: one map of fields per file");
      }
      continue;
    }
    const size_t first = line.find_first_not_of(' ');
    if (first == std::string_view::npos || line[first] == '#' || line[first] == '\r' ||
        (line[first] == '%' && !marker_seen)) {
      continue;  // blank, a comment or a directive (after '---' a '%' line is content)
    }
    if (first == 0 && line.rfind("---", 0) == 0 && !marker_seen) {
      const size_t after = line.find_first_not_of(' ', 3);
      if (after == std::string_view::npos || line[after] == '#' || line[after] == '\r') {
        marker_seen = true;
        continue;
      }
    }
    const char c = line[first];
    if (first != 0 || !(std::isalnum(static_cast<unsigned char>(c)) || c == '_')) {
      throw Error(at + ": expected a field name at the start of the line (the file must be one YAML map "
                       "of fields), got '" + Excerpt(line, 40) + "'");
    }
    content_seen = true;
  }
}

}  // namespace

std::string ReadFileText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path + ": cannot read (" + std::strerror(errno) + ")");
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw Error(path + ": read error");
  return ss.str();
}

void WriteFileAtomically(const std::string& path, std::string_view content) {
  const std::string tmp = path + ".tmp." + std::to_string(::getpid());
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw Error(path + ": cannot write (" + std::strerror(errno) + ")");
    out.write(content.data(), static_cast<std::streamsize>(content.size()));
    out.flush();
    if (!out) {
      std::remove(tmp.c_str());
      throw Error(path + ": write failed (disk full?)");
    }
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string reason = std::strerror(errno);
    std::remove(tmp.c_str());
    throw Error(path + ": cannot replace (" + reason + ")");
  }
}

cv::FileStorage OpenForRead(std::string_view text, const std::string& source) {
  if (text.find_first_not_of(" \t\r\n") == std::string_view::npos) {
    throw Error(source + ": empty file");
  }
  // OpenCV wants the %YAML header to tell the format from the text; accept files without it.
  std::string body(text);
  int added_lines = 0;
  if (body.rfind("%YAML", 0) != 0) {
    body = "%YAML:1.0\n---\n" + body;
    added_lines = 2;
  }
  CheckSingleMap(body, added_lines, source);
  cv::FileStorage fs;
  try {
    fs.open(body, cv::FileStorage::READ | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
  } catch (const cv::Exception& e) {
    throw Error(source + ": not valid YAML (" + Excerpt(FirstLine(e.err), 200) + ")");
  } catch (const std::exception& e) {
    // OpenCV 4.6's parser has a few bugs of its own (an empty key makes it construct a string of
    // negative length): the text is still not something it can read.
    throw Error(source + ": not valid YAML (the parser failed: " + Excerpt(e.what(), 200) + ")");
  }
  if (!fs.isOpened()) throw Error(source + ": not valid YAML");
  if (!fs.root().isMap()) throw Error(source + ": expected a map of fields at the top level");
  return fs;
}

double ReadDouble(const cv::FileNode& map, const char* key, const std::string& where) {
  return FiniteNumber(Required(map, key, where), where + ": field '" + key + "'");
}

int ReadInt(const cv::FileNode& map, const char* key, const std::string& where) {
  cv::FileNode node = Required(map, key, where);
  if (!node.isInt()) throw Error(where + ": field '" + key + "' must be an integer");
  return static_cast<int>(node);
}

std::string ReadString(const cv::FileNode& map, const char* key, const std::string& where) {
  cv::FileNode node = Required(map, key, where);
  if (!node.isString()) throw Error(where + ": field '" + key + "' must be a string");
  return Text(node, where + ": field '" + key + "'");
}

Eigen::Vector3d ReadVector3(const cv::FileNode& map, const char* key, const std::string& where) {
  return ReadMatrix(map, key, 3, 1, where);
}

Eigen::MatrixXd ReadMatrix(const cv::FileNode& map, const char* key, int rows, int cols,
                           const std::string& where) {
  cv::FileNode node = Required(map, key, where);
  const std::string what = where + ": field '" + key + "'";
  const std::string shape = std::to_string(rows) + "x" + std::to_string(cols);
  Eigen::MatrixXd m(rows, cols);
  if (node.isMap()) {
    // OpenCV allocates rows x cols before it reads the data, and reads a rows or cols that is not
    // a number as INT_MAX: check the shape first, so a corrupt header cannot ask for gigabytes.
    const cv::FileNode file_rows = node["rows"], file_cols = node["cols"];
    if (!file_rows.isInt() || !file_cols.isInt() || static_cast<int>(file_rows) <= 0 ||
        static_cast<int>(file_cols) <= 0) {
      throw Error(what + " is not a valid matrix (rows and cols must be positive integers)");
    }
    if (static_cast<int64_t>(static_cast<int>(file_rows)) * static_cast<int>(file_cols) != rows * cols) {
      throw Error(what + " must be " + shape + ", got " + std::to_string(static_cast<int>(file_rows)) + "x" +
                  std::to_string(static_cast<int>(file_cols)));
    }
    cv::Mat mat;
    try {
      node >> mat;
    } catch (const cv::Exception& e) {
      throw Error(what + " is not a valid matrix (" + FirstLine(e.err) + ")");
    }
    if (mat.empty() || mat.channels() != 1) throw Error(what + " is not a valid matrix");
    if (mat.total() != static_cast<size_t>(rows * cols)) {
      throw Error(what + " must be " + shape + ", got " + std::to_string(mat.rows) + "x" +
                  std::to_string(mat.cols));
    }
    mat.convertTo(mat, CV_64F);
    mat = mat.reshape(1, rows);
    for (int r = 0; r < rows; ++r)
      for (int c = 0; c < cols; ++c) m(r, c) = mat.at<double>(r, c);
  } else if (node.isSeq()) {
    if (node.size() != static_cast<size_t>(rows * cols)) {
      throw Error(what + " must have " + std::to_string(rows * cols) + " numbers, got " +
                  std::to_string(node.size()));
    }
    for (int i = 0; i < rows * cols; ++i) {
      m(i / cols, i % cols) = FiniteNumber(node[i], what + "[" + std::to_string(i) + "]");
    }
  } else {
    throw Error(what + " must be a " + shape + " matrix");
  }
  for (int i = 0; i < m.size(); ++i) {
    if (!std::isfinite(m.data()[i])) throw Error(what + " has a non-finite entry");
  }
  return m;
}

double ReadDoubleOr(const cv::FileNode& map, const char* key, double fallback,
                    const std::string& where) {
  cv::FileNode node = Optional(map, key, where);
  if (node.empty() || node.isNone()) return fallback;
  return FiniteNumber(node, where + ": field '" + key + "'");
}

std::string ReadStringOr(const cv::FileNode& map, const char* key, const std::string& fallback,
                         const std::string& where) {
  cv::FileNode node = Optional(map, key, where);
  if (node.empty() || node.isNone()) return fallback;
  if (!node.isString()) throw Error(where + ": field '" + key + "' must be a string");
  return Text(node, where + ": field '" + key + "'");
}

void WriteVector3(cv::FileStorage& fs, const char* key, const Eigen::Vector3d& v) {
  fs << key << "[:" << v.x() << v.y() << v.z() << "]";
}

}  // namespace handtrack::yaml
