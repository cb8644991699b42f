#pragma once
// The ranging laws of docs/model.md ("Measurement models"; the paper's eq. (8), (10)), each
// written once: how a range is drawn, its density, its Fisher information, and the residual
// forms the estimators minimize. Sampling (measurement.h), the log-likelihood, the Fisher
// information and the bounds (bounds/crlb.h), the localizer, the EKF and the smoother all
// take a law's numbers from here; a new law is one more struct below (and its case in
// visit()), with its tests.
//
// For a link at distance d with the law's σ0 (eq. (11)) and a standard normal n:
//   gaussian   z = d + σ0 d n                 ln f = −ln(√(2π) σ0 d) − (z − d)² / (2 σ0² d²)
//              F(d) = (1/σ0² + 2) / d²         (1/σ0²: the mean; 2/d²: the variance's slope)
//   lognormal  z = d exp(σ0 n)               ln f = −ln(√(2π) σ0 z) − (ln z − ln d)² / (2 σ0²)
//              F(d) = 1 / (σ0 d)²
// The bound's A = (1 + 2ξσ0²) / (σ0 d)² (docs/model.md, "The anchor-free bound") is F of the
// gaussian law for ξ = 1 and of the lognormal law for ξ = 0; ξ is the user's model of the
// variance, not the law's, so both laws take it as given.
//
// The residual forms, each as a whitened residual r(d) with ∂r/∂d (the link's row of the
// Gauss–Newton Jacobian is ∂r/∂d · ∂d/∂p_i, observation.h) and its cost (−ln f up to a
// constant):
//   scoring      the exact likelihood by Fisher scoring: r = ∂(−ln f)/∂d / √F(d),
//                ∂r/∂d = √F(d) — the Gauss–Newton step is the scoring step, and ½ r² is not
//                the cost: −ln f is (the windows' step control reads it);
//   reference    gaussian: σ taken at a reference distance d_ref (an EKF's R(θ⁻)),
//                r = (z − d) / (σ0 d_ref); lognormal: its scoring form;
//   least squares  −ln f = ½ Σ_k r_k² + const exactly (the localizer's Levenberg–Marquardt):
//                gaussian r_0 = (z − d)/(σ0 d) and the log-determinant term
//                r_1 = √(2 ln(d/z) + c), c = 2 ln 10, real for d > z/10 and continued
//                linearly in ln d below r_1² = a0 (no statistical weight there); lognormal
//                r_0 = (ln z − ln d)/σ0. A robust loss (the localizer's Huber) acts on r_0.
#include <array>
#include <cmath>
#include <numbers>

