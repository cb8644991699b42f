#pragma once
// `estimator: ekf` — an iterated extended Kalman filter: the fixed-lag smoother's trajectory
// window (smoother.h, src/estimation/window.h) with L = 1, so that the whole past is the
// prior of the newest epoch and nothing behind it is relinearized. (Chosen over a UKF: the
// state has 2(N−1) components and the measurements N(N+1)/2, so a UKF's 2n+1 sigma points
// through every measurement cost O(n·m) per step against the IEKF's O(m + n³), and the
// Gauss–Newton iterations handle the range/bearing non-linearity that a single EKF update
// linearizes badly at short distances.)
//   predict  θ⁻ = θ⁺ + u (the commands the user sent), turned into the new frame (UAV 1's
//            commanded position defines it): θ⁻ = A θ⁺ + c; the prior of the new epoch is
//            N(θ⁻, P⁻), P⁻ = A P⁺ Aᵀ + Q, Q the random walk's process noise
//            (bounds/posterior_crlb.h: each UAV's actuation error and the frame's rotation);
//   update   Gauss–Newton on ½‖θ − θ⁻‖²_{P⁻⁻¹} + ½ Σ r_l² (r_l the whitened residuals of
//            the measurements, each range's σ taken at the prediction θ⁻ — the reference form
//            of estimation/residuals.h, whose fixed point is unbiased where the exact
//            likelihood's ML shortens every range and a filter would keep that bias in its
//            prior), at most `iterations` steps under the window's step control (a step that
//            raises the cost is halved), stopped once δᵀ A δ / n < `tolerance`
//            (A = P⁻⁻¹ + Hᵀ W H, n the unknowns). Innovations beyond `gate_sigma` σ of their
//            predicted spread are gated out once, when the epoch arrives (NLOS outliers the
//            predicted LOS flags missed). P⁺ = A⁻¹ from the last factor. The LOS flags of the
//            links are predicted from θ⁻ and the obstacle map (estimator.h), never taken
//            from the truth. The motion's Jacobian A is the frame's turn R on each UAV, so
//            the prior's weak direction — the frame's heading, when UAV 1 is near the user —
//            is carried into the new frame with the estimate.
//   A UAV that a step's links cannot fix is carried by the prediction, its covariance grows
//   by Q, and the step is counted unobservable — never dropped.
//   Initialization: the snapshot ML at k = 0 started from the launch formation θ⁽⁰⁾ (the
//   paper's θ̂⁽⁻¹⁾ = θ⁽⁰⁾; also the prior of the reflection), with a 1/σ_max² prior.
//   The launch (dense storage): a filter never relinearizes the past, and the launch — UAVs
//   a couple of metres apart under ±40 % range noise, the prior from one snapshot — is
//   where its linearization fails and the error it makes stays. So the window holds the
//   first `launch_epochs` epochs (the smoother's window over all of them, each step
//   relinearizing every epoch, with its restart from dead reckoning) before it shrinks to
//   L = 1; 0: the filter from the snapshot.
//   The launch (chordal storage): over the first `launch_epochs` epochs each update is
//   linearized at the reckoning θ̄_j — the launch formation θ⁽⁰⁾ moved by the commands alone
//   (θ̄_j = R_j θ̄_{j−1} + c_j, the prediction's map) — and solved once, the first epoch's
//   measurements alone at θ⁽⁰⁾. A Kalman filter with fixed linearization points ends at the
//   newest epoch of the window's least-squares solution, so each such epoch's estimate is a
//   Gauss–Newton step of the whole window so far from one trajectory, at the cost of one
//   filter step. The reckoning drifts from the truth by √k σ_a per UAV and by the frame's
//   turn, far less than the links' lengths over a launch, so it is a linearization point,
//   not a claim. Where the first epoch's step from θ⁽⁰⁾ refutes it (δᵀ A δ beyond
//   n + 5 √(2n), n the unknowns: χ²_n where θ⁽⁰⁾ is the truth; a launch formation the swarm
//   did not fly), the filter starts from the snapshot ML and its Gauss–Newton updates
//   instead.
// Its bound is the posterior CRLB of the same model (bounds/posterior_crlb.h), which the
// simulator runs beside it on the truth.
// Range-limited swarms (LinearSolver::sparse; automatic from `sparse_min_parameters` unknowns,
// the rule of takes_sparse_path): the window's chordal storage (src/estimation/window_chordal.h).
// The information Y is kept on the chordal fill F of the pairs within the sensing range + a
// margin, and each prediction is the maximum-determinant completion of (Y⁻¹ + Q) on F
// (bounds/posterior_crlb.h) — exact in every covariance entry on F (each UAV's block, each
// measured pair's cross block, which is all the gate reads). The update is the same
// Gauss–Newton, on one sparse factor. Links off F are left out while they are at most
// `repattern_fraction` of the step's links; beyond that F is chosen again and Y moved onto it
// through the selected inverse of a factor holding both patterns. EkfSparseMonteCarlo tests
// compare it with the exact filter.
#include <memory>
#include <vector>

