#pragma once
// Internal to the smoother and the EKF's launch (skein/estimation/smoother.h, ekf.h), not
// installed: the trajectory window — the last L epochs of the closed loop's model, the older
// ones marginalized into a prior — written once over a storage of its quadratic model.
//   Over the window's epochs j = 0 … w−1 (oldest first) it minimizes
//     ½‖θ_0 − μ‖²_Y + Σ_{j≥1} ½‖θ_j − A_j θ_{j−1} − c_j‖²_{Q_j⁻¹} + Σ_j Σ_l −ln f(z_l | θ_j),
//   the prior, the motion (θ_j⁻ = A_j θ_{j−1} + c_j the prediction of estimator.h) and each
//   epoch's measurements (the exact likelihood of residuals.h, Fisher information H_j and
//   descent b̄_j = −Hᵀr at its linearization point θ̄_j). The window owns the epochs and the
//   loop: the prediction of a new epoch, its LOS flags, relinearization, the cost, the
//   Gauss–Newton step control, the launch, marginalizing beyond the lag. The storage
//   (window_storage.h) owns the quadratic model M δ = r: how H_j, the prior and the motion
//   are kept, factored, solved, marginalized, and which covariance blocks it can return —
//   dense blocks (window_dense.h) or the chordal pattern of range-limited swarms
//   (window_chordal.h).
//   Step control: a Gauss–Newton step δ = M⁻¹ r that raises the exact cost is halved, at
//   most kHalvings times; else the estimates stay and the iterations end. They also end once
//   δᵀ r / (w n) < `tolerance` (n unknowns per epoch).
//   The launch (the first epochs, where the launch's 2 m spacing under ±40 % range noise is
//   where a linearization fails), one of two ways:
//   – snapshot: the first epoch at the snapshot ML started from the launch formation θ⁽⁰⁾,
//     and while no epoch has been marginalized every step relinearizes the whole window, then
//     runs again from the dead-reckoned trajectory (θ⁽⁰⁾ moved by the commands alone) and keeps
//     the lower cost: a snapshot that folds under the noise leaves its basin this way;
//   – reckoning: the first `launch_epochs` epochs are each linearized at the reckoning and the
//     window's model solved once per step (the sparse EKF's launch, ekf.h), unless the first
//     epoch's step refutes θ⁽⁰⁾ (launch_refuted): then the first epoch starts at the snapshot
//     ML from θ⁽⁰⁾ and Gauss–Newton follows.
//   After the launch, a window of L > 1 on a storage whose factor is incremental (a
//   relinearized epoch j refactors j … newest only) refines: the model's minimizer, then
//   only the epochs that moved more than `relinearize` RMS σ from their linearization point
//   are relinearized (iSAM2's fluid relinearization), and an oldest epoch the last step no
//   longer moved (`settled`) is marginalized early. Any other window (L = 1: the filter)
//   runs the step-controlled Gauss–Newton every epoch.
#include <Eigen/Core>
#include <deque>
#include <limits>
#include <memory>
#include <vector>

#include "skein/core/geometry.h"
#include "skein/estimation/estimator.h"
#include "skein/estimation/smoother.h"
#include "skein/sensing/measurement.h"

namespace skein {

class WindowStorage;

/// The links whose LOS state the prediction cannot tell: each node n is within
/// m_n = 2 `spread`_n of its predicted position (`spread`_n = √(tr P_nn), P its predicted
/// covariance), and a segment whose ends move by at most m keeps its state when it misses
/// every box grown by m (LOS) or meets one shrunk by m (NLOS: each of its points stays
/// inside). Otherwise the state is uncertain, and with it the link's σ0.
std::vector<char> uncertain_los(const Measurements& z, const Points& predicted, const std::vector<double>& spread,
                                const RelativeFrame& frame, const std::vector<Box>& boxes);

/// One epoch of the window (either storage; each keeps its own blocks beside it).
struct WindowEpoch {
  Points nodes;              ///< θ_j as D × (N+1) positions
  Eigen::VectorXd theta;     ///< θ_j
  Points predicted;          ///< the prediction at its arrival (where Q_j is taken)
  Points reckoned;           ///< the launch formation moved by the commands alone (dead reckoning)
  Measurements z;            ///< its links, LOS predicted; gated and left-out entries NaN
  /// Links whose LOS state the prediction cannot tell (uncertain_los), so neither their σ0:
  /// fitted in the reference form (residuals.h) at each linearization point, whose fixed point
  /// is unbiased whatever σ0, instead of the exact likelihood.
  std::vector<char> uncertain;
  /// Its measurements in the exact likelihood, or every range in the reference form at
  /// `predicted` (WindowPolicy::likelihood; set at each linearization).
  bool exact = true;
  Eigen::VectorXd offset;    ///< c_j of the motion from the epoch before (j ≥ 1)
  /// σ of Q_j, the motion's random walk from the epoch before [m] (j ≥ 1): the input's
  /// process_sigma_m, else σ_a, at least `process_noise_floor_m`.
  double process_sigma = 0.0;
  // The measurements linearized at θ̄_j (H_j is the storage's).
  Eigen::VectorXd at;        ///< θ̄_j
  Eigen::VectorXd descent;   ///< b̄_j
  double cost = 0.0;         ///< their −ln f at θ̄_j (up to a constant)
  std::vector<Eigen::MatrixXd> own;  ///< each node's block of H_j
};
using WindowEpochs = std::deque<WindowEpoch>;

/// How the window's first epochs are estimated (see the header).
enum class WindowLaunch { snapshot, reckoning };

/// The window's rules, resolved from SmootherOptions (or the EKF's) by its owner.
struct WindowPolicy {
  int lag = 20;                 ///< L ≥ 1
  int iterations = 2;           ///< Gauss–Newton steps per epoch ≥ 1
  WindowLaunch launch = WindowLaunch::snapshot;
  int launch_epochs = 20;       ///< reckoning: this many epochs at the reckoning
  /// snapshot: the window's L until its first marginalization, when larger than `lag` (the
  /// EKF's launch: the filter is the window with L = 1 after a launch of this many epochs).
  int launch_lag = 0;
  /// Each epoch's measurements in the exact likelihood (the smoother's). False, once the
  /// launch is over: every range weighted at its epoch's prediction — the reference form of
  /// residuals.h, as an EKF evaluates R(θ⁻) — the filter's, whose prior carries every past
  /// epoch's fit: the exact likelihood's ML shortens a range by O(σ0²), and a filter, which
  /// never refits the past, keeps that bias in its prior, where the reference form's fixed
  /// point is unbiased.
  bool likelihood = true;
};

/// The storage rule (takes_sparse_path, bounds/fisher.h) for a window launched at `launch`
/// whose first epoch is `first`: the chordal storage, or the dense one.
bool takes_chordal_storage(LinearSolver solver, int sparse_min_parameters, const Points& launch,
                           const EstimatorInput& first);

class TrajectoryWindow {
 public:
  /// On the chordal storage (`chordal`) or the dense one.
  TrajectoryWindow(const SensorModel& model, std::vector<Box> obstacles, const SmootherOptions& options,
                   const WindowPolicy& policy, bool chordal);
  /// `storage`: dense or chordal (make_dense_storage, make_chordal_storage).
  TrajectoryWindow(const SensorModel& model, std::vector<Box> obstacles, const SmootherOptions& options,
                   const WindowPolicy& policy, std::unique_ptr<WindowStorage> storage);
  ~TrajectoryWindow();
  TrajectoryWindow(TrajectoryWindow&&) noexcept;
  TrajectoryWindow& operator=(TrajectoryWindow&&) noexcept;

