#pragma once
// The closed-form maths of every camera model, templated on the scalar so that Ceres autodiff
// (ceres::Jet) and the double-precision CameraModel share one implementation. Most users want the
// CameraModel interface of camera.h instead.
//
// Conventions (all models):
// - p is a point in the camera frame (metres; +z forward, +x right, +y down). uv is in pixels with
//   pixel centres at integer coordinates (Kalibr and OpenCV convention).
// - Project returns false outside the model's valid domain and then leaves the outputs undefined.
// - J_p is 2x3, d(uv)/d(p). J_k is 2xN, d(uv)/d(params), columns in the order of the parameters.
// - Parameters are in Kalibr's order for each model (listed below), so a Kalibr `intrinsics` list
//   followed by `distortion_coeffs` is the parameter vector.

#include <Eigen/Core>

#include <cmath>
#include <limits>

namespace omni {
namespace camera_math {

template <typename T> using Vec2 = Eigen::Matrix<T, 2, 1>;
template <typename T> using Vec3 = Eigen::Matrix<T, 3, 1>;
template <typename T, int N> using Mat2N = Eigen::Matrix<T, 2, N>;

// Slope below which a radial distortion polynomial is considered to have folded over: the
// valid domain of radtan and equidistant ends where d(r_distorted)/d(r) drops to this value. Real
// calibrations are fitted inside that radius; beyond it the polynomial extrapolates and the map
// stops being invertible (at slope 0). 0.2 keeps unprojection well conditioned to the very edge.
inline constexpr double kMinRadialSlope = 0.2;

// Domain limits that depend on the distortion polynomial, precomputed in double by the model
// (ComputeLimits). Autodiff users can pass the default (unlimited).
struct DomainLimits {
  double max_r2 = std::numeric_limits<double>::infinity();       // Undistorted |m|^2 (radtan).
  double max_theta = std::numeric_limits<double>::infinity();    // Incidence angle (equidistant).
};

// Kalibr's radial-tangential distortion (= OpenCV's k1, k2, p1, p2) on the normalized plane.
// d = [k1, k2, p1, p2]. J_m is 2x2 d(md)/d(m), J_d is 2x4 d(md)/d(d).
template <typename T>
inline void DistortRadtan(const T* d, const Vec2<T>& m, Vec2<T>* md, Eigen::Matrix<T, 2, 2>* J_m,
                          Mat2N<T, 4>* J_d) {
  const T& k1 = d[0];
  const T& k2 = d[1];
  const T& p1 = d[2];
  const T& p2 = d[3];
  const T mx = m.x(), my = m.y();
  const T mx2 = mx * mx, my2 = my * my, mxy = mx * my, r2 = mx2 + my2;
  const T radial = k1 * r2 + k2 * r2 * r2;
  (*md) << mx + mx * radial + T(2) * p1 * mxy + p2 * (r2 + T(2) * mx2),
      my + my * radial + T(2) * p2 * mxy + p1 * (r2 + T(2) * my2);
  if (J_m) {
    const T dr = T(2) * (k1 + T(2) * k2 * r2);  // d(radial)/d(mx) = mx * dr.
    const T off = mxy * dr + T(2) * p1 * mx + T(2) * p2 * my;
    (*J_m) << T(1) + radial + mx2 * dr + T(2) * p1 * my + T(6) * p2 * mx, off, off,
        T(1) + radial + my2 * dr + T(2) * p2 * mx + T(6) * p1 * my;
  }
  if (J_d) {
    (*J_d) << mx * r2, mx * r2 * r2, T(2) * mxy, r2 + T(2) * mx2, my * r2, my * r2 * r2,
        r2 + T(2) * my2, T(2) * mxy;
  }
}

// Applies the focal lengths and principal point: uv = (f0 * m0 + c0, f1 * m1 + c1).
template <typename T>
inline Vec2<T> ApplyFocal(const T* f, const Vec2<T>& m) {
  return Vec2<T>(f[0] * m.x() + f[2], f[1] * m.y() + f[3]);
}

// d(uv)/d(f0, f1, c0, c1) for uv = ApplyFocal(f, m), written into 4 columns of J starting at col.
template <typename T, int N>
inline void FocalJacobian(const Vec2<T>& m, int col, Mat2N<T, N>* J) {
  J->template block<2, 4>(0, col) << m.x(), T(0), T(1), T(0), T(0), m.y(), T(0), T(1);
}

// The normalized-plane point of an omnidirectional-style model: m = (x, y) / den, with
// d(m)/d(p) = ([I2 | 0] - m * d(den)/d(p)^T) / den.
template <typename T>
inline Eigen::Matrix<T, 2, 3> RatioJacobian(const Vec2<T>& m, const T& den, const Vec3<T>& dden_dp) {
  Eigen::Matrix<T, 2, 3> J;
  J << T(1) - m.x() * dden_dp.x(), -m.x() * dden_dp.y(), -m.x() * dden_dp.z(),
      -m.y() * dden_dp.x(), T(1) - m.y() * dden_dp.y(), -m.y() * dden_dp.z();
  return J / den;
}

// ---------------------------------------------------------------------------------------------
// Pinhole + radtan. params = [fu, fv, pu, pv, k1, k2, p1, p2].
// Valid: z > 1e-6 |p| (in front, up to 89.99994 deg off axis) and |m|^2 <= limits.max_r2.
struct PinholeRadtanMath {
  static constexpr int kNumParams = 8;
  template <typename T>
  static bool Project(const T* k, const DomainLimits& lim, const Vec3<T>& p, Vec2<T>* uv,
                      Eigen::Matrix<T, 2, 3>* J_p, Mat2N<T, kNumParams>* J_k) {
    using std::sqrt;
    const T norm = sqrt(p.squaredNorm());
    if (!(p.z() > T(1e-6) * norm)) return false;
    const T iz = T(1) / p.z();
    const Vec2<T> m(p.x() * iz, p.y() * iz);
    if (!(m.squaredNorm() <= T(lim.max_r2))) return false;
    Vec2<T> md;
    Eigen::Matrix<T, 2, 2> Jd;
    Mat2N<T, 4> Jdk;
    DistortRadtan(k + 4, m, &md, (J_p || J_k) ? &Jd : nullptr, J_k ? &Jdk : nullptr);
    *uv = ApplyFocal(k, md);
    const Eigen::DiagonalMatrix<T, 2> F(k[0], k[1]);
    if (J_p) {
      Eigen::Matrix<T, 2, 3> dm_dp;
      dm_dp << iz, T(0), -m.x() * iz, T(0), iz, -m.y() * iz;
      *J_p = F * Jd * dm_dp;
    }
    if (J_k) {
      FocalJacobian(md, 0, J_k);
      J_k->template block<2, 4>(0, 4) = F * Jdk;
    }
    return true;
  }
};

// ---------------------------------------------------------------------------------------------
// MEI unified model with radtan (Kalibr `omni` + `radtan`, cv::omnidir).
// params = [xi, fu, fv, pu, pv, k1, k2, p1, p2].
// Valid: z > -w |p| with w = 1/xi for xi > 1 else xi (the projection stays injective), and the
// undistorted |m|^2 <= limits.max_r2.
struct MeiRadtanMath {
  static constexpr int kNumParams = 9;
  template <typename T>
  static bool Project(const T* k, const DomainLimits& lim, const Vec3<T>& p, Vec2<T>* uv,
                      Eigen::Matrix<T, 2, 3>* J_p, Mat2N<T, kNumParams>* J_k) {
    using std::sqrt;
    const T& xi = k[0];
    const T r = sqrt(p.squaredNorm());
    const T w = xi > T(1) ? T(1) / xi : xi;
    if (!(r > T(0)) || !(p.z() > -w * r)) return false;
    const T den = p.z() + xi * r;
    if (!(den > T(1e-12) * r)) return false;
    const Vec2<T> m(p.x() / den, p.y() / den);
    if (!(m.squaredNorm() <= T(lim.max_r2))) return false;
    Vec2<T> md;
    Eigen::Matrix<T, 2, 2> Jd;
    Mat2N<T, 4> Jdk;
    DistortRadtan(k + 5, m, &md, (J_p || J_k) ? &Jd : nullptr, J_k ? &Jdk : nullptr);
    *uv = ApplyFocal(k + 1, md);
    const Eigen::DiagonalMatrix<T, 2> F(k[1], k[2]);
    if (J_p) {
      const Vec3<T> dden_dp(xi * p.x() / r, xi * p.y() / r, T(1) + xi * p.z() / r);
      *J_p = F * Jd * RatioJacobian(m, den, dden_dp);
    }
    if (J_k) {
      const Vec2<T> dm_dxi = -m * (r / den);
      J_k->col(0) = F * (Jd * dm_dxi);
      FocalJacobian(md, 1, J_k);
      J_k->template block<2, 4>(0, 5) = F * Jdk;
    }
    return true;
  }
};

// ---------------------------------------------------------------------------------------------
// Pinhole + equidistant (Kannala-Brandt, as Kalibr `pinhole` + `equidistant` and cv::fisheye
// define it): theta = atan2(|(x, y)|, z), theta_d = theta (1 + k1 theta^2 + ... + k4 theta^8),
// m = theta_d (x, y) / |(x, y)|. params = [fu, fv, pu, pv, k1, k2, k3, k4].
// Valid: theta <= limits.max_theta (< pi); points behind the camera are valid where the
// calibration's polynomial still increases.
struct EquidistantMath {
  static constexpr int kNumParams = 8;
  template <typename T>
  static T ThetaD(const T* d, const T& theta, T* slope) {
    const T t2 = theta * theta;
    const T poly = T(1) + t2 * (d[0] + t2 * (d[1] + t2 * (d[2] + t2 * d[3])));
    if (slope) {
      *slope = T(1) + t2 * (T(3) * d[0] + t2 * (T(5) * d[1] + t2 * (T(7) * d[2] + t2 * T(9) * d[3])));
    }
    return theta * poly;
  }

