#include "common/yaml.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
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

double FiniteNumber(const cv::FileNode& node, const std::string& what) {
  if (!node.isReal() && !node.isInt()) throw Error(what + " must be a number");
  double v = static_cast<double>(node);
  if (!std::isfinite(v)) throw Error(what + " is not finite");
  return v;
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
  cv::FileStorage fs;
  try {
    // OpenCV wants the %YAML header to tell the format from the text; accept files without it.
    std::string body(text);
    if (body.rfind("%YAML", 0) != 0) body = "%YAML:1.0\n---\n" + body;
    fs.open(body, cv::FileStorage::READ | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
  } catch (const cv::Exception& e) {
    throw Error(source + ": not valid YAML (" + FirstLine(e.err) + ")");
  }
  if (!fs.isOpened()) throw Error(source + ": not valid YAML");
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
  return static_cast<std::string>(node);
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
    cv::Mat mat;
    try {
      node >> mat;
    } catch (const cv::Exception& e) {
      throw Error(what + " is not a valid matrix (" + FirstLine(e.err) + ")");
    }
    if (mat.empty()) throw Error(what + " is not a valid matrix");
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
  cv::FileNode node = map[key];
  if (node.empty() || node.isNone()) return fallback;
  return FiniteNumber(node, where + ": field '" + key + "'");
}

std::string ReadStringOr(const cv::FileNode& map, const char* key, const std::string& fallback,
                         const std::string& where) {
  cv::FileNode node = map[key];
  if (node.empty() || node.isNone()) return fallback;
  if (!node.isString()) throw Error(where + ": field '" + key + "' must be a string");
  return static_cast<std::string>(node);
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
