#pragma once
// `estimator: smoother` — a fixed-lag smoother: the maximum a posteriori trajectory of the
// last L epochs, the older ones marginalized into a prior (the sliding-window idea of iSAM2
// and visual–inertial odometry, on the closed loop's model of ekf.h and
// bounds/posterior_crlb.h). Over the window's epochs j = k−L+1 … k it minimizes
//   ½‖θ_{k−L+1} − μ‖²_Y                                    (the prior of the older epochs)
//   + Σ_j ½‖θ_j − A_j θ_{j−1} − c_j‖²_{Q_j⁻¹}               (motion: the commands sent)
//   + Σ_j Σ_l −ln f(z_l | θ_j)                             (the measurements, eq. (8)–(11))
// where θ_j⁻ = A_j θ_{j−1} + c_j is the prediction of estimator.h (the commands, then the turn
// into the frame of UAV 1's commanded position: A_j the frame's rotation on each UAV), Q_j the
// random walk's process noise σ_a² I + (σ_a/d1)² v vᵀ (bounds/posterior_crlb.h), and f the
// sensing law's exact likelihood (Fisher scoring, estimation/residuals.h).
//   Gauss–Newton on the window: the normal equations are block tridiagonal (one block per
//   epoch), factored by a block Cholesky oldest first; the newest block's Schur complement is
//   the newest epoch's marginal information, whose inverse is the reported covariance. Each
//   epoch keeps its linearization and its block of the factor (src/estimation/window_dense.h).
//   While the launch is in the window (its first L epochs) every step relinearizes the whole
//   window, with step control on the exact cost and a restart from dead reckoning — the
//   launch's 2 m spacing is where a filter's linearization fails. After it, a step is
//   incremental: the new epoch's blocks, then only the epochs whose estimate moved more than
//   `relinearize` σ from their linearization point (iSAM2's fluid relinearization).
//   Each epoch's residuals are gated once, when it arrives (innovations beyond `gate_sigma`
//   σ of their predicted spread, as the EKF's), and keep that verdict in the window.
//   Marginalizing the oldest epoch uses its block of the factor: the prior of the next epoch
//   is its Schur complement, (A Λ⁻¹ Aᵀ + Q)⁻¹ with Λ the oldest epoch's information, and the
//   other blocks stay valid.
//   With σ_a = 0 the motion is exact and Q⁻¹ infinite: Q takes `process_noise_floor_m`
//   instead (a random walk of that size, far below the bound), so the window stays definite.
//   Initialization: the snapshot ML at k = 0 started from the launch formation θ⁽⁰⁾, as the
//   EKF's, with a 1/σ_max² prior.
// Range-limited swarms (`solver`; automatic from `sparse_min_parameters` unknowns, as the
// EKF): the window's blocks are kept on the chordal pattern F of the EKF's sparse path and the
// whole window is one sparse factor per Gauss–Newton step (src/estimation/window_chordal.h).
// Marginalizing the oldest epoch is then the sparse EKF's prediction (the maximum-determinant
// completion on F), the motion's Jacobian is the identity (the frame's per-step turn kept in
// the offsets, as the EKF's P⁻ = P⁺ + Q), the dense Q⁻¹ enters by Woodbury, and the window
// holds `sparse_lag` epochs, every one relinearized at each step. It starts at the launch
// formation θ⁽⁰⁾ with the prior N(θ⁽⁰⁾, σ_max² I); over the first `launch_epochs` epochs
// every epoch in the window is linearized at the reckoning (θ⁽⁰⁾ moved by the commands) and
// the window solved once — the sparse EKF's launch, whose reasons ekf.h gives — unless the
// first epoch's step refutes θ⁽⁰⁾; then it starts from the snapshot ML.
// Its bound is the posterior CRLB of the same model (bounds/posterior_crlb.h).
#include <memory>
#include <vector>

#include "skein/bounds/crlb.h"
#include "skein/bounds/posterior_crlb.h"
#include "skein/core/geometry.h"
#include "skein/estimation/estimator.h"
#include "skein/sensing/measurement.h"

