#pragma once
// Position estimators of the closed loop (paper §III, eq. (4); DESIGN.md §1 "Estimation").
//
// `crlb` — the paper's estimation model: no measurement is processed; the estimate is the
// truth plus an error drawn from the anchor-free CRLB evaluated at the previous estimate,
//   θ̂⁽ᵏ⁾ = θ⁽ᵏ⁾ + ω,   ω ~ N(0, κ(θ̂⁽ᵏ⁻¹⁾)),   θ̂⁽⁻¹⁾ = θ⁽⁰⁾,
// with the geometry and the LOS flags of θ̂⁽ᵏ⁻¹⁾ (the user has the obstacle map).
// ω = L⁻ᵀ n through the Cholesky factor of J (never J⁻¹). Where J is not positive definite
// its eigenvalues are floored at 1/σ_max² and the step is counted as unobservable.
// The known nodes (user, UAV 1) are returned exactly.
//
// `ml` — the snapshot maximum-likelihood localizer (localizer.h) on each step's measurements,
// started from the previous estimate moved by the commands (a warm start; the LOS flags of
// the links come from that prediction and the obstacle map, never from the truth).
//
// `ekf` — an iterated extended Kalman filter in information form (chosen over a UKF: the
// state has 2(N−1) components and the measurements N(N+1)/2, so a UKF's 2n+1 sigma points
// through every measurement cost O(n·m) per step against the IEKF's O(m + n³), and the
// Gauss–Newton iterations handle the range/bearing non-linearity that a single EKF update
// linearizes badly at short distances):
//   predict  θ⁻ = θ⁺ + u (the commands the user sent), turned into the new frame (UAV 1's
//            commanded position defines it), P⁻ = P⁺ + Q,
//            Q = σ_a² I + (σ_a/d1)² v vᵀ, v = (p_i⊥)_i   (each UAV's actuation error, and the
//            frame's rotation by UAV 1's lateral error, δψ ≈ w/d1, common to all UAVs);
//   update   Gauss–Newton on ½‖θ − θ⁻‖²_{P⁻⁻¹} + ½ Σ r_l²  (r_l the whitened residuals of the
//            measurements, as the localizer's), 3 iterations, innovations beyond 5 σ gated
//            out (NLOS outliers the predicted LOS flags missed); P⁺ = (P⁻⁻¹ + Hᵀ W H)⁻¹.
//   A UAV that a step's links cannot fix is carried by the prediction, its covariance grows
//   by Q, and the step is counted unobservable — never dropped.
//   Initialization: the snapshot ML at k = 0 started from the launch formation θ⁽⁰⁾ (the
//   paper's θ̂⁽⁻¹⁾ = θ⁽⁰⁾; also the prior of the reflection), P = κ(θ̂).
// Its bound, the posterior CRLB (Tichavský et al. 1998) for this random-walk model:
//   J_k = (Q + J_{k−1}⁻¹)⁻¹ + J_z(θ_k),   J_0 = J_z(θ_0),
// J_z the Fisher information of the step's measurements at the true state (crlb.h); the
// estimator reports tr(J_k⁻¹) each step (EstimateInfo::bound_trace).
// Range-limited swarms (EkfSolver::sparse; automatic from 800 unknowns): the information Y
// is kept on F, the chordal fill of the pairs within the sensing range + a margin under a
// METIS ordering (sparse.h). The exact prediction (Y⁻¹ + Q)⁻¹ is dense; it is replaced by the
// information of the maximum-determinant completion of (Y⁻¹ + Q) given on F — the Gaussian
// nearest to the exact prediction in Kullback–Leibler divergence among those with pattern F,
// exact in every covariance entry on F (each UAV's block, each measured pair's cross block,
// which is all the gate reads). The update is the same Gauss–Newton on sparse matrices
// (stopped once a step is below 0.03 σ RMS; the last iterate's factor is the posterior's).
// Links off F (a pair closed in beyond the margin) are left out while they are ≤ 1 % of the
// step's links; beyond that F is chosen again and Y moved onto it through the selected
// inverse of a factor holding both patterns. The bound runs the same projected recursion
// (so on this path it is the bound of that recursion, not the exact PCRLB). Measured against
// the exact filter on the same draws (2-D, hybrid, 5 m grid, 20 m range): N = 300 RMSE
// +3 %, N = 1000 +8 %; the bound 2–4 % lower.
#include <memory>
#include <random>
#include <vector>

#include "skein/bounds/crlb.h"
#include "skein/core/frame.h"
#include "skein/sensing/measurement.h"

