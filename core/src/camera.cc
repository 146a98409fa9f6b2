#include "omni/core/camera.h"

#include <fmt/format.h>

#include <Eigen/LU>

#include <algorithm>
#include <cmath>

namespace omni {
namespace {

using camera_math::DomainLimits;
using camera_math::kMinRadialSlope;

constexpr double kPi = 3.14159265358979323846;

// The squared radius where the radial slope of radtan, 1 + 3 k1 s + 5 k2 s^2 (s = r^2), drops to
// kMinRadialSlope; infinity where it never does.
double RadtanMaxR2(double k1, double k2) {
  const double a = 5.0 * k2, b = 3.0 * k1, c = 1.0 - kMinRadialSlope;
  double best = std::numeric_limits<double>::infinity();
  if (std::abs(a) < 1e-15) {
    if (b < 0) best = -c / b;
    return best;
  }
  const double disc = b * b - 4 * a * c;
  if (disc < 0) return best;
  const double sq = std::sqrt(disc);
  for (double s : {(-b - sq) / (2 * a), (-b + sq) / (2 * a)}) {
    if (s > 0 && s < best) best = s;
  }
  return best;
}

// The first incidence angle in (0, pi) where d(theta_d)/d(theta) drops to kMinRadialSlope, found
// by a scan and bisection; just below pi where it never does.
double EquidistantMaxTheta(const double* d) {
  auto slope = [d](double theta) {
    double s;
    camera_math::EquidistantMath::ThetaD(d, theta, &s);
    return s - kMinRadialSlope;
  };
  const double kEnd = kPi - 1e-6;
  const double step = 1e-3;
  for (double t = step; t <= kEnd; t += step) {
    if (slope(t) <= 0) {
      double lo = t - step, hi = t;
      for (int i = 0; i < 60; ++i) {
        const double mid = 0.5 * (lo + hi);
        (slope(mid) > 0 ? lo : hi) = mid;
      }
      return lo;
    }
  }
  return kEnd;
}

// Shared implementation: binds a camera_math model to the virtual interface.
template <typename Math>
class CameraModelImpl : public CameraModel {
 public:
  static constexpr int N = Math::kNumParams;
  using ParamJ = Eigen::Matrix<double, 2, N>;

  CameraModelImpl(CameraModelType type, Eigen::VectorXd params, int width, int height)
      : CameraModel(type, std::move(params), width, height) {}

  bool Project(const Eigen::Vector3d& p, Eigen::Vector2d* uv, Jacobian2x3* J_p,
               JacobianParams* J_k) const override {
    if (J_k == nullptr) return Math::Project(params_.data(), limits_, p, uv, J_p, static_cast<ParamJ*>(nullptr));
    ParamJ Jk;
    if (!Math::Project(params_.data(), limits_, p, uv, J_p, &Jk)) return false;
    *J_k = Jk;
    return true;
  }

  bool Unproject(const Eigen::Vector2d& uv, Eigen::Vector3d* ray) const override;

  std::unique_ptr<CameraModel> Clone() const override {
    return std::make_unique<CameraModelImpl<Math>>(*this);
  }

