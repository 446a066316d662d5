#pragma once

// Erosion and dilation of binary masks by a structuring element each of whose rows is one run of
// ones (an ellipse, a rectangle, a cross): the same pixels as cv::erode and cv::dilate with that
// element, its centre as the anchor and OpenCV's default border (outside the image counts as
// hand for erosion and as background for dilation), computed from run lengths.
//
// The palm frame (palm_frame.h) opens the hand mask with a disc about as wide as the palm, 25 px
// across at 400 mm on the default depth camera. OpenCV visits every one of the element's ~490
// pixels for every pixel of the mask. Here a pixel survives erosion when, in each of the
// element's rows, the run of hand pixels that starts under the row's first pixel is at least as
// long as the row: one comparison per row of the element, vectorised along the image row.
//
//   const cv::Mat disc = cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(25, 25));
//   const cv::Mat opened = BinaryOpen(mask, disc);  // == cv::morphologyEx(mask, .., MORPH_OPEN, disc)

#include <opencv2/core.hpp>

namespace handtrack {

// `mask`: CV_8UC1, 0 = background, anything else = set (the result is 0 or 255). `element`:
// CV_8UC1 with odd width and height, each row's non-zero pixels one contiguous run (a row may be
// empty). Throws handtrack::Error otherwise.
cv::Mat BinaryErode(const cv::Mat& mask, const cv::Mat& element);
cv::Mat BinaryDilate(const cv::Mat& mask, const cv::Mat& element);
// Erosion then dilation (cv::MORPH_OPEN), dilation then erosion (cv::MORPH_CLOSE).
cv::Mat BinaryOpen(const cv::Mat& mask, const cv::Mat& element);
cv::Mat BinaryClose(const cv::Mat& mask, const cv::Mat& element);

}  // namespace handtrack
