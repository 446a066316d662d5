#include "io/pos3d.h"

#include <cmath>
#include <cstdlib>
#include <sstream>

#include "common/yaml.h"
#include "handtrack/error.h"

namespace handtrack {
namespace {

// Beyond this a coordinate is a marker, not a measurement (the workspace is < 2 m across).
constexpr double kInvalidThreshold = 1e6;

bool Blank(const std::string& line) { return line.find_first_not_of(" \t\r") == std::string::npos; }

// "x, y, z" with any mix of commas and white space between the numbers.
bool ParsePoint(const std::string& line, Eigen::Vector3d* p) {
  std::string s = line;
  for (char& c : s) {
    if (c == ',' || c == '\t' || c == '\r' || c == ';') c = ' ';
  }
  std::istringstream in(s);
  double v[3];
  for (double& x : v) {
    if (!(in >> x)) return false;
  }
  std::string rest;
  if (in >> rest) return false;
  *p = Eigen::Vector3d(v[0], v[1], v[2]);
  return true;
}

}  // namespace

std::vector<SiteFrame> ParsePos3D(const std::string& text, const std::string& source) {
  std::vector<SiteFrame> frames;
  std::istringstream in(text);
  std::string line;
  SiteFrame current;
  int points = 0;
  int line_no = 0;
  int frame_start = 1;
  auto finish_frame = [&] {
    if (points == 0) return;
    if (points != kNumSites) {
      throw Error(source + ":" + std::to_string(frame_start) + ": frame " +
                  std::to_string(frames.size()) + " has " + std::to_string(points) +
                  " points, expected 6 (thumb, index, middle, ring, little tip, palm centre)");
    }
    frames.push_back(current);
    current = SiteFrame{};
    points = 0;
  };
  while (std::getline(in, line)) {
    ++line_no;
    if (Blank(line)) {
      finish_frame();
      continue;
    }
    if (points == 0) frame_start = line_no;
    if (points == kNumSites) finish_frame();  // frames not separated by a blank line
    if (points == 0) frame_start = line_no;
    Eigen::Vector3d p;
    if (!ParsePoint(line, &p)) {
      throw Error(source + ":" + std::to_string(line_no) + ": expected three numbers \"x, y, z\", got \"" +
                  Excerpt(line) + "\"");
    }
    const bool valid = p.allFinite() && p.cwiseAbs().maxCoeff() < kInvalidThreshold;
    current.position[points] = valid ? p : Eigen::Vector3d::Zero();
    current.valid[points] = valid;
    ++points;
  }
  finish_frame();
  if (frames.empty()) throw Error(source + ": no frames (empty Pos3D file)");
  return frames;
}

std::vector<SiteFrame> ReadPos3D(const std::string& path) {
  return ParsePos3D(yaml::ReadFileText(path), path);
}

void WritePos3D(const std::string& path, const std::vector<SiteFrame>& frames) {
  std::ostringstream out;
  out.precision(9);
  for (const SiteFrame& f : frames) {
    for (int s = 0; s < kNumSites; ++s) {
      if (f.valid[s]) {
        out << f.position[s].x() << ", " << f.position[s].y() << ", " << f.position[s].z() << "\n";
      } else {
        out << "3.2001e+007, 3.2001e+007, 3.2001e+007\n";
      }
    }
    out << "\n";
  }
  yaml::WriteFileAtomically(path, out.str());
}

}  // namespace handtrack
