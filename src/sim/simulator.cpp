#include "skein/sim/simulator.h"

#include <Eigen/Cholesky>
#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <exception>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <mutex>
#include <utility>
#include <random>
#include <thread>

#include "skein/estimation/ekf.h"
#include "skein/estimation/estimator.h"
#include "skein/estimation/ml.h"
#include "skein/estimation/smoother.h"
#include "skein/core/frame.h"
#include "skein/sensing/measurement.h"
#include "skein/sim/central_unit.h"
#include "skein/sim/reference.h"
#include "skein/sim/swarm.h"

namespace skein {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

/// Appends the loop's current step to `t` (Trajectory); `err2` the step's N ‖θ_i − θ*_i‖².
void record_step(const ClosedLoop& loop, const double* err2, const SimulationOptions& options, Trajectory& t) {
  const int n = loop.scenario().uav_count();
  const RelativeFrame& frame = loop.frame();
  t.truth.push_back(loop.world().rightCols(n));
  t.estimate.push_back(frame.to_world(loop.estimate()).rightCols(n));
  t.target.push_back(frame.to_world(loop.scenario().target));
  t.user.push_back(loop.world().col(0));
  double rmse = 0.0;
  for (int i = 0; i < n; ++i) rmse += std::sqrt(err2[i]);
  t.formation_rmse_m.push_back(rmse / n);
  if (!options.record_covariance) return;
  const Eigen::Index dim = frame.rotation.rows();
  Eigen::MatrixXd cov(dim * dim, n);
  for (int i = 1; i <= n; ++i) {
    const Eigen::MatrixXd c = loop.node_covariance(i);
    if (c.size() == 0) {
      cov.resize(0, 0);
      break;
    }
    const Eigen::MatrixXd w = frame.covariance_to_world(c);
    cov.col(i - 1) = Eigen::Map<const Eigen::VectorXd>(w.data(), w.size());
  }
  t.covariance.push_back(std::move(cov));
}

}  // namespace

/// Σ_{i≥2} e_iᵀ P_i⁻¹ e_i over each UAV's free coordinates (its covariance's positive
/// diagonal) and their count; (0, 0) when the estimator gives no covariance.
std::pair<double, int> nees_of(const ClosedLoop& loop) {
  const int n = loop.scenario().uav_count();
  double nees = 0.0;
  int dof = 0;
  for (int i = 2; i <= n; ++i) {
    const Eigen::MatrixXd p = loop.node_covariance(i);
    if (p.size() == 0) return {0.0, 0};
    std::array<Eigen::Index, 3> free{};
    Eigen::Index f = 0;
    for (Eigen::Index c = 0; c < p.rows(); ++c)
      if (p(c, c) > 0.0) free[static_cast<std::size_t>(f++)] = c;
    if (f == 0) continue;
    Eigen::Matrix3d pf = Eigen::Matrix3d::Identity();  // the free block, padded (fixed size: no allocation)
    Eigen::Vector3d e = Eigen::Vector3d::Zero();
    for (Eigen::Index a = 0; a < f; ++a) {
      e[a] = loop.estimate()(free[a], i) - loop.truth()(free[a], i);
      for (Eigen::Index b = 0; b < f; ++b) pf(a, b) = p(free[a], free[b]);
    }
    const Eigen::LDLT<Eigen::Matrix3d> ldlt(pf);
    if (ldlt.info() != Eigen::Success) continue;
    nees += e.dot(ldlt.solve(e));
    dof += static_cast<int>(f);
  }
  return {nees, dof};
}

