#pragma once
// Closed-loop Monte Carlo simulation of joint localization and formation control
// (paper §II and §IV-B; docs/model.md).
//
// One trial, for k = 0..K:
//   1. the relative frame of the true positions: origin the user, +x toward UAV 1;
//      θ⁽ᵏ⁾ the true relative positions, metrics recorded (below);
//   2. the estimate θ̂⁽ᵏ⁾ (relative frame): an Estimator (estimation/estimator.h) receives
//      the measurements z⁽ᵏ⁾, drawn at the true relative positions with the true LOS flags
//      and delivered without them, the known nodes, the commands and the user's own motion;
//      the paper's model (estimation/paper_model.h) instead draws θ̂⁽ᵏ⁾ around the truth;
//      the posterior CRLB (bounds/posterior_crlb.h), when asked for, is fed the true
//      positions and the true links;
//   3. the controller turns θ̂⁽ᵏ⁾ and the targets θ* (a formation in the relative frame)
//      into nominal steps, expressed in the relative frame and executed by the UAVs in it
//      (they share its heading): the simulator maps them to the world, applies the safety
//      constraints there on the true positions (proximity sensing; obstacles are
//      axis-aligned boxes in the world) and moves the UAVs, each by u + N(0, σ_a² I)
//      (control.actuation_noise_m).
// Metrics over N_MC trials:
//   RMSE⁽ᵏ⁾ = (1/N) Σ_i √( (1/N_MC) Σ_m ‖θ_im⁽ᵏ⁾ − θ*_i‖² )   (eq. (22), true positions, all N UAVs)
//   minimum inter-UAV distance and the number of steps with some d_ij < d_S; minimum obstacle
//   clearance and the steps with some clearance < d_O; steps whose FIM was floored.
// Determinism: trial m draws from its own generator seeded by (seed, m) and the trials are
// reduced in trial order, so a result is bit-identical whatever the thread count.
#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "skein/bounds/posterior_crlb.h"
#include "skein/control/controller.h"
#include "skein/estimation/estimator.h"
#include "skein/estimation/paper_model.h"
#include "skein/core/frame.h"
#include "skein/sensing/measurement.h"
#include "skein/io/scenario.h"
#include "skein/sim/central_unit.h"
#include "skein/sim/swarm.h"

