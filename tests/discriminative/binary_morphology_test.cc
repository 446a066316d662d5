// Binary erosion, dilation, opening and closing from run lengths (binary_morphology.h) against
// OpenCV's cv::erode / cv::dilate / cv::morphologyEx, pixel for pixel, over masks of many sizes
// and densities and over ellipses, rectangles, crosses and lopsided elements.
#include "discriminative/binary_morphology.h"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>
#include <cstdlib>
#include <random>
#include <string>

#include "handtrack/error.h"

namespace handtrack {
namespace {

// 0/255 masks: salt and pepper of the given density, or blobs (blurred noise, thresholded) that
// look like a silhouette with holes and slivers.
cv::Mat RandomMask(int w, int h, double density, bool blobs, std::mt19937* rng) {
  cv::Mat noise(h, w, CV_32F);
  std::uniform_real_distribution<float> u(0.f, 1.f);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) noise.at<float>(y, x) = u(*rng);
  }
  if (blobs) {
    cv::GaussianBlur(noise, noise, cv::Size(0, 0), 3.0);
    cv::normalize(noise, noise, 0, 1, cv::NORM_MINMAX);
  }
  cv::Mat mask = noise < static_cast<float>(density);
  return mask;
}

// Erosion, dilation, opening and closing of `mask` by `element`, each pixel for pixel against
// OpenCV's; `what` names the case in a failure.
void ExpectEqualsOpenCv(const cv::Mat& mask, const cv::Mat& element, const std::string& what) {
  cv::Mat expected;
  cv::erode(mask, expected, element);
  ASSERT_EQ(cv::countNonZero(BinaryErode(mask, element) != expected), 0) << "erode, " << what;
  cv::dilate(mask, expected, element);
  ASSERT_EQ(cv::countNonZero(BinaryDilate(mask, element) != expected), 0) << "dilate, " << what;
  cv::morphologyEx(mask, expected, cv::MORPH_OPEN, element);
  ASSERT_EQ(cv::countNonZero(BinaryOpen(mask, element) != expected), 0) << "open, " << what;
  cv::morphologyEx(mask, expected, cv::MORPH_CLOSE, element);
  ASSERT_EQ(cv::countNonZero(BinaryClose(mask, element) != expected), 0) << "close, " << what;
}

std::vector<std::pair<std::string, cv::Mat>> Elements() {
  std::vector<std::pair<std::string, cv::Mat>> e;
  for (int d : {1, 3, 5, 9, 15, 25, 41}) {
    e.emplace_back("ellipse " + std::to_string(d), cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(d, d)));
  }
  e.emplace_back("ellipse 7x21", cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(7, 21)));
  e.emplace_back("ellipse 19x5", cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(19, 5)));
  e.emplace_back("rect 3x7", cv::getStructuringElement(cv::MORPH_RECT, cv::Size(3, 7)));
  e.emplace_back("cross 9", cv::getStructuringElement(cv::MORPH_CROSS, cv::Size(9, 9)));
  // Rows off the anchor, of different lengths, and an empty row: no symmetry to hide a sign error.
  cv::Mat lopsided = (cv::Mat_<uint8_t>(5, 7) << 0, 0, 0, 0, 1, 1, 1,
                                                  1, 1, 0, 0, 0, 0, 0,
                                                  0, 0, 1, 1, 1, 1, 1,
                                                  0, 0, 0, 0, 0, 0, 0,
                                                  0, 0, 0, 0, 0, 0, 1);
  e.emplace_back("lopsided 7x5", lopsided);
  return e;
}

TEST(BinaryMorphology, EqualsOpenCvOnManyMasksAndElements) {
  std::mt19937 rng(11);
  const std::vector<cv::Size> sizes = {{1, 1}, {1, 17}, {23, 1}, {6, 9}, {40, 33}, {145, 212}};
  int compared = 0;
  for (const auto& [name, element] : Elements()) {
    for (const cv::Size& size : sizes) {
      for (double density : {0.1, 0.5, 0.9}) {
        for (bool blobs : {false, true}) {
          const cv::Mat mask = RandomMask(size.width, size.height, density, blobs, &rng);
          const std::string what = name + " on " + std::to_string(size.width) + "x" +
                                   std::to_string(size.height) + " density " + std::to_string(density) +
                                   (blobs ? " blobs" : " noise");
          ASSERT_NO_FATAL_FAILURE(ExpectEqualsOpenCv(mask, element, what));
          ++compared;
        }
      }
    }
  }
  EXPECT_EQ(compared, 12 * 6 * 3 * 2);
}

