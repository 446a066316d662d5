#include "discriminative/hand_segmentation.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include <opencv2/imgproc.hpp>

#include "handtrack/error.h"

namespace handtrack {

cv::Mat DepthToMillimetres(const cv::Mat& depth, double unit_mm) {
  if (depth.empty()) return cv::Mat();
  if (depth.channels() != 1 || (depth.depth() != CV_16U && depth.depth() != CV_32F)) {
    throw Error("depth image: expected 16-bit or float single-channel depth, got " +
                std::to_string(depth.channels()) + " channel(s) of OpenCV depth type " +
                std::to_string(depth.depth()));
  }
  cv::Mat mm;
  depth.convertTo(mm, CV_32F, unit_mm);
  for (int v = 0; v < mm.rows; ++v) {
    float* row = mm.ptr<float>(v);
    for (int u = 0; u < mm.cols; ++u) row[u] = std::isfinite(row[u]) && row[u] > 0.f ? row[u] : 0.f;
  }
  return mm;
}

namespace {

// The depth below which at least `count` valid pixels lie (1 mm histogram bins up to 10 m).
double NearestSurface(const cv::Mat& depth_mm, int count) {
  constexpr int kBins = 10000;
  std::vector<int> histogram(kBins, 0);
  int valid = 0;
  for (int v = 0; v < depth_mm.rows; ++v) {
    const float* row = depth_mm.ptr<float>(v);
    for (int u = 0; u < depth_mm.cols; ++u) {
      if (row[u] > 0.f) {
        ++histogram[std::min(kBins - 1, static_cast<int>(row[u]))];
        ++valid;
      }
    }
  }
  if (valid < count) return -1;
  int sum = 0;
  for (int b = 0; b < kBins; ++b) {
    sum += histogram[b];
    if (sum >= count) return b;
  }
  return -1;
}

// Keeps one connected blob of `mask`, in place: the largest (box mode) or the one with the
// nearest mean depth among those of at least min_pixels (nearest-blob mode). Returns false when
// none is left.
bool KeepOneBlob(const cv::Mat& depth_mm, bool nearest, int min_pixels, cv::Mat* mask) {
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(*mask, labels, stats, centroids, 8, CV_32S);
  std::vector<double> depth_sum(n, 0.0);
  for (int v = 0; v < labels.rows; ++v) {
    const int* l = labels.ptr<int>(v);
    const float* d = depth_mm.ptr<float>(v);
    for (int u = 0; u < labels.cols; ++u) depth_sum[l[u]] += l[u] ? d[u] : 0.0;
  }
  int best = -1;
  double best_score = 0;
  for (int i = 1; i < n; ++i) {
    const int area = stats.at<int>(i, cv::CC_STAT_AREA);
    if (area < min_pixels) continue;
    const double score = nearest ? depth_sum[i] / area : -static_cast<double>(area);
    if (best < 0 || score < best_score) {
      best = i;
      best_score = score;
    }
  }
  if (best < 0) return false;
  for (int v = 0; v < labels.rows; ++v) {  // in place: `mask` may be a view of a larger image
    const int* l = labels.ptr<int>(v);
    uint8_t* m = mask->ptr<uint8_t>(v);
    for (int u = 0; u < labels.cols; ++u) m[u] = l[u] == best ? 255 : 0;
  }
  return true;
}

}  // namespace

std::optional<HandSegment> SegmentHand(const cv::Mat& depth_mm, const Camera& camera,
                                       const SegmentationOptions& options) {
  if (depth_mm.empty()) return std::nullopt;
  if (depth_mm.type() != CV_32FC1) {
    throw Error("SegmentHand: depth must be CV_32FC1 millimetres (use DepthToMillimetres)");
  }
  cv::Mat mask(depth_mm.size(), CV_8UC1, cv::Scalar(0));
  const double fx = camera.K(0, 0), fy = camera.K(1, 1), cx = camera.K(0, 2), cy = camera.K(1, 2);
  const auto back_project = [&](int u, int v, float z) {
    return Eigen::Vector3d((u - cx) * z / fx, (v - cy) * z / fy, z);
  };
  double near = 0;
  if (!options.box) {
    near = NearestSurface(depth_mm, options.min_nearest_pixels);
    if (near < 0) return std::nullopt;
  }
  // The largest float not above the band's far end: a float depth is within the band exactly
  // when it is not above this.
  const double band_end = near + options.depth_band_mm;
  float far = static_cast<float>(band_end);
  if (far > band_end) far = std::nextafter(far, -std::numeric_limits<float>::infinity());
  for (int v = 0; v < depth_mm.rows; ++v) {
    const float* d = depth_mm.ptr<float>(v);
    uint8_t* m = mask.ptr<uint8_t>(v);
    if (options.box) {
      for (int u = 0; u < depth_mm.cols; ++u) {
        if (d[u] > 0.f && options.box->Contains(back_project(u, v, d[u]))) m[u] = 255;
      }
    } else {
      for (int u = 0; u < depth_mm.cols; ++u) m[u] = d[u] > 0.f && d[u] <= far ? 255 : 0;
    }
  }
  // The blob search and the points need only the box around what the band or box kept; outside
  // it the mask is empty.
  const cv::Rect roi = cv::boundingRect(mask);
  if (roi.empty()) return std::nullopt;
  cv::Mat blob = mask(roi);
  if (!KeepOneBlob(depth_mm(roi), !options.box, options.min_blob_pixels, &blob)) return std::nullopt;

  HandSegment seg;
  seg.mask = mask;
  std::vector<float> depths;
  for (int v = roi.y; v < roi.br().y; ++v) {
    const uint8_t* m = mask.ptr<uint8_t>(v);
    const float* d = depth_mm.ptr<float>(v);
    for (int u = roi.x; u < roi.br().x; ++u) {
      if (!m[u]) continue;
      seg.points.push_back(back_project(u, v, d[u]).cast<float>());
      seg.pixels.emplace_back(u, v);
      depths.push_back(d[u]);
    }
  }
  std::nth_element(depths.begin(), depths.begin() + depths.size() / 2, depths.end());
  seg.median_depth_mm = depths[depths.size() / 2];
  return seg;
}

WorkspaceBox ParseWorkspaceBox(const std::vector<double>& numbers, const std::string& flag) {
  if (numbers.size() != 6) throw Error(flag + ": expects 6 numbers xmin ymin zmin xmax ymax zmax (mm)");
  const WorkspaceBox box{Eigen::Vector3d(numbers[0], numbers[1], numbers[2]),
                         Eigen::Vector3d(numbers[3], numbers[4], numbers[5])};
  if (!(box.min.array() < box.max.array()).all()) throw Error(flag + ": each min must be below its max");
  return box;
}

}  // namespace handtrack