namespace skein {

class ClosedLoop;

struct SimulationOptions {
  int threads = 0;             ///< worker threads; 0 = all cores
  bool record_trajectory = true;  ///< keep trial 0's trajectory
  /// Also keep its covariances (Trajectory::covariance): N node_covariance() calls per step.
  bool record_covariance = false;
  double convergence_m = 5.0;  ///< a UAV has converged when it ends within this of its target [m]
  /// Called after each finished trial with (finished, total); from worker threads, serialized.
  std::function<void(int, int)> progress;
  /// The caller's estimator, one per trial (called from worker threads); unset: the
  /// scenario's (ClosedLoop).
  std::function<std::unique_ptr<Estimator>(const Scenario&)> estimator;
  /// Called at every step k = 0..K of every trial, after the step's estimate (before its
  /// control), with (trial, loop); from the trial's worker thread. Unset: none.
  std::function<void(int, const ClosedLoop&)> on_step;
};

/// Trial 0's trajectory in the world frame, one entry per step k = 0..K, with R⁽ᵏ⁾, p_0⁽ᵏ⁾
/// step k's relative frame (p_rel = R (p_world − p_0)):
///   truth, estimate  D × N true and estimated UAV positions (p = Rᵀ θ + p_0);
///   target           D × N targets where step k's frame puts them: Rᵀ θ*_i + p_0;
///   user             the user's true position p_0⁽ᵏ⁾ (it walks where it walks);
///   formation_rmse_m the trial's formation error, eq. (22) for one trial:
///                    (1/N) Σ_i ‖θ_i − θ*_i‖ (true positions, current targets);
///   covariance       (SimulationOptions::record_covariance) D·D × N, column i − 1 UAV i's
///                    world covariance Σ_w = Rᵀ Σ R of its estimate (column-major), Σ the
///                    estimator's node_covariance (for the paper's model the κ its draw used);
///                    0 × 0 when the estimator keeps none.
struct Trajectory {
  std::vector<Points> truth;
  std::vector<Points> estimate;
  std::vector<Points> target;
  std::vector<Vec> user;
  std::vector<double> formation_rmse_m;
  std::vector<Eigen::MatrixXd> covariance;
};

struct SimulationResult {
  std::vector<double> rmse_m;          ///< RMSE⁽ᵏ⁾, k = 0..K
  /// Estimation error per step: √( (1/N_MC) Σ_m (1/N_u) Σ_{i≥2} ‖θ̂_im − θ_im‖² ), the
  /// quantity the CRLB's RMSE √(tr κ / N_u) bounds.
  std::vector<double> estimation_rmse_m;
  /// Monte Carlo standard error of estimation_rmse_m (from the spread over trials).
  std::vector<double> estimation_rmse_se_m;
  /// √( (1/N_MC) Σ_m tr J_k⁻¹ / N_u ): the posterior CRLB (`ekf` with simulation.bound); empty if none.
  std::vector<double> bound_rmse_m;
  /// Per step the NEES per coordinate, Σ_m Σ_{i≥2} e_iᵀ P_i⁻¹ e_i / Σ_m Σ_{i≥2} f_i (f_i UAV i's
  /// free coordinates): 1 where the claimed covariances are the errors'; its χ² 95 % band is
  /// 1 ± 1.96 √(2 / nees_dof[k]) (0 with nees_dof 0 at a step where no UAV has a covariance).
  /// Empty when the estimator gives no covariance.
  std::vector<double> nees;
  std::vector<double> nees_dof;  ///< per step Σ_m Σ_{i≥2} f_i, the χ²'s degrees of freedom
  double final_rmse_m = 0.0;           ///< RMSE⁽ᴷ⁾
  double min_separation_m = 0.0;       ///< over all trials and steps (UAV pairs)
  long separation_violations = 0;      ///< steps (summed over trials) with some d_ij < d_S
  double min_clearance_m = 0.0;        ///< over all trials, steps, UAVs and obstacles (+inf without obstacles)
  long clearance_violations = 0;       ///< steps with some clearance < d_O
  long unobservable_steps = 0;         ///< steps whose Fisher information was floored
  int trials = 0;
  int steps = 0;
  int not_converged_trials = 0;        ///< trials with some UAV ending beyond convergence_m
  std::vector<int> not_converged_uavs; ///< per UAV (index i−1): trials in which it did not converge
  ControlStats control;                ///< summed over trials
  double seconds = 0.0;                ///< wall time
  int threads = 1;                     ///< threads used
  Trajectory trajectory;               ///< trial 0 (when recorded)
  Points targets_world;                ///< D × N targets mapped to the world with the start frame
                                       ///< (Trajectory::target: with each step's frame)
};

/// One trial's raw record: the unit of work of simulate() and of a sweep (sim/sweep.h), and
/// everything the reduction over trials needs. A trial depends only on (scenario, trial): its
/// generator is seeded by (simulation.seed, trial).
struct TrialRecord {
  int trial = 0;
  std::vector<double> err2;   ///< (K+1) × N, row-major in k: ‖θ_i − θ*_i‖² per step and UAV
  std::vector<double> est2;   ///< K+1: (1/N_u) Σ_{i≥2} ‖θ̂_i − θ_i‖²
  std::vector<double> bound;  ///< K+1: tr J_k⁻¹ / N_u; empty when the posterior CRLB does not run
  /// K+1: Σ_{i≥2} e_iᵀ P_i⁻¹ e_i (the NEES of UAVs 2…N against the estimator's node
  /// covariances, over their free coordinates) and the count of those coordinates; empty when
  /// the estimator gives no covariance.
  std::vector<double> nees, nees_dof;
  double min_separation_m = std::numeric_limits<double>::infinity();
  long separation_violations = 0;
  double min_clearance_m = std::numeric_limits<double>::infinity();
  long clearance_violations = 0;
  long unobservable_steps = 0;
  std::vector<char> not_converged;  ///< N flags: UAV i+1 ended beyond SimulationOptions::convergence_m
  ControlStats control;
  Trajectory trajectory;  ///< when recorded
};

/// Flies trial `trial` of the scenario (options: estimator, on_step, convergence_m).
/// Precondition: validate_navigation (io/scenario.h) passed.
TrialRecord run_trial(const Scenario& scenario, int trial, const SimulationOptions& options = {},
                      bool record_trajectory = false);

/// Reduces trial records into a SimulationResult. Records may arrive in any order; each is kept
/// until the trials before it have arrived and they are merged strictly in trial order 0, 1, …
/// (so the sums, and hence the result, are bit-identical however the trials were distributed).
class TrialReducer {
 public:
  explicit TrialReducer(const Scenario& scenario);
  /// Trials merged so far (0, 1, …, merged() − 1).
  int merged() const { return next_; }
  /// Keeps the record, then merges what is in order. std::invalid_argument for a trial out of
  /// range, one already received, or a record of another size.
  void add(TrialRecord record);
  /// The result over scenario.simulation.trials trials (std::logic_error if some are missing);
  /// `seconds` and `threads` are the caller's. Moves the reduction out: call it once.
  SimulationResult finish();