  void set_limits(const DomainLimits& l) { limits_ = l; }
};

template <>
bool CameraModelImpl<camera_math::PinholeRadtanMath>::Unproject(const Eigen::Vector2d& uv,
                                                                Eigen::Vector3d* ray) const {
  const double* k = params_.data();
  const Eigen::Vector2d md((uv.x() - k[2]) / k[0], (uv.y() - k[3]) / k[1]);
  Eigen::Vector2d m;
  if (!UndistortRadtan(k + 4, md, limits_.max_r2, &m) || !(m.squaredNorm() <= limits_.max_r2)) return false;
  *ray = Eigen::Vector3d(m.x(), m.y(), 1.0).normalized();
  return true;
}

template <>
bool CameraModelImpl<camera_math::MeiRadtanMath>::Unproject(const Eigen::Vector2d& uv,
                                                            Eigen::Vector3d* ray) const {
  const double* k = params_.data();
  const double xi = k[0];
  const Eigen::Vector2d md((uv.x() - k[3]) / k[1], (uv.y() - k[4]) / k[2]);
  Eigen::Vector2d m;
  if (!UndistortRadtan(k + 5, md, limits_.max_r2, &m) || !(m.squaredNorm() <= limits_.max_r2)) return false;
  // Lift to the unit sphere: Xs = (f mx, f my, f - xi), f = (xi + sqrt(1 + (1 - xi^2) r2)) / (1 + r2).
  const double r2 = m.squaredNorm();
  const double disc = 1.0 + (1.0 - xi * xi) * r2;
  if (disc < 0) return false;
  const double f = (xi + std::sqrt(disc)) / (1.0 + r2);
  *ray = Eigen::Vector3d(f * m.x(), f * m.y(), f - xi).normalized();
  return true;
}

template <>
bool CameraModelImpl<camera_math::EquidistantMath>::Unproject(const Eigen::Vector2d& uv,
                                                              Eigen::Vector3d* ray) const {
  const double* k = params_.data();
  const Eigen::Vector2d m((uv.x() - k[2]) / k[0], (uv.y() - k[3]) / k[1]);
  const double theta_d = m.norm();
  if (theta_d < 1e-15) {
    *ray = Eigen::Vector3d(m.x(), m.y(), 1.0).normalized();
    return true;
  }
  const double theta_d_max = camera_math::EquidistantMath::ThetaD(k + 4, limits_.max_theta, static_cast<double*>(nullptr));
  if (!(theta_d <= theta_d_max)) return false;
  // theta_d(theta) increases on [0, max_theta]: Newton from theta = theta_d, kept in the bracket.
  double theta = std::min(theta_d, limits_.max_theta);
  bool converged = false;
  for (int i = 0; i < 50; ++i) {
    double slope;
    const double f = camera_math::EquidistantMath::ThetaD(k + 4, theta, &slope) - theta_d;
    if (std::abs(f) < 1e-13) {
      converged = true;
      break;
    }
    theta = std::clamp(theta - f / slope, 0.0, limits_.max_theta);
  }
  if (!converged) return false;
  const double s = std::sin(theta) / theta_d;
  *ray = Eigen::Vector3d(s * m.x(), s * m.y(), std::cos(theta));
  return true;
}

template <>
bool CameraModelImpl<camera_math::DoubleSphereMath>::Unproject(const Eigen::Vector2d& uv,
                                                               Eigen::Vector3d* ray) const {
  const double* k = params_.data();
  const double xi = k[0], alpha = k[1];
  const double mx = (uv.x() - k[4]) / k[2], my = (uv.y() - k[5]) / k[3];
  const double r2 = mx * mx + my * my;
  if (alpha > 0.5 && r2 > 1.0 / (2.0 * alpha - 1.0)) return false;
  const double mz = (1.0 - alpha * alpha * r2) / (alpha * std::sqrt(1.0 - (2.0 * alpha - 1.0) * r2) + 1.0 - alpha);
  const double disc = mz * mz + (1.0 - xi * xi) * r2;
  if (disc < 0) return false;
  const double f = (mz * xi + std::sqrt(disc)) / (mz * mz + r2);
  *ray = Eigen::Vector3d(f * mx, f * my, f * mz - xi).normalized();
  // Near the rim of the unprojection domain the lifted ray can fall just outside the projection's
  // domain (z > -w2 |p|, the paper's condition): such pixels have no valid preimage.
  const double w1 = alpha > 0.5 ? (1.0 - alpha) / alpha : alpha / (1.0 - alpha);
  const double w2 = (w1 + xi) / std::sqrt(2.0 * w1 * xi + xi * xi + 1.0);
  return ray->z() > -w2;
}

template <>
bool CameraModelImpl<camera_math::EucmMath>::Unproject(const Eigen::Vector2d& uv,
                                                       Eigen::Vector3d* ray) const {
  const double* k = params_.data();
  const double alpha = k[0], beta = k[1];
  const double mx = (uv.x() - k[4]) / k[2], my = (uv.y() - k[5]) / k[3];
  const double r2 = mx * mx + my * my;
  if (alpha > 0.5 && r2 > 1.0 / (beta * (2.0 * alpha - 1.0))) return false;
  const double mz = (1.0 - beta * alpha * alpha * r2) /
                    (alpha * std::sqrt(1.0 - (2.0 * alpha - 1.0) * beta * r2) + 1.0 - alpha);
  *ray = Eigen::Vector3d(mx, my, mz).normalized();
  return true;
}

template <>
bool CameraModelImpl<camera_math::CylindricalMath>::Unproject(const Eigen::Vector2d& uv,
                                                              Eigen::Vector3d* ray) const {
  const double* k = params_.data();
  const double phi = (uv.x() - k[2]) / k[0];
  if (!(std::abs(phi) <= kPi)) return false;
  const double h = (uv.y() - k[3]) / k[1];
  *ray = Eigen::Vector3d(std::sin(phi), h, std::cos(phi)) / std::sqrt(1.0 + h * h);
  return true;
}

template <typename Math>
std::unique_ptr<CameraModel> Make(CameraModelType type, const Eigen::VectorXd& params, int w, int h,
                                  const DomainLimits& limits) {
  auto model = std::make_unique<CameraModelImpl<Math>>(type, params, w, h);
  model->set_limits(limits);
  return model;
}

}  // namespace

bool UndistortRadtan(const double* d, const Eigen::Vector2d& md, double max_r2, Eigen::Vector2d* m) {
  if (d[0] == 0 && d[1] == 0 && d[2] == 0 && d[3] == 0) {
    *m = md;
    return true;
  }
  // Start from the radial-only inverse: r_d = r (1 + k1 r^2 + k2 r^4), solved by a safeguarded
  // Newton iteration on a bracket (the polynomial increases on the valid domain), then refine with
  // 2-D Newton for the tangential terms. A plain 2-D Newton from m = md diverges far off axis.
  const double rd = md.norm();
  Eigen::Vector2d x = md;
  if (rd > 0) {
    auto f = [d](double r) { const double r2 = r * r; return r * (1 + r2 * (d[0] + r2 * d[1])); };
    auto df = [d](double r) { const double r2 = r * r; return 1 + r2 * (3 * d[0] + 5 * d[1] * r2); };
    double lo = 0, hi;
    if (std::isfinite(max_r2)) {
      hi = std::sqrt(max_r2);  // The polynomial increases up to here and no further.
    } else {
      hi = std::max(rd, 1e-3);
      for (int i = 0; i < 200 && f(hi) < rd; ++i) hi *= 2;
    }
    // Where even the valid radius maps short of rd (the tangential terms can add a little at the
    // rim), start from the rim and let the 2-D iteration (and the caller's domain check) decide.
    double r = f(hi) >= rd ? std::min(rd, hi) : hi;
    const double radial_tol = 1e-13 * std::max(1.0, rd);
    for (int i = 0; i < 100 && f(hi) >= rd; ++i) {
      const double fr = f(r) - rd;
      if (std::abs(fr) <= radial_tol) break;
      if (fr > 0) hi = r; else lo = r;
      const double slope = df(r);
      double next = slope > 0 ? r - fr / slope : 0.5 * (lo + hi);
      if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);
      if (std::abs(next - r) <= 1e-16 * std::max(1.0, r)) { r = next; break; }
      r = next;
    }
    x = md * (r / rd);
  }
  const double tol = 1e-12 * std::max(1.0, rd);
  for (int i = 0; i < 50; ++i) {
    Eigen::Vector2d fx;
    Eigen::Matrix2d J;
    camera_math::DistortRadtan<double>(d, x, &fx, &J, nullptr);
    const Eigen::Vector2d res = fx - md;
    if (res.norm() < tol) {
      *m = x;
      return true;
    }
    if (!std::isfinite(res.x()) || !std::isfinite(res.y())) return false;
    x -= J.lu().solve(res);
  }
  return false;
}

