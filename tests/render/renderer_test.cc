// The synthetic renderer: geometry against an independent ray caster, the ground-truth outputs
// (masks, z-buffers) against the kinematics, and every sensor effect switched on and off.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "handtrack/error.h"
#include "model/kinematics.h"
#include "model/model_io.h"
#include "render/renderer.h"
#include "rig/rig.h"

namespace handtrack {
namespace {


// The palm faces the depth camera with the fingers up (world -y), the wrist at (0, 80, z).
Pose DemoPose(const HandModel& model, double z = 380.0) {
  return PalmTowardDepthCamera(model, Eigen::Vector3d(0, 80, z));
}

// A handful of different hand shapes and orientations in the workspace.
std::vector<Pose> TestPoses(const HandModel& model) {
  std::vector<Pose> poses;
  poses.push_back(DemoPose(model));
  Pose curled = DemoPose(model, 400);
  for (int f = 1; f < kNumFingers; ++f) {
    curled[FingerParam(static_cast<Finger>(f))] = 0.6;
    curled[FingerParam(static_cast<Finger>(f)) + 2] = 0.5;
  }
  poses.push_back(curled);
  Pose turned = DemoPose(model, 360);
  turned[kRy] = 0.5;
  turned[kRz] = 0.3;
  turned[kIndexMcpAbd] = 0.2;
  turned[kLittleMcpAbd] = -0.2;
  poses.push_back(turned);
  Pose side = DemoPose(model, 420);
  side[kRy] = 1.2;
  side[kTx] = -30;
  side[kThumbCmcAbd] = 0.4;
  side[kMiddlePipFlex] = 1.0;
  poses.push_back(side);
  return poses;
}

// An independent reference for the rasteriser: the camera-frame z of the nearest intersection of
// the ray through pixel (u, v) (no distortion) with the triangles, by Moller-Trumbore; 0 if none.
double RayCastZ(const Camera& camera, const std::vector<Eigen::Vector3f>& world,
                const std::vector<Eigen::Vector3i>& triangles, double u, double v) {
  const Eigen::Vector3d d = camera.K.inverse() * Eigen::Vector3d(u, v, 1.0);  // d.z() == 1
  double best = std::numeric_limits<double>::infinity();
  for (const Eigen::Vector3i& t : triangles) {
    const Eigen::Vector3d a = camera.ToCamera(world[t.x()].cast<double>());
    const Eigen::Vector3d e1 = camera.ToCamera(world[t.y()].cast<double>()) - a;
    const Eigen::Vector3d e2 = camera.ToCamera(world[t.z()].cast<double>()) - a;
    const Eigen::Vector3d p = d.cross(e2);
    const double det = e1.dot(p);
    if (std::abs(det) < 1e-12) continue;
    const Eigen::Vector3d s = -a;
    const double bu = s.dot(p) / det;
    if (bu < 0.0 || bu > 1.0) continue;
    const Eigen::Vector3d q = s.cross(e1);
    const double bv = d.dot(q) / det;
    if (bv < 0.0 || bu + bv > 1.0) continue;
    const double range = e2.dot(q) / det;
    if (range > 0.0) best = std::min(best, range);
  }
  return std::isfinite(best) ? best * d.z() : 0.0;
}

std::vector<Eigen::Vector3f> PosedMesh(const HandModel& model, const Pose& pose) {
  HandKinematics kinematics(model);
  kinematics.Update(pose);
  return kinematics.MeshVertices();
}

bool Equal(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() &&
         (a.empty() || cv::countNonZero(a.reshape(1) != b.reshape(1)) == 0);
}

cv::Mat Erode(const cv::Mat& mask, int radius) {
  cv::Mat out;
  cv::erode(mask, out, cv::getStructuringElement(cv::MORPH_RECT, {2 * radius + 1, 2 * radius + 1}));
  return out;
}

class RendererTest : public ::testing::Test {
 protected:
  HandModel model_ = DefaultHandModel();
  Rig rig_ = DefaultRig();
  int depth_ = rig_.DepthCameraIndex();
};

TEST_F(RendererTest, SameSeedFrameAndPoseGiveIdenticalBytes) {
  const Pose pose = DemoPose(model_);
  const Renderer a(model_, rig_, RenderOptions(), 11);
  const Renderer b(model_, rig_, RenderOptions(), 11);
  const RenderedFrame fa = a.Render(pose, 3), fb = b.Render(pose, 3), fa2 = a.Render(pose, 3);
  ASSERT_EQ(fa.rgb.size(), rig_.cameras.size());
  for (size_t i = 0; i < rig_.cameras.size(); ++i) {
    EXPECT_TRUE(Equal(fa.rgb[i], fb.rgb[i])) << "camera " << i;
    EXPECT_TRUE(Equal(fa.rgb[i], fa2.rgb[i])) << "camera " << i;
    EXPECT_TRUE(Equal(fa.hand_mask[i], fb.hand_mask[i]));
    EXPECT_TRUE(Equal(fa.zbuffer[i], fb.zbuffer[i]));
  }
  EXPECT_TRUE(Equal(fa.depth, fb.depth));
  EXPECT_TRUE(Equal(fa.depth, fa2.depth));
}

TEST_F(RendererTest, DifferentSeedsAndFramesGiveDifferentNoiseOnTheSameScene) {
  const Pose pose = DemoPose(model_);
  const Renderer a(model_, rig_, RenderOptions(), 1);
  const Renderer b(model_, rig_, RenderOptions(), 2);
  const RenderedFrame fa = a.Render(pose, 0), fb = b.Render(pose, 0), fa1 = a.Render(pose, 1);
  const int rgb0 = rig_.RgbCameraIndices()[0];
  // Most pixels differ: the noise is independent (sigma 2 levels leaves few equal by chance).
  const int pixels = rig_.cameras[rgb0].width * rig_.cameras[rgb0].height;
  EXPECT_GT(cv::countNonZero(fa.rgb[rgb0].reshape(1) != fb.rgb[rgb0].reshape(1)), pixels);
  EXPECT_GT(cv::countNonZero(fa.rgb[rgb0].reshape(1) != fa1.rgb[rgb0].reshape(1)), pixels);
  EXPECT_GT(cv::countNonZero(fa.depth != fb.depth), pixels / 4);
  EXPECT_GT(cv::countNonZero(fa.depth != fa1.depth), pixels / 4);
  // The noise-free ground truth is the same.
  EXPECT_TRUE(Equal(fa.zbuffer[depth_], fb.zbuffer[depth_]));
  EXPECT_TRUE(Equal(fa.hand_mask[rgb0], fb.hand_mask[rgb0]));
}

TEST_F(RendererTest, ZBufferMatchesRayCastAtRandomHandPixels) {
  const Renderer renderer(model_, rig_, NoNoise(), 0);
  std::mt19937 rng(5);
  double overall_worst = 0.0;
  for (const Pose& pose : TestPoses(model_)) {
    const RenderedFrame frame = renderer.Render(pose, 0);
    const std::vector<Eigen::Vector3f> mesh = PosedMesh(model_, pose);
    for (size_t c = 0; c < rig_.cameras.size(); ++c) {
      std::vector<cv::Point> pixels;
      cv::findNonZero(Erode(frame.hand_mask[c], 1), pixels);
      ASSERT_GE(pixels.size(), 50u) << "camera " << c;
      std::shuffle(pixels.begin(), pixels.end(), rng);
      double worst = 0.0;
      for (int k = 0; k < 50; ++k) {
        const cv::Point p = pixels[k];
        const double expected = RayCastZ(rig_.cameras[c], mesh, model_.mesh.triangles, p.x, p.y);
        ASSERT_GT(expected, 0.0) << "camera " << c << " pixel " << p;
        worst = std::max(worst, std::abs(frame.zbuffer[c].at<float>(p) - expected));
      }
      EXPECT_LE(worst, 0.5) << "camera " << c;
      overall_worst = std::max(overall_worst, worst);
    }
  }
  RecordProperty("worst_error_mm", std::to_string(overall_worst));
}

TEST_F(RendererTest, DepthAtPalmCentreIsTheMeshSurface) {
  const Renderer renderer(model_, rig_, NoNoise(), 0);
  double worst = 0.0;
  for (const Pose& pose : TestPoses(model_)) {
    HandKinematics kinematics(model_);
    kinematics.Update(pose);
    const Camera& camera = rig_.cameras[depth_];
    Eigen::Vector2d pixel;
    ASSERT_TRUE(camera.Project(kinematics.Sites()[kPalmCentre], &pixel));
    const int u = static_cast<int>(std::lround(pixel.x())), v = static_cast<int>(std::lround(pixel.y()));
    const RenderedFrame frame = renderer.Render(pose, 0);
    const double expected = RayCastZ(camera, kinematics.MeshVertices(), model_.mesh.triangles, u, v);
    ASSERT_GT(expected, 0.0);
    const double measured = frame.depth.at<std::uint16_t>(v, u) * camera.depth_unit_mm;
    EXPECT_NEAR(measured, expected, 1.5) << "pixel " << u << ", " << v;
    worst = std::max(worst, std::abs(measured - expected));
  }
  RecordProperty("worst_error_mm", std::to_string(worst));
}

// The lead's acceptance test: wherever a fingertip is visible, it lies on the hand mask.
TEST_F(RendererTest, VisibleFingertipsFallOnTheHandMask) {
  const Renderer renderer(model_, rig_, RenderOptions(), 0);
  int visible = 0;
  for (const Pose& pose : TestPoses(model_)) {
    const RenderedFrame frame = renderer.Render(pose, 0);
    HandKinematics kinematics(model_);
    kinematics.Update(pose);
    const auto sites = kinematics.Sites();
    for (size_t c = 0; c < rig_.cameras.size(); ++c) {
      const Camera& camera = rig_.cameras[c];
      for (int tip = kThumbTip; tip <= kLittleTip; ++tip) {
        Eigen::Vector2d pixel;
        if (!camera.Project(sites[tip], &pixel) || !camera.InImage(pixel)) continue;
        const cv::Point p(static_cast<int>(std::lround(pixel.x())),
                          static_cast<int>(std::lround(pixel.y())));
        if (p.x >= camera.width || p.y >= camera.height) continue;
        const double z = camera.ToCamera(sites[tip]).z();
        if (std::abs(z - frame.zbuffer[c].at<float>(p)) > 12.0) continue;  // occluded
        ++visible;
        EXPECT_EQ(frame.hand_mask[c].at<std::uint8_t>(p), 255)
            << "camera " << c << " tip " << tip << " pixel " << p;
      }
    }
  }
  // 4 poses x 6 cameras x 5 tips = 120; most must be visible for the test to mean something.
  EXPECT_GE(visible, 70);
  RecordProperty("visible_tips", visible);
}

TEST_F(RendererTest, HandCoversAPlausibleAreaInSkinColours) {
  const Renderer renderer(model_, rig_, RenderOptions(), 0);
  const RenderedFrame frame = renderer.Render(DemoPose(model_), 0);
  for (size_t c = 0; c < rig_.cameras.size(); ++c) {
    const int area = cv::countNonZero(frame.hand_mask[c]);
    EXPECT_GE(area, 1500) << "camera " << c;
    EXPECT_LE(area, 40000) << "camera " << c;
    RecordProperty("area_" + rig_.cameras[c].name, area);
  }
  for (int c : rig_.RgbCameraIndices()) {
    cv::Mat hsv;
    cv::cvtColor(frame.rgb[c], hsv, cv::COLOR_BGR2HSV);  // H in [0, 180)
    std::vector<cv::Mat> channels;
    cv::split(hsv, channels);
    // Skin: red-orange hue (0-50 degrees or above 340), saturated enough to have a hue.
    const cv::Mat skin_like = ((channels[0] <= 25) | (channels[0] >= 170)) & (channels[1] >= 50);
    const cv::Mat hand = Erode(frame.hand_mask[c], 2);
    const cv::Mat background = frame.zbuffer[c] > 800.0f;  // the wall and the far table
    const double hand_skin = cv::countNonZero(skin_like & hand) / double(cv::countNonZero(hand));
    const double background_skin =
        cv::countNonZero(skin_like & background) / double(cv::countNonZero(background));
    EXPECT_GE(hand_skin, 0.9) << "camera " << c;
    EXPECT_LE(background_skin, 0.05) << "camera " << c;
    // The skin has texture: its brightness varies beyond the noise (sigma 2).
    cv::Scalar mean, stddev;
    cv::meanStdDev(channels[2], mean, stddev, hand);
    EXPECT_GT(stddev[0], 4.0) << "camera " << c;
    RecordProperty("skin_" + rig_.cameras[c].name,
                   std::to_string(hand_skin) + " bg " + std::to_string(background_skin) +
                       " texture " + std::to_string(stddev[0]));
  }
}

// Robust standard deviation of (a - b) / sqrt(2) over the pixels of `mask` where both measure.
double NoiseSigma(const cv::Mat& a, const cv::Mat& b, const cv::Mat& mask) {
  std::vector<double> diffs;
  for (int v = 0; v < a.rows; ++v) {
    for (int u = 0; u < a.cols; ++u) {
      const int da = a.at<std::uint16_t>(v, u), db = b.at<std::uint16_t>(v, u);
      if (mask.at<std::uint8_t>(v, u) && da > 0 && db > 0) diffs.push_back(std::abs(da - db));
    }
  }
  EXPECT_GT(diffs.size(), 500u);
  std::nth_element(diffs.begin(), diffs.begin() + diffs.size() / 2, diffs.end());
  return 1.4826 * diffs[diffs.size() / 2] / std::sqrt(2.0);  // MAD -> sigma
}

TEST_F(RendererTest, DepthNoiseGrowsWithDistance) {
  const Renderer a(model_, rig_, RenderOptions(), 1);
  const Renderer b(model_, rig_, RenderOptions(), 2);
  double sigma[2];
  const double distances[2] = {300.0, 600.0};
  for (int k = 0; k < 2; ++k) {
    const Pose pose = DemoPose(model_, distances[k]);
    const RenderedFrame fa = a.Render(pose, 0), fb = b.Render(pose, 0);
    sigma[k] = NoiseSigma(fa.depth, fb.depth, Erode(fa.hand_mask[depth_], 3));
  }
  // The model: 0.5 + 6.25e-6 z^2 / cos, i.e. >= 1.06 mm at 300 and >= 2.75 mm at 600 (frontal).
  EXPECT_GT(sigma[0], 0.7);
  EXPECT_LT(sigma[0], 2.0);
  EXPECT_GT(sigma[1], 2.2);
  EXPECT_LT(sigma[1], 5.0);
  EXPECT_GT(sigma[1], 1.8 * sigma[0]);
  RecordProperty("sigma_300_mm", std::to_string(sigma[0]));
  RecordProperty("sigma_600_mm", std::to_string(sigma[1]));
}

TEST_F(RendererTest, DepthIsWholeMillimetresOfTheZBuffer) {
  const Renderer renderer(model_, rig_, NoNoise(), 0);
  const RenderedFrame frame = renderer.Render(DemoPose(model_), 0);
  ASSERT_EQ(frame.depth.type(), CV_16UC1);
  const RenderOptions o = NoNoise();
  const cv::Mat& z = frame.zbuffer[depth_];
  int measured = 0;
  for (int v = 0; v < z.rows; ++v) {
    for (int u = 0; u < z.cols; ++u) {
      const float ideal = z.at<float>(v, u);
      const int stored = frame.depth.at<std::uint16_t>(v, u);
      const bool in_range = ideal >= o.depth_min_range_mm && ideal <= o.depth_max_range_mm;
      ASSERT_EQ(stored > 0, in_range) << u << ", " << v << ": z " << ideal;
      if (stored > 0) {
        ++measured;
        ASSERT_LE(std::abs(stored - ideal), 0.5f + 1e-3f) << u << ", " << v;
      }
    }
  }
  EXPECT_EQ(measured, z.rows * z.cols);  // the wall and the table fill the view, inside range
}

TEST_F(RendererTest, MissingHandPixelsOnlyWithDropout) {
  const Pose pose = DemoPose(model_);
  const RenderedFrame noisy = Renderer(model_, rig_, RenderOptions(), 0).Render(pose, 0);
  const RenderedFrame clean = Renderer(model_, rig_, NoNoise(), 0).Render(pose, 0);
  const cv::Mat missing_noisy = (noisy.depth == 0) & noisy.hand_mask[depth_];
  const cv::Mat missing_clean = (clean.depth == 0) & clean.hand_mask[depth_];
  EXPECT_GT(cv::countNonZero(missing_noisy), 20);
  EXPECT_EQ(cv::countNonZero(missing_clean), 0);
  // More of them on the silhouette (grazing incidence, rejected mixed pixels) than inside.
  const cv::Mat inner = Erode(noisy.hand_mask[depth_], 2);
  const cv::Mat rim = noisy.hand_mask[depth_] & ~inner;
  const double rim_rate = cv::countNonZero(missing_noisy & rim) / double(cv::countNonZero(rim));
  const double inner_rate =
      cv::countNonZero(missing_noisy & inner) / double(cv::countNonZero(inner));
  EXPECT_GT(rim_rate, 3.0 * inner_rate);
  RecordProperty("missing_hand_pixels", cv::countNonZero(missing_noisy));
  RecordProperty("rim_rate", std::to_string(rim_rate));
  RecordProperty("inner_rate", std::to_string(inner_rate));
}

// Pixels whose measured depth lies well between the near and the far surface around them.
cv::Mat InBetweenPixels(const cv::Mat& depth, const cv::Mat& zbuffer) {
  cv::Mat near, far, z = zbuffer.clone();
  cv::dilate(z, far, cv::Mat());
  z.setTo(1e6f, z == 0.0f);
  cv::erode(z, near, cv::Mat());
  cv::Mat out(depth.size(), CV_8UC1, cv::Scalar(0));
  for (int v = 0; v < depth.rows; ++v) {
    for (int u = 0; u < depth.cols; ++u) {
      const float d = depth.at<std::uint16_t>(v, u), n = near.at<float>(v, u), f = far.at<float>(v, u);
      if (d > 0 && f - n > 50.0f && d > n + 20.0f && d < f - 20.0f) out.at<std::uint8_t>(v, u) = 255;
    }
  }
  return out;
}

TEST_F(RendererTest, FlyingPixelsOnlyAtSilhouettes) {
  RenderOptions options;
  options.forearm = false;  // only the hand's silhouette against the background
  RenderOptions clean_options = NoNoise();
  clean_options.forearm = false;
  const Pose pose = DemoPose(model_);
  const RenderedFrame noisy = Renderer(model_, rig_, options, 0).Render(pose, 0);
  const RenderedFrame clean = Renderer(model_, rig_, clean_options, 0).Render(pose, 0);

  const cv::Mat& mask = noisy.hand_mask[depth_];
  cv::Mat edge_band;
  cv::dilate(mask & ~Erode(mask, 1), edge_band,
             cv::getStructuringElement(cv::MORPH_RECT, {5, 5}));  // within 2 px of the edge
  const cv::Mat flying = InBetweenPixels(noisy.depth, noisy.zbuffer[depth_]);
  EXPECT_GT(cv::countNonZero(flying), 20);
  EXPECT_EQ(cv::countNonZero(flying & ~edge_band), 0);
  RecordProperty("flying_pixels", cv::countNonZero(flying));
  EXPECT_EQ(cv::countNonZero(InBetweenPixels(clean.depth, clean.zbuffer[depth_])), 0);
}

double Distance(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat fa, fb;
  a.convertTo(fa, CV_32F);
  b.convertTo(fb, CV_32F);
  return cv::norm(fa, fb, cv::NORM_L2);
}

TEST_F(RendererTest, MotionBlurAveragesTheExposure) {
  RenderOptions options = NoNoise();
  options.motion_blur_subframes = 4;
  const Renderer renderer(model_, rig_, options, 0);
  const Pose a = DemoPose(model_);
  Pose b = a;
  b[kTx] += 30.0;
  b[kIndexPipFlex] = 0.8;
  const RenderedFrame end_a = renderer.Render(a, 0), end_b = renderer.Render(b, 0);
  const RenderedFrame blurred = renderer.Render(b, 0, &a);
  for (int c : rig_.RgbCameraIndices()) {
    cv::Mat mean;
    cv::addWeighted(end_a.rgb[c], 0.5, end_b.rgb[c], 0.5, 0.0, mean, CV_32F);
    const double to_mean = Distance(blurred.rgb[c], mean);
    const double to_a = Distance(blurred.rgb[c], end_a.rgb[c]);
    const double to_b = Distance(blurred.rgb[c], end_b.rgb[c]);
    EXPECT_GT(to_a, 0.0);
    EXPECT_GT(to_b, 0.0);
    EXPECT_LT(to_mean, to_a) << "camera " << c;
    EXPECT_LT(to_mean, to_b) << "camera " << c;
    RecordProperty("blur_" + rig_.cameras[c].name, std::to_string(to_mean) + " vs " +
                                                       std::to_string(to_a) + ", " +
                                                       std::to_string(to_b));
    // The ground truth is the current pose.
    EXPECT_TRUE(Equal(blurred.hand_mask[c], end_b.hand_mask[c]));
  }
  EXPECT_TRUE(Equal(blurred.depth, end_b.depth));
}

TEST_F(RendererTest, ForearmBelowTheWristOnlyWhenEnabled) {
  const Pose pose = DemoPose(model_);
  RenderOptions off = NoNoise();
  off.forearm = false;
  const RenderedFrame with = Renderer(model_, rig_, NoNoise(), 0).Render(pose, 0);
  const RenderedFrame without = Renderer(model_, rig_, off, 0).Render(pose, 0);
  // The wrist (0, 80, 380) is at row 120 + 224.5 * 80 / 380 = 167; look 15 rows below it at
  // anything about as near as the hand.
  auto near_below_wrist = [&](const RenderedFrame& f) {
    const cv::Mat z = f.zbuffer[depth_].rowRange(182, 240);
    return cv::countNonZero((z > 300.0f) & (z < 470.0f));
  };
  EXPECT_GT(near_below_wrist(with), 1000);
  RecordProperty("forearm_pixels", near_below_wrist(with));
  EXPECT_EQ(near_below_wrist(without), 0);
  // The forearm is not hand.
  EXPECT_EQ(cv::countNonZero(with.hand_mask[depth_].rowRange(190, 240)), 0);
}

TEST_F(RendererTest, CameraThatDoesNotSeeTheHandGivesAnEmptyMask) {
  Rig rig = rig_;
  Camera away = rig.cameras[rig.RgbCameraIndices()[0]];
  away.name = "away";
  away.R = Eigen::Vector3d(-1, 1, -1).asDiagonal();  // at the origin, looking along -z
  away.t.setZero();
  rig.cameras.push_back(away);
  const Renderer renderer(model_, rig, RenderOptions(), 0);
  const RenderedFrame frame = renderer.Render(DemoPose(model_), 0);
  const int c = static_cast<int>(rig.cameras.size()) - 1;
  ASSERT_EQ(frame.rgb[c].size(), cv::Size(away.width, away.height));
  EXPECT_EQ(cv::countNonZero(frame.hand_mask[c]), 0);
  EXPECT_GT(cv::countNonZero(frame.hand_mask[depth_]), 1500);
}

TEST_F(RendererTest, RigWithoutDepthCameraRendersRgbAndEmptyDepth) {
  Rig rig = rig_;
  rig.cameras.erase(rig.cameras.begin() + depth_);
  ASSERT_EQ(rig.DepthCameraIndex(), -1);
  const RenderedFrame frame = Renderer(model_, rig, RenderOptions(), 0).Render(DemoPose(model_), 0);
  EXPECT_TRUE(frame.depth.empty());
  ASSERT_EQ(frame.rgb.size(), rig.cameras.size());
  for (const cv::Mat& image : frame.rgb) {
    EXPECT_EQ(image.type(), CV_8UC3);
    EXPECT_EQ(image.size(), cv::Size(320, 240));
  }
}

TEST_F(RendererTest, NonFinitePoseThrows) {
  const Renderer renderer(model_, rig_, RenderOptions(), 0);
  Pose bad = DemoPose(model_);
  bad[kIndexPipFlex] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(renderer.Render(bad, 0), Error);
  const Pose good = DemoPose(model_);
  EXPECT_THROW(renderer.Render(good, 0, &bad), Error);
  bad = good;
  bad[kTz] = std::numeric_limits<double>::infinity();
  EXPECT_THROW(renderer.Render(bad, 0), Error);
}

TEST_F(RendererTest, BadOptionsThrow) {
  RenderOptions o;
  o.rgb_noise_sigma = -1.0;
  EXPECT_THROW(Renderer(model_, rig_, o, 0), Error);
  o = RenderOptions();
  o.motion_blur_subframes = 0;
  EXPECT_THROW(Renderer(model_, rig_, o, 0), Error);
  o = RenderOptions();
  o.flying_pixel_probability = 1.5;
  EXPECT_THROW(Renderer(model_, rig_, o, 0), Error);
  o = RenderOptions();
  o.light_direction.setZero();
  EXPECT_THROW(Renderer(model_, rig_, o, 0), Error);
}

TEST_F(RendererTest, BackFaceCullingDoesNotChangeTheImage) {
  RenderOptions no_cull = NoNoise();
  no_cull.cull_back_faces = false;
  const Pose pose = TestPoses(model_)[1];
  const RenderedFrame culled = Renderer(model_, rig_, NoNoise(), 0).Render(pose, 0);
  const RenderedFrame all = Renderer(model_, rig_, no_cull, 0).Render(pose, 0);
  for (size_t c = 0; c < rig_.cameras.size(); ++c) {
    cv::Mat diff;
    cv::absdiff(culled.zbuffer[c], all.zbuffer[c], diff);
    EXPECT_LE(cv::countNonZero(diff > 0.01f), 5) << "camera " << c;
  }
}

TEST_F(RendererTest, ConcurrentRendersAgreeWithSerialOnes) {
  const Renderer renderer(model_, rig_, RenderOptions(), 4);
  const std::vector<Pose> poses = TestPoses(model_);
  std::vector<RenderedFrame> parallel(2);
  std::thread t0([&] { parallel[0] = renderer.Render(poses[0], 7); });
  std::thread t1([&] { parallel[1] = renderer.Render(poses[1], 8); });
  t0.join();
  t1.join();
  const RenderedFrame serial0 = renderer.Render(poses[0], 7), serial1 = renderer.Render(poses[1], 8);
  EXPECT_TRUE(Equal(parallel[0].depth, serial0.depth));
  EXPECT_TRUE(Equal(parallel[1].depth, serial1.depth));
  EXPECT_TRUE(Equal(parallel[0].rgb[0], serial0.rgb[0]));
  EXPECT_TRUE(Equal(parallel[1].rgb[0], serial1.rgb[0]));
}

TEST_F(RendererTest, BackgroundIsTexturedAndFixedBySeed) {
  const Renderer a(model_, rig_, RenderOptions(), 1), a2(model_, rig_, RenderOptions(), 1);
  const Renderer b(model_, rig_, RenderOptions(), 2);
  const int rgb0 = rig_.RgbCameraIndices()[0];
  EXPECT_TRUE(Equal(a.Background(rgb0), a2.Background(rgb0)));
  EXPECT_FALSE(Equal(a.Background(rgb0), b.Background(rgb0)));
  EXPECT_TRUE(a.Background(depth_).empty());
  EXPECT_THROW(a.Background(99), Error);
  // Texture: the brightness varies over the wall well beyond 8-bit rounding.
  cv::Mat grey;
  cv::cvtColor(a.Background(rgb0), grey, cv::COLOR_BGR2GRAY);
  cv::Scalar mean, stddev;
  cv::meanStdDev(grey, mean, stddev);
  EXPECT_GT(stddev[0], 8.0);
  // Without a hand in the way and without noise, a frame shows exactly the background.
  Pose far_away = DemoPose(model_);
  far_away[kTx] = 5000.0;
  const RenderedFrame frame = Renderer(model_, rig_, NoNoise(), 1).Render(far_away, 0);
  EXPECT_TRUE(Equal(frame.rgb[rgb0], a.Background(rgb0)));
}

}  // namespace
}  // namespace handtrack
