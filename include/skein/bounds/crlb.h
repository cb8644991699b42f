#pragma once
// The anchor-free Cramér–Rao lower bound (paper §III-B, eq. (13)–(16), with the errata of
// docs/model.md, "Errata of the print").
//
// Fisher information built from the measurement Jacobians (sensing/observation.h), over the
// unknowns θ only:
//   J = Σ_links Σ_measurements A · g gᵀ,   g = ∂h/∂θ
//   ranging  g from ∂d/∂p_i = Δ/d,  A = (1 + 2 ξ σ0²) / (σ0 d)²     (erratum 1: σ0², not σ0)
//            ξ = 1 adds ½ tr(Q⁻¹∂Q Q⁻¹∂Q): exact for the gaussian law; ξ = 0 exact for lognormal
//   bearing  g from ∂φ/∂p_i = (−Δy, Δx)/ρ² (and, in 3-D, ∂ε/∂p_i), A = 1/σ0_b²; NLOS bearings
//            carry no information (erratum 2, 2-D: J_xx collects Δy²/d⁴, J_yy Δx²/d⁴,
//            J_xy −ΔxΔy/d⁴)
//   hybrid   the sum.
// Bound: E[(θ̂ − θ)(θ̂ − θ)ᵀ] ⪰ κ = J⁻¹ (eq. (13)); κ_i the D × D block of UAV i (eq. (16));
//   RMSE = √(tr κ / N_u) (eq. (17)); 1-σ ellipse of UAV i: semi-axes √eig(κ_i) (erratum 3),
//   directions the eigenvectors.
//
// Numerics: J = L Lᵀ (Cholesky). κ = L⁻ᵀ L⁻¹ is never formed by inverting J: tr κ = ‖L⁻¹‖_F²
// and κ_i are dot products of columns of L⁻¹, obtained by a recursive blocked triangular
// inverse (n³/3 flops); samples ω ~ N(0, κ) are ω = L⁻ᵀ n (one triangular solve).
// When J is not positive definite (a pivot below max(1/σ_max², ε·max J_kk)) or a UAV's
// bound exceeds σ_max, J is eigen-decomposed and its eigenvalues floored at 1/σ_max²: a
// normal outcome, never a crash or a NaN. A UAV is unobservable when the unfloored bound
// [J⁻¹]_nn has a variance above σ_max² in some direction (docs/model.md, "Unobservable UAVs";
// the same rule on the dense and the sparse path).
#include <Eigen/Core>
#include <vector>

#include "skein/core/frame.h"
#include "skein/sensing/measurement.h"

namespace skein {

/// How an information matrix is stored and factored — one choice for the CRLB, the posterior
/// CRLB, the EKF and the smoother. `dense`: a dense matrix and its Cholesky (n³/3). `sparse`
/// (range-limited swarms): the supernodal Cholesky factor with a METIS ordering and its
/// selected inverse (src/linalg/sparse.h), κ only on the factor's pattern, which holds every
/// κ_i and the diagonal for tr κ (where J is not definite above the floor, the same factor
/// with its failing pivots ridged: the pivot floor); the trackers keep their information on a
/// chordal pattern. `automatic`: sparse when θ has ≥ `sparse_min_parameters` entries and at most a
/// quarter of the pairs measure, the one rule of every user (takes_sparse_path in
/// src/bounds/fisher.h; bench/crlb_bench compares the two paths).
enum class LinearSolver { automatic, dense, sparse };

struct CrlbOptions {
  LinearSolver solver = LinearSolver::automatic;
  /// automatic: the sparse path from this length of θ — where a range-limited J's sparse
  /// factor with its selected inverse overtakes the dense Cholesky and triangular inverse
  /// (bench/crlb_bench.cpp). The EKF and the posterior CRLB, which invert
  /// an information of the same pattern each step, take the same crossover.
  int sparse_min_parameters = 800;
  /// σ_max [m]: eigenvalue floor 1/σ_max² of J, > 0 — the one default of every estimator's
  /// and bound's floor (they read it from here).
  double sigma_max_m = 100.0;
  double confidence_scale = 1.0;       ///< ellipse semi-axes = scale · √eig(κ_i); 1 = 1-σ
  double coincident_tolerance_m = 1e-9;///< links shorter than this carry no information
};

/// The uncertainty ellipse (ellipsoid in 3-D) of one UAV.
struct ErrorEllipse {
  Vec semi_axes_m;        ///< D semi-axes, largest first [m]
  Eigen::MatrixXd axes;   ///< D × D, column k the unit direction of semi_axes_m[k]
  double semi_major_m = 0.0;
  double semi_minor_m = 0.0;  ///< smallest semi-axis
  double angle_deg = 0.0;     ///< major axis from +x in (−90, 90] (of the xy-projection in 3-D)
};

/// κ_i → ellipse. Precondition: cov symmetric positive semi-definite.
ErrorEllipse error_ellipse(const Eigen::MatrixXd& cov, double scale = 1.0);

/// The Fisher information J (gauge.size × gauge.size) of the links at D × M `nodes`
/// (positions in the relative frame). `skipped_out` counts links with coincident nodes.
Eigen::MatrixXd fisher_information(const Points& nodes, const std::vector<Link>& links,
                                   const SensorModel& model, const Gauge& gauge,
                                   double coincident_tolerance_m = 1e-9, int* skipped_out = nullptr);

struct UavBound {
  int id = 0;                  ///< UAV number 2..N
  Vec position;                ///< in the relative frame [m]
  Eigen::MatrixXd covariance;  ///< κ_i, D × D [m²] (zero rows for gauge-fixed coordinates)
  ErrorEllipse ellipse;
  bool observable = true;
};

/// Result of anchor_free_crlb.
struct CrlbResult {
  double rmse_m = 0.0;               ///< √(tr κ / N_u)
  std::vector<UavBound> uavs;        ///< the unknown UAVs, id order
  std::vector<int> unobservable;     ///< ids of UAVs the links do not fix to within σ_max
  bool positive_definite = true;     ///< J positive definite (no flooring)
  int floored_eigenvalues = 0;
  int skipped_links = 0;             ///< links with coincident nodes
  int parameters = 0;                ///< length of θ
  int components = 1;                ///< connected components of the measurement graph (user's included)
  bool sparse = false;               ///< computed by the sparse path
};

/// The anchor-free CRLB at D × M `nodes` (relative frame; column 0 user, 1 UAV 1).
CrlbResult anchor_free_crlb(const Points& nodes, const std::vector<Link>& links, const SensorModel& model,
                            const CrlbOptions& options = {});

/// The bound on the frame's heading from the links at `nodes` (one snapshot): the turn of
/// UAVs 2…N about the user (about its vertical axis in 3-D) that best carries an estimate θ̂
/// onto θ is, to first order, ψ = vᵀ(θ̂ − θ) / vᵀv with v = (−y_i, x_i)_i the turn's
/// direction, a linear function of θ̂; any unbiased θ̂ has var ψ ≥ vᵀ J⁻¹ v / (vᵀv)² (the
/// CRLB of a linear function). Returns √ of it [rad]; +∞ where J is not positive definite.
/// When UAV 1 is near the user against the swarm's span this is the estimate's weakest
/// direction (docs/model.md, "Large swarms"; docs/scenario-format.md, uavs.reference);
/// bounds/heading.h gives it for every choice of UAV 1 at once.
double heading_bound_rad(const Points& nodes, const std::vector<Link>& links, const SensorModel& model,
                         const CrlbOptions& options = {});

}  // namespace skein