 private:
  void merge(TrialRecord& record);

  int n_ = 0, steps_ = 0, trials_ = 0, next_ = 0;
  SimulationResult r_;
  std::vector<double> sum_err2_, sum_est2_, sum_est4_, sum_bound_, sum_nees_, sum_nees_dof_;
  std::vector<std::unique_ptr<TrialRecord>> pending_;  ///< received, not yet merged
};

/// One trial of the closed loop, step by step (setup → step → done?):
///   ClosedLoop loop(scenario, trial);   // step k = 0 observed: frame, truth, estimate
///   while (!loop.done()) loop.step();   // control from θ̂⁽ᵏ⁾, move, observe step k + 1
/// The world side is a Swarm (sim/swarm.h), the user's side a CentralUnit
/// (sim/central_unit.h): the swarm's measurements go to the central unit's estimator, its
/// commands back to the swarm, the true positions to its controller as proximity sensing.
/// The loop owns its scenario. The estimator and the controller are the caller's when given,
/// otherwise the scenario's (simulation.estimator: make_estimator, or the paper's model —
/// an oracle drawn around the truth on the world side; the controller from `control`). The
/// posterior CRLB runs when the scenario's estimator is `ekf` and simulation.bound is set,
/// whoever supplies the estimator.
/// Precondition: validate_navigation (io/scenario.h) passed.
/// The closed loop's time by part, summed over its steps [s].
struct LoopTimes {
  double measure_s = 0.0;   ///< the world side: the links, their LOS and the measurements
  double estimate_s = 0.0;  ///< the estimator (or the paper model's draw)
  double bound_s = 0.0;     ///< the posterior CRLB beside a tracker
  double control_s = 0.0;   ///< the controller's safe steps and the UAVs' move
};

class ClosedLoop {
 public:
  ClosedLoop(Scenario scenario, int trial, std::unique_ptr<Estimator> estimator = nullptr,
             std::unique_ptr<Controller> controller = nullptr);
  ~ClosedLoop();
  ClosedLoop(ClosedLoop&&) noexcept;
  ClosedLoop& operator=(ClosedLoop&&) noexcept;

