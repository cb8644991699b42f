#pragma once
// The observation functions of one link and their Jacobians — the h(θ) of the paper's
// measurement models (§III-A, eq. (8)–(9)) and the g = ∂h/∂θ of its Fisher information
// (eq. (15), with the errata of docs/model.md). Written once; sampling, the log-likelihood,
// the Fisher information, the localizer and the EKF all call these.
//
// For the link (i, j), with Δ = p_i − p_j ∈ R^D (D = 2, 3) and ρ = ‖Δ_xy‖ = √(Δx² + Δy²):
//
//   range      d = ‖Δ‖                          ∂d/∂p_i = Δᵀ / d
//   azimuth    φ = atan2(Δy, Δx) ∈ [−π, π]      ∂φ/∂p_i = (−Δy, Δx [, 0]) / ρ²
//   elevation  ε = atan2(Δz, ρ) ∈ [−π/2, π/2]   ∂ε/∂p_i = (−Δx Δz / (ρ d²), −Δy Δz / (ρ d²), ρ / d²)
//              (D = 3)
//
// Each depends on Δ only, so ∂/∂p_j = −∂/∂p_i. The functions take Δ; the Jacobian with
// respect to p_i is an optional output (a row vector, 1 × D; null: not computed), as in
// manif and Ceres; azimuth_jacobian and elevation_jacobian give the rows alone.
//
// Domain: d > 0 for the range, ρ > 0 for the angles (off the vertical through p_j). Outside
// it the value is still returned — d = 0; φ = atan2(Δy, Δx) at ρ = 0 (0 or ±π, by the signs
// of the zeros); ε = ±π/2 at the pole, 0 at d = 0 — and the Jacobian is zero: the function is
// not differentiable there. Callers that need a margin (a link 1 nm long carries no useful
// bearing) test bearing_defined(Δ, tolerance) or d against their own tolerance. For a finite
// Δ nothing is a NaN: the angles and every Jacobian entry are finite (the elevation's
// Jacobian is zero also where ρ d² underflows to 0 or overflows), and d overflows to +∞ only
// beyond ‖Δ‖ ≈ 10¹⁵⁴ m.
//
// The fixed-size forms are inline and allocation-free (the Fisher information and the
// estimators' residuals evaluate them per link per iteration); bearing_angles() is the
// dynamic-size form for callers holding Vec positions.
#include <Eigen/Core>
#include <cmath>
#include <limits>
#include <numbers>

#include "skein/core/geometry.h"

