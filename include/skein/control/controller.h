#pragma once
// Formation control by the projected-gradient law (paper §IV, eq. (5)–(7) and (18)–(21);
// docs/model.md, "Control").
//
// For UAV i with estimate θ̂_i, target θ*_i and step length γ = v Δt:
//   nominal step    s = −min(γ, ‖θ̂_i − θ*_i‖) · (θ̂_i − θ*_i)/‖θ̂_i − θ*_i‖        (eq. 19–20,
//                   the gradient of ‖θ̂_i − θ*_i‖ times γ, without overshoot)
//   constraints     node j (other UAVs and the user, eq. (5) takes i, j = 0..N):
//                     n = (p_i − p_j)/d_ij,  g = d_ij − d_S
//                   obstacle o: n = ∇l_{i,o} (away from the nearest point), g = l_{i,o} − d_O
//                   — true positions: on-board proximity sensing, as the paper says.
//   `paper` policy  activated when g < 0; N = [n_1 … n_m],
//                   u = P s − N (NᵀN)⁺ g,  P = I − N (NᵀN)⁺ Nᵀ                      (eq. 21)
//                   (pseudo-inverse: conflicting constraints make NᵀN singular). Reactive:
//                   a separation can dip below d_S by up to a step before it is restored.
//   `guarded`       activated with a look-ahead margin (d_ij < d_S + 2γ: both UAVs may close
//                   by γ; l < d_O + γ). Each activated constraint becomes the half-space
//                     nᵀu ≥ b,   b = −(share of the slack g)   (pairs: half, user and obstacles: all)
//                   and only those the step would cross are projected (Rosen's rule; with
//                   b = 0 it is the sign test s·n < 0): u = the projection of s onto the
//                   active set, grown greedily, then scaled back into the feasible polytope
//                   (u = 0 is always feasible). Because the signed distance to a convex box is
//                   convex, l(p + u) ≥ l(p) + ∇lᵀu ≥ d_O; for pairs, d_ij' ≥ d_ij + nᵀ(u_i − u_j)
//                   ≥ d_S. So the true separation never drops below d_S nor the clearance below
//                   d_O. A violated constraint (g < 0, e.g. after actuation noise) is restored
//                   first (b = min(γ, −g)). Deadlock escape: a step blocked head-on (> 60°)
//                   by a constraint at its boundary slides along the tangent on its right —
//                   on its left where the step itself runs along the wall to the left by more
//                   than a quarter of its length (toward the target's side) — and keeps
//                   sliding on that side while an activated constraint opposes it (wall
//                   following, as the Bug algorithms): around an obstacle face; two UAVs
//                   meeting head-on both keep right. Given the targets (set_targets), only an
//                   obstacle with the target behind it is followed.
// Every step has length ≤ γ under `guarded`; `paper` follows the print (restoration may add).
// With actuation error (u executed as u + N(0, σ_a² I)) no deterministic law can promise the
// distances; `guarded` keeps a 5-σ_a margin on top of d_S and d_O (noise_margin_m).
#include <Eigen/Core>
#include <memory>
#include <vector>

#include "skein/core/geometry.h"

namespace skein {

enum class ControlPolicy { paper, guarded };
/// The policy's name in a scenario (control.policy). Inline: the scenario reader names it
/// without linking the controller.
inline const char* to_string(ControlPolicy p) { return p == ControlPolicy::paper ? "paper" : "guarded"; }

/// `control`: the parameters of the projected-gradient law (paper eq. (13)) and of the UAVs' motion.
struct ControlParams {
  double speed = 1.0;              ///< v [m/s], > 0
  double dt = 0.1;                 ///< Δt [s], > 0; the step is γ = v Δt
  double safety_distance = 0.5;    ///< d_S [m], > 0
  double obstacle_distance = 5.0;  ///< d_O [m], > 0
  ControlPolicy policy = ControlPolicy::guarded;
  /// σ_a [m per step, per axis], ≥ 0: the UAVs execute u + N(0, σ_a² I). The paper has none
  /// (skein reproduce sets 0 for Figs. 6–8); the default models a real multirotor.
  double actuation_noise_m = 0.05;
};


struct ControllerOptions {
  double step_m = 0.1;             ///< γ = v Δt [m], > 0
  double safety_distance_m = 0.5;  ///< d_S [m], > 0
  double obstacle_distance_m = 5.0;///< d_O [m], > 0
  ControlPolicy policy = ControlPolicy::guarded;
  double tolerance = 1e-9;         ///< numerical slack of the feasibility tests [m]
  /// `guarded` only: extra distance kept against actuation error [m] — obstacles and the
  /// user get d + margin, UAV pairs d_S + √2·margin (two independent errors). from() sets
  /// 5 σ_a: a 5-σ excursion per step and axis.
  double noise_margin_m = 0.0;
  /// From this many nodes (user + UAVs) the pairs that can activate a d_S constraint — closer
  /// than d_S + √2·margin + 2γ — come from a grid neighbour search (geometry.h) instead of
  /// all pairs; the constraints, their order and so the steps are identical (tested).
  int neighbour_search_min_nodes = 64;
  /// A walking user's step per control step [m] (v_user Δt; 0: static). The user may close in
  /// by that much while a UAV steps, so the d_S constraint with the user keeps it in addition
  /// (and the user is then not treated as a node that never closes in).
  double user_step_m = 0.0;

