#pragma once
// Internal to the smoother (skein/estimation/smoother.h), not installed: its window of epochs
// with each epoch's linearization and its block of the factor, kept from one epoch to the next
// so that a step refactors only the blocks that changed (iSAM2's incremental idea on a chain).
//   The window's quadratic model: the measurements of epoch j linearized at θ̄_j (residuals.h,
//   the exact likelihood: Fisher information H_j, descent b̄_j = −Hᵀr), the prior
//   ½ θ_0ᵀ Y θ_0 − ηᵀ θ_0 and the motion ½ ‖θ_j − A_j θ_{j−1} − c_j‖²_{Q_j⁻¹} exact. Its minimizer
//   solves M θ = b, M block tridiagonal, one block per epoch:
//     M_jj = H_j + (j = 0 ? Y : Q_j⁻¹) + A_{j+1}ᵀ Q_{j+1}⁻¹ A_{j+1},   M_{j,j−1} = −Q_j⁻¹ A_j,
//     b_j  = H_j θ̄_j + b̄_j + (j = 0 ? η : Q_j⁻¹ c_j) − (Q_{j+1}⁻¹ A_{j+1})ᵀ c_{j+1}.
//   Factor, oldest first: S_0 = M_00;  X_j = L_{j−1}⁻¹ M_{j,j−1}ᵀ,  S_j = M_jj − X_jᵀ X_j = L_j L_jᵀ,
//     y_j = L_j⁻¹ (b_j − X_jᵀ y_{j−1}). Block j depends on the epochs ≤ j only: a new
//     linearization of epoch j refactors j … newest, a new epoch the two newest.
//   Solve, newest first: θ_j = L_j⁻ᵀ (y_j − X_{j+1} θ_{j+1}); S_newest⁻¹ is the newest epoch's
//     marginal covariance.
//   Marginalizing the oldest epoch with its factor leaves every other block as it is:
//     Y ← Q_1⁻¹ − X_1ᵀ X_1 (= (A_1 (M_00 − A_1ᵀ Q_1⁻¹ A_1)⁻¹ A_1ᵀ + Q_1)⁻¹ by Woodbury),
//     η ← Q_1⁻¹ c_1 − X_1ᵀ y_0.
#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <deque>
#include <vector>

#include "skein/core/geometry.h"
#include "skein/estimation/estimator.h"
#include "skein/estimation/smoother.h"
#include "skein/sensing/measurement.h"

namespace skein {

/// The links whose LOS state the prediction cannot tell: each node n is within
/// m_n = 2 `spread`_n of its predicted position (`spread`_n = √(tr P_nn), P its predicted
/// covariance), and a segment whose ends move by at most m keeps its state when it misses
/// every box grown by m (LOS) or meets one shrunk by m (NLOS: each of its points stays
/// inside). Otherwise the state is uncertain, and with it the link's σ0.
std::vector<char> uncertain_los(const Measurements& z, const Points& predicted, const std::vector<double>& spread,
                                const RelativeFrame& frame, const std::vector<Box>& boxes);

/// One epoch of the window.
struct SmootherEpoch {
  Points nodes;              ///< θ_j as D × (N+1) positions
  Eigen::VectorXd theta;     ///< θ_j
  Points reckoned;           ///< the launch formation moved by the commands alone (dead reckoning)
  Measurements z;            ///< its links, LOS predicted, gated entries NaN
  /// Links whose LOS state the prediction cannot tell (uncertain_los), so neither their σ0:
  /// fitted in the reference form (residuals.h) at each linearization point, whose fixed point
  /// is unbiased whatever σ0, instead of the exact likelihood.
  std::vector<char> uncertain;
  // The motion from the epoch before: θ_j = A θ_{j−1} + c + w, A = R on each UAV,
  // w ~ N(0, Q), Q = σ² (I + v vᵀ / d1²).
  Eigen::MatrixXd rotation;  ///< R (D × D)
  Eigen::VectorXd offset;    ///< c
  Eigen::VectorXd v;         ///< the frame's rotation direction (bounds/information_chain.h)
  double d1 = 1.0;
  Eigen::MatrixXd qi, qi_a, a_qi_a;  ///< Q⁻¹, Q⁻¹ A, Aᵀ Q⁻¹ A
  // The measurements linearized at θ̄_j.
  Eigen::VectorXd at;        ///< θ̄_j
  Eigen::MatrixXd fisher;    ///< H_j
  Eigen::VectorXd descent;   ///< b̄_j
  double cost = 0.0;         ///< their −ln f at θ̄_j (up to a constant)
  std::vector<Eigen::MatrixXd> own;  ///< each node's block of H_j
  // Its block of the factor.
  Eigen::MatrixXd lower;            ///< L_j: S_j = L_j L_jᵀ
  Eigen::MatrixXd x;                ///< X_j (j ≥ 1)
  Eigen::VectorXd y;                ///< y_j = L_j⁻¹ (b_j − X_jᵀ y_{j−1})
};

class SmootherWindow {
 public:
  SmootherWindow(const SensorModel& model, std::vector<Box> obstacles, const SmootherOptions& options);
  void reset(const Points& launch);
  /// One epoch: the first starts the window, the others arrive; then the window is trimmed
  /// and optimized (the whole window while the launch is in it, incrementally after).
  void step(const EstimatorInput& in);