namespace skein {

/// d = ‖Δ‖; with `jacobian`, ∂d/∂p_i = Δᵀ/d (zero at d = 0). Δ any Eigen column vector or
/// expression: fixed-size (D = 2, 3) in the hot loops; d is rounded as Eigen reduces that type.
template <class Derived>
inline double range(const Eigen::MatrixBase<Derived>& delta,
                    Eigen::Matrix<double, 1, Derived::RowsAtCompileTime>* jacobian = nullptr) {
  static_assert(Derived::ColsAtCompileTime == 1, "range: Δ is a column vector");
  const double d = delta.norm();
  if (jacobian) {
    if (d > 0.0) {
      *jacobian = delta.transpose() / d;
    } else {
      jacobian->setZero(delta.size());
    }
  }
  return d;
}

/// ρ² = Δx² + Δy², the squared horizontal distance (ρ = d in 2-D).
template <int D>
inline double horizontal_squared(const Eigen::Matrix<double, D, 1>& delta) {
  return delta[0] * delta[0] + delta[1] * delta[1];
}

/// Whether Δ lies inside the angles' domain with a margin: ρ > tolerance_m (ρ > 0 for the
/// default 0).
template <int D>
inline bool bearing_defined(const Eigen::Matrix<double, D, 1>& delta, double tolerance_m = 0.0) {
  return horizontal_squared(delta) > tolerance_m * tolerance_m;
}

/// ∂φ/∂p_i = (−Δy, Δx [, 0])/ρ² (zero at ρ = 0), without φ itself (the Fisher information
/// needs only the row, and std::atan2 is a library call the compiler cannot drop).
template <int D>
inline Eigen::Matrix<double, 1, D> azimuth_jacobian(const Eigen::Matrix<double, D, 1>& delta) {
  static_assert(D == 2 || D == 3, "azimuth: D = 2 or 3");
  Eigen::Matrix<double, 1, D> jacobian = Eigen::Matrix<double, 1, D>::Zero();
  const double rho2 = horizontal_squared(delta);
  if (rho2 > 0.0) {
    jacobian[0] = -delta[1] / rho2;
    jacobian[1] = delta[0] / rho2;
  }
  return jacobian;
}

/// φ = atan2(Δy, Δx); with `jacobian`, azimuth_jacobian(Δ).
template <int D>
inline double azimuth(const Eigen::Matrix<double, D, 1>& delta, Eigen::Matrix<double, 1, D>* jacobian = nullptr) {
  if (jacobian) *jacobian = azimuth_jacobian(delta);
  return std::atan2(delta[1], delta[0]);
}

/// ∂ε/∂p_i = (−Δx Δz/(ρ d²), −Δy Δz/(ρ d²), ρ/d²) (3-D; zero at ρ = 0), without ε itself.
inline Eigen::RowVector3d elevation_jacobian(const Eigen::Vector3d& delta) {
  const double rho2 = horizontal_squared(delta);
  const double rho = std::sqrt(rho2);
  const double d2 = rho2 + delta[2] * delta[2];
  const double den = rho * d2;
  if (!(den > 0.0 && den < std::numeric_limits<double>::infinity())) return Eigen::RowVector3d::Zero();
  return Eigen::RowVector3d(-delta[0] * delta[2] / den, -delta[1] * delta[2] / den, rho / d2);
}

/// ε = atan2(Δz, ρ) (3-D); with `jacobian`, elevation_jacobian(Δ).
inline double elevation(const Eigen::Vector3d& delta, Eigen::RowVector3d* jacobian = nullptr) {
  if (jacobian) *jacobian = elevation_jacobian(delta);
  return std::atan2(delta[2], std::sqrt(horizontal_squared(delta)));
}

/// The D − 1 angles of Δ: (φ) in 2-D, (φ, ε) in 3-D; with `jacobian`, their rows of ∂/∂p_i.
template <int D>
inline Eigen::Matrix<double, D - 1, 1> bearing(const Eigen::Matrix<double, D, 1>& delta,
                                               Eigen::Matrix<double, D - 1, D>* jacobian = nullptr) {
  static_assert(D == 2 || D == 3, "bearing: D = 2 or 3");
  Eigen::Matrix<double, D - 1, 1> angles;
  Eigen::Matrix<double, 1, D> row;
  angles[0] = azimuth(delta, jacobian ? &row : nullptr);
  if (jacobian) jacobian->row(0) = row;
  if constexpr (D == 3) {
    Eigen::RowVector3d el;
    angles[1] = elevation(delta, jacobian ? &el : nullptr);
    if (jacobian) jacobian->row(1) = el;
  }
  return angles;
}

/// bearing() of Δ = p_i − p_j for Vec positions (D = 2 or 3 at run time); with `jacobian`,
/// the (D − 1) × D rows of ∂/∂p_i. Precondition: pi.size() == pj.size() ∈ {2, 3}.
Vec bearing_angles(const Vec& pi, const Vec& pj, Eigen::MatrixXd* jacobian = nullptr);

/// A full turn, 2π [rad]: the period of an angle reading.
inline constexpr double kTwoPi = 2.0 * std::numbers::pi;

/// Wraps an angle to (−π, π] (the residual of a measured angle against a predicted one).
double wrap_angle(double a);

}  // namespace skein
