#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "handtrack/pose.h"
#include "io/pos3d.h"

// The poses file that `handtrack track` writes (docs/design.md, "Poses file"), the ground-truth
// parameters file of a dataset (annotations/pose.csv), and a reader that takes the fingertips and
// palm centre out of any of the three trajectory layouts `handtrack eval` accepts.
namespace handtrack {

// One row of a poses file.
struct PoseRecord {
  int frame = 0;               // frame index of the dataset (frames.csv)
  Pose pose = Pose::Zero();    // the 26 parameters, kParamNames order
  SiteFrame sites;             // fingertips + palm centre, mm, depth camera frame
  std::string winner;          // which estimator won the fusion: "sog", "discriminative", "none", ...
};

// The header line, without a newline:
//   frame,tx,ty,...,little_dip_flex,thumb_tip_x,thumb_tip_y,thumb_tip_z,...,palm_centre_z,winner
std::string PosesCsvHeader();

// Writes the rows atomically (temporary file + rename). Numbers are written with the shortest
// decimal form that reads back to the same double, so a round trip is exact. An invalid site is
// written as three empty cells: a NaN is never written. Throws handtrack::Error naming the path
// and the frame when a parameter or a valid site is not finite, or when the winner contains a
// comma or a line break.
void WritePosesCsv(const std::string& path, const std::vector<PoseRecord>& rows);

// Writes a poses file as tracking goes (a live session): the header at once, then rows as they
// come, written out by Flush in whole lines, so that after every Flush the file on disk is a
// complete poses file that ReadPosesCsv reads. A tracker killed between two flushes keeps every
// row of the earlier one. Memory holds only the rows since the last Flush.
class PosesCsvWriter {
 public:
  // Creates (or truncates) `path` and writes the header. Throws handtrack::Error naming the path.
  explicit PosesCsvWriter(const std::string& path);
  ~PosesCsvWriter();  // Close(), its errors dropped: call Close() to see them
  PosesCsvWriter(const PosesCsvWriter&) = delete;
  PosesCsvWriter& operator=(const PosesCsvWriter&) = delete;

  // Queues one row; the checks of WritePosesCsv, and frame indices must increase.
  void Append(const PoseRecord& row);
  // Writes the queued rows. On a failed write the file is cut back to the rows written before and
  // handtrack::Error says how many it holds.
  void Flush();
  // Flush, then close. Safe to call twice.
  void Close();

  const std::string& path() const { return path_; }
  size_t rows() const { return rows_; }                // appended so far
  size_t flushed_rows() const { return flushed_rows_; }  // on disk

 private:
  std::string path_;
  int fd_ = -1;
  std::string pending_;  // whole lines not yet written
  size_t rows_ = 0, flushed_rows_ = 0, flushed_bytes_ = 0;
  int last_frame_ = 0;
};

// Reads a poses file. Checks the header column by column (an error names the first wrong column),
// the number of cells on every line, every number (NaN and infinity are errors), that a site has
// all three coordinates or none, and that frame indices increase. Every error names the file and
// the line.
std::vector<PoseRecord> ReadPosesCsv(const std::string& path);
std::vector<PoseRecord> ParsePosesCsv(const std::string& text, const std::string& source);

// The fingertips and palm centre per frame, from whichever of these `path` holds (told apart by
// the first non-blank line):
//   - the poses file above (the first line starts with "frame,"); row k goes to position `frame`,
//     and frames the file skips are returned with every site invalid;
//   - the Dexter 1 annotation layout, Pos3D.txt (the first line holds three numbers);
//   - the htrack layout (Tagliasacchi et al. 2015, the peer output in ../shared/data/dexter1):
//     one line per frame of 24 joints x (x y z) = 72 numbers; the fingertips are joints 8 (thumb),
//     24 (index), 20 (middle), 16 (ring) and 12 (little), counted from 1; it has no palm centre, so
//     that site is invalid.
// Throws handtrack::Error naming the file (and line) on anything else, and on a poses file with a
// frame index of kMaxPoseSitesFrames or more: the result has an entry for every index up to the
// last, so one corrupt index would otherwise cost gigabytes.
inline constexpr int kMaxPoseSitesFrames = 1'000'000;  // 9 hours at 30 frames per second
std::vector<SiteFrame> ReadPoseSites(const std::string& path);
std::vector<SiteFrame> ParsePoseSites(const std::string& text, const std::string& source);

// annotations/pose.csv of a dataset: header "frame" + the 26 kParamNames, one row per frame.
struct FramePose {
  int frame = 0;
  Pose pose = Pose::Zero();
};
void WritePoseAnnotations(const std::string& path, const std::vector<FramePose>& rows);
std::vector<FramePose> ReadPoseAnnotations(const std::string& path);

// Small CSV helpers shared by the dataset files (frames.csv). The project's CSV files hold no
// quoted cells, so a line is split at every comma.
namespace csv {

// The cells of one line, each with surrounding spaces, tabs and a trailing '\r' removed.
std::vector<std::string> SplitLine(std::string_view line);

// Appends ",<cell>" to a line.
void AppendCell(std::string* line, std::string_view cell);

// The shortest text that reads back to exactly `value` (std::to_chars), e.g. "0.1", "1e-300".
std::string FormatDouble(double value);

// Parses a whole cell as a finite double / a non-negative int. False on anything else (empty,
// trailing characters, nan, inf, out of range).
bool ParseFiniteDouble(std::string_view cell, double* value);
bool ParseFrameIndex(std::string_view cell, int* value);

}  // namespace csv
}  // namespace handtrack