namespace skein {

class TrajectoryWindow;  // internal (src/estimation/window.h)

struct SmootherOptions {
  int lag = 20;  ///< L: at most this many epochs relinearized together (≥ 1)
  /// Once the launch has left the window, an oldest epoch whose coordinates the last step
  /// moved by less than this fraction of the newest epoch's RMS σ (√(tr P / n)) is
  /// marginalized before the window is full: its linearization is final to well within the
  /// estimate's own error.
  double settled = 0.1;
  /// Once the launch has left the window, an epoch is relinearized only when its estimate has
  /// moved farther than this fraction of the RMS σ from where it was last linearized.
  double relinearize = 2.0;
  double actuation_noise_m = PosteriorCrlbOptions{}.actuation_noise_m;  ///< σ_a [m per step]
  /// σ of Q where σ_a is below it [m per step] (see the header).
  double process_noise_floor_m = 1e-4;
  int iterations = 2;       ///< at most this many Gauss–Newton steps over the window per epoch
  /// stop once a step δ has δᵀ A δ / (L n) below this (the EKF's rule over the window).
  double tolerance = 1e-4;
  double gate_sigma = 5.0;  ///< innovations beyond this many σ are rejected on arrival
  double sigma_max_m = CrlbOptions{}.sigma_max_m;  ///< prior 1/σ_max² at the start
  /// The window on dense blocks (`dense`), or on the EKF's chordal pattern (`sparse`, see the
  /// header); `automatic`: sparse from `sparse_min_parameters` unknowns when at most a
  /// quarter of the pairs measure at the first step (the EKF's rule).
  LinearSolver solver = LinearSolver::automatic;
  int sparse_min_parameters = CrlbOptions{}.sparse_min_parameters;
  /// The sparse window's L (≥ 1), in place of `lag`: its joint factor grows faster than
  /// its length, and this many epochs keep a step of a 1000-UAV swarm within the EKF's
  /// order of cost (bench/flight_bench.cpp).
  int sparse_lag = 2;
  /// The sparse window's Gauss–Newton steps per epoch (≥ 1), in place of `iterations`: each
  /// costs a factor of the whole window, and every epoch is relinearized at each of the
  /// `sparse_lag` steps it stays in it.
  int sparse_iterations = 1;
  ChordalPatternOptions pattern;  ///< the sparse window's pattern (the EKF's)
  /// The sparse window's launch (≥ 0): its first this many epochs are linearized at the
  /// reckoning, as the sparse EKF's launch (ekf.h), and the window solved once per step;
  /// 0: Gauss–Newton at the estimates from the first epoch on.
  int launch_epochs = 20;
};

class SmootherEstimator final : public Estimator {
 public:
  /// Throws std::invalid_argument for lag < 1, sparse_lag < 1, iterations < 1, sparse_iterations < 1, negative noises, a negative
  /// `settled` or `relinearize`.
  SmootherEstimator(const SensorModel& model, std::vector<Box> obstacles, const SmootherOptions& options = {});
  ~SmootherEstimator() override;
  SmootherEstimator(SmootherEstimator&&) noexcept;
  SmootherEstimator& operator=(SmootherEstimator&&) noexcept;
  void reset(const Points& initial) override;
  Points estimate(const EstimatorInput& in, EstimateInfo* info = nullptr) override;
  /// The newest epoch's marginal covariance (gauge.size²); empty before the first estimate
  /// and on the sparse path (use node_covariance()).
  const Eigen::MatrixXd& covariance() const;
  Eigen::MatrixXd node_covariance(int n) const override;
  /// Epochs in the window (≤ lag, or ≤ sparse_lag on the sparse path).
  int window() const;
  /// Whether the window runs on the sparse path (decided at its first step).
  bool sparse() const;

 private:
  SensorModel model_;
  std::vector<Box> obstacles_;
  SmootherOptions options_;
  Points launch_;
  std::unique_ptr<TrajectoryWindow> w_;  ///< on dense or chordal storage, from the first step
  bool sparse_ = false;                   ///< the chordal storage
};

}  // namespace skein