TrialRecord run_trial(const Scenario& s, int trial, const SimulationOptions& options, bool record) {
  const int n = s.uav_count();
  const int steps = s.simulation.steps;
  TrialRecord out;
  out.trial = trial;
  out.err2.assign(static_cast<std::size_t>(steps + 1) * n, 0.0);
  out.est2.assign(static_cast<std::size_t>(steps + 1), 0.0);
  out.not_converged.assign(static_cast<std::size_t>(n), 0);
  ClosedLoop loop(s, trial, options.estimator ? options.estimator(s) : nullptr);
  const double unknown = std::max(1, n - 1);
  for (;;) {
    const int k = loop.k();
    const StepMetrics m = step_metrics(loop, out.err2.data() + static_cast<std::size_t>(k) * n);
    out.est2[k] = m.estimation_error2;
    if (const auto [nees, dof] = nees_of(loop); dof > 0) {
      if (out.nees.empty()) out.nees.assign(static_cast<std::size_t>(steps + 1), 0.0), out.nees_dof = out.nees;
      out.nees[k] = nees;
      out.nees_dof[k] = dof;
    }
    if (loop.bound_trace() >= 0.0) {
      if (out.bound.empty()) out.bound.assign(static_cast<std::size_t>(steps + 1), 0.0);
      out.bound[k] = loop.bound_trace() / unknown;
    }
    out.min_separation_m = std::min(out.min_separation_m, m.min_separation_m);
    out.separation_violations += m.min_separation_m < s.control.safety_distance;
    if (!s.obstacles.empty()) {
      out.min_clearance_m = std::min(out.min_clearance_m, m.min_clearance_m);
      out.clearance_violations += m.min_clearance_m < s.control.obstacle_distance;
    }
    out.unobservable_steps += loop.unobservable();
    if (options.on_step) options.on_step(trial, loop);
    if (record) record_step(loop, out.err2.data() + static_cast<std::size_t>(k) * n, options, out.trajectory);
    if (loop.done()) break;
    loop.step();
  }
  out.control = loop.control_stats();
  const double* last = out.err2.data() + static_cast<std::size_t>(steps) * n;
  const double convergence_m = options.convergence_m;
  for (int i = 0; i < n; ++i) out.not_converged[i] = last[i] > convergence_m * convergence_m;
  return out;
}


StepMetrics step_metrics(const ClosedLoop& loop, double* target_error2) {
  const Scenario& s = loop.scenario();
  const int n = s.uav_count();
  const Points& world = loop.world();
  StepMetrics m;
  if (target_error2)
    for (int i = 1; i <= n; ++i) target_error2[i - 1] = (loop.truth().col(i) - s.target.col(i - 1)).squaredNorm();
  m.estimation_error2 =
      (loop.estimate().rightCols(n - 1) - loop.truth().rightCols(n - 1)).squaredNorm() / std::max(1, n - 1);
  double sep = kInf;
  for (int i = 1; i <= n; ++i)
    for (int j = i + 1; j <= n; ++j) sep = std::min(sep, (world.col(i) - world.col(j)).squaredNorm());
  m.min_separation_m = std::sqrt(sep);
  for (int i = 1; i <= n; ++i)
    for (const Box& b : s.obstacles) m.min_clearance_m = std::min(m.min_clearance_m, clearance(world.col(i), b));
  return m;
}

std::unique_ptr<Estimator> make_estimator(const Scenario& s) {
  require_resolved_reference(s, "make_estimator");
  const SensorModel model = SensorModel::from(s.sensing);
  switch (s.simulation.estimator) {
    case EstimatorKind::ml:
      return std::make_unique<MlEstimator>(model, s.obstacles);
    case EstimatorKind::ekf: {
      EkfOptions o;
      o.actuation_noise_m = s.control.actuation_noise_m;
      o.launch_epochs = s.simulation.launch_epochs.value_or(o.launch_epochs);
      return std::make_unique<EkfEstimator>(model, s.obstacles, o);
    }
    case EstimatorKind::smoother: {
      SmootherOptions o;
      o.actuation_noise_m = s.control.actuation_noise_m;
      o.launch_epochs = s.simulation.launch_epochs.value_or(o.launch_epochs);
      return std::make_unique<SmootherEstimator>(model, s.obstacles, o);
    }
    case EstimatorKind::paper:
      break;
  }
  return nullptr;
}

PaperModel make_paper_model(const Scenario& s) {
  PaperModelOptions o;
  // Estimated links shorter than d_S/2 are artifacts of the previous draw (the true
  // separation is ≥ d_S); with σ = σ0 d they would claim near-infinite information and wreck
  // the conditioning of J (eigenvalue round-off of 1e14-sized entries floors real directions).
  o.min_link_m = 0.5 * s.control.safety_distance;
  return PaperModel(SensorModel::from(s.sensing), s.obstacles, o);
}

PosteriorCrlb make_posterior_crlb(const Scenario& s) {
  PosteriorCrlbOptions o;
  o.actuation_noise_m = s.control.actuation_noise_m;
  return PosteriorCrlb(SensorModel::from(s.sensing), o);
}

ClosedLoop::ClosedLoop(Scenario scenario, int trial, std::unique_ptr<Estimator> estimator,
                       std::unique_ptr<Controller> controller)
    : scenario_(std::move(scenario)),
      swarm_(std::make_unique<Swarm>(scenario_, trial)),
      central_(std::make_unique<CentralUnit>(scenario_, estimator ? std::move(estimator) : make_estimator(scenario_),
                                             std::move(controller))),
      steps_(scenario_.simulation.steps) {
  const Points initial = swarm_->frame().to_relative(swarm_->world());
  if (central_->estimating()) {
    central_->reset(initial);
  } else {
    paper_ = std::make_unique<PaperModel>(make_paper_model(scenario_));
    paper_->reset(initial);
  }
  if (tracks(scenario_.simulation.estimator) && scenario_.simulation.bound)
    bound_ = std::make_unique<PosteriorCrlb>(make_posterior_crlb(scenario_));
  observe();
}

