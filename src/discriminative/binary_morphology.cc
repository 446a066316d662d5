#include "discriminative/binary_morphology.h"

#include <algorithm>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "handtrack/error.h"

namespace handtrack {
namespace {

// One row of the structuring element: offsets from the anchor of the row and of its first pixel,
// and the number of its pixels.
struct ElementRow {
  int dy = 0, dx = 0, length = 0;
};

// Run lengths are stored in the narrowest unsigned type whose largest value exceeds every row of
// the element, and saturate there: a saturated run covers any row. One byte (16 pixels to a
// vector instruction) serves the palm frame's discs on ordinary depth cameras; two or four bytes
// serve the discs of large images (a 3200x2400 depth camera's palm is ~300 px across).
template <typename Run>
constexpr int kLongRun = static_cast<int>(std::min<int64_t>(std::numeric_limits<Run>::max(), INT32_MAX));

std::vector<ElementRow> ElementRows(const cv::Mat& element) {
  if (element.type() != CV_8UC1 || element.empty() || element.cols % 2 == 0 || element.rows % 2 == 0) {
    throw Error("binary morphology: the structuring element must be CV_8UC1 with odd width and height");
  }
  std::vector<ElementRow> rows;
  for (int i = 0; i < element.rows; ++i) {
    const uint8_t* e = element.ptr<uint8_t>(i);
    const uint8_t* first = std::find_if(e, e + element.cols, [](uint8_t v) { return v != 0; });
    if (first == e + element.cols) continue;
    const uint8_t* end = std::find(first, e + element.cols, uint8_t{0});
    if (std::find_if(end, e + element.cols, [](uint8_t v) { return v != 0; }) != e + element.cols) {
      throw Error("binary morphology: row " + std::to_string(i) +
                  " of the structuring element is not one run of ones");
    }
    rows.push_back({i - element.rows / 2, static_cast<int>(first - e) - element.cols / 2,
                    static_cast<int>(end - first)});
  }
  return rows;
}

// Erosion of the set pixels (mask != 0, or mask == 0 when `complement`), the outside counting as
// set: 255 where every pixel under the element is set. Each row of the element asks that the run
// of set pixels starting under its first pixel be at least as long as the row.
template <typename Run>
cv::Mat ErodeSetWith(const cv::Mat& mask, const std::vector<ElementRow>& element, bool complement) {
  constexpr int kLong = kLongRun<Run>;
  const int w = mask.cols, h = mask.rows;
  // run[y * w + x]: set pixels from (x, y) rightward, through the right border (the outside is
  // set), at most kLong.
  std::vector<Run> run(static_cast<size_t>(w) * h);
  for (int y = 0; y < h; ++y) {
    const uint8_t* m = mask.ptr<uint8_t>(y);
    Run* r = &run[static_cast<size_t>(y) * w];
    int next = kLong;
    for (int x = w - 1; x >= 0; --x) {
      next = ((m[x] != 0) != complement) ? std::min(next, kLong - 1) + 1 : 0;
      r[x] = static_cast<Run>(next);
    }
  }
  std::vector<uint8_t> kept(static_cast<size_t>(w) * h, 0xFF);
  for (const ElementRow& e : element) {
    // Columns whose row lies wholly outside the image on either side keep what they have.
    const int x_left_part = std::clamp(-e.dx - e.length + 1, 0, w);  // from here the row reaches the image
    const int x_inside = std::clamp(-e.dx, 0, w);                      // from here it starts inside
    const int x_right = std::clamp(w - e.dx, 0, w);                    // from here it starts right of it
    for (int y = 0; y < h; ++y) {
      const int yy = y + e.dy;
      if (yy < 0 || yy >= h) continue;
      const Run* r = &run[static_cast<size_t>(yy) * w];
      uint8_t* k = &kept[static_cast<size_t>(y) * w];
      // Started left of the image: its part inside runs from column 0.
      for (int x = x_left_part; x < x_inside; ++x) k[x] &= int64_t{r[0]} >= e.length + x + e.dx ? 0xFF : 0;
      const Run* r_start = r + e.dx;
      const Run length = static_cast<Run>(e.length);
      for (int x = x_inside; x < x_right; ++x) k[x] &= r_start[x] >= length ? 0xFF : 0;
    }
  }
  cv::Mat out(h, w, CV_8UC1);
  for (int y = 0; y < h; ++y) {
    const uint8_t* k = &kept[static_cast<size_t>(y) * w];
    uint8_t* o = out.ptr<uint8_t>(y);
    for (int x = 0; x < w; ++x) o[x] = ((k[x] != 0) != complement) ? 255 : 0;
  }
  return out;
}

cv::Mat ErodeSet(const cv::Mat& mask, const std::vector<ElementRow>& element, bool complement) {
  if (mask.type() != CV_8UC1) throw Error("binary morphology: the mask must be CV_8UC1");
  int longest = 0;
  for (const ElementRow& e : element) longest = std::max(longest, e.length);
  if (longest < kLongRun<uint8_t>) return ErodeSetWith<uint8_t>(mask, element, complement);
  if (longest < kLongRun<uint16_t>) return ErodeSetWith<uint16_t>(mask, element, complement);
  return ErodeSetWith<uint32_t>(mask, element, complement);
}

}  // namespace

cv::Mat BinaryErode(const cv::Mat& mask, const cv::Mat& element) {
  return ErodeSet(mask, ElementRows(element), false);
}

// Dilation is the complement of the eroded complement (the outside, background for dilation, is
// set in the complement).
cv::Mat BinaryDilate(const cv::Mat& mask, const cv::Mat& element) {
  return ErodeSet(mask, ElementRows(element), true);
}

cv::Mat BinaryOpen(const cv::Mat& mask, const cv::Mat& element) {
  const std::vector<ElementRow> rows = ElementRows(element);
  return ErodeSet(ErodeSet(mask, rows, false), rows, true);
}

cv::Mat BinaryClose(const cv::Mat& mask, const cv::Mat& element) {
  const std::vector<ElementRow> rows = ElementRows(element);
  return ErodeSet(ErodeSet(mask, rows, true), rows, false);
}

}  // namespace handtrack
