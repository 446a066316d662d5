#pragma once

#include <Eigen/Core>
#include <string>

#include "rig/camera_source.h"

namespace handtrack {

enum class CameraKind { kRgb, kDepth };

// A 2D isotropic Gaussian in pixel coordinates: the image of a model Gaussian under Ψ.
struct ProjectedGaussian {
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();  // pixels
  double sigma = 0.0;                              // pixels
  double depth = 0.0;                              // camera-frame z of the 3D mean, mm
};

// Derivatives of a ProjectedGaussian with respect to the 3D mean (world, mm) and the 3D sigma.
struct ProjectedGaussianJacobian {
  Eigen::Matrix<double, 2, 3> dmean_dmean3 = Eigen::Matrix<double, 2, 3>::Zero();
  Eigen::Matrix<double, 1, 3> dsigma_dmean3 = Eigen::Matrix<double, 1, 3>::Zero();
  double dsigma_dsigma3 = 0.0;
};

// A calibrated pinhole camera with OpenCV's distortion model (k1, k2, p1, p2, k3).
// Extrinsics map world to camera: x_cam = R x_world + t, in millimetres. The camera looks along its
// +z axis; x to the right, y down in the image.
struct Camera {
  std::string name;
  CameraKind kind = CameraKind::kRgb;
  int width = 0;
  int height = 0;
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  Eigen::Matrix<double, 5, 1> distortion = Eigen::Matrix<double, 5, 1>::Zero();
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  double depth_unit_mm = 1.0;  // depth cameras: millimetres per stored depth unit
  // How to open the live camera later (e.g. an Aravis device name or an address); empty for
  // recorded or synthetic data. Carried through load/save untouched, never interpreted here.
  std::string source;
  // The capture settings of the live camera (the rig file's optional `source:` block); how
  // `source` is looked up is source_options.lookup. Ignored for recorded or synthetic data.
  CameraSource source_options;

  Eigen::Vector3d ToCamera(const Eigen::Vector3d& world) const { return R * world + t; }
  Eigen::Vector3d Centre() const { return -R.transpose() * t; }  // world position
  double MeanFocal() const { return 0.5 * (K(0, 0) + K(1, 1)); }

  // Projects a world point to pixels. Returns false (and leaves `pixel` untouched) when the point
  // is not in front of the camera (z <= 1 mm). `jacobian` (d pixel / d world) may be null.
  bool Project(const Eigen::Vector3d& world, Eigen::Vector2d* pixel,
               Eigen::Matrix<double, 2, 3>* jacobian = nullptr) const;

  // The operator Ψ of Stoll et al. (ICCV 2011, Sec. 3.1): the 3D isotropic Gaussian (mean, sigma)
  // becomes a 2D isotropic Gaussian with mean = Project(mean) and sigma_2d = sigma * f / z, with
  // f = MeanFocal() and z the camera-frame depth of the mean. Returns false when the mean is not in
  // front of the camera. `jacobian` may be null.
  bool ProjectGaussian(const Eigen::Vector3d& mean, double sigma, ProjectedGaussian* out,
                       ProjectedGaussianJacobian* jacobian = nullptr) const;

  // Back-projects pixel (u, v) with camera-frame depth z (mm) to a world point, ignoring distortion
  // (depth images are undistorted by their cameras).
  Eigen::Vector3d Unproject(const Eigen::Vector2d& pixel, double depth_mm) const;

  bool InImage(const Eigen::Vector2d& pixel) const {
    return pixel.x() >= 0 && pixel.y() >= 0 && pixel.x() < width && pixel.y() < height;
  }
};

// A depth camera at the world origin (its frame is the world frame, as in Dexter 1) with pinhole
// intrinsics and no distortion: a single depth image's camera, given only its intrinsics.
Camera PinholeDepthCamera(const std::string& name, int width, int height, double fx, double fy, double cx,
                          double cy);

}  // namespace handtrack