ClosedLoop::~ClosedLoop() = default;
ClosedLoop::ClosedLoop(ClosedLoop&&) noexcept = default;
ClosedLoop& ClosedLoop::operator=(ClosedLoop&&) noexcept = default;

Eigen::MatrixXd ClosedLoop::node_covariance(int n) const {
  if (paper_) return paper_->node_covariance(n);
  return central_->estimator()->node_covariance(n);
}

namespace {

/// Adds the seconds since it was made (or last lapped) to a part's total.
class Stopwatch {
 public:
  void lap(double& total) {
    const auto now = std::chrono::steady_clock::now();
    total += std::chrono::duration<double>(now - last_).count();
    last_ = now;
  }

 private:
  std::chrono::steady_clock::time_point last_ = std::chrono::steady_clock::now();
};

}  // namespace

void ClosedLoop::observe() {
  Swarm& w = *swarm_;
  Stopwatch clock;
  if (central_->estimating() || bound_) w.link();
  EstimateInfo info;
  if (central_->estimating()) {
    w.measure();
    clock.lap(times_.measure_s);
    estimate_ = central_->estimate(w.received(), w.known(), w.frame(), w.user_motion(), &info);
  } else {
    clock.lap(times_.measure_s);
    paper_->draw(w.truth(), w.frame(), w.rng(), estimate_, &info);
  }
  clock.lap(times_.estimate_s);
  unobservable_ = info.unobservable;
  if (bound_) bound_trace_ = bound_->update(w.truth(), w.links());
  clock.lap(times_.bound_s);
}

void ClosedLoop::step() {
  Stopwatch clock;
  // The controller sees the true positions: the UAVs' on-board proximity sensing.
  swarm_->move(central_->command(estimate_, swarm_->frame(), swarm_->world(), &stats_));
  ++k_;
  clock.lap(times_.control_s);
  observe();
}

TrialReducer::TrialReducer(const Scenario& s)
    : n_(s.uav_count()), steps_(s.simulation.steps), trials_(s.simulation.trials) {
  r_.trials = trials_;
  r_.steps = steps_;
  r_.not_converged_uavs.assign(static_cast<std::size_t>(n_), 0);
  r_.min_separation_m = kInf;
  r_.min_clearance_m = kInf;
  r_.targets_world = relative_frame(s.with_user(s.start))->to_world(s.target);
  sum_err2_.assign(static_cast<std::size_t>(steps_ + 1) * n_, 0.0);
  sum_est2_.assign(static_cast<std::size_t>(steps_ + 1), 0.0);
  sum_est4_.assign(static_cast<std::size_t>(steps_ + 1), 0.0);
  pending_.resize(static_cast<std::size_t>(trials_));
}

void TrialReducer::add(TrialRecord t) {
  const int m = t.trial;
  if (next_ < 0 || m < next_ || m >= trials_ || pending_[m])
    throw std::invalid_argument(
        fmt::format("TrialReducer: trial {} is out of range 0..{} or was received already", m, trials_ - 1));
  if (t.err2.size() != sum_err2_.size() || t.est2.size() != sum_est2_.size() ||
      t.not_converged.size() != static_cast<std::size_t>(n_) || (!t.bound.empty() && t.bound.size() != sum_est2_.size()))
    throw std::invalid_argument(fmt::format("TrialReducer: trial {}'s record does not match the scenario's {} UAVs × {} steps",
                                            t.trial, n_, steps_));
  pending_[m] = std::make_unique<TrialRecord>(std::move(t));
  for (; next_ < trials_ && pending_[next_]; ++next_) {
    merge(*pending_[next_]);
    pending_[next_].reset();
  }
}

