#pragma once
// The posterior Cramér–Rao bound of the closed loop's tracking model (Tichavský, Muravchik
// and Nehorai 1998), the bound of the `ekf` estimator (estimation/ekf.h); docs/model.md.
//
// Model: the relative positions random-walk, θ_k = θ_{k−1} + u_{k−1} + w, w ~ N(0, Q), with
//   Q = σ_a² I + (σ_a/d1)² v vᵀ,  v = (p_i⊥)_i
// (each UAV's actuation error and the frame's rotation by UAV 1's lateral error, δψ ≈ w/d1,
// common to all UAVs); the commands u are known, so they leave the bound unchanged.
// Recursion (the information of a random walk with additive measurements):
//   J_0 = J_z(θ_0),   J_k = (Q + J_{k−1}⁻¹)⁻¹ + J_z(θ_k),
// J_z the Fisher information of the step's measurements at the TRUE state and the TRUE LOS
// flags (bounds/crlb.h, paper eq. (14)–(15)); the bound is tr J_k⁻¹. The simulator feeds it
// the truth each step: it is a property of the model, never an estimator's output.
//
// Range-limited swarms (LinearSolver::sparse, or automatic from `sparse_min_parameters`
// unknowns when at most a quarter of the pairs measure at the first step): J is kept on the
// chordal fill F of the pairs within the sensing range + a margin, and each prediction
// replaces the dense (J⁻¹ + Q)⁻¹ by the information of the maximum-determinant completion
// of (J⁻¹ + Q) on F — the same projected recursion as the sparse EKF, so on this path the
// number is the bound of that recursion, a few per cent below the exact PCRLB. Links off F
// (a pair closed in beyond the margin) are left out while they are at most
// `repattern_fraction` of the step's links; beyond that F is chosen again.
// J's eigenvalues are floored at 1/σ_max² wherever it is not definite.
#include <memory>
#include <optional>
#include <vector>

#include "skein/bounds/crlb.h"
#include "skein/core/frame.h"
#include "skein/sensing/measurement.h"

namespace skein {

/// The chordal pattern of an information kept sparse (the EKF's and the posterior CRLB's).
struct ChordalPatternOptions {
  /// The pattern holds every pair within the sensing range plus this margin [m] (at the
  /// positions where it was chosen), so that it is chosen again only when a pair closes in
  /// by more than the margin.
  double margin_m = 2.0;
  /// Links off the pattern are left out of a step while they are at most this fraction of
  /// the step's links; beyond it the pattern is chosen again.
  double repattern_fraction = 0.01;
};

struct PosteriorCrlbOptions {
  double actuation_noise_m = 0.05;  ///< σ_a of the random walk [m per step], ≥ 0
  double sigma_max_m = CrlbOptions{}.sigma_max_m;  ///< eigenvalue floor 1/σ_max² of J
  LinearSolver solver = LinearSolver::automatic;       ///< dense, sparse, or chosen at the first step
  /// automatic: the sparse recursion from this length of θ (the crossover of the bound's).
  int sparse_min_parameters = CrlbOptions{}.sparse_min_parameters;
  ChordalPatternOptions pattern;
};

/// The posterior CRLB, one step at a time. One instance per Monte Carlo trial.
class PosteriorCrlb {
 public:
  explicit PosteriorCrlb(const SensorModel& model, const PosteriorCrlbOptions& options = {});
  ~PosteriorCrlb();
  PosteriorCrlb(PosteriorCrlb&&) noexcept;
  PosteriorCrlb& operator=(PosteriorCrlb&&) noexcept;

  /// Forgets the recursion: the next update() is J_0.
  void reset();
  /// J_k from the D × (N+1) true relative positions (column 0 the user, 1 UAV 1) and the
  /// true links of the step (with their true LOS flags); returns tr J_k⁻¹ [m²].
  /// `process_sigma_m`: this step's σ of the random walk in place of σ_a (a step of its own
  /// length: an asynchronous log's q √Δt, sim/replay.h).
  /// Throws std::runtime_error if the sparse information cannot be factored even floored.
  double update(const Points& truth, const std::vector<Link>& links, std::optional<double> process_sigma_m = {});
  /// tr J_k⁻¹ of the last update (−1 before the first).
  double trace() const { return trace_; }
  /// Whether the recursion runs on the chordal pattern (decided at its first update).
  bool sparse() const { return sparse_ != nullptr; }

 private:
  struct Sparse;
  double update_sparse(const Points& truth, const std::vector<Link>& links, double sigma);

  SensorModel model_;
  PosteriorCrlbOptions options_;
  Gauge gauge_;
  Eigen::MatrixXd information_;  ///< J_k (dense path)
  std::unique_ptr<Sparse> sparse_;
  bool started_ = false;
  double trace_ = -1.0;
};

}  // namespace skein
