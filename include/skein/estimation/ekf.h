#pragma once
// `estimator: ekf` — an iterated extended Kalman filter in information form (chosen over a
// UKF: the state has 2(N−1) components and the measurements N(N+1)/2, so a UKF's 2n+1 sigma
// points through every measurement cost O(n·m) per step against the IEKF's O(m + n³), and the
// Gauss–Newton iterations handle the range/bearing non-linearity that a single EKF update
// linearizes badly at short distances):
//   predict  θ⁻ = θ⁺ + u (the commands the user sent), turned into the new frame (UAV 1's
//            commanded position defines it), P⁻ = P⁺ + Q, Q the random walk's process noise
//            (bounds/posterior_crlb.h: each UAV's actuation error and the frame's rotation);
//   update   Gauss–Newton on ½‖θ − θ⁻‖²_{P⁻⁻¹} + ½ Σ r_l²  (r_l the whitened residuals of the
//            measurements, as the localizer's), at most `iterations` steps, stopped once a
//            step δ has δᵀ A δ / n < `tolerance` (A = P⁻⁻¹ + Hᵀ W H, n the unknowns), innovations
//            beyond `gate_sigma` σ gated out (NLOS outliers the predicted LOS flags missed);
//            P⁺ = (P⁻⁻¹ + Hᵀ W H)⁻¹ with H at the last linearization. The LOS flags of the links are predicted from θ⁻ and the
//            obstacle map (estimator.h), never taken from the truth. Each linearization
//            takes the prior carried along the iterate's turn about the user (the frame's
//            heading, its weakest direction when UAV 1 is near the user): mean and
//            information turned with UAVs 2…N, so that the prior's weak direction stays the
//            turn at the iterate and the sum with the new epoch's information does not
//            claim a heading neither holds (src/estimation/frame_turn.h).
//   A UAV that a step's links cannot fix is carried by the prediction, its covariance grows
//   by Q, and the step is counted unobservable — never dropped.
//   Initialization: the snapshot ML at k = 0 started from the launch formation θ⁽⁰⁾ (the
//   paper's θ̂⁽⁻¹⁾ = θ⁽⁰⁾; also the prior of the reflection), P = κ(θ̂).
//   The launch (dense path): a filter never relinearizes the past, and the launch — UAVs a
//   couple of metres apart under ±40 % range noise, the prior from one snapshot — is where
//   its linearization fails and the error it makes stays. So the first `launch_epochs`
//   epochs are estimated by the fixed-lag smoother's window over all of them
//   (estimation/smoother.h, each step relinearizing every epoch), and the filter starts from
//   the newest epoch's estimate and marginal covariance. 0: the filter from the snapshot.
//   The launch (sparse path): the window's dense blocks do not scale. Instead, over the
//   first `launch_epochs` epochs each update is linearized at the reckoning θ̄_j — the launch
//   formation θ⁽⁰⁾ moved by the commands alone (θ̄_j = R_j θ̄_{j−1} + c_j, the prediction's
//   map) — and solved once, the first epoch's measurements alone at θ⁽⁰⁾. A Kalman filter
//   with fixed linearization points ends at the newest epoch of the window's least-squares
//   solution, so each such epoch's estimate is a Gauss–Newton step of the whole window so
//   far from one trajectory, at the cost of one filter step. The reckoning drifts from the
//   truth by √k σ_a per UAV and by the frame's turn, far less than the links' lengths over
//   a launch, so it is a linearization point, not a claim. Where the first epoch's step
//   from θ⁽⁰⁾ refutes it (δᵀ A δ beyond n + 5 √(2n), n the unknowns: χ²_n where θ⁽⁰⁾ is the
//   truth; a launch formation the swarm did not fly), the filter starts from the snapshot
//   ML and its Gauss–Newton updates instead.
// Its bound is the posterior CRLB of the same model (bounds/posterior_crlb.h), which the
// simulator runs beside it on the truth.
// Range-limited swarms (LinearSolver::sparse; automatic from `sparse_min_parameters` unknowns):
// the information Y is kept on the chordal fill F of the pairs within the sensing range + a
// margin, and each prediction is the maximum-determinant completion of (Y⁻¹ + Q) on F
// (bounds/posterior_crlb.h) — exact in every covariance entry on F (each UAV's block, each
// measured pair's cross block, which is all the gate reads). The update is the same
// Gauss–Newton, on sparse matrices. Links off F are left out while they are at most
// `repattern_fraction` of the step's links; beyond that F is chosen again and Y moved onto it
// through the selected inverse of a factor holding both patterns. EkfSparseMonteCarlo tests
// compare it with the exact filter.
#include <memory>
#include <optional>
#include <vector>

#include "skein/bounds/crlb.h"
#include "skein/bounds/posterior_crlb.h"
#include "skein/core/frame.h"
#include "skein/core/geometry.h"
#include "skein/estimation/estimator.h"
#include "skein/sensing/measurement.h"

namespace skein {

class EkfInformation;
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
  /// The launch (see the header; ≥ 0): the dense path estimates the first this many epochs
  /// by the smoother's window, the sparse path linearizes them at the reckoning.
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
  Points start(const EstimatorInput& in, EstimateInfo* info);
  Points launch(const EstimatorInput& in, EstimateInfo* info);
  void update(const EstimatorInput& in, EstimateInfo* info);
  bool start_at_reckoning(const Points& launch, const Measurements& z, std::unique_ptr<EkfInformation>& information,
                          EstimateInfo* info);
  bool update_at_reckoning(const EstimatorInput& in, const Points& commands, const Points& predicted,
                           const Measurements& z, EstimateInfo* info);
  std::unique_ptr<EkfInformation> information_;  ///< dense or chordal (src/estimation/ekf_information.h)
  std::unique_ptr<TrajectoryWindow> launch_;     ///< the smoother's dense window while the launch lasts
  std::optional<Points> reckoned_;  ///< sparse path: the reckoning while the launch linearizes there
  int launch_left_ = 0;             ///< its epochs still to come
  SensorModel model_;
  std::vector<Box> obstacles_;
  EkfOptions options_;
  Gauge gauge_;
  Points prior_;             ///< θ⁽⁰⁾ (reflection of the initial snapshot)
  Points state_;             ///< D × (N+1), relative frame
};

}  // namespace skein