const char* ToString(CameraModelType type) {
  switch (type) {
    case CameraModelType::kPinholeRadtan: return "pinhole-radtan";
    case CameraModelType::kPinholeEquidistant: return "pinhole-equi";
    case CameraModelType::kMeiRadtan: return "omni-radtan";
    case CameraModelType::kDoubleSphere: return "ds";
    case CameraModelType::kExtendedUnified: return "eucm";
    case CameraModelType::kCylindrical: return "cylindrical";
  }
  return "unknown";
}

Result<CameraModelType> CameraModelTypeFromString(std::string_view name) {
  for (auto t : {CameraModelType::kPinholeRadtan, CameraModelType::kPinholeEquidistant,
                 CameraModelType::kMeiRadtan, CameraModelType::kDoubleSphere,
                 CameraModelType::kExtendedUnified, CameraModelType::kCylindrical}) {
    if (name == ToString(t)) return t;
  }
  return InvalidArgumentError("unknown camera model '" + std::string(name) +
                              "' (expected pinhole-radtan, pinhole-equi, omni-radtan, ds, eucm or cylindrical)");
}

int NumParams(CameraModelType type) { return static_cast<int>(ParamNames(type).size()); }

std::vector<std::string> ParamNames(CameraModelType type) {
  switch (type) {
    case CameraModelType::kPinholeRadtan: return {"fu", "fv", "pu", "pv", "k1", "k2", "p1", "p2"};
    case CameraModelType::kPinholeEquidistant: return {"fu", "fv", "pu", "pv", "k1", "k2", "k3", "k4"};
    case CameraModelType::kMeiRadtan: return {"xi", "fu", "fv", "pu", "pv", "k1", "k2", "p1", "p2"};
    case CameraModelType::kDoubleSphere: return {"xi", "alpha", "fu", "fv", "pu", "pv"};
    case CameraModelType::kExtendedUnified: return {"alpha", "beta", "fu", "fv", "pu", "pv"};
    case CameraModelType::kCylindrical: return {"f_phi", "f_y", "u0", "v0"};
  }
  return {};
}

