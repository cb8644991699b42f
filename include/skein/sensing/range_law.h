#pragma once
// The ranging laws of docs/model.md ("Measurement models"; the paper's eq. (8), (10)), each
// written once: how a range is drawn, its density, its Fisher information, and the residual
// forms the estimators minimize. Sampling (measurement.h), the log-likelihood, the Fisher
// information and the bounds (bounds/crlb.h), the localizer, the EKF and the smoother all
// take a law's numbers from here; a new law is one more struct below (and its case in
// visit()), with its tests.
//
// Each link's spread is σ(d) = σ_m + σ_r d (Spread): the paper's RSS law has σ_m = 0 and
// σ_r = σ0 of eq. (11); time-of-flight ranging (UWB two-way ranging, `law: additive`) has a
// spread in metres, σ_m > 0 and σ_r ≥ 0. For a link at distance d and a standard normal n:
//   gaussian   z = d + σ(d) n                 ln f = −ln(√(2π) σ(d)) − (z − d)² / (2 σ(d)²)
//              F(d) = (1 + 2 σ_r²) / σ(d)²     (1: the mean; 2 σ_r²: the variance's slope)
//   lognormal  z = d exp(σ_r n)              ln f = −ln(√(2π) σ_r z) − (ln z − ln d)² / (2 σ_r²)
//              F(d) = 1 / (σ_r d)²            (σ_m = 0)
//   student_t  z = d + σ(d) t, t ~ t_ν        ln f = c_ν − ln σ(d) − (ν+1)/2 · ln(1 + r²/ν),
//              (heavy tails: NLOS, multipath)  r = (z − d)/σ(d)
//              F(d) = ((ν+1) + 2ν σ_r²) / ((ν+3) σ(d)²)   (→ the gaussian's as ν → ∞)
//   excess     z = d + σ n + e, e = 0 with probability 1 − p, else e ~ Exp(mean μ): a
//              (NLOS, multipath)  positive excess with its probability; σ flat (σ_r = 0)
//              ln f = −ln σ + ln q(u),  u = (z − d)/σ,  κ = σ/μ,
//              q(u) = (1 − p) φ(u) + p κ e^{κ²/2 − κu} Φ(u − κ)  (the ex-Gaussian's share)
//              F(d) = I(p, κ) / σ²,  I = ∫ ψ² q du, ψ = q'/q  (by quadrature on a grid in κ,
//              interpolated); ψ → −κ for a large excess: an outlier's pull is bounded
// The bound's A = (1 + 2ξσ_r²) / σ(d)² (docs/model.md, "The anchor-free bound"; with the RSS
// spread (1 + 2ξσ0²) / (σ0 d)²) is F of the gaussian law for ξ = 1 and of the lognormal law
// for ξ = 0; ξ is the user's model of the variance, not the law's, so both laws take it as
// given. The Student-t law's is ((ν+1) + 2ξν σ_r²) / ((ν+3) σ(d)²).
//
// The residual forms, each as a whitened residual r(d) with ∂r/∂d (the link's row of the
// Gauss–Newton Jacobian is ∂r/∂d · ∂d/∂p_i, observation.h) and its cost (−ln f up to a
// constant):
//   scoring      the exact likelihood by Fisher scoring: r = ∂(−ln f)/∂d / √F(d),
//                ∂r/∂d = √F(d) — the Gauss–Newton step is the scoring step, and ½ r² is not
//                the cost: −ln f is (the windows' step control reads it);
//   reference    gaussian: σ taken at a reference distance d_ref (an EKF's R(θ⁻)),
//                r = (z − d) / σ(d_ref); lognormal: its scoring form; Student-t: its
//                scoring form with σ taken at d_ref;
//   least squares  −ln f = ½ Σ_k r_k² + const exactly (the localizer's Levenberg–Marquardt):
//                gaussian r_0 = (z − d)/σ(d) and the log-determinant term
//                r_1 = √(2 ln(σ(d)/σ(z⁺)) + c), c = 2 ln 10, z⁺ = max(z, 10⁻³ m), real for
//                σ(d) > σ(z⁺)/10 and continued linearly in ln σ below r_1² = a0 (no
//                statistical weight there; constant where σ_r = 0); lognormal
//                r_0 = (ln z − ln d)/σ_r; Student-t r_0 = sign(r) √((ν+1) ln(1 + r²/ν)) and the
//                gaussian's r_1. A robust loss (the localizer's Huber) acts on r_0.
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <random>
#include <numbers>

