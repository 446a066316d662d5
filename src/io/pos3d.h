#pragma once

#include <Eigen/Core>
#include <array>
#include <string>
#include <vector>

#include "handtrack/pose.h"

namespace handtrack {

// The five fingertips and the palm centre of one frame (Site order: thumb, index, middle, ring,
// little tip, palm centre), mm, in the depth camera's frame, each with a validity flag.
struct SiteFrame {
  std::array<Eigen::Vector3d, kNumSites> position{};
  std::array<bool, kNumSites> valid{};
};

// The value Dexter 1 writes in x, y and z of a point that was not annotated.
inline constexpr double kPos3DInvalid = 3.2001e7;

// Reads a Dexter 1 annotation file (annotations/Pos3D.txt): per frame six lines "x, y, z" in Site
// order, frames separated by blank lines. Tolerant of the separators the real files mix (", ",
// ",", spaces, tabs), of CRLF line ends and of a missing final blank line. A point whose
// coordinates are 3.2001e+007 (or any coordinate beyond 1e6 mm, or non-finite) is invalid.
// Throws handtrack::Error naming the file and line on anything else: a missing or unreadable file,
// a line without three numbers, a frame with other than six points, an empty file.
std::vector<SiteFrame> ReadPos3D(const std::string& path);

// Parses the same from text; `source` names it in messages.
std::vector<SiteFrame> ParsePos3D(const std::string& text, const std::string& source);

// Writes frames in the same layout (invalid points as 3.2001e+007), atomically (temp + rename).
void WritePos3D(const std::string& path, const std::vector<SiteFrame>& frames);

}  // namespace handtrack