// Elements 255 px and wider (the palm frame's disc on a large depth camera: ~300 px at 400 mm on
// a 3200x2400 one) count runs in two bytes instead of one: the same pixels as OpenCV. Flat
// elements keep OpenCV's reference fast; one disc as wide checks a round element too.
TEST(BinaryMorphology, EqualsOpenCvForElementsWiderThan254Pixels) {
  std::mt19937 rng(5);
  std::vector<std::pair<std::string, cv::Mat>> elements;
  for (const cv::Size& size : {cv::Size(253, 3), cv::Size(255, 5), cv::Size(257, 3), cv::Size(301, 7)}) {
    elements.emplace_back("ellipse " + std::to_string(size.width) + "x" + std::to_string(size.height),
                          cv::getStructuringElement(cv::MORPH_ELLIPSE, size));
  }
  elements.emplace_back("rect 263x1", cv::getStructuringElement(cv::MORPH_RECT, cv::Size(263, 1)));
  cv::Mat lopsided(3, 279, CV_8UC1, cv::Scalar(0));
  lopsided(cv::Rect(0, 0, 270, 1)).setTo(1);
  lopsided(cv::Rect(200, 2, 79, 1)).setTo(1);
  elements.emplace_back("lopsided 279x3", lopsided);
  for (const auto& [name, element] : elements) {
    for (const cv::Size& size : {cv::Size(1, 1), cv::Size(40, 3), cv::Size(300, 20), cv::Size(700, 31)}) {
      for (double density : {0.5, 0.97}) {
        const cv::Mat mask = RandomMask(size.width, size.height, density, true, &rng);
        const std::string what = name + " on " + std::to_string(size.width) + "x" + std::to_string(size.height) +
                                 " density " + std::to_string(density);
        ASSERT_NO_FATAL_FAILURE(ExpectEqualsOpenCv(mask, element, what));
      }
    }
  }
  const cv::Mat disc = cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(271, 271));
  const cv::Mat mask = RandomMask(360, 330, 0.8, true, &rng) | [] {
    cv::Mat hand(330, 360, CV_8UC1, cv::Scalar(0));
    cv::circle(hand, cv::Point(180, 165), 150, cv::Scalar(255), cv::FILLED);
    return hand;
  }();
  cv::Mat expected;
  cv::morphologyEx(mask, expected, cv::MORPH_OPEN, disc);
  ASSERT_GT(cv::countNonZero(expected), 0) << "the disc fits somewhere: the test compares something";
  EXPECT_EQ(cv::countNonZero(BinaryOpen(mask, disc) != expected), 0);
}

// Rows of 65535 px and more count runs in four bytes. A line erodes a row to the pixels whose
// whole neighbourhood of the line's length is set (outside the image counts as set).
TEST(BinaryMorphology, ErodesWithALineLongerThan65535Pixels) {
  const int width = 70001, length = 65537, gap = 40000;
  cv::Mat row(1, width, CV_8UC1, cv::Scalar(255));
  row.at<uint8_t>(0, gap) = 0;
  const cv::Mat line(1, length, CV_8UC1, cv::Scalar(1));
  const cv::Mat eroded = BinaryErode(row, line);
  for (int x = 0; x < width; ++x) {
    const bool cleared = std::abs(x - gap) <= length / 2;
    ASSERT_EQ(eroded.at<uint8_t>(0, x), cleared ? 0 : 255) << x;
  }
  const cv::Mat dilated = BinaryDilate(255 - row, line);
  EXPECT_EQ(cv::countNonZero(dilated != 255 - eroded), 0) << "dilation is the complement of erosion";
}

TEST(BinaryMorphology, AnyNonZeroIsSetAndTheResultIsZeroOr255) {
  cv::Mat mask(9, 9, CV_8UC1, cv::Scalar(0));
  mask(cv::Rect(2, 2, 5, 5)).setTo(1);
  const cv::Mat square = cv::getStructuringElement(cv::MORPH_RECT, cv::Size(3, 3));
  const cv::Mat eroded = BinaryErode(mask, square);
  EXPECT_EQ(cv::countNonZero(eroded), 9);
  EXPECT_EQ(cv::countNonZero(eroded == 255), 9);
  EXPECT_EQ(cv::countNonZero(BinaryDilate(mask, square) == 255), 49);
}

TEST(BinaryMorphology, BadElementsAndMasksAreErrors) {
  const cv::Mat mask(8, 8, CV_8UC1, cv::Scalar(255));
  const auto message = [&](const cv::Mat& m, const cv::Mat& element) {
    try {
      BinaryErode(m, element);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message(mask, cv::Mat(4, 3, CV_8UC1, cv::Scalar(1))).find("odd width and height"), std::string::npos);
  EXPECT_NE(message(mask, cv::Mat(3, 3, CV_32FC1, cv::Scalar(1))).find("CV_8UC1"), std::string::npos);
  const cv::Mat gap = (cv::Mat_<uint8_t>(1, 5) << 1, 1, 0, 1, 1);
  EXPECT_NE(message(mask, gap).find("row 0 of the structuring element is not one run"), std::string::npos);
  const cv::Mat square(3, 3, CV_8UC1, cv::Scalar(1));
  EXPECT_NE(message(cv::Mat(8, 8, CV_16UC1, cv::Scalar(1)), square).find("mask must be CV_8UC1"), std::string::npos);
}

}  // namespace
}  // namespace handtrack