  void reset(const Points& launch);
  /// One epoch: the first starts the window, the others arrive; the oldest is marginalized
  /// beyond the lag; then the launch, the refinement or Gauss–Newton (see the header).
  void step(const EstimatorInput& in);
  /// step(), then the estimator's answer: the newest epoch's estimate, and in `info` whether
  /// it counts as unobservable.
  Points estimate(const EstimatorInput& in, EstimateInfo* info);
  /// The newest epoch's dense covariance; empty where the storage holds blocks only.
  const Eigen::MatrixXd& covariance() const;
  /// The storage's pattern choices (WindowStorage::pattern_choices).
  int pattern_choices() const;

  const WindowEpochs& epochs() const { return epochs_; }
  const Gauge& gauge() const { return gauge_; }
  WindowStorage& storage() { return *storage_; }
  const WindowStorage& storage() const { return *storage_; }
  /// Whether a factor needed a ridge to be definite in the last step.
  bool degenerate() const;
  /// The newest epoch counts as unobservable: degenerate(), or a node its links leave weaker
  /// than 1/σ_max² (the EKF's rule, estimator.h).
  bool unobservable() const;
  /// Node n's D × D block of the newest epoch's marginal covariance (zero rows for its known
  /// coordinates; zero before the first step).
  Eigen::MatrixXd node_covariance(int n) const;

  // The parts of a step, for the tests.
  void start(const EstimatorInput& in);
  void arrive(const EstimatorInput& in);
  void marginalize_oldest();
  void relinearize(std::size_t j);  ///< epoch j's measurements at its θ_j
  void relinearize_all();
  /// The window's cost at the current estimates (each epoch linearized at them).
  double cost() const;
  /// r = −∇ of the model at the current estimates, the epochs stacked oldest first.
  Eigen::VectorXd descent() const;
  /// θ_j ← `theta` (and its positions).
  void set(std::size_t j, const Eigen::VectorXd& theta);

 private:
  static constexpr double kUnmeasured = std::numeric_limits<double>::infinity();  ///< no step taken yet
  static constexpr int kHalvings = 4;  ///< step halvings before a Gauss–Newton step is refused
  static constexpr int kRestartIterations = 10;  ///< Gauss–Newton steps of the restart from the reckoning

  Eigen::VectorXd stacked_theta() const;
  void set_stacked(const Eigen::VectorXd& theta);
  double optimize(int iterations);
  void restart_from_reckoning(double cost);
  void refine(int iterations);
  void launch_at_reckoning(const EstimatorInput& in);
  void start_from_snapshot(const EstimatorInput& in);
  bool launching() const;
  int current_lag() const;

  SensorModel model_;
  std::vector<Box> obstacles_;
  SmootherOptions options_;
  WindowPolicy policy_;
  std::unique_ptr<WindowStorage> storage_;
  Gauge gauge_;
  Points launch_;                    ///< θ⁽⁰⁾
  WindowEpochs epochs_;
  bool marginalized_ = false;        ///< an epoch has been marginalized since the start
  int launch_left_ = 0;              ///< reckoning: launch epochs still to come
  double oldest_step_ = kUnmeasured;  ///< the oldest epoch's move in the last step [m]
};

}  // namespace skein
