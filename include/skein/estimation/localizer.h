#pragma once
// Snapshot maximum-likelihood anchor-free localization (beyond the paper, which draws the
// error from the CRLB instead).
//
//   θ̂ = argmax_θ Λ(z | θ)            (eq. (12), the laws of docs/model.md)
// over the unknowns θ (UAVs 2..N) in the relative frame, the user at the origin and UAV 1
// at its known position (d1, 0). Steps:
//   1. initialization without any prior —
//      ranges:   classical MDS: B = −½ H D⁽²⁾ H (H the centering matrix, D⁽²⁾ the squared
//                distances, missing pairs completed by shortest paths), X = V_D Λ_D^{1/2},
//                then the rigid motion that puts the user at the origin and UAV 1 on +x;
//      bearings: linear least squares, each LOS bearing u_ij giving (I − u uᵀ)(p_i − p_j) = 0,
//                iteratively reweighted (Cauchy weights) against NLOS outliers;
//      or `initial` when the caller has one (a tracker's prediction);
//   2. Levenberg–Marquardt (on dense normal equations, or sparse ones for large problems) on
//      −Λ, per link the least-squares form of the ranging law (skein/sensing/range_law.h):
//      gaussian  r = (z − d)/(σ0 d) and r' = √(2 ln(d/z) + c), so ½r² + ½r'² = −ln f + const
//                (exact ML for the distance-dependent variance; c keeps r' real),
//      lognormal r = (ln z − ln d)/σ0,
//      bearing   r = wrap(z − φ)/σ0_b per angle,
//      with robust losses (Cauchy on bearings: NLOS outliers; Huber on ranges: NLOS
//      spread) when `robust`;
//   3. the reflection ambiguity of range-only data (θ and its mirror y → −y have the same
//      likelihood): the mirror closer to `prior` (else `initial`) is kept, or, without either,
//      the one with UAV 2 at y ≥ 0 (a gauge convention, like the 3-D frame's UAV 2 in the
//      xy-plane);
//   4. covariance estimate: κ = J(θ̂)⁻¹, the anchor-free CRLB at the estimate.
//
// Bad measurements: a link naming a node that does not exist, i ≥ j, a repeated link or
// sizes that do not match the links throw MeasurementError; a NaN, infinite, zero or negative
// range and a NaN or out-of-(−π, π] bearing are skipped and counted (skipped_measurements).
// A missing pair is simply absent information. Never a NaN in an estimate: a UAV the
// remaining links cannot fix is reported in `unobservable` and keeps its initial position.
#include <Eigen/Core>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "skein/bounds/crlb.h"
#include "skein/core/error.h"
#include "skein/sensing/measurement.h"

namespace skein {

/// What localize_ml solves and how. The problem's fields come first (`node_count` and `uav1`
/// have no usable default: localize_ml throws MeasurementError until they are set), then the
/// solver's.
struct LocalizerOptions {
  // The problem.
  int dimension = 2;  ///< D: 2 or 3
  /// The nodes 0..node_count−1: the user (0), UAV 1 (1) and UAVs 2..N; at least 3. The
  /// measurements' links name nodes below it.
  int node_count = 0;
  /// UAV 1's known position in the relative frame, (d1, 0[, 0]) with d1 > 0.
  Vec uav1;
  /// Optional D × node_count start of Levenberg–Marquardt (a tracker's prediction): step 1 is
  /// skipped when every value is finite (otherwise step 1 runs). Unless `prior` is set, it
  /// also resolves the reflection (step 3): the common case of a tracker, one field for both.
  std::optional<Points> initial;
  /// Optional D × node_count positions resolving the reflection (step 3) instead of `initial`;
  /// never a start. In both, a node with a non-finite coordinate is left out of step 3; either
  /// of another shape throws std::invalid_argument.
  std::optional<Points> prior;

  /// The options of a tracker's snapshot: `dimension` and `node_count` from the shape of
  /// `initial` (D × node_count), UAV 1 at `uav1`, Levenberg–Marquardt started from `initial`
  /// (which also resolves the reflection); every other field at its default.
  static LocalizerOptions starting_at(const Points& initial, const Vec& uav1);

  // The solver.
  bool robust = true;             ///< robust losses (Cauchy on bearings, Huber on ranges)
  double robust_scale = 3.0;      ///< loss scale, in units of the residual's σ
  int max_iterations = 50;        ///< Levenberg–Marquardt iterations
  bool compute_covariance = true; ///< κ at θ̂ (n³ for n unknowns)
  double sigma_max_m = CrlbOptions{}.sigma_max_m;  ///< floor of the covariance (see crlb.h)
  /// The storage of Levenberg–Marquardt's normal equations. `dense`: JᵀJ dense, factored by
  /// a dense Cholesky (the nearly complete graphs of an indoor swarm); `sparse`: JᵀJ on the
  /// links' pattern, factored by the supernodal sparse Cholesky (large range-limited swarms);
  /// `automatic`: dense up to `dense_max_unknowns` unknowns (length of θ), sparse above. One
  /// loop, the same residuals, step control and stop tests; they agree to the solver
  /// tolerance (tested). (The enum of the bound and the trackers, crlb.h; the localizer's
  /// `automatic` rule is its own: the LM's normal equations are JᵀJ, not a covariance.)
  LinearSolver solver = LinearSolver::automatic;
  int dense_max_unknowns = 400;
  /// LM stops when the relative cost decrease falls below this (as Ceres' function_tolerance).
  double function_tolerance = 1e-5;
  /// SMACOF iterations refining the MDS start (ranges, no `initial`); the start of least −Λ
  /// among MDS and MDS + SMACOF is kept. 0: classical MDS only.
  int smacof_iterations = 30;
  /// Extra LM runs from SMACOF of random positions when more than a tenth of the range pairs
  /// are missing (sparse graphs fold: a ring without its chords); the least cost is kept.
  /// (Nearly) complete graphs and calls with `initial` never restart.
  int restarts = 4;
  /// Rounds of fold repair after LM (range-only): a UAV is moved to its mirror image across a line
  /// (3-D: plane) through two (three) of its nearest neighbours when that lowers −Λ, then LM
  /// runs again. 0: off.
  int fold_repair_rounds = 2;
  /// Fold repair runs up to this many nodes (its candidate search costs O(N²) link
  /// evaluations per round; with bearings there are no folds and it never runs).
  int fold_repair_max_nodes = 40;
  /// Robust bearings: when the estimate leaves a bearing residual beyond `robust_scale` σ_b,
  /// also run LM with an 8× wider Cauchy scale, then the nominal one from its result
  /// (graduated non-convexity), and keep the lower cost (two more LM runs).
  bool graduated_robust = true;
};

struct LocalizerResult {
  Points positions;            ///< D × (N+1), relative frame; columns 0, 1 the known nodes
  Eigen::MatrixXd covariance;  ///< gauge.size² (empty unless compute_covariance)
  std::vector<int> unobservable;
  bool converged = false;
  int iterations = 0;
  double cost = 0.0;               ///< final −Λ up to a constant
  bool mirrored = false;           ///< range-only: the mirror image of the initialization was kept
  int skipped_measurements = 0;    ///< invalid values skipped
};

/// Maximum-likelihood positions from one measurement vector `z` (links i < j over nodes
/// 0..options.node_count−1; LOS flags choose σ0: give all-LOS when unknown and let the robust
/// losses work), the problem and the solver as `options` say.
LocalizerResult localize_ml(const Measurements& z, const SensorModel& model, const LocalizerOptions& options);

}  // namespace skein