  static ControllerOptions from(const ControlParams& control);
};

/// Counters of one call (for diagnostics and tests).
struct ControlStats {
  int activated = 0;  ///< constraints activated, over all UAVs
  int projected = 0;  ///< constraints the step was projected on
  int slides = 0;     ///< deadlock slides
  int stopped = 0;    ///< UAVs left with a zero step although not at their target
};

/// s = −min(γ, ‖e‖) e/‖e‖ with e = estimate − target; zero when e = 0.
Vec nominal_step(const VecRef& estimate, const VecRef& target, double step_m);
/// The same into `out` (length D).
void nominal_step(const VecRef& estimate, const VecRef& target, double step_m, Eigen::Ref<Vec> out);

/// The controller of a swarm (one per trial: it remembers which UAVs are sliding along a
/// constraint, the deadlock escape of the guarded policy).
/// Another control law derives from it and overrides the `out` overload of steps(), the one the
/// closed loop calls (the returning overload forwards to it): it writes D × N finite steps into
/// `out` (resized to D × N: a no-op on the closed loop's reused storage, so an override
/// that writes in place allocates nothing), may add to `*stats` when given, and takes `options()` as its step length and
/// distances. Bring the other overload into scope (`using Controller::steps;`).
class Controller {
 public:
  Controller(const ControllerOptions& options, int uav_count);
  virtual ~Controller();
  Controller(Controller&&) noexcept;
  Controller& operator=(Controller&&) noexcept;

  /// The safe steps of all UAVs at once.
  /// `nominal`   D × N nominal steps (from nominal_step on the estimates);
  /// `positions` D × (N+1) true positions, column 0 the user (static), same frame as
  ///             `nominal` and `obstacles` (the world frame: boxes are axis-aligned there).
  /// Returns the D × N steps u (D ≤ 3; std::invalid_argument otherwise). Never NaN: degenerate geometry (coincident nodes, a UAV
  /// squeezed between constraints) yields a finite, possibly zero, step.
  Points steps(const Points& nominal, const Points& positions, const std::vector<Box>& obstacles,
               ControlStats* stats = nullptr);
  /// The same into `out` (D × N, its storage reused).
  virtual void steps(const Points& nominal, const Points& positions, const std::vector<Box>& obstacles, Points& out,
                     ControlStats* stats = nullptr);

  const ControllerOptions& options() const { return options_; }

  /// The UAVs' targets for the next steps() calls (D × N, the frame of `positions`), or null:
  /// none. With them the guarded deadlock escape follows an obstacle's wall only when the
  /// UAV's target lies behind the box, beyond the tangent plane at the UAV's nearest point
  /// (nᵀ(θ*_i − p_i) + l < 0, n the clearance gradient, l the clearance): a target on the
  /// UAV's side of the wall is reached, or approached as near as d_O allows, by the projected
  /// step, and a nominal step that an estimation error turns into the box is projected, not
  /// taken as a deadlock (wall following there carries the UAV around the box, away from its
  /// target). Without targets every head-on block may start the escape. Copied; allocates
  /// nothing once the size is set.
  void set_targets(const Points* targets);

 private:
  ControllerOptions options_;
  std::vector<signed char> sliding_;  ///< per UAV: 0, or the side of its slide (±1)
  Points targets_;       ///< set_targets(), D × N; empty: none
  struct Workspace;  ///< the constraints and projections of one call, kept between calls
  std::unique_ptr<Workspace> work_;
};

}  // namespace skein