  template <typename T>
  static bool Project(const T* k, const DomainLimits& lim, const Vec3<T>& p, Vec2<T>* uv,
                      Eigen::Matrix<T, 2, 3>* J_p, Mat2N<T, kNumParams>* J_k) {
    using std::atan2;
    using std::sqrt;
    const T r2 = p.x() * p.x() + p.y() * p.y();
    const T rho2 = r2 + p.z() * p.z();
    if (!(rho2 > T(0))) return false;
    const T r = sqrt(r2);
    const T theta = atan2(r, p.z());
    if (!(theta <= T(lim.max_theta))) return false;
    const Eigen::DiagonalMatrix<T, 2> F(k[0], k[1]);
    if (r < T(1e-7) * sqrt(rho2)) {
      // On the optical axis (z > 0 here since theta < pi): theta_d / r -> 1 / z.
      const T iz = T(1) / p.z();
      const Vec2<T> m(p.x() * iz, p.y() * iz);
      *uv = ApplyFocal(k, m);
      if (J_p) *J_p << k[0] * iz, T(0), -k[0] * m.x() * iz, T(0), k[1] * iz, -k[1] * m.y() * iz;
      if (J_k) {
        FocalJacobian(m, 0, J_k);
        J_k->template block<2, 4>(0, 4).setZero();
      }
      return true;
    }
    T slope;
    const T theta_d = ThetaD(k + 4, theta, &slope);
    const T s = theta_d / r;
    const Vec2<T> m(s * p.x(), s * p.y());
    *uv = ApplyFocal(k, m);
    if (J_p) {
      const Vec3<T> dtheta_dp(p.z() * p.x() / (r * rho2), p.z() * p.y() / (r * rho2), -r / rho2);
      const Vec3<T> dr_dp(p.x() / r, p.y() / r, T(0));
      const Vec3<T> ds_dp = dtheta_dp * (slope / r) - dr_dp * (theta_d / (r * r));
      Eigen::Matrix<T, 2, 3> dm_dp;
      dm_dp << s + p.x() * ds_dp.x(), p.x() * ds_dp.y(), p.x() * ds_dp.z(), p.y() * ds_dp.x(),
          s + p.y() * ds_dp.y(), p.y() * ds_dp.z();
      *J_p = F * dm_dp;
    }
    if (J_k) {
      FocalJacobian(m, 0, J_k);
      const Vec2<T> dir(p.x() / r, p.y() / r);
      T pw = theta * theta * theta;
      for (int i = 0; i < 4; ++i) {
        J_k->col(4 + i) = F * (dir * pw);
        pw *= theta * theta;
      }
    }
    return true;
  }
};

// The shared tail of the ds and eucm models: uv = (fu, fv, pu, pv) applied to m = (x, y) / den,
// where the two shape parameters (params[0], params[1]) enter only through den. The derivatives
// of den are computed lazily, only for the Jacobians asked for.
template <typename T, typename DdenDp, typename DdenDshape>
inline void FinishShapeModel(const T* k, const Vec2<T>& m, const T& den, DdenDp dden_dp, DdenDshape dden_dshape,
                             Vec2<T>* uv, Eigen::Matrix<T, 2, 3>* J_p, Mat2N<T, 6>* J_k) {
  *uv = ApplyFocal(k + 2, m);
  const Eigen::DiagonalMatrix<T, 2> F(k[2], k[3]);
  if (J_p) *J_p = F * RatioJacobian(m, den, dden_dp());
  if (J_k) {
    const Vec2<T> d = dden_dshape();
    J_k->col(0) = F * (-m * (d.x() / den));
    J_k->col(1) = F * (-m * (d.y() / den));
    FocalJacobian(m, 2, J_k);
  }
}

// ---------------------------------------------------------------------------------------------
// Double sphere (Usenko et al. 2018; Kalibr `ds`). params = [xi, alpha, fu, fv, pu, pv].
// Valid: z > -w2 |p| (the paper's condition), alpha in [0, 1].
struct DoubleSphereMath {
  static constexpr int kNumParams = 6;
  template <typename T>
  static bool Project(const T* k, const DomainLimits&, const Vec3<T>& p, Vec2<T>* uv,
                      Eigen::Matrix<T, 2, 3>* J_p, Mat2N<T, kNumParams>* J_k) {
    using std::sqrt;
    const T& xi = k[0];
    const T& alpha = k[1];
    const T d1 = sqrt(p.squaredNorm());
    if (!(d1 > T(0))) return false;
    const T w1 = alpha > T(0.5) ? (T(1) - alpha) / alpha : alpha / (T(1) - alpha);
    const T w2 = (w1 + xi) / sqrt(T(2) * w1 * xi + xi * xi + T(1));
    if (!(p.z() > -w2 * d1)) return false;
    const T zeta = xi * d1 + p.z();
    const T d2 = sqrt(p.x() * p.x() + p.y() * p.y() + zeta * zeta);
    const T den = alpha * d2 + (T(1) - alpha) * zeta;
    if (!(den > T(1e-12) * d1)) return false;
    const Vec2<T> m(p.x() / den, p.y() / den);
    FinishShapeModel(
        k, m, den,
        [&] {
          const Vec3<T> dzeta_dp = p * (xi / d1) + Vec3<T>(T(0), T(0), T(1));
          const Vec3<T> dd2_dp = (Vec3<T>(p.x(), p.y(), T(0)) + dzeta_dp * zeta) / d2;
          return Vec3<T>(dd2_dp * alpha + dzeta_dp * (T(1) - alpha));
        },
        [&] { return Vec2<T>(alpha * zeta * d1 / d2 + (T(1) - alpha) * d1, d2 - zeta); }, uv, J_p, J_k);
    return true;
  }
};

// ---------------------------------------------------------------------------------------------
// Extended unified camera model (Khomutenko et al. 2016; Kalibr `eucm`).
// params = [alpha, beta, fu, fv, pu, pv]. Valid: den > 0 and, for alpha > 0.5,
// z / den >= (alpha - 1) / (2 alpha - 1) (the boundary of the unprojection's domain).
struct EucmMath {
  static constexpr int kNumParams = 6;
  template <typename T>
  static bool Project(const T* k, const DomainLimits&, const Vec3<T>& p, Vec2<T>* uv,
                      Eigen::Matrix<T, 2, 3>* J_p, Mat2N<T, kNumParams>* J_k) {
    using std::sqrt;
    const T& alpha = k[0];
    const T& beta = k[1];
    const T r2 = p.x() * p.x() + p.y() * p.y();
    const T rho = sqrt(beta * r2 + p.z() * p.z());
    const T den = alpha * rho + (T(1) - alpha) * p.z();
    if (!(den > T(1e-12) * sqrt(p.squaredNorm()))) return false;
    if (alpha > T(0.5) && !(p.z() / den >= (alpha - T(1)) / (T(2) * alpha - T(1)))) return false;
    const Vec2<T> m(p.x() / den, p.y() / den);
    FinishShapeModel(
        k, m, den,
        [&] {
          const Vec3<T> drho_dp(beta * p.x() / rho, beta * p.y() / rho, p.z() / rho);
          return Vec3<T>(drho_dp * alpha + Vec3<T>(T(0), T(0), T(1) - alpha));
        },
        [&] { return Vec2<T>(rho - p.z(), alpha * r2 / (T(2) * rho)); }, uv, J_p, J_k);
    return true;
  }
};

// ---------------------------------------------------------------------------------------------
// Cylindrical virtual camera of the seed design: u = f_phi atan2(x, z) + u0,
// v = f_y y / sqrt(x^2 + z^2) + v0. params = [f_phi, f_y, u0, v0].
// Valid: every direction but within 1e-6 rad of the cylinder's axis (the +-y poles).
struct CylindricalMath {
  static constexpr int kNumParams = 4;
  template <typename T>
  static bool Project(const T* k, const DomainLimits&, const Vec3<T>& p, Vec2<T>* uv,
                      Eigen::Matrix<T, 2, 3>* J_p, Mat2N<T, kNumParams>* J_k) {
    using std::atan2;
    using std::sqrt;
    const T rho2 = p.x() * p.x() + p.z() * p.z();
    const T rho = sqrt(rho2);
    if (!(rho > T(1e-6) * sqrt(p.squaredNorm()))) return false;
    const Vec2<T> m(atan2(p.x(), p.z()), p.y() / rho);
    *uv = ApplyFocal(k, m);
    if (J_p) {
      *J_p << k[0] * p.z() / rho2, T(0), -k[0] * p.x() / rho2, -k[1] * m.y() * p.x() / rho2,
          k[1] / rho, -k[1] * m.y() * p.z() / rho2;
    }
    if (J_k) FocalJacobian(m, 0, J_k);
    return true;
  }
};

}  // namespace camera_math
}  // namespace omni
