#include "io/poses_csv.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <cstring>
#include <cmath>
#include <sstream>

#include "common/yaml.h"
#include "handtrack/error.h"

namespace handtrack {
namespace csv {

std::vector<std::string> SplitLine(std::string_view line) {
  std::vector<std::string> cells;
  size_t start = 0;
  while (true) {
    const size_t comma = line.find(',', start);
    std::string_view cell = line.substr(start, comma == std::string_view::npos ? comma : comma - start);
    const size_t first = cell.find_first_not_of(" \t\r");
    const size_t last = cell.find_last_not_of(" \t\r");
    cells.emplace_back(first == std::string_view::npos ? std::string_view() : cell.substr(first, last - first + 1));
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  return cells;
}

void AppendCell(std::string* line, std::string_view cell) {
  line->push_back(',');
  line->append(cell);
}

std::string FormatDouble(double value) {
  char buffer[64];
  const auto [end, ec] = std::to_chars(buffer, buffer + sizeof(buffer), value);
  return std::string(buffer, end);
}

bool ParseFiniteDouble(std::string_view cell, double* value) {
  if (cell.empty()) return false;
  const char* begin = cell.data();
  if (*begin == '+') ++begin;  // from_chars does not take a leading '+', other writers do
  const auto [end, ec] = std::from_chars(begin, cell.data() + cell.size(), *value);
  return ec == std::errc() && end == cell.data() + cell.size() && std::isfinite(*value);
}

bool ParseFrameIndex(std::string_view cell, int* value) {
  const auto [end, ec] = std::from_chars(cell.data(), cell.data() + cell.size(), *value);
  return !cell.empty() && ec == std::errc() && end == cell.data() + cell.size() && *value >= 0;
}

}  // namespace csv

namespace {

// The lines of a text with their 1-based numbers; blank lines are dropped (a trailing newline or
// an editor's empty last line is not a row).
struct Line {
  int number;
  std::string text;
};
std::vector<Line> NonBlankLines(const std::string& text) {
  std::vector<Line> lines;
  std::istringstream in(text);
  std::string line;
  for (int n = 1; std::getline(in, line); ++n) {
    if (line.find_first_not_of(" \t\r") != std::string::npos) lines.push_back({n, line});
  }
  return lines;
}

std::string At(const std::string& source, int line) { return source + ":" + std::to_string(line); }

std::vector<std::string> PoseHeaderCells(bool with_sites) {
  std::vector<std::string> cells = {"frame"};
  for (std::string_view name : kParamNames) cells.emplace_back(name);
  if (!with_sites) return cells;
  for (std::string_view site : kSiteNames) {
    for (const char* axis : {"_x", "_y", "_z"}) cells.push_back(std::string(site) + axis);
  }
  cells.emplace_back("winner");
  return cells;
}

std::string JoinCells(const std::vector<std::string>& cells) {
  std::string line;
  for (size_t i = 0; i < cells.size(); ++i) line += (i ? "," : "") + cells[i];
  return line;
}

// Throws naming the first column that differs from `expected`.
void CheckHeader(const Line& line, const std::vector<std::string>& expected, const std::string& source) {
  const std::vector<std::string> cells = csv::SplitLine(line.text);
  for (size_t i = 0; i < expected.size(); ++i) {
    if (i >= cells.size()) {
      throw Error(At(source, line.number) + ": header ends after " + std::to_string(cells.size()) +
                  " columns; column " + std::to_string(i + 1) + " should be '" + expected[i] + "'");
    }
    if (cells[i] != expected[i]) {
      throw Error(At(source, line.number) + ": header column " + std::to_string(i + 1) + " is '" +
                  Excerpt(cells[i]) + "', expected '" + expected[i] + "'");
    }
  }
  if (cells.size() > expected.size()) {
    throw Error(At(source, line.number) + ": header has " + std::to_string(cells.size()) +
                " columns, expected " + std::to_string(expected.size()) + " (extra column '" +
                Excerpt(cells[expected.size()]) + "')");
  }
}

// Splits a data row and checks its cell count.
std::vector<std::string> RowCells(const Line& line, size_t expected, const std::string& source) {
  std::vector<std::string> cells = csv::SplitLine(line.text);
  if (cells.size() != expected) {
    throw Error(At(source, line.number) + ": " + std::to_string(cells.size()) + " columns, expected " +
                std::to_string(expected));
  }
  return cells;
}

double NumberCell(const std::string& cell, const std::string& column, const Line& line,
                  const std::string& source) {
  double v = 0;
  if (!csv::ParseFiniteDouble(cell, &v)) {
    throw Error(At(source, line.number) + ": column '" + column + "' is '" + Excerpt(cell) +
                "', expected a finite number");
  }
  return v;
}

// The frame column, which must increase from row to row.
int FrameCell(const std::string& cell, int previous, const Line& line, const std::string& source) {
  int frame = 0;
  if (!csv::ParseFrameIndex(cell, &frame)) {
    throw Error(At(source, line.number) + ": frame '" + Excerpt(cell) + "' is not a non-negative integer");
  }
  if (frame <= previous) {
    throw Error(At(source, line.number) + ": frame " + std::to_string(frame) +
                " does not follow frame " + std::to_string(previous) + " (frames must increase)");
  }
  return frame;
}

Pose ParamCells(const std::vector<std::string>& cells, const Line& line, const std::string& source) {
  Pose pose;
  for (int p = 0; p < kNumParams; ++p) {
    pose[p] = NumberCell(cells[1 + p], std::string(kParamNames[p]), line, source);
  }
  return pose;
}

void AppendPose(const Pose& pose, int frame, const std::string& path, std::string* out) {
  for (int p = 0; p < kNumParams; ++p) {
    if (!std::isfinite(pose[p])) {
      throw Error(path + ": frame " + std::to_string(frame) + ": parameter '" +
                  std::string(kParamNames[p]) + "' is not finite (not written)");
    }
    csv::AppendCell(out, csv::FormatDouble(pose[p]));
  }
}

// Splits a line of numbers at commas, spaces and tabs.
std::vector<std::string> Tokens(const std::string& line) {
  std::vector<std::string> tokens;
  std::string token;
  std::istringstream in(line);
  while (in >> token) {
    size_t start = 0;
    while (start <= token.size()) {
      const size_t comma = token.find(',', start);
      const std::string part = token.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
      if (!part.empty()) tokens.push_back(part);
      if (comma == std::string::npos) break;
      start = comma + 1;
    }
  }
  return tokens;
}

// The htrack layout: 24 joints x (x y z) per line; fingertip joints in Site order, 0-based.
constexpr int kHtrackNumbers = 72;
constexpr int kHtrackTipJoint[kNumFingers] = {7, 23, 19, 15, 11};

std::vector<SiteFrame> ParseHtrack(const std::vector<Line>& lines, const std::string& source) {
  std::vector<SiteFrame> frames;
  for (const Line& line : lines) {
    const std::vector<std::string> tokens = Tokens(line.text);
    if (tokens.size() != kHtrackNumbers) {
      throw Error(At(source, line.number) + ": " + std::to_string(tokens.size()) +
                  " numbers, expected 72 (htrack layout: 24 joints x y z)");
    }
    double v[kHtrackNumbers];
    for (int i = 0; i < kHtrackNumbers; ++i) {
      if (!csv::ParseFiniteDouble(tokens[i], &v[i])) {
        throw Error(At(source, line.number) + ": number " + std::to_string(i + 1) + " is '" +
                    Excerpt(tokens[i]) + "', expected a finite number");
      }
    }
    SiteFrame frame;
    for (int f = 0; f < kNumFingers; ++f) {
      const double* joint = v + 3 * kHtrackTipJoint[f];
      frame.position[f] = Eigen::Vector3d(joint[0], joint[1], joint[2]);
      frame.valid[f] = true;
    }
    frame.position[kPalmCentre].setZero();  // and invalid: htrack has no such joint
    frames.push_back(frame);
  }
  return frames;
}

}  // namespace

std::string PosesCsvHeader() { return JoinCells(PoseHeaderCells(true)); }

// Appends one poses-file line (with its newline) for `row`; errors name `path`.
void AppendPoseRow(const PoseRecord& row, const std::string& path, std::string* out) {
  *out += std::to_string(row.frame);
  AppendPose(row.pose, row.frame, path, out);
  for (int s = 0; s < kNumSites; ++s) {
    const Eigen::Vector3d& p = row.sites.position[s];
    if (!row.sites.valid[s]) {
      *out += ",,,";
      continue;
    }
    if (!p.allFinite()) {
      throw Error(path + ": frame " + std::to_string(row.frame) + ": site '" + std::string(kSiteNames[s]) +
                  "' is valid but not finite (not written)");
    }
    for (int a = 0; a < 3; ++a) csv::AppendCell(out, csv::FormatDouble(p[a]));
  }
  if (row.winner.find_first_of(",\r\n") != std::string::npos) {
    throw Error(path + ": frame " + std::to_string(row.frame) + ": winner '" + row.winner +
                "' contains a comma or a line break");
  }
  csv::AppendCell(out, row.winner);
  *out += "\n";
}

void WritePosesCsv(const std::string& path, const std::vector<PoseRecord>& rows) {
  std::string out = PosesCsvHeader() + "\n";
  for (const PoseRecord& row : rows) AppendPoseRow(row, path, &out);
  yaml::WriteFileAtomically(path, out);
}

PosesCsvWriter::PosesCsvWriter(const std::string& path) : path_(path) {
  fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd_ < 0) throw Error(path + ": cannot write the poses file (" + std::strerror(errno) + ")");
  pending_ = PosesCsvHeader() + "\n";
  Flush();
}

PosesCsvWriter::~PosesCsvWriter() {
  try {
    Close();
  } catch (const Error&) {
    // Close() is how a caller learns of a failed write; a destructor cannot report it.
  }
}

void PosesCsvWriter::Append(const PoseRecord& row) {
  if (fd_ < 0) throw Error(path_ + ": the poses file is closed");
  if (rows_ > 0 && row.frame <= last_frame_) {
    throw Error(path_ + ": frame " + std::to_string(row.frame) + " after frame " + std::to_string(last_frame_) +
                " (frame indices must increase)");
  }
  AppendPoseRow(row, path_, &pending_);
  last_frame_ = row.frame;
  ++rows_;
}

// Writes the pending lines. A write that fails part-way (a full disk, a file size limit) is cut
// back to the last complete line, so the file stays a complete poses CSV.
void PosesCsvWriter::Flush() {
  if (fd_ < 0 || pending_.empty()) return;
  size_t done = 0;
  while (done < pending_.size()) {
    const ssize_t n = ::write(fd_, pending_.data() + done, pending_.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const std::string reason = n < 0 ? std::strerror(errno) : "nothing written";
      if (::ftruncate(fd_, static_cast<off_t>(flushed_bytes_)) == 0) ::lseek(fd_, 0, SEEK_END);
      throw Error(path_ + ": cannot write the poses file (" + reason + "); it holds the " +
                  std::to_string(flushed_rows_) + " rows written before");
    }
    done += static_cast<size_t>(n);
  }
  flushed_bytes_ += pending_.size();
  flushed_rows_ = rows_;
  pending_.clear();
}

void PosesCsvWriter::Close() {
  if (fd_ < 0) return;
  try {
    Flush();
  } catch (const Error&) {
    ::close(fd_);
    fd_ = -1;
    throw;
  }
  const int fd = fd_;
  fd_ = -1;
  if (::close(fd) != 0) throw Error(path_ + ": cannot close the poses file (" + std::strerror(errno) + ")");
}

std::vector<PoseRecord> ParsePosesCsv(const std::string& text, const std::string& source) {
  const std::vector<Line> lines = NonBlankLines(text);
  if (lines.empty()) throw Error(source + ": empty file (expected a poses CSV header)");
  const std::vector<std::string> header = PoseHeaderCells(true);
  CheckHeader(lines[0], header, source);
  std::vector<PoseRecord> rows;
  int previous = -1;
  for (size_t i = 1; i < lines.size(); ++i) {
    const Line& line = lines[i];
    const std::vector<std::string> cells = RowCells(line, header.size(), source);
    PoseRecord row;
    row.frame = previous = FrameCell(cells[0], previous, line, source);
    row.pose = ParamCells(cells, line, source);
    for (int s = 0; s < kNumSites; ++s) {
      const size_t c = 1 + kNumParams + 3 * s;
      const int empty = cells[c].empty() + cells[c + 1].empty() + cells[c + 2].empty();
      if (empty == 3) continue;  // an invalid site
      if (empty != 0) {
        throw Error(At(source, line.number) + ": site '" + std::string(kSiteNames[s]) +
                    "' has some coordinates empty: give all three or none");
      }
      for (int a = 0; a < 3; ++a) row.sites.position[s][a] = NumberCell(cells[c + a], header[c + a], line, source);
      row.sites.valid[s] = true;
    }
    row.winner = cells.back();
    rows.push_back(std::move(row));
  }
  return rows;
}

std::vector<PoseRecord> ReadPosesCsv(const std::string& path) {
  return ParsePosesCsv(yaml::ReadFileText(path), path);
}

std::vector<SiteFrame> ParsePoseSites(const std::string& text, const std::string& source) {
  const std::vector<Line> lines = NonBlankLines(text);
  if (lines.empty()) throw Error(source + ": empty file (expected poses or a trajectory)");
  const std::string& first = lines[0].text;
  if (first.compare(first.find_first_not_of(" \t"), 5, "frame") == 0) {
    std::vector<SiteFrame> frames;
    for (const PoseRecord& row : ParsePosesCsv(text, source)) {
      if (row.frame >= kMaxPoseSitesFrames) {
        throw Error(source + ": frame " + std::to_string(row.frame) + " is beyond the last frame " +
                    std::to_string(kMaxPoseSitesFrames - 1) + " a poses file may have (the sites are "
                    "returned by frame index)");
      }
      frames.resize(static_cast<size_t>(row.frame) + 1);  // frames the file skips stay all-invalid
      frames[row.frame] = row.sites;
    }
    if (frames.empty()) throw Error(source + ": poses file has a header but no rows");
    return frames;
  }
  const size_t fields = Tokens(lines[0].text).size();
  if (fields == 3) return ParsePos3D(text, source);
  if (fields == kHtrackNumbers) return ParseHtrack(lines, source);
  throw Error(At(source, lines[0].number) + ": not a poses CSV (header 'frame,...'), a Pos3D file " +
              "(3 numbers a line) or an htrack file (72 numbers a line): the line has " +
              std::to_string(fields) + " fields");
}

std::vector<SiteFrame> ReadPoseSites(const std::string& path) {
  return ParsePoseSites(yaml::ReadFileText(path), path);
}

void WritePoseAnnotations(const std::string& path, const std::vector<FramePose>& rows) {
  std::string out = JoinCells(PoseHeaderCells(false)) + "\n";
  for (const FramePose& row : rows) {
    out += std::to_string(row.frame);
    AppendPose(row.pose, row.frame, path, &out);
    out += "\n";
  }
  yaml::WriteFileAtomically(path, out);
}

std::vector<FramePose> ReadPoseAnnotations(const std::string& path) {
  const std::vector<Line> lines = NonBlankLines(yaml::ReadFileText(path));
  if (lines.empty()) throw Error(path + ": empty file (expected a pose.csv header)");
  const std::vector<std::string> header = PoseHeaderCells(false);
  CheckHeader(lines[0], header, path);
  std::vector<FramePose> rows;
  int previous = -1;
  for (size_t i = 1; i < lines.size(); ++i) {
    const std::vector<std::string> cells = RowCells(lines[i], header.size(), path);
    FramePose row;
    row.frame = previous = FrameCell(cells[0], previous, lines[i], path);
    row.pose = ParamCells(cells, lines[i], path);
    rows.push_back(row);
  }
  return rows;
}

}  // namespace handtrack