namespace skein {

class SupernodalCholesky;

/// What an estimator learns about one step.
struct EstimateInfo {
  bool unobservable = false;  ///< some UAV was not fixed by this step's links
  double bound_trace = -1.0;  ///< tr of the estimator's bound at this step (−1: none)
};

/// The inputs of one estimation step.
struct EstimatorInput {
  const Points& truth;        ///< D × (N+1) true positions, relative frame: the `crlb` oracle
                              ///< uses all of it, the others only columns 0, 1 (the known nodes)
                              ///< and, for the bound, the truth
  const RelativeFrame& frame; ///< this step's relative frame (world ↔ relative)
  const Measurements* z = nullptr;   ///< this step's measurements (relative frame), ml/ekf
  const Points* commands = nullptr;  ///< D × N steps sent at k − 1 (previous frame); null at k = 0
  /// A walking user's own step since k − 1 in the previous frame (it knows where it walks);
  /// null for a static user. The prediction moves the origin by it.
  const Vec* user_motion = nullptr;
};

/// A position estimator of the closed loop. One instance per Monte Carlo trial.
class Estimator {
 public:
  virtual ~Estimator() = default;
  /// Starts a trial at the D × (N+1) relative positions θ⁽⁰⁾.
  virtual void reset(const Points& initial) = 0;
  /// θ̂⁽ᵏ⁾: D × (N+1) in the relative frame (columns 0 and 1 exact).
  virtual Points estimate(const EstimatorInput& in, std::mt19937_64& rng, EstimateInfo* info) = 0;
};

/// The paper's model (`estimator: crlb`).
class CrlbEstimator final : public Estimator {
 public:
  /// `min_link_m`: links of the previous estimate shorter than this are left out of J.
  CrlbEstimator(const SensorModel& model, std::vector<Box> obstacles, double sigma_max_m = 100.0,
                double min_link_m = 1e-9);
  ~CrlbEstimator() override;
  CrlbEstimator(CrlbEstimator&&) noexcept;
  CrlbEstimator& operator=(CrlbEstimator&&) noexcept;
  void reset(const Points& initial) override;
  Points estimate(const EstimatorInput& in, std::mt19937_64& rng, EstimateInfo* info) override;

 private:
  SensorModel model_;
  std::vector<Box> obstacles_;
  double sigma_max_;
  double min_link_m_;
  Points previous_;
  Gauge gauge_;
  Eigen::VectorXd noise_;
  /// Range-limited large swarms: a supernodal sparse Cholesky (CHOLMOD, sparse.h) kept between
  /// steps, its symbolic analysis reused while J's pattern stays the same.
  std::unique_ptr<SupernodalCholesky> sparse_;
};

/// Snapshot ML on every step (`estimator: ml`).
class MlEstimator final : public Estimator {
 public:
  MlEstimator(const SensorModel& model, std::vector<Box> obstacles);
  void reset(const Points& initial) override;
  Points estimate(const EstimatorInput& in, std::mt19937_64& rng, EstimateInfo* info) override;

 private:
  SensorModel model_;
  std::vector<Box> obstacles_;
  Points previous_;
};

/// How the EKF stores its information: `dense` (the exact filter, P as a dense matrix, n³
/// per step), `sparse` (range-limited swarms: the information on a chordal pattern, see the
/// header), `automatic`: sparse from `sparse_min_parameters` unknowns when at most a quarter
/// of the pairs measure at the first step.
enum class EkfSolver { automatic, dense, sparse };

struct EkfOptions {
  double actuation_noise_m = 0.05;  ///< σ_a of the process model [m per step]
  int iterations = 3;               ///< Gauss–Newton iterations of the update
  double gate_sigma = 5.0;          ///< innovations beyond this many σ are rejected
  bool track_bound = true;          ///< run the posterior CRLB recursion beside the filter
  double sigma_max_m = 100.0;
  EkfSolver solver = EkfSolver::automatic;
  int sparse_min_parameters = 800;  ///< automatic: the sparse filter from this length of θ
  /// Sparse filter: the pattern holds every pair within the sensing range plus this margin
  /// [m] (at the positions where it was chosen), so that it is re-chosen only when a pair
  /// closes in by more than the margin.
  double pattern_margin_m = 2.0;
  /// Sparse filter: links off the pattern are left out of the update while they are at most
  /// this fraction of the step's links; beyond it the pattern is chosen again.
  double repattern_fraction = 0.01;
};

/// Iterated EKF in information form (`estimator: ekf`).
class EkfEstimator final : public Estimator {
 public:
  EkfEstimator(const SensorModel& model, std::vector<Box> obstacles, const EkfOptions& options = {});
  ~EkfEstimator() override;
  EkfEstimator(EkfEstimator&&) noexcept;
  EkfEstimator& operator=(EkfEstimator&&) noexcept;
  void reset(const Points& initial) override;
  Points estimate(const EstimatorInput& in, std::mt19937_64& rng, EstimateInfo* info) override;
  /// Covariance of the current estimate (gauge.size²); empty on the sparse path (use
  /// node_covariance()).
  const Eigen::MatrixXd& covariance() const { return covariance_; }
  /// Node n's D × D covariance block (zero rows for its known coordinates), either path.
  Eigen::MatrixXd node_covariance(int n) const;
  /// Whether the filter runs on the sparse path (decided at its first step).
  bool sparse() const { return sparse_ != nullptr; }
  /// Sparse path: how often the pattern was chosen (1 at the start, +1 per re-choice).
  int pattern_choices() const;

 private:
  struct Sparse;
  Points estimate_sparse(const EstimatorInput& in, EstimateInfo* info);
  std::unique_ptr<Sparse> sparse_;
  SensorModel model_;
  std::vector<Box> obstacles_;
  EkfOptions options_;
  Gauge gauge_;
  Points prior_;             ///< θ⁽⁰⁾ (reflection of the initial snapshot)
  Points state_;             ///< D × (N+1), relative frame
  Eigen::MatrixXd covariance_;
  Eigen::MatrixXd bound_;    ///< posterior CRLB information J_k
  bool started_ = false;
};

/// θ̂⁽ᵏ⁻¹⁾ moved by the commands and turned into the frame that UAV 1's commanded position
/// defines, with the known nodes of `known` (D × ≥2: user, UAV 1) put in place.
Points predict_positions(const Points& previous, const Points& commands, const Points& known,
                         const Vec* user_motion = nullptr);

}  // namespace skein
