// Camera projection: Project against OpenCV's cv::projectPoints (an independent implementation of
// the same distortion model), every analytic Jacobian against central finite differences, and
// Unproject as the inverse of the undistorted projection.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <opencv2/calib3d.hpp>
#include <random>
#include <vector>

#include "rig/camera.h"

namespace handtrack {
namespace {

double Uniform(std::mt19937& rng, double lo, double hi) {
  return std::uniform_real_distribution<double>(lo, hi)(rng);
}

// A camera with random intrinsics, a random proper rotation and a random position; with
// `distortion`, coefficients of the size real lenses have (|k1| up to 0.3).
Camera RandomCamera(std::mt19937& rng, bool distortion, bool skew) {
  Camera c;
  c.width = 640;
  c.height = 480;
  c.K << Uniform(rng, 200, 800), skew ? Uniform(rng, -5, 5) : 0.0, Uniform(rng, 280, 360),
      0.0, Uniform(rng, 200, 800), Uniform(rng, 200, 280),
      0.0, 0.0, 1.0;
  if (distortion) {
    c.distortion << Uniform(rng, -0.3, 0.3), Uniform(rng, -0.1, 0.1), Uniform(rng, -0.01, 0.01),
        Uniform(rng, -0.01, 0.01), Uniform(rng, -0.05, 0.05);
  }
  std::normal_distribution<double> normal;
  Eigen::Quaterniond q(normal(rng), normal(rng), normal(rng), normal(rng));
  c.R = q.normalized().toRotationMatrix();
  c.t = Eigen::Vector3d(Uniform(rng, -500, 500), Uniform(rng, -500, 500), Uniform(rng, -500, 500));
  return c;
}

// A world point in front of `c`, within ~60 degrees of its optical axis.
Eigen::Vector3d RandomPointInFront(const Camera& c, std::mt19937& rng) {
  const double z = Uniform(rng, 200, 2000);
  const Eigen::Vector3d pc(Uniform(rng, -0.6, 0.6) * z, Uniform(rng, -0.6, 0.6) * z, z);
  return c.R.transpose() * (pc - c.t);
}

// max |analytic - numeric| / max |numeric|, the error measure of every Jacobian test.
double RelativeError(const Eigen::MatrixXd& analytic, const Eigen::MatrixXd& numeric) {
  return (analytic - numeric).cwiseAbs().maxCoeff() /
         std::max(numeric.cwiseAbs().maxCoeff(), 1e-12);
}

constexpr double kStepMm = 1e-3;  // central differences: error ~ h^2 f''' + eps |f| / h, ~1e-9

Eigen::Vector2d ProjectOrDie(const Camera& c, const Eigen::Vector3d& p) {
  Eigen::Vector2d pixel;
  EXPECT_TRUE(c.Project(p, &pixel));
  return pixel;
}

Eigen::Matrix<double, 2, 3> NumericProjectJacobian(const Camera& c, const Eigen::Vector3d& p) {
  Eigen::Matrix<double, 2, 3> J;
  for (int k = 0; k < 3; ++k) {
    const Eigen::Vector3d h = Eigen::Vector3d::Unit(k) * kStepMm;
    J.col(k) = (ProjectOrDie(c, p + h) - ProjectOrDie(c, p - h)) / (2 * kStepMm);
  }
  return J;
}

TEST(CameraTest, ProjectMatchesOpenCvProjectPoints) {
  std::mt19937 rng(1);
  double worst = 0.0;
  for (int trial = 0; trial < 50; ++trial) {
    const Camera c = RandomCamera(rng, /*distortion=*/true, /*skew=*/false);
    std::vector<cv::Point3d> world;
    for (int i = 0; i < 100; ++i) {
      const Eigen::Vector3d p = RandomPointInFront(c, rng);
      world.emplace_back(p.x(), p.y(), p.z());
    }
    cv::Mat R(3, 3, CV_64F), rvec, K(3, 3, CV_64F), dist(5, 1, CV_64F);
    for (int r = 0; r < 3; ++r)
      for (int k = 0; k < 3; ++k) {
        R.at<double>(r, k) = c.R(r, k);
        K.at<double>(r, k) = c.K(r, k);
      }
    for (int i = 0; i < 5; ++i) dist.at<double>(i) = c.distortion(i);
    cv::Rodrigues(R, rvec);
    const cv::Mat tvec = (cv::Mat_<double>(3, 1) << c.t.x(), c.t.y(), c.t.z());
    std::vector<cv::Point2d> expected;
    cv::projectPoints(world, rvec, tvec, K, dist, expected);
    for (size_t i = 0; i < world.size(); ++i) {
      const Eigen::Vector2d got =
          ProjectOrDie(c, Eigen::Vector3d(world[i].x, world[i].y, world[i].z));
      worst = std::max(
          {worst, std::abs(got.x() - expected[i].x), std::abs(got.y() - expected[i].y)});
    }
  }
  EXPECT_LE(worst, 1e-9) << "max pixel difference to cv::projectPoints";
}

TEST(CameraTest, ProjectAppliesSkewAndPrincipalPoint) {
  Camera c;
  c.K << 300, 2, 160, 0, 310, 120, 0, 0, 1;
  Eigen::Vector2d pixel;
  ASSERT_TRUE(c.Project(Eigen::Vector3d(50, -20, 500), &pixel));
  // x' = 0.1, y' = -0.04: u = 300 * 0.1 + 2 * -0.04 + 160, v = 310 * -0.04 + 120.
  EXPECT_NEAR(pixel.x(), 189.92, 1e-12);
  EXPECT_NEAR(pixel.y(), 107.6, 1e-12);
}

TEST(CameraTest, ProjectRejectsPointsNotInFront) {
  Camera c;
  c.K << 300, 0, 160, 0, 300, 120, 0, 0, 1;
  const Eigen::Vector2d sentinel(-7, -7);
  for (double z : {1.0, 0.5, 0.0, -300.0}) {
    Eigen::Vector2d pixel = sentinel;
    EXPECT_FALSE(c.Project(Eigen::Vector3d(10, 10, z), &pixel)) << "z = " << z;
    EXPECT_EQ(pixel, sentinel) << "pixel must be left untouched, z = " << z;
    ProjectedGaussian g;
    EXPECT_FALSE(c.ProjectGaussian(Eigen::Vector3d(10, 10, z), 10.0, &g)) << "z = " << z;
  }
  Eigen::Vector2d pixel;
  EXPECT_TRUE(c.Project(Eigen::Vector3d(10, 10, 1.001), &pixel));
}

void CheckProjectJacobian(bool distortion) {
  std::mt19937 rng(distortion ? 2 : 3);
  double worst = 0.0;
  for (int trial = 0; trial < 100; ++trial) {
    const Camera c = RandomCamera(rng, distortion, /*skew=*/true);
    for (int i = 0; i < 20; ++i) {
      const Eigen::Vector3d p = RandomPointInFront(c, rng);
      Eigen::Vector2d pixel;
      Eigen::Matrix<double, 2, 3> J;
      ASSERT_TRUE(c.Project(p, &pixel, &J));
      EXPECT_EQ(pixel, ProjectOrDie(c, p)) << "the Jacobian must not change the projection";
      worst = std::max(worst, RelativeError(J, NumericProjectJacobian(c, p)));
    }
  }
  EXPECT_LE(worst, 1e-5);
}

TEST(CameraTest, ProjectJacobianMatchesFiniteDifferencesWithoutDistortion) {
  CheckProjectJacobian(false);
}

TEST(CameraTest, ProjectJacobianMatchesFiniteDifferencesWithDistortion) {
  CheckProjectJacobian(true);
}

TEST(CameraTest, ProjectGaussianScalesSigmaByFocalOverDepth) {
  Camera c;
  c.K << 290, 0, 159.5, 0, 310, 119.5, 0, 0, 1;  // MeanFocal() = 300
  c.t = Eigen::Vector3d(0, 0, 100);              // the point below is at camera depth 600
  ProjectedGaussian g;
  ASSERT_TRUE(c.ProjectGaussian(Eigen::Vector3d(0, 0, 500), 10.0, &g));
  EXPECT_NEAR(g.sigma, 10.0 * 300 / 600, 1e-12);
  EXPECT_NEAR(g.depth, 600.0, 1e-12);
  EXPECT_NEAR((g.mean - Eigen::Vector2d(159.5, 119.5)).norm(), 0.0, 1e-12);
}

TEST(CameraTest, ProjectGaussianJacobiansMatchFiniteDifferences) {
  std::mt19937 rng(4);
  double worst_mean = 0.0, worst_sigma_mean = 0.0, worst_sigma_sigma = 0.0;
  for (int trial = 0; trial < 100; ++trial) {
    const Camera c = RandomCamera(rng, /*distortion=*/trial % 2 == 0, /*skew=*/true);
    for (int i = 0; i < 20; ++i) {
      const Eigen::Vector3d mean = RandomPointInFront(c, rng);
      const double sigma = Uniform(rng, 3, 20);
      ProjectedGaussian g;
      ProjectedGaussianJacobian J;
      ASSERT_TRUE(c.ProjectGaussian(mean, sigma, &g, &J));

      auto project = [&](const Eigen::Vector3d& m, double s) {
        ProjectedGaussian out;
        EXPECT_TRUE(c.ProjectGaussian(m, s, &out));
        return out;
      };
      Eigen::Matrix<double, 2, 3> dmean;
      Eigen::Matrix<double, 1, 3> dsigma;
      for (int k = 0; k < 3; ++k) {
        const Eigen::Vector3d h = Eigen::Vector3d::Unit(k) * kStepMm;
        const ProjectedGaussian plus = project(mean + h, sigma), minus = project(mean - h, sigma);
        dmean.col(k) = (plus.mean - minus.mean) / (2 * kStepMm);
        dsigma(k) = (plus.sigma - minus.sigma) / (2 * kStepMm);
      }
      const double dsigma_dsigma =
          (project(mean, sigma + kStepMm).sigma - project(mean, sigma - kStepMm).sigma) /
          (2 * kStepMm);
      worst_mean = std::max(worst_mean, RelativeError(J.dmean_dmean3, dmean));
      worst_sigma_mean = std::max(worst_sigma_mean, RelativeError(J.dsigma_dmean3, dsigma));
      worst_sigma_sigma = std::max(
          worst_sigma_sigma, std::abs(J.dsigma_dsigma3 - dsigma_dsigma) / std::abs(dsigma_dsigma));
    }
  }
  EXPECT_LE(worst_mean, 1e-5) << "d mean_2d / d mean_3d";
  EXPECT_LE(worst_sigma_mean, 1e-5) << "d sigma_2d / d mean_3d";
  EXPECT_LE(worst_sigma_sigma, 1e-5) << "d sigma_2d / d sigma_3d";
}

TEST(CameraTest, UnprojectInvertsProjectWithoutDistortion) {
  std::mt19937 rng(5);
  double worst = 0.0;
  for (int trial = 0; trial < 50; ++trial) {
    const Camera c = RandomCamera(rng, /*distortion=*/false, /*skew=*/true);
    for (int i = 0; i < 20; ++i) {
      const Eigen::Vector3d p = RandomPointInFront(c, rng);
      const double z = c.ToCamera(p).z();
      worst = std::max(worst, (c.Unproject(ProjectOrDie(c, p), z) - p).norm());
    }
  }
  EXPECT_LE(worst, 1e-9) << "mm";
}

}  // namespace
}  // namespace handtrack