namespace skein {

/// The law of the range error (`sensing.ranging.noise`).
enum class RangingNoise { gaussian, lognormal };
/// Every law, in the order the scenario reader lists them.
inline constexpr std::array<RangingNoise, 2> kRangingNoises{RangingNoise::gaussian, RangingNoise::lognormal};
const char* to_string(RangingNoise n);

namespace range_law {

/// One residual of a range at distance d: r, ∂r/∂d and its cost (−ln f up to a constant):
/// ½ r² where `half_square` (the caller squares r into its own sum), else `cost`.
struct Residual {
  double r = 0.0, dr_dd = 0.0, cost = 0.0;
  bool half_square = true;
};

/// The least-squares form's constants (see the header).
inline constexpr double kLogOffset = 2.0 * std::numbers::ln10;  ///< c of r_1² = 2 ln(d/z) + c
inline constexpr double kLogFloor = 0.25;                        ///< a0: r_1 continues linearly below

/// z = d + v, v ~ N(0, (σ0 d)²), paper eq. (8), (10).
struct Gaussian {
  static constexpr int kLeastSquares = 2;  ///< residuals of the least-squares form
  static constexpr int kExactXi = 1;       ///< the ξ for which information() is its F
  /// Whether z is a range it draws: it has density on the whole line.
  static bool is_reading(double z) { return std::isfinite(z); }
  static double draw(double d, double s0, double n) { return d + s0 * d * n; }
  /// ln f(z | d), and ∂ln f/∂d.
  static double log_density(double z, double d, double s0, double& dlnf_dd) {
    const double r = z - d;
    const double s2 = s0 * s0 * d * d;
    dlnf_dd = -1.0 / d + r / s2 + r * r / (s2 * d);
    return -0.5 * std::log(2.0 * std::numbers::pi) - std::log(s0 * d) - r * r / (2.0 * s2);
  }
  static Residual scoring(double z, double d, double s0) {
    Residual out;
    const double root = std::sqrt((1.0 / (s0 * s0) + 2.0) / (d * d));  // √F
    out.r = (-(z - d) * z / (s0 * s0 * d * d * d) + 1.0 / d) / root;    // ∂(−ln f)/∂d / √F
    out.dr_dd = root;
    out.cost = (z - d) * (z - d) / (2.0 * s0 * s0 * d * d) + std::log(d);
    out.half_square = false;
    return out;
  }
  static Residual reference(double z, double d, double s0, double d_ref) {
    Residual out;
    out.r = (z - d) / (s0 * d_ref);
    out.dr_dd = -1.0 / (s0 * d_ref);
    return out;
  }
  /// The least-squares residuals into r[0], r[1] and ∂r/∂d into dr[0], dr[1]; `robust`
  /// (r, k) → r̃ with k = dr̃/dr acts on r[0].
  template <class Robust>
  static void least_squares(double z, double log_z, double d, double s0, const Robust& robust, double* r,
                            double* dr) {
    double k = 1.0;
    r[0] = robust((z - d) / (s0 * d), k);
    dr[0] = -k * z / (s0 * d * d);
    const double a = 2.0 * (std::log(d) - log_z) + kLogOffset;
    if (a >= kLogFloor) {
      r[1] = std::sqrt(a);
      dr[1] = 1.0 / (d * r[1]);
    } else {
      const double root = std::sqrt(kLogFloor);
      r[1] = root + (a - kLogFloor) / (2.0 * root);
      dr[1] = 1.0 / (d * root);
    }
  }
};

/// z = d exp(σ0 n): ln z ~ N(ln d, σ0²) (physical RSS).
struct Lognormal {
  static constexpr int kLeastSquares = 1;
  static constexpr int kExactXi = 0;
  /// Whether z is a range it draws: z > 0 (ln z).
  static bool is_reading(double z) { return std::isfinite(z) && z > 0.0; }
  static double draw(double d, double s0, double n) { return d * std::exp(s0 * n); }
  static double log_density(double z, double d, double s0, double& dlnf_dd) {
    const double r = std::log(z) - std::log(d);
    dlnf_dd = r / (s0 * s0 * d);
    return -0.5 * std::log(2.0 * std::numbers::pi) - std::log(s0 * z) - r * r / (2.0 * s0 * s0);
  }
  static Residual scoring(double z, double d, double s0) {
    Residual out;
    out.r = (std::log(z) - std::log(d)) / s0;
    out.dr_dd = -1.0 / (s0 * d);
    return out;
  }
  static Residual reference(double z, double d, double s0, double) { return scoring(z, d, s0); }
  template <class Robust>
  static void least_squares(double, double log_z, double d, double s0, const Robust& robust, double* r, double* dr) {
    double k = 1.0;
    r[0] = robust((log_z - std::log(d)) / s0, k);
    dr[0] = -k / (s0 * d);
  }
};

/// The bound's A = (1 + 2ξσ0²) / (σ0² d²) of a link at squared distance d2 (see the header).
inline double information(double d2, double s0, int xi) { return (1.0 + 2.0 * xi * s0 * s0) / (s0 * s0 * d2); }

/// f(law) for the law of `noise` (Gaussian{} or Lognormal{}).
template <class F>
decltype(auto) visit(RangingNoise noise, F&& f) {
  switch (noise) {
    case RangingNoise::lognormal:
      return f(Lognormal{});
    case RangingNoise::gaussian:
      break;
  }
  return f(Gaussian{});
}

}  // namespace range_law
}  // namespace skein