  /// Control from the current estimate, world update, then frame and estimate of k + 1.
  void step();
  bool done() const { return k_ >= steps_; }
  int k() const { return k_; }
  /// D × (N+1) true positions in the world (column 0 the user).
  const Points& world() const { return swarm_->world(); }
  /// This step's relative frame and the true and estimated positions in it.
  const RelativeFrame& frame() const { return swarm_->frame(); }
  const Points& truth() const { return swarm_->truth(); }
  const Points& estimate() const { return estimate_; }
  /// Node n's D × D covariance at this step (relative frame): the estimator's
  /// node_covariance, or under the paper's model the κ its draw used (PaperModel); empty if
  /// none is kept.
  Eigen::MatrixXd node_covariance(int n) const;
  /// What the estimator received at this step (EstimatorInput; empty under the paper's model):
  /// the measurements, the known nodes, the steps sent at k − 1 (null at k = 0) and a walking
  /// user's own step (null at k = 0 or static).
  const Received& received() const { return swarm_->received(); }
  const Points& known() const { return swarm_->known(); }
  const Points* commands() const { return central_->commands(); }
  const Vec* user_motion() const { return swarm_->user_motion(); }
  /// Some UAV was not fixed by this step's links (the estimator floored or carried it).
  bool unobservable() const { return unobservable_; }
  /// tr J_k⁻¹ of the posterior CRLB at this step, −1 if it does not run.
  double bound_trace() const { return bound_trace_; }
  const ControlStats& control_stats() const { return stats_; }
  const Scenario& scenario() const { return scenario_; }
  const CentralUnit& central_unit() const { return *central_; }
  /// Where the loop's time went since its construction, part by part (steady clock).
  const LoopTimes& times() const { return times_; }

 private:
  void observe();

  Scenario scenario_;
  std::unique_ptr<Swarm> swarm_;
  std::unique_ptr<CentralUnit> central_;
  std::unique_ptr<PaperModel> paper_;      ///< the paper's model, when no estimator
  std::unique_ptr<PosteriorCrlb> bound_;   ///< null unless the bound runs
  Points estimate_;
  bool unobservable_ = false;
  ControlStats stats_;
  double bound_trace_ = -1.0;
  LoopTimes times_;
  int k_ = 0;
  int steps_ = 0;
};

/// One step's metrics of simulate() from the loop's state (true positions in the world and
/// the relative frame; eq. (22) and the safety distances).
struct StepMetrics {
  double estimation_error2 = 0.0;  ///< (1/N_u) Σ_{i≥2} ‖θ̂_i − θ_i‖²
  double min_separation_m = 0.0;   ///< min over UAV pairs of d_ij (+∞ for one UAV)
  double min_clearance_m = std::numeric_limits<double>::infinity();  ///< over UAVs and obstacles
};

/// The metrics of the loop's current step; `target_error2` (N entries, or null) receives
/// ‖θ_i − θ*_i‖² per UAV. Allocates nothing.
StepMetrics step_metrics(const ClosedLoop& loop, double* target_error2 = nullptr);

/// The estimator a scenario asks for (`simulation.estimator`: ml, ekf, smoother); null for `paper`,
/// which is not an estimator of the measurements (make_paper_model).
std::unique_ptr<Estimator> make_estimator(const Scenario& scenario);

/// The paper's model with the scenario's sensing, obstacles and d_S.
PaperModel make_paper_model(const Scenario& scenario);

/// The posterior CRLB with the scenario's sensing and actuation noise.
PosteriorCrlb make_posterior_crlb(const Scenario& scenario);

/// Runs scenario.simulation.trials trials of scenario.simulation.steps steps.
/// Precondition: validate_navigation (io/scenario.h) passed.
SimulationResult simulate(const Scenario& scenario, const SimulationOptions& options = {});

/// The summary of a simulation as JSON text indented by 2 (`summary.json` of `skein simulate`,
/// docs/cli.md): the scenario's name, model, policy, estimator and seed, the result's curves
/// (rmse_m, estimation_rmse_m, pcrlb_rmse_m when the bound ran) and counters; min_clearance_m
/// is null without obstacles.
std::string simulation_summary_json(const Scenario& scenario, const SimulationResult& result);

}  // namespace skein