Result<std::unique_ptr<CameraModel>> CameraModel::Create(CameraModelType type, const Eigen::VectorXd& params,
                                                         int width, int height) {
  const std::vector<std::string> names = ParamNames(type);
  if (params.size() != static_cast<Eigen::Index>(names.size())) {
    return InvalidArgumentError(fmt::format("{} takes {} parameters ({}), got {}", ToString(type), names.size(),
                                            fmt::join(names, ", "), params.size()));
  }
  for (Eigen::Index i = 0; i < params.size(); ++i) {
    if (!std::isfinite(params[i])) {
      return InvalidArgumentError(fmt::format("{} parameter '{}' is not finite", ToString(type), names[i]));
    }
  }
  if (width <= 0 || height <= 0) {
    return InvalidArgumentError(fmt::format("image size {}x{} must be positive", width, height));
  }
  auto param = [&](const char* name) {
    for (size_t i = 0; i < names.size(); ++i) {
      if (names[i] == name) return params[static_cast<Eigen::Index>(i)];
    }
    return 0.0;
  };
  auto positive = [&](const char* name) -> Status {
    if (!(param(name) > 0)) {
      return InvalidArgumentError(fmt::format("{} parameter '{}' = {} must be positive", ToString(type), name, param(name)));
    }
    return Status::Ok();
  };
  for (const char* f : {"fu", "fv", "f_phi", "f_y"}) {
    if (std::find(names.begin(), names.end(), f) != names.end()) OMNI_RETURN_IF_ERROR(positive(f));
  }
  DomainLimits limits;
  switch (type) {
    case CameraModelType::kPinholeRadtan:
      limits.max_r2 = RadtanMaxR2(params[4], params[5]);
      return Make<camera_math::PinholeRadtanMath>(type, params, width, height, limits);
    case CameraModelType::kMeiRadtan:
      if (params[0] < 0) return InvalidArgumentError(fmt::format("omni-radtan parameter 'xi' = {} must be >= 0", params[0]));
      limits.max_r2 = RadtanMaxR2(params[5], params[6]);
      return Make<camera_math::MeiRadtanMath>(type, params, width, height, limits);
    case CameraModelType::kPinholeEquidistant:
      limits.max_theta = EquidistantMaxTheta(params.data() + 4);
      return Make<camera_math::EquidistantMath>(type, params, width, height, limits);
    case CameraModelType::kDoubleSphere:
      if (!(params[1] >= 0 && params[1] <= 1)) {
        return InvalidArgumentError(fmt::format("ds parameter 'alpha' = {} must be in [0, 1]", params[1]));
      }
      return Make<camera_math::DoubleSphereMath>(type, params, width, height, limits);
    case CameraModelType::kExtendedUnified:
      if (!(params[0] >= 0 && params[0] <= 1)) {
        return InvalidArgumentError(fmt::format("eucm parameter 'alpha' = {} must be in [0, 1]", params[0]));
      }
      if (!(params[1] > 0)) return InvalidArgumentError(fmt::format("eucm parameter 'beta' = {} must be positive", params[1]));
      return Make<camera_math::EucmMath>(type, params, width, height, limits);
    case CameraModelType::kCylindrical:
      return Make<camera_math::CylindricalMath>(type, params, width, height, limits);
  }
  return InternalError("unhandled camera model type");
}

Result<std::unique_ptr<CameraModel>> CameraModel::Scaled(int width, int height) const {
  if (width <= 0 || height <= 0) return InvalidArgumentError(fmt::format("image size {}x{} must be positive", width, height));
  const double sx = static_cast<double>(width) / width_, sy = static_cast<double>(height) / height_;
  const std::vector<std::string> names = ParamNames(type_);
  Eigen::VectorXd p = params_;
  for (size_t i = 0; i < names.size(); ++i) {
    const std::string& n = names[i];
    const auto k = static_cast<Eigen::Index>(i);
    if (n == "fu" || n == "f_phi") p[k] *= sx;
    if (n == "fv" || n == "f_y") p[k] *= sy;
    if (n == "pu" || n == "u0") p[k] = (p[k] + 0.5) * sx - 0.5;
    if (n == "pv" || n == "v0") p[k] = (p[k] + 0.5) * sy - 0.5;
  }
  return Create(type_, p, width, height);
}

bool CameraModel::InImage(const Eigen::Vector2d& uv, double margin) const {
  return uv.x() >= -0.5 + margin && uv.y() >= -0.5 + margin && uv.x() <= width_ - 0.5 - margin &&
         uv.y() <= height_ - 0.5 - margin;
}

std::string CameraModel::Summary() const {
  const std::vector<std::string> names = ParamNames(type_);
  std::string s = fmt::format("{} {}x{}", ToString(type_), width_, height_);
  for (size_t i = 0; i < names.size(); ++i) s += fmt::format(" {}={:.6g}", names[i], params_[static_cast<Eigen::Index>(i)]);
  return s;
}

}  // namespace omni