  const std::deque<SmootherEpoch>& epochs() const { return epochs_; }
  const Gauge& gauge() const { return gauge_; }
  const SmootherOptions& options() const { return options_; }
  const Eigen::MatrixXd& covariance() const { return covariance_; }
  /// Whether a block of the factor needed a ridge to be definite since the last step.
  bool degenerate() const { return degenerate_; }
  /// The newest epoch counts as unobservable: degenerate(), or a node its links leave weaker
  /// than 1/σ_max² (the EKF's rule, estimator.h).
  bool unobservable() const;
  /// Node n's D × D block of covariance() (zero rows for its known coordinates; zero before
  /// the first step).
  Eigen::MatrixXd node_covariance(int n) const;

  // The parts of a step, for the tests.
  void start(const EstimatorInput& in);
  void arrive(const EstimatorInput& in);
  void marginalize_oldest();
  void relinearize(std::size_t j);  ///< epoch j's measurements at its θ_j
  void relinearize_all();
  void factor();                    ///< the blocks from the first changed one to the newest
  /// The window's cost at the current estimates (each epoch linearized at them).
  double cost() const;
  /// r = b − M θ at the current estimates: the model's −gradient there.
  std::vector<Eigen::VectorXd> descent() const;
  /// The model's minimizer M⁻¹ b from the factor (factor() first), per epoch.
  std::vector<Eigen::VectorXd> solve() const;
  /// S_j⁻¹ from the factor: for the newest epoch, its marginal covariance.
  Eigen::MatrixXd block_inverse(std::size_t j) const;
  /// M assembled dense (the tests' reference).
  Eigen::MatrixXd hessian() const;
  /// θ_j ← `theta` (and its positions).
  void set(std::size_t j, const Eigen::VectorXd& theta);

 private:
  Eigen::MatrixXd diagonal(std::size_t j) const;  ///< M_jj
  Eigen::VectorXd rhs(std::size_t j) const;       ///< b_j
  double rms_sigma() const;                       ///< √(tr P / n) of the newest epoch
  double optimize(int iterations);
  void restart_from_reckoning(double cost);
  void refine(int iterations);

  SensorModel model_;
  std::vector<Box> obstacles_;
  SmootherOptions options_;
  Gauge gauge_;
  Points launch_;                    ///< θ⁽⁰⁾
  std::deque<SmootherEpoch> epochs_;
  Eigen::MatrixXd prior_information_;  ///< Y
  Eigen::VectorXd prior_linear_;       ///< η
  Eigen::MatrixXd covariance_;         ///< the newest epoch's marginal covariance
  std::size_t dirty_ = 0;              ///< the first block of the factor to recompute
  bool launch_in_window_ = true;       ///< no epoch marginalized yet
  double oldest_step_;                 ///< the oldest epoch's move in the last step [m]
  bool degenerate_ = false;
};

}  // namespace skein