namespace skein {

/// The law of the range error (`sensing.ranging.noise`).
enum class RangingNoise { gaussian, lognormal, student_t, excess };
/// Every law, in the order the scenario reader lists them.
inline constexpr std::array<RangingNoise, 4> kRangingNoises{RangingNoise::gaussian, RangingNoise::lognormal,
                                                            RangingNoise::student_t, RangingNoise::excess};
const char* to_string(RangingNoise n);

namespace range_law {

/// One link's spread σ(d) = sigma_m + relative · d (see the header).
struct Spread {
  double sigma_m = 0.0;   ///< σ_m [m]: the part that does not grow with the distance
  double relative = 0.0;  ///< σ_r [-]: the part proportional to d (RSS's σ0; the lognormal law's σ of ln z)
  double dof = std::numeric_limits<double>::infinity();  ///< ν of the Student-t law (the others ignore it)
  double excess_probability = 0.0;  ///< p of the excess law (the others ignore it)
  double excess_mean_m = 0.0;       ///< μ [m] of the excess law's positive excess
  double at(double d) const { return sigma_m + relative * d; }
  /// The same law's spread with σ(d) = sigma [m] flat (a reading's own σ, a σ frozen at d_ref).
  Spread flat(double sigma) const {
    Spread out = *this;
    out.sigma_m = sigma;
    out.relative = 0.0;
    return out;
  }
};

/// Whether `s` is a spread of `noise`'s law: σ_m and σ_r finite and ≥ 0, not both 0; σ_m = 0
/// under the lognormal law.
inline bool valid(const Spread& s, RangingNoise noise) {
  const bool finite = std::isfinite(s.sigma_m) && std::isfinite(s.relative);
  const bool lognormal_ok = noise != RangingNoise::lognormal || (s.sigma_m == 0.0 && s.relative > 0.0);
  const bool dof_ok = noise != RangingNoise::student_t || (s.dof > 0.0 && std::isfinite(s.dof));
  const bool excess_ok = noise != RangingNoise::excess ||
                         (s.relative == 0.0 && s.excess_probability > 0.0 && s.excess_probability < 1.0 &&
                          s.excess_mean_m > 0.0 && std::isfinite(s.excess_mean_m));
  return finite && s.sigma_m >= 0.0 && s.relative >= 0.0 && s.sigma_m + s.relative > 0.0 && lognormal_ok && dof_ok &&
         excess_ok;
}

/// One residual of a range at distance d: r, ∂r/∂d and its cost (−ln f up to a constant):
/// ½ r² where `half_square` (the caller squares r into its own sum), else `cost`.
struct Residual {
  double r = 0.0, dr_dd = 0.0, cost = 0.0;
  bool half_square = true;
};

/// The scoring form of a law's slope ∂ln f/∂d and Fisher information F at d (see the header):
/// r = −slope/√F, ∂r/∂d = √F, the cost −ln f.
inline Residual scoring_form(double slope, double fisher, double minus_log_f) {
  Residual out;
  const double root = std::sqrt(fisher);
  out.r = -slope / root;
  out.dr_dd = root;
  out.cost = minus_log_f;
  out.half_square = false;
  return out;
}

/// The least-squares form's constants (see the header).
inline constexpr double kLogOffset = 2.0 * std::numbers::ln10;  ///< c of r_1² = 2 ln(σ(d)/σ(z⁺)) + c
inline constexpr double kLogFloor = 0.25;                        ///< a0: r_1 continues linearly below
inline constexpr double kLeastReading = 1e-3;                    ///< z⁺'s floor [m]

/// z = d + v, v ~ N(0, σ(d)²), paper eq. (8), (10).
struct Gaussian {
  static constexpr int kLeastSquares = 2;  ///< residuals of the least-squares form
  static constexpr int kExactXi = 1;       ///< the ξ for which information() is its F
  /// Whether z is a range it draws: it has density on the whole line.
  static bool is_reading(double z) { return std::isfinite(z); }
  /// z from the standard normal n (`rng` for laws that need more than n).
  template <class Rng>
  static double draw(double d, const Spread& s, double n, Rng&) {
    return d + s.at(d) * n;
  }
  /// ln f(z | d), and ∂ln f/∂d.
  static double log_density(double z, double d, const Spread& s, double& dlnf_dd) {
    const double r = z - d;
    const double sd = s.at(d);
    const double s2 = sd * sd;
    dlnf_dd = -s.relative / sd + r / s2 + r * r * s.relative / (s2 * sd);
    return -0.5 * std::log(2.0 * std::numbers::pi) - std::log(sd) - r * r / (2.0 * s2);
  }
  static Residual scoring(double z, double d, const Spread& s) {
    Residual out;
    const double sd = s.at(d);
    const double r = z - d;
    const double root = std::sqrt(1.0 + 2.0 * s.relative * s.relative) / sd;  // √F
    out.r = (s.relative / sd - r / (sd * sd) - r * r * s.relative / (sd * sd * sd)) / root;  // ∂(−ln f)/∂d / √F
    out.dr_dd = root;
    out.cost = r * r / (2.0 * sd * sd) + std::log(sd);
    out.half_square = false;
    return out;
  }
  static Residual reference(double z, double d, const Spread& s, double d_ref) {
    Residual out;
    out.r = (z - d) / s.at(d_ref);
    out.dr_dd = -1.0 / s.at(d_ref);
    return out;
  }
  /// ln σ(z⁺), the least-squares form's constant for the reading z (see the header).
  static double log_scale(double z, const Spread& s) { return std::log(s.at(std::max(z, kLeastReading))); }
  /// The least-squares residuals into r[0], r[1] and ∂r/∂d into dr[0], dr[1]; `robust`
  /// (r, k) → r̃ with k = dr̃/dr acts on r[0]. `log_scale`: log_scale(z, s).
  template <class Robust>
  static void least_squares(double z, double log_scale, double d, const Spread& s, const Robust& robust, double* r,
                            double* dr) {
    double k = 1.0;
    const double sd = s.at(d);
    r[0] = robust((z - d) / sd, k);
    dr[0] = -k * (s.sigma_m + s.relative * z) / (sd * sd);
    log_determinant(log_scale, sd, s, r[1], dr[1]);
  }
  /// The least-squares form's log-determinant residual r_1 at σ(d) = sd (see the header), and ∂r_1/∂d.
  static void log_determinant(double log_scale, double sd, const Spread& s, double& r1, double& dr1) {
    const double a = 2.0 * (std::log(sd) - log_scale) + kLogOffset;
    if (a >= kLogFloor) {
      r1 = std::sqrt(a);
      dr1 = s.relative / (sd * r1);
    } else {
      const double root = std::sqrt(kLogFloor);
      r1 = root + (a - kLogFloor) / (2.0 * root);
      dr1 = s.relative / (sd * root);
    }
  }
};

/// z = d exp(σ_r n): ln z ~ N(ln d, σ_r²) (physical RSS). Its spread has σ_m = 0.
struct Lognormal {
  static constexpr int kLeastSquares = 1;
  static constexpr int kExactXi = 0;
  /// Whether z is a range it draws: z > 0 (ln z).
  static bool is_reading(double z) { return std::isfinite(z) && z > 0.0; }
  template <class Rng>
  static double draw(double d, const Spread& s, double n, Rng&) {
    return d * std::exp(s.relative * n);
  }
  static double log_density(double z, double d, const Spread& s, double& dlnf_dd) {
    const double s0 = s.relative;
    const double r = std::log(z) - std::log(d);
    dlnf_dd = r / (s0 * s0 * d);
    return -0.5 * std::log(2.0 * std::numbers::pi) - std::log(s0 * z) - r * r / (2.0 * s0 * s0);
  }
  static Residual scoring(double z, double d, const Spread& s) {
    Residual out;
    out.r = (std::log(z) - std::log(d)) / s.relative;
    out.dr_dd = -1.0 / (s.relative * d);
    return out;
  }
  static Residual reference(double z, double d, const Spread& s, double) { return scoring(z, d, s); }
  static double log_scale(double z, const Spread&) { return std::log(z); }
  template <class Robust>
  static void least_squares(double, double log_z, double d, const Spread& s, const Robust& robust, double* r,
                            double* dr) {
    double k = 1.0;
    r[0] = robust((log_z - std::log(d)) / s.relative, k);
    dr[0] = -k / (s.relative * d);
  }
};

/// The Student-t law's ln(1 + r²/ν).
inline double student_log_term(double r, double nu) { return std::log1p(r * r / nu); }

/// The scoring and reference forms of a law whose likelihood is no least squares (the
/// Student-t and excess laws): from Law::log_density and Law::fisher(σ(d), s); the reference
/// form is the scoring form with σ frozen at d_ref (σ_r's pull on d left out, as the
/// gaussian's), and the least-squares form's constant the gaussian's.
template <class Law>
struct ScoredLaw {
  static Residual scoring(double z, double d, const Spread& s) {
    double slope = 0.0;
    const double lnf = Law::log_density(z, d, s, slope);
    return scoring_form(slope, Law::fisher(s.at(d), s), -lnf);
  }
  static Residual reference(double z, double d, const Spread& s, double d_ref) {
    return scoring(z, d, s.flat(s.at(d_ref)));
  }
  static double log_scale(double z, const Spread& s) { return Gaussian::log_scale(z, s); }
};

/// z = d + σ(d) t, t ~ t_ν (the spread's dof): heavy tails for NLOS and multipath.
struct StudentT : ScoredLaw<StudentT> {
  static constexpr int kLeastSquares = 2;
  static constexpr int kExactXi = 1;
  static bool is_reading(double z) { return std::isfinite(z); }
  /// t = n / √(χ²_ν / ν): n the standard normal given, χ² drawn from `rng`.
  template <class Rng>
  static double draw(double d, const Spread& s, double n, Rng& rng) {
    std::gamma_distribution<double> chi2(0.5 * s.dof, 2.0);
    return d + s.at(d) * n / std::sqrt(chi2(rng) / s.dof);
  }
  static double log_density(double z, double d, const Spread& s, double& dlnf_dd) {
    const double nu = s.dof, sd = s.at(d), r = (z - d) / sd;
    dlnf_dd = (nu + 1.0) * r * (1.0 + r * s.relative) / ((nu + r * r) * sd) - s.relative / sd;
    const double c = std::lgamma(0.5 * (nu + 1.0)) - std::lgamma(0.5 * nu) - 0.5 * std::log(nu * std::numbers::pi);
    return c - std::log(sd) - 0.5 * (nu + 1.0) * student_log_term(r, nu);
  }
  static double fisher(double sd, const Spread& s) {
    const double nu = s.dof;
    return ((nu + 1.0) + 2.0 * nu * s.relative * s.relative) / ((nu + 3.0) * sd * sd);
  }
  template <class Robust>
  static void least_squares(double z, double log_scale, double d, const Spread& s, const Robust& robust, double* r,
                            double* dr) {
    const double nu = s.dof, sd = s.at(d), u = (z - d) / sd;
    const double du_dd = -(s.sigma_m + s.relative * z) / (sd * sd);
    const double r0 = std::copysign(std::sqrt((nu + 1.0) * student_log_term(u, nu)), u);
    // ∂r_0/∂u = (ν+1) u / ((ν + u²) r_0), √((ν+1)/ν) at u = 0.
    const double dr0_du = std::abs(u) < 1e-8 ? std::sqrt((nu + 1.0) / nu) : (nu + 1.0) * u / ((nu + u * u) * r0);
    double k = 1.0;
    r[0] = robust(r0, k);
    dr[0] = k * dr0_du * du_dd;
    Gaussian::log_determinant(log_scale, sd, s, r[1], dr[1]);
  }
};

/// The grid of κ on which excess_shape() computes: this many points per octave (linear
/// interpolation between them: I within about 1e-5 of its quadrature at κ itself).
inline constexpr double kExcessGridPerOctave = 64.0;
/// The standardized excess density's numbers for (p, κ) (see the header): by quadrature at the
/// grid's κ (once per p, grid point and thread, src/sensing/range_law.cpp), interpolated.
struct ExcessShape {
  double information = 0.0;  ///< I(p, κ) = ∫ ψ² q du
  double mode = 0.0;         ///< u* = argmax q (to the interpolation: ln q(u*) is evaluated at it)
  double curvature = 0.0;    ///< −ψ'(u*)
};
ExcessShape excess_shape(double p, double kappa);
/// ln q(u), and ψ(u) = q'(u)/q(u) into `psi`, of the standardized excess density.
double excess_log_shape(double u, double p, double kappa, double* psi);

/// z = d + σ n + e, a positive excess e ~ Exp(μ) with probability p (see the header).
struct Excess : ScoredLaw<Excess> {
  static constexpr int kLeastSquares = 2;
  static constexpr int kExactXi = 1;  ///< σ_r = 0: every ξ
  static bool is_reading(double z) { return std::isfinite(z); }
  template <class Rng>
  static double draw(double d, const Spread& s, double n, Rng& rng) {
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    double z = d + s.at(d) * n;
    if (unit(rng) < s.excess_probability) z += std::exponential_distribution<double>(1.0 / s.excess_mean_m)(rng);
    return z;
  }
  static double kappa(const Spread& s, double sd) { return sd / s.excess_mean_m; }
  static double log_density(double z, double d, const Spread& s, double& dlnf_dd) {
    const double sd = s.at(d);
    double psi = 0.0;
    const double lq = excess_log_shape((z - d) / sd, s.excess_probability, kappa(s, sd), &psi);
    dlnf_dd = -psi / sd;
    return lq - std::log(sd);
  }
  static double fisher(double sd, const Spread& s) {
    return excess_shape(s.excess_probability, kappa(s, sd)).information / (sd * sd);
  }
  /// r_0 = sign(u − u*) √(2 (ln q(u*) − ln q(u))), so that ½ r_0² = −ln q + const, and the
  /// gaussian's r_1 (constant: σ_r = 0).
  template <class Robust>
  static void least_squares(double z, double log_scale, double d, const Spread& s, const Robust& robust, double* r,
                            double* dr) {
    const double sd = s.at(d), u = (z - d) / sd;
    const ExcessShape shape = excess_shape(s.excess_probability, kappa(s, sd));
    double psi = 0.0, r0 = 0.0, dr0_du = 0.0;
    const double lq = excess_log_shape(u, s.excess_probability, kappa(s, sd), &psi);
    const double gap = 2.0 * (excess_log_shape(shape.mode, s.excess_probability, kappa(s, sd), nullptr) - lq);
    if (std::abs(u - shape.mode) < 1e-5 || !(gap > 0.0)) {  // ½ r_0² ≈ ½ c (u − u*)² at the mode
      dr0_du = std::sqrt(shape.curvature);
      r0 = dr0_du * (u - shape.mode);
    } else {
      r0 = std::copysign(std::sqrt(gap), u - shape.mode);
      dr0_du = -psi / r0;
    }
    double k = 1.0;
    r[0] = robust(r0, k);
    dr[0] = -k * dr0_du / sd;
    Gaussian::log_determinant(log_scale, sd, s, r[1], dr[1]);
  }
};

/// The bound's A = (1 + 2ξσ_r²) / σ(d)² of a link at squared distance d2 (see the header);
/// without σ_m no square root is taken. A finite dof: the Student-t law's.
inline double information(double d2, const Spread& s, int xi) {
  if (s.excess_probability > 0.0) return Excess::fisher(s.at(std::sqrt(d2)), s);
  if (std::isfinite(s.dof)) {
    const double sd = s.at(std::sqrt(d2)), nu = s.dof;
    return ((nu + 1.0) + 2.0 * xi * nu * s.relative * s.relative) / ((nu + 3.0) * sd * sd);
  }
  const double numerator = 1.0 + 2.0 * xi * s.relative * s.relative;
  if (s.sigma_m == 0.0) return numerator / (s.relative * s.relative * d2);
  const double sd = s.at(std::sqrt(d2));
  return numerator / (sd * sd);
}

/// f(law) for the law of `noise` (Gaussian{} or Lognormal{}).
template <class F>
decltype(auto) visit(RangingNoise noise, F&& f) {
  switch (noise) {
    case RangingNoise::lognormal:
      return f(Lognormal{});
    case RangingNoise::student_t:
      return f(StudentT{});
    case RangingNoise::excess:
      return f(Excess{});
    case RangingNoise::gaussian:
      break;
  }
  return f(Gaussian{});
}

}  // namespace range_law
}  // namespace skein