#include "skein/bounds/crlb.h"
#include "skein/bounds/posterior_crlb.h"
#include "skein/core/frame.h"
#include "skein/core/geometry.h"
#include "skein/estimation/estimator.h"
#include "skein/sensing/measurement.h"

namespace skein {

class TrajectoryWindow;  // internal (src/estimation/window.h)

struct EkfOptions {
  double actuation_noise_m = PosteriorCrlbOptions{}.actuation_noise_m;  ///< σ_a of the process model [m per step]
  int iterations = 3;               ///< at most this many Gauss–Newton steps per update
  /// the update stops once a step δ has δᵀ A δ / n below this (A the information it was
  /// solved with, n the unknowns): a step under √tolerance = 0.01 σ in the RMS, far below
  /// the estimate's own error.
  double tolerance = 1e-4;
  double gate_sigma = 5.0;          ///< innovations beyond this many σ are rejected
  double sigma_max_m = CrlbOptions{}.sigma_max_m;  ///< eigenvalue floor 1/σ_max² of the information
  LinearSolver solver = LinearSolver::automatic;
  /// automatic: the sparse filter from this length of θ — the same crossover as the bound's
  /// (a sparse factor with its selected inverse against a dense n³ inverse).
  int sparse_min_parameters = CrlbOptions{}.sparse_min_parameters;
  ChordalPatternOptions pattern;    ///< the sparse filter's pattern
  /// The launch (see the header; ≥ 0): the dense storage holds the first this many epochs
  /// in its window, the chordal storage linearizes them at the reckoning.
  int launch_epochs = 20;
};

class EkfEstimator final : public Estimator {
 public:
  /// Throws std::invalid_argument for iterations < 1, launch_epochs < 0 or a negative noise.
  EkfEstimator(const SensorModel& model, std::vector<Box> obstacles, const EkfOptions& options = {});
  ~EkfEstimator() override;
  EkfEstimator(EkfEstimator&&) noexcept;
  EkfEstimator& operator=(EkfEstimator&&) noexcept;
  void reset(const Points& initial) override;
  Points estimate(const EstimatorInput& in, EstimateInfo* info = nullptr) override;
  /// Covariance of the current estimate (gauge.size²); empty on the sparse path (use
  /// node_covariance()).
  const Eigen::MatrixXd& covariance() const;
  /// Node n's D × D covariance block (zero rows for its known coordinates), either path.
  Eigen::MatrixXd node_covariance(int n) const override;
  /// Whether the filter runs on the sparse path (decided at its first step).
  bool sparse() const;
  /// Sparse path: how often the pattern was chosen (1 at the start, +1 per re-choice).
  int pattern_choices() const;

 private:
  SensorModel model_;
  std::vector<Box> obstacles_;
  EkfOptions options_;
  Points launch_;                        ///< θ⁽⁰⁾
  std::unique_ptr<TrajectoryWindow> w_;  ///< L = 1, on dense or chordal storage, from the first step
  bool sparse_ = false;                  ///< the chordal storage
};

}  // namespace skein