void TrialReducer::merge(TrialRecord& t) {
  for (std::size_t k = 0; k < sum_err2_.size(); ++k) sum_err2_[k] += t.err2[k];
  for (std::size_t k = 0; k < sum_est2_.size(); ++k) {
    sum_est2_[k] += t.est2[k];
    sum_est4_[k] += t.est2[k] * t.est2[k];
  }
  if (!t.bound.empty()) {
    if (sum_bound_.empty()) sum_bound_.assign(t.bound.size(), 0.0);
    for (std::size_t k = 0; k < sum_bound_.size(); ++k) sum_bound_[k] += t.bound[k];
  }
  if (!t.nees.empty()) {
    if (sum_nees_.empty()) sum_nees_.assign(t.nees.size(), 0.0), sum_nees_dof_ = sum_nees_;
    for (std::size_t k = 0; k < sum_nees_.size(); ++k) {
      sum_nees_[k] += t.nees[k];
      sum_nees_dof_[k] += t.nees_dof[k];
    }
  }
  r_.min_separation_m = std::min(r_.min_separation_m, t.min_separation_m);
  r_.separation_violations += t.separation_violations;
  r_.min_clearance_m = std::min(r_.min_clearance_m, t.min_clearance_m);
  r_.clearance_violations += t.clearance_violations;
  r_.unobservable_steps += t.unobservable_steps;
  bool any = false;
  for (int i = 0; i < n_; ++i) {
    r_.not_converged_uavs[i] += t.not_converged[i];
    any = any || t.not_converged[i];
  }
  r_.not_converged_trials += any;
  r_.control.activated += t.control.activated;
  r_.control.projected += t.control.projected;
  r_.control.slides += t.control.slides;
  r_.control.stopped += t.control.stopped;
  if (!t.trajectory.truth.empty()) r_.trajectory = std::move(t.trajectory);
}

SimulationResult TrialReducer::finish() {
  if (next_ != trials_)
    throw std::logic_error(fmt::format("TrialReducer: {} of {} trials merged", next_, trials_));
  SimulationResult r = std::move(r_);
  next_ = -1;  // finished
  r.rmse_m.resize(static_cast<std::size_t>(steps_ + 1));
  for (int k = 0; k <= steps_; ++k) {
    double acc = 0.0;
    for (int i = 0; i < n_; ++i) acc += std::sqrt(sum_err2_[static_cast<std::size_t>(k) * n_ + i] / trials_);
    r.rmse_m[k] = acc / n_;
  }
  r.final_rmse_m = r.rmse_m.back();
  r.estimation_rmse_m.resize(sum_est2_.size());
  r.estimation_rmse_se_m.resize(sum_est2_.size());
  for (std::size_t k = 0; k < sum_est2_.size(); ++k) {
    const double mse = sum_est2_[k] / trials_;
    r.estimation_rmse_m[k] = std::sqrt(mse);
    // SE of the mean of the per-trial MSEs, carried to the RMSE: SE(√m) ≈ SE(m) / (2√m).
    const double var = trials_ > 1 ? std::max(0.0, (sum_est4_[k] / trials_ - mse * mse) * trials_ / (trials_ - 1)) : 0.0;
    r.estimation_rmse_se_m[k] = mse > 0.0 ? std::sqrt(var / trials_) / (2.0 * std::sqrt(mse)) : 0.0;
  }
  for (double b : sum_bound_) r.bound_rmse_m.push_back(std::sqrt(b / trials_));
  for (std::size_t k = 0; k < sum_nees_.size(); ++k)
    r.nees.push_back(sum_nees_dof_[k] > 0.0 ? sum_nees_[k] / sum_nees_dof_[k] : 0.0);
  r.nees_dof = sum_nees_dof_;
  return r;
}

SimulationResult simulate(const Scenario& s, const SimulationOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  const int trials = s.simulation.trials;
  TrialReducer reducer(s);  // trials finish in any order; it merges them in trial order
  std::mutex mutex;
  std::atomic<int> next{0};
  std::exception_ptr failure;
  auto worker = [&]() {
    for (int m = next++; m < trials; m = next++) {
      TrialRecord out;
      try {
        out = run_trial(s, m, options, options.record_trajectory && m == 0);
      } catch (...) {
        std::lock_guard<std::mutex> lock(mutex);
        if (!failure) failure = std::current_exception();
        next = trials;  // stop handing out trials
        return;
      }
      std::lock_guard<std::mutex> lock(mutex);
      const int before = reducer.merged();
      reducer.add(std::move(out));
      if (options.progress)
        for (int done = before + 1; done <= reducer.merged(); ++done) options.progress(done, trials);
    }
  };
  const int hw = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  const int threads = std::clamp(options.threads > 0 ? options.threads : hw, 1, std::max(1, trials));
  {
    std::vector<std::jthread> pool;
    for (int t = 1; t < threads; ++t) pool.emplace_back(worker);
    worker();
  }
  if (failure) std::rethrow_exception(failure);
  SimulationResult r = reducer.finish();
  r.threads = threads;
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

}  // namespace skein
