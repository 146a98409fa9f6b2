#pragma once
// Camera models behind one interface. Every model projects a 3-D point of its camera frame to a
// pixel and unprojects a pixel to a unit ray, with an explicit valid domain (Project/Unproject
// return false outside it) and optional Jacobians that cost nothing when not asked for.
//
// Models and their parameter vectors (Kalibr order; see camera_models.h for the maths):
//   kPinholeRadtan       pinhole + radtan               [fu, fv, pu, pv, k1, k2, p1, p2]
//   kPinholeEquidistant  Kannala-Brandt (equidistant)   [fu, fv, pu, pv, k1, k2, k3, k4]
//   kMeiRadtan           MEI (Kalibr omni + radtan)     [xi, fu, fv, pu, pv, k1, k2, p1, p2]
//   kDoubleSphere        double sphere (ds)             [xi, alpha, fu, fv, pu, pv]
//   kExtendedUnified     EUCM (eucm)                    [alpha, beta, fu, fv, pu, pv]
//   kCylindrical         cylindrical virtual camera     [f_phi, f_y, u0, v0]
//
// Unprojection is closed form for ds, eucm and cylindrical. For radtan it undistorts by Newton's
// method and for equidistant it solves theta_d(theta) by Newton's method; both iterate to a
// residual below 1e-12 (normalized units, i.e. < 1e-9 px for f < 1000 px) or report failure.

#include <Eigen/Core>

#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "omni/core/camera_models.h"
#include "omni/core/status.h"

namespace omni {

enum class CameraModelType {
  kPinholeRadtan,
  kPinholeEquidistant,
  kMeiRadtan,
  kDoubleSphere,
  kExtendedUnified,
  kCylindrical,
};

// "pinhole-radtan", "pinhole-equi", "omni-radtan", "ds", "eucm", "cylindrical".
const char* ToString(CameraModelType type);
Result<CameraModelType> CameraModelTypeFromString(std::string_view name);
// Number of parameters of a model.
int NumParams(CameraModelType type);
// Parameter names in order, e.g. {"xi", "fu", ...}.
std::vector<std::string> ParamNames(CameraModelType type);

class CameraModel {
 public:
  using Jacobian2x3 = Eigen::Matrix<double, 2, 3>;
  using JacobianParams = Eigen::Matrix<double, 2, Eigen::Dynamic>;

  virtual ~CameraModel() = default;

  // Checks the parameters (count, finite, positive focal lengths, model ranges) and builds the
  // model. width/height are the image size in pixels (> 0).
  static Result<std::unique_ptr<CameraModel>> Create(CameraModelType type,
                                                     const Eigen::VectorXd& params, int width,
                                                     int height);

  CameraModelType type() const { return type_; }
  const Eigen::VectorXd& params() const { return params_; }
  int num_params() const { return static_cast<int>(params_.size()); }
  int width() const { return width_; }
  int height() const { return height_; }

  // Projects p_cam (camera frame, metres) to pixels. Returns false outside the valid domain.
  // J_uv_p (2x3) and J_uv_params (resized to 2 x num_params) are filled when non-null.
  virtual bool Project(const Eigen::Vector3d& p_cam, Eigen::Vector2d* uv,
                       Jacobian2x3* J_uv_p = nullptr, JacobianParams* J_uv_params = nullptr) const = 0;

  // Unprojects a pixel to a unit-norm ray in the camera frame. Returns false where the pixel has
  // no preimage in the valid domain (or an iterative solve did not converge).
  virtual bool Unproject(const Eigen::Vector2d& uv, Eigen::Vector3d* ray) const = 0;

  // Whether p_cam lies in the valid domain of Project.
  bool IsValidPoint(const Eigen::Vector3d& p_cam) const {
    Eigen::Vector2d uv;
    return Project(p_cam, &uv);
  }
  // Whether uv lies in the valid domain of Unproject (it may be outside the image).
  bool IsValidPixel(const Eigen::Vector2d& uv) const {
    Eigen::Vector3d ray;
    return Unproject(uv, &ray);
  }
  // Whether uv lies inside the image, at least `margin` pixels from its border. The image spans
  // [-0.5, width - 0.5] x [-0.5, height - 0.5] (pixel centres at integers).
  bool InImage(const Eigen::Vector2d& uv, double margin = 0.0) const;

  // The limits of the valid domain that come from the distortion polynomial.
  const camera_math::DomainLimits& limits() const { return limits_; }

  // A copy with the same model and parameters.
  virtual std::unique_ptr<CameraModel> Clone() const = 0;

  // The same camera at another resolution (an image resampled by width/width() and
  // height/height()): focal lengths scale, and the principal point scales about pixel corners
  // (c' = (c + 0.5) s - 0.5); dimensionless parameters stay.
  Result<std::unique_ptr<CameraModel>> Scaled(int width, int height) const;

  // One line: "omni-radtan 1280x720 xi=2.078 fu=1124.7 ...".
  std::string Summary() const;

 protected:
  CameraModel(CameraModelType type, Eigen::VectorXd params, int width, int height)
      : type_(type), params_(std::move(params)), width_(width), height_(height) {}

  CameraModelType type_;
  Eigen::VectorXd params_;
  int width_;
  int height_;
  camera_math::DomainLimits limits_;
};

// Undistorts a radtan-distorted normalized point md: a bracketed radial solve on |m|^2 <= max_r2
// (pass infinity when unlimited), then Newton's method for the tangential terms. Returns false
// when md has no preimage there or the residual does not reach 1e-12 max(1, |md|).
// d = [k1, k2, p1, p2].
bool UndistortRadtan(const double* d, const Eigen::Vector2d& md, double max_r2, Eigen::Vector2d* m);

}  // namespace omni
