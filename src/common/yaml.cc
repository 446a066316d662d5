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
#include <utility>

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

AtomicFile::AtomicFile(std::string path, const std::string& flag)
    : path_(std::move(path)), tmp_(path_ + ".tmp." + std::to_string(::getpid())) {
  errno = 0;
  out_.open(tmp_, std::ios::binary | std::ios::trunc);
  if (!out_) {
    const std::string reason = errno != 0 ? std::strerror(errno) : "cannot create a file there";
    throw Error(path_ + ": cannot write (" + reason + ")" + (flag.empty() ? "" : " (" + flag + ")"));
  }
}

AtomicFile::~AtomicFile() {
  if (done_) return;
  out_.close();
  std::remove(tmp_.c_str());
}

void AtomicFile::Fail() {
  // errno still holds the failed write's reason (ENOSPC, EFBIG) unless a later call reset it.
  const std::string reason = errno != 0 ? std::strerror(errno) : "disk full or file size limit?";
  done_ = true;
  out_.close();
  std::remove(tmp_.c_str());
  throw Error(path_ + ": write failed (" + reason + "); the file was not written");
}

void AtomicFile::Check() {
  if (done_) throw Error(path_ + ": written after Commit");
  if (!out_) Fail();
}

void AtomicFile::Flush() {
  Check();  // a write that already failed: errno still says why
  errno = 0;
  out_.flush();
  if (!out_) Fail();
}

void AtomicFile::Commit() {
  Flush();
  out_.close();
  if (!out_) Fail();
  done_ = true;
  if (std::rename(tmp_.c_str(), path_.c_str()) != 0) {
    const std::string reason = std::strerror(errno);
    std::remove(tmp_.c_str());
    throw Error(path_ + ": cannot replace (" + reason + ")");
  }
}

void WriteFileAtomically(const std::string& path, std::string_view content) {
  AtomicFile file(path);
  errno = 0;
  file.stream().write(content.data(), static_cast<std::streamsize>(content.size()));
  file.Commit();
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

namespace {

// Optimal string alignment distance: insertions, deletions, substitutions and transpositions of
// neighbours ("iteratoins" is one edit from "iterations").
size_t EditDistance(std::string_view a, std::string_view b) {
  std::vector<std::vector<size_t>> d(a.size() + 1, std::vector<size_t>(b.size() + 1));
  for (size_t i = 0; i <= a.size(); ++i) d[i][0] = i;
  for (size_t j = 0; j <= b.size(); ++j) d[0][j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    for (size_t j = 1; j <= b.size(); ++j) {
      const size_t cost = a[i - 1] == b[j - 1] ? 0 : 1;
      d[i][j] = std::min({d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + cost});
      if (i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1]) {
        d[i][j] = std::min(d[i][j], d[i - 2][j - 2] + 1);
      }
    }
  }
  return d[a.size()][b.size()];
}

}  // namespace

std::string DidYouMean(std::string_view key, const std::vector<std::string>& known) {
  const std::string* best = nullptr;
  size_t best_distance = 0;
  for (const std::string& k : known) {
    const size_t distance = EditDistance(key, k);
    if (best == nullptr || distance < best_distance) {
      best = &k;
      best_distance = distance;
    }
  }
  // Close: at most a third of the key's letters changed (and at least two edits allowed), so that
  // "colour_radus" finds "colour_radius" but "foo" does not find "grow".
  if (best == nullptr || best_distance > std::max<size_t>(2, key.size() / 3)) return "";
  return " (did you mean '" + *best + "'?)";
}

void CheckKeys(const cv::FileNode& map, const std::vector<std::string>& known, const std::string& where) {
  if (!map.isMap()) return;
  for (const cv::FileNode& entry : map) {
    const std::string key = entry.name();
    if (std::find(known.begin(), known.end(), key) != known.end()) continue;
    std::string hint = DidYouMean(key, known);
    if (hint.empty() && !known.empty()) {
      hint = " (known keys:";
      for (size_t i = 0; i < known.size(); ++i) hint += (i ? ", " : " ") + known[i];
      hint += ")";
    }
    throw Error(where + ": unknown key '" + key + "'" + hint);
  }
}

void CheckKeys(const cv::FileNode& map, std::initializer_list<std::string_view> known,
               const std::string& where) {
  CheckKeys(map, std::vector<std::string>(known.begin(), known.end()), where);
}

void WriteVector3(cv::FileStorage& fs, const char* key, const Eigen::Vector3d& v) {
  fs << key << "[:" << v.x() << v.y() << v.z() << "]";
}

}  // namespace handtrack::yaml
