#include "rig/camera.h"

namespace handtrack {
namespace {

// Points closer than this to the camera plane (camera-frame z, mm) are "not in front": the
// projection blows up there, and no hand is ever that close to a lens.
constexpr double kMinDepthMm = 1.0;

// OpenCV's lens distortion (Brown-Conrady with k1, k2, p1, p2, k3; the model of cv::projectPoints
// and the OpenCV calibration docs) applied to normalised coordinates xn = (X/Z, Y/Z):
//   r2 = x'^2 + y'^2,  radial = 1 + k1 r2 + k2 r2^2 + k3 r2^3
//   x'' = x' radial + 2 p1 x' y' + p2 (r2 + 2 x'^2)
//   y'' = y' radial + p1 (r2 + 2 y'^2) + 2 p2 x' y'
// Also returns d(x'', y'') / d(x', y') when `jacobian` is not null.
Eigen::Vector2d Distort(const Eigen::Matrix<double, 5, 1>& d, const Eigen::Vector2d& xn,
                        Eigen::Matrix2d* jacobian) {
  const double k1 = d(0), k2 = d(1), p1 = d(2), p2 = d(3), k3 = d(4);
  const double x = xn.x(), y = xn.y();
  const double r2 = x * x + y * y;
  const double radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
  const Eigen::Vector2d out(x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
                            y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y);
  if (jacobian != nullptr) {
    // d radial / d r2, and d r2 / dx = 2x, d r2 / dy = 2y.
    const double dradial_dr2 = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2);
    const double dradial_dx = 2.0 * x * dradial_dr2;
    const double dradial_dy = 2.0 * y * dradial_dr2;
    *jacobian << radial + x * dradial_dx + 2.0 * p1 * y + 6.0 * p2 * x,
        x * dradial_dy + 2.0 * p1 * x + 2.0 * p2 * y,
        y * dradial_dx + 2.0 * p1 * x + 2.0 * p2 * y,
        radial + y * dradial_dy + 6.0 * p1 * y + 2.0 * p2 * x;
  }
  return out;
}

}  // namespace

// Pinhole projection with OpenCV's distortion (see Distort), then the intrinsic matrix:
//   u = fx x'' + s y'' + cx,  v = fy y'' + cy   (s = K(0,1), zero for OpenCV calibrations).
// The Jacobian is the chain rule d(u,v)/d(x'',y'') * d(x'',y'')/d(x',y') * d(x',y')/d(X,Y,Z) * R.
bool Camera::Project(const Eigen::Vector3d& world, Eigen::Vector2d* pixel,
                     Eigen::Matrix<double, 2, 3>* jacobian) const {
  const Eigen::Vector3d pc = ToCamera(world);
  if (!(pc.z() > kMinDepthMm)) return false;  // also rejects NaN
  const double inv_z = 1.0 / pc.z();
  const Eigen::Vector2d xn(pc.x() * inv_z, pc.y() * inv_z);

  Eigen::Matrix2d ddist;
  const Eigen::Vector2d xd = Distort(distortion, xn, jacobian != nullptr ? &ddist : nullptr);
  const Eigen::Matrix2d A = K.topLeftCorner<2, 2>();  // [fx s; 0 fy]
  *pixel = A * xd + K.block<2, 1>(0, 2);

  if (jacobian != nullptr) {
    Eigen::Matrix<double, 2, 3> dxn_dpc;
    dxn_dpc << inv_z, 0.0, -xn.x() * inv_z,
        0.0, inv_z, -xn.y() * inv_z;
    *jacobian = A * ddist * dxn_dpc * R;
  }
  return true;
}

// Ψ of Stoll et al. (ICCV 2011, Sec. 3.1): the projected mean, and sigma_2d = sigma f / z with
// f = MeanFocal(). It ignores the lens distortion's local scaling of sigma, as the paper does.
// Derivatives: d sigma_2d / d mean3 = -sigma f / z^2 * dz/dmean3 = -sigma f / z^2 * R.row(2),
// d sigma_2d / d sigma = f / z.
bool Camera::ProjectGaussian(const Eigen::Vector3d& mean, double sigma, ProjectedGaussian* out,
                             ProjectedGaussianJacobian* jacobian) const {
  Eigen::Vector2d pixel;
  if (!Project(mean, &pixel, jacobian != nullptr ? &jacobian->dmean_dmean3 : nullptr)) {
    return false;
  }
  const double z = R.row(2).dot(mean) + t.z();
  const double f = MeanFocal();
  out->mean = pixel;
  out->sigma = sigma * f / z;
  out->depth = z;
  if (jacobian != nullptr) {
    jacobian->dsigma_dmean3 = (-sigma * f / (z * z)) * R.row(2);
    jacobian->dsigma_dsigma3 = f / z;
  }
  return true;
}

// Inverse of the undistorted pinhole model: y = (v - cy) / fy, x = (u - cx - s y) / fx, then
// x_cam = z (x, y, 1) and x_world = R^T (x_cam - t).
Eigen::Vector3d Camera::Unproject(const Eigen::Vector2d& pixel, double depth_mm) const {
  const double y = (pixel.y() - K(1, 2)) / K(1, 1);
  const double x = (pixel.x() - K(0, 2) - K(0, 1) * y) / K(0, 0);
  const Eigen::Vector3d pc(x * depth_mm, y * depth_mm, depth_mm);
  return R.transpose() * (pc - t);
}

Camera PinholeDepthCamera(const std::string& name, int width, int height, double fx, double fy, double cx,
                          double cy) {
  Camera c;
  c.name = name;
  c.kind = CameraKind::kDepth;
  c.width = width;
  c.height = height;
  c.K << fx, 0, cx, 0, fy, cy, 0, 0, 1;
  return c;
}

}  // namespace handtrack
