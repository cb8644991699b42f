#pragma once
// Internal to the estimators (ekf.h, smoother.h), not installed: the Gauss–Newton normal
// equations of one step's whitened measurement residuals (the laws of docs/model.md, paper
// eq. (8)–(11)), the gate against a residual's predicted spread, and θ's packing. Written
// once for the filter and the smoother.
//   ranging             the law's scoring or reference form (skein/sensing/range_law.h)
//   bearing             r = wrap(z − φ) / σ0_b  (and the elevation in 3-D), LOS links only
// with ∂r/∂p_i from the observation Jacobians of observation.h (∂r/∂p_j = −∂r/∂p_i).
#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "skein/core/frame.h"
#include "skein/core/geometry.h"
#include "skein/sensing/measurement.h"
#include "skein/sensing/observation.h"
#include "skein/sensing/range_law.h"

namespace skein {

/// A gate no whitened residual reaches: the normal equations of every measured link.
constexpr double kNoGate = std::numeric_limits<double>::infinity();

/// Gauss–Newton normal equations of the whitened measurement residuals at `nodes`:
/// Hᵀ H over the unknowns goes to `sink(i, j, g gᵀ)` per residual (g = ∂r/∂p_i, ∂r/∂p_j = −g),
/// b −= Hᵀ r; `info` (D × D per node) collects each node's own block of Hᵀ H. Residuals beyond
/// `gate` are left out: r² > gate² · spread(l, i, j, g), spread = 1 + g_fᵀ P⁻ g_f over the free
/// coordinates (the whitened residual against its predicted spread, so a filter still far
/// from the truth is not gated blind). Returns the number gated.
/// The gaussian law's σ = σ0 d is evaluated at `reference` (the prediction), as an EKF
/// evaluates R(θ⁻): iterating it with d in the denominator would bias d by (1 + σ0²) — the
/// minimizer of Σ (z_k/d − 1)² is Σz²/Σz, 15 % long at σ0 = 0.39.
/// `form` (below) chooses the exact likelihood, collects the cost, keeps the gate's verdicts.
struct ResidualForm {
  /// The gaussian law's exact −ln f = (z − d)²/(2σ0²d²) + ln d instead of the reference's
  /// weighting, by Fisher scoring: per link the row √F ∂d/∂p_i and the residual
  /// (∂(−ln f)/∂d)/√F, so that Hᵀ r is the gradient and Hᵀ H the Fisher information,
  /// F = 1/(σ0² d²) + 2/d² (eq. (14) with ξ = 1). Its minimizer is the ML estimate; the
  /// reference's weighting leaves out the variance term's information (23 % at σ0 = 0.39).
  /// Far from the minimum it needs step control (the caller's). The gate reads r²/F·F as it
  /// is; use it without a gate.
  bool likelihood = false;
  /// Σ −ln f (up to constants) of the kept residuals: ½ r², or the exact gaussian term.
  double* cost = nullptr;
  /// Each gated residual's entry is set NaN here (the same links as `z`): the verdict kept.
  Measurements* strike = nullptr;
  /// The gate's verdicts (and b, the own blocks, the cost) without Hᵀ H: `a` is left empty.
  bool verdicts_only = false;
  /// With `likelihood`: the links (by index, entries ≠ 0) kept in the reference form. The
  /// exact likelihood reads d through its σ0 d variance, so a wrong σ0 biases it: a NLOS range
  /// taken as LOS (σ0 = 0.37 for 0.64) is fitted 21 % long, a LOS one taken as NLOS 15 % short
  /// (its stationary point x = d/d_true solves s² x² + x − 1 − σ² = 0, s the σ0 assumed). The
  /// reference form's weighted least squares is unbiased whatever σ0, and so is its fixed
  /// point when the reference is each iterate in turn (Σ (z − d) / d̄² = 0 at d = d̄: the mean).
  const std::vector<char>* reference_links = nullptr;
};

/// One range reading's residual (range_law.h) at the distance d: the law's scoring form when
/// `exact`, else its reference form at the reference distance (`reference_distance()`).
template <class ReferenceDistance>
range_law::Residual range_residual(double zr, double d, const range_law::Spread& s0, RangingNoise noise, bool exact,
                                   const ReferenceDistance& reference_distance) {
  return range_law::visit(noise, [&](auto law) {
    return exact ? law.scoring(zr, d, s0) : law.reference(zr, d, s0, std::max(1e-9, reference_distance()));
  });
}

template <int D, class Spread, class Sink>
int accumulate_residuals(const Points& nodes, const Points& reference, const Measurements& z, const SensorModel& model,
                         const Gauge& gauge, double gate, const Spread& spread, const Sink& sink, Eigen::VectorXd& b,
                         std::vector<Eigen::MatrixXd>& info, const ResidualForm& form = {}) {
  using V = Eigen::Matrix<double, D, 1>;
  using M = Eigen::Matrix<double, D, D>;
  int gated = 0;
  const double sb = model.sigma_bearing_rad;
  double cost = 0.0;
  // `entry`: the residual's row in `form.strike` (0 the range, 1.. the angles); `c` its cost.
  auto add = [&](std::size_t l, int entry, int i, int j, const V& g, double r, double c) {
    if (r * r > gate * gate * spread(l, i, j, g)) {
      ++gated;
      if (form.strike) {
        const auto e = static_cast<Eigen::Index>(l);
        constexpr double nan = std::numeric_limits<double>::quiet_NaN();
        if (entry == 0) form.strike->range[e] = nan;
        else form.strike->bearing(entry - 1, e) = nan;
      }
      return;
    }
    cost += c;
    const M gg = g * g.transpose();
    const int oi = gauge.offset[i], fi = gauge.free[i], oj = gauge.offset[j], fj = gauge.free[j];
    if (fi > 0) b.segment(oi, fi) -= (g * r).head(fi);
    if (fj > 0) b.segment(oj, fj) += (g * r).head(fj);
    sink(i, j, gg);
    info[i].template topLeftCorner<D, D>() += gg;
    info[j].template topLeftCorner<D, D>() += gg;
  };
  using G = Eigen::Matrix<double, 1, D>;
  for (std::size_t l = 0; l < z.links.size(); ++l) {
    const Link& link = z.links[l];
    const auto e = static_cast<Eigen::Index>(l);
    const V delta = nodes.col(link.i).template head<D>() - nodes.col(link.j).template head<D>();
    G jacobian;  // ∂h/∂p_i of the observation (observation.h); the whitened row is ∂r/∂p_i = −J/σ
    const double d = range(delta, model.ranging() ? &jacobian : nullptr);
    if (!(d > 1e-9)) continue;
    if (model.ranging() && z.range.size() > 0) {
      const double zr = z.range[e] - model.offset(link);
      if (is_range_reading(zr, model.noise)) {
        const bool exact = form.likelihood && !(form.reference_links && (*form.reference_links)[l]);
        const range_law::Residual rr = range_residual(zr, d, model.spread(link), model.noise, exact, [&] {
          return (reference.col(link.i) - reference.col(link.j)).norm();
        });
        add(l, 0, link.i, link.j, V(rr.dr_dd * jacobian.transpose()), rr.r, rr.half_square ? 0.5 * rr.r * rr.r : rr.cost);
      }
    }
    if (model.bearing() && z.bearing.size() > 0 && link.los) {
      if (!bearing_defined(delta, 1e-9)) continue;
      const double phi = azimuth(delta, &jacobian);
      const double zb = z.bearing(0, e);
      if (std::isfinite(zb)) {
        const double rb = wrap_angle(zb - phi) / sb;
        add(l, 1, link.i, link.j, V(jacobian.transpose() / -sb), rb, 0.5 * rb * rb);
      }
      if constexpr (D == 3) {
        const double el = elevation(delta, &jacobian);
        const double ze = z.bearing(1, e);
        if (std::isfinite(ze)) {
          const double re = wrap_angle(ze - el) / sb;
          add(l, 2, link.i, link.j, V(jacobian.transpose() / -sb), re, 0.5 * re * re);
        }
      }
    }
  }
  if (form.cost) *form.cost = cost;
  return gated;
}


/// The dense normal equations: a = Hᵀ H, b = −Hᵀ r, gated against the dense P⁻ (null: no
/// gate spread); `form` as in accumulate_residuals. Returns the number gated.
int normal_equations(const Points& nodes, const Points& reference, const Measurements& z, const SensorModel& model,
                     const Gauge& gauge, double gate, const Eigen::MatrixXd* p_pred, Eigen::MatrixXd& a,
                     Eigen::VectorXd& b, std::vector<Eigen::MatrixXd>& info, const ResidualForm& form = {});

/// The predicted covariance as the sparse paths hold it: each node's D × D block and each
/// link's cross block (zero-padded to 3 × 3; `cross` indexed as the links of `z`), which is
/// all the gate's spread reads.
struct PredictedBlocks {
  std::vector<Eigen::Matrix3d> node;
  std::vector<Eigen::Matrix3d> cross;
};

/// The sparse normal equations: a = Hᵀ H (both triangles, compressed), b = −Hᵀ r, gated
/// against `p_pred` (null: no gate spread); otherwise as normal_equations.
int sparse_normal_equations(const Points& nodes, const Points& reference, const Measurements& z,
                            const SensorModel& model, const Gauge& gauge, double gate, const PredictedBlocks* p_pred,
                            Eigen::SparseMatrix<double>& a, Eigen::VectorXd& b, std::vector<Eigen::MatrixXd>& info,
                            const ResidualForm& form = {});

/// Whether the first epoch refutes the launch formation it was linearized at (the sparse
/// launches of ekf.h and smoother.h): its step δ from there has δᵀ A δ (χ²_n where the launch
/// formation is the truth, n the unknowns) beyond n + 5 √(2n).
inline bool launch_refuted(double step_information, int n) {
  constexpr double kRefutedSigmas = 5.0;
  return !(step_information <= n + kRefutedSigmas * std::sqrt(2.0 * n));
}

/// θ (the gauge's unknowns) of D × (N+1) `nodes`, and back.
Eigen::VectorXd pack(const Points& nodes, const Gauge& g);
void unpack(const Eigen::VectorXd& t, const Gauge& g, Points& nodes);

/// Whether some node is unobservable by the rule of bounds/fisher.h (unobservable()), taken on
/// the inverse of its own block of this step's information (`own`, from the normal
/// equations): the bound with the other nodes held known, which κ_n of the step's whole
/// information exceeds — a node flagged here is flagged by the rule on the whole J too, at the
/// cost of a D × D inverse per node instead of a factorization of J. A singular block has a
/// non-finite inverse: unobservable.
bool any_weak(const std::vector<Eigen::MatrixXd>& own, const Gauge& gauge, double sigma_max_m);

}  // namespace skein
