#include "skein/sim/simulator.h"

#include <fmt/format.h>

#include <algorithm>
#include <exception>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <mutex>
#include <random>
#include <thread>

#include "skein/estimation/ekf.h"
#include "skein/estimation/estimator.h"
#include "skein/estimation/ml.h"
#include "skein/core/frame.h"
#include "skein/sensing/measurement.h"
#include "skein/sim/central_unit.h"
#include "skein/sim/swarm.h"

namespace skein {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

struct TrialOut {
  std::vector<double> err2;  // (K+1) × N, row-major in k
  std::vector<double> est2;  // (K+1): Σ_{i≥2} ‖θ̂_i − θ_i‖² / N_u
  std::vector<double> bound; // (K+1): tr J_k⁻¹ / N_u, or empty
  double min_separation = kInf;
  long separation_violations = 0;
  double min_clearance = kInf;
  long clearance_violations = 0;
  long unobservable = 0;
  std::vector<char> not_converged;
  ControlStats control;
  Trajectory trajectory;
};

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

TrialOut run_trial(const Scenario& s, int trial, bool record, const SimulationOptions& options) {
  const int n = s.uav_count();
  const int steps = s.simulation.steps;
  TrialOut out;
  out.err2.assign(static_cast<std::size_t>(steps + 1) * n, 0.0);
  out.est2.assign(static_cast<std::size_t>(steps + 1), 0.0);
  out.not_converged.assign(static_cast<std::size_t>(n), 0);
  ClosedLoop loop(s, trial, options.estimator ? options.estimator(s) : nullptr);
  const double unknown = std::max(1, n - 1);
  for (;;) {
    const int k = loop.k();
    const StepMetrics m = step_metrics(loop, out.err2.data() + static_cast<std::size_t>(k) * n);
    out.est2[k] = m.estimation_error2;
    if (loop.bound_trace() >= 0.0) {
      if (out.bound.empty()) out.bound.assign(static_cast<std::size_t>(steps + 1), 0.0);
      out.bound[k] = loop.bound_trace() / unknown;
    }
    out.min_separation = std::min(out.min_separation, m.min_separation_m);
    out.separation_violations += m.min_separation_m < s.control.safety_distance;
    if (!s.obstacles.empty()) {
      out.min_clearance = std::min(out.min_clearance, m.min_clearance_m);
      out.clearance_violations += m.min_clearance_m < s.control.obstacle_distance;
    }
    out.unobservable += loop.unobservable();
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

}  // namespace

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
  const SensorModel model = SensorModel::from(s.sensing);
  switch (s.simulation.estimator) {
    case EstimatorKind::ml:
      return std::make_unique<MlEstimator>(model, s.obstacles);
    case EstimatorKind::ekf: {
      EkfOptions o;
      o.actuation_noise_m = s.control.actuation_noise_m;
      return std::make_unique<EkfEstimator>(model, s.obstacles, o);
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
  if (scenario_.simulation.estimator == EstimatorKind::ekf && scenario_.simulation.bound)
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

void ClosedLoop::observe() {
  Swarm& w = *swarm_;
  if (central_->estimating() || bound_) w.link();
  EstimateInfo info;
  if (central_->estimating()) {
    w.measure();
    estimate_ = central_->estimate(w.received(), w.known(), w.frame(), w.user_motion(), &info);
  } else {
    paper_->draw(w.truth(), w.frame(), w.rng(), estimate_, &info);
  }
  unobservable_ = info.unobservable;
  if (bound_) bound_trace_ = bound_->update(w.truth(), w.links());
}

void ClosedLoop::step() {
  // The controller sees the true positions: the UAVs' on-board proximity sensing.
  swarm_->move(central_->command(estimate_, swarm_->frame(), swarm_->world(), &stats_));
  ++k_;
  observe();
}

SimulationResult simulate(const Scenario& s, const SimulationOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  const int n = s.uav_count();
  const int steps = s.simulation.steps;
  const int trials = s.simulation.trials;
  SimulationResult r;
  r.trials = trials;
  r.steps = steps;
  r.not_converged_uavs.assign(static_cast<std::size_t>(n), 0);
  r.min_separation_m = kInf;
  r.min_clearance_m = kInf;
  r.targets_world = relative_frame(s.with_user(s.start))->to_world(s.target);
  std::vector<double> sum_err2(static_cast<std::size_t>(steps + 1) * n, 0.0);
  std::vector<double> sum_est2(static_cast<std::size_t>(steps + 1), 0.0);
  std::vector<double> sum_est4(static_cast<std::size_t>(steps + 1), 0.0);
  std::vector<double> sum_bound;

  // Trials finish in any order; they are merged strictly in trial order (determinism).
  std::vector<std::unique_ptr<TrialOut>> pending(static_cast<std::size_t>(trials));
  int next_merge = 0;
  std::mutex mutex;
  auto merge = [&](TrialOut& t) {
    for (std::size_t k = 0; k < sum_err2.size(); ++k) sum_err2[k] += t.err2[k];
    for (std::size_t k = 0; k < sum_est2.size(); ++k) {
      sum_est2[k] += t.est2[k];
      sum_est4[k] += t.est2[k] * t.est2[k];
    }
    if (!t.bound.empty()) {
      if (sum_bound.empty()) sum_bound.assign(t.bound.size(), 0.0);
      for (std::size_t k = 0; k < sum_bound.size(); ++k) sum_bound[k] += t.bound[k];
    }
    r.min_separation_m = std::min(r.min_separation_m, t.min_separation);
    r.separation_violations += t.separation_violations;
    r.min_clearance_m = std::min(r.min_clearance_m, t.min_clearance);
    r.clearance_violations += t.clearance_violations;
    r.unobservable_steps += t.unobservable;
    bool any = false;
    for (int i = 0; i < n; ++i) {
      r.not_converged_uavs[i] += t.not_converged[i];
      any = any || t.not_converged[i];
    }
    r.not_converged_trials += any;
    r.control.activated += t.control.activated;
    r.control.projected += t.control.projected;
    r.control.slides += t.control.slides;
    r.control.stopped += t.control.stopped;
    if (!t.trajectory.truth.empty()) r.trajectory = std::move(t.trajectory);
  };
  std::atomic<int> next{0};
  std::exception_ptr failure;
  auto worker = [&]() {
    for (int m = next++; m < trials; m = next++) {
      std::unique_ptr<TrialOut> out;
      try {
        out = std::make_unique<TrialOut>(run_trial(s, m, options.record_trajectory && m == 0, options));
      } catch (...) {
        std::lock_guard<std::mutex> lock(mutex);
        if (!failure) failure = std::current_exception();
        next = trials;  // stop handing out trials
        return;
      }
      std::lock_guard<std::mutex> lock(mutex);
      pending[m] = std::move(out);
      while (next_merge < trials && pending[next_merge]) {
        merge(*pending[next_merge]);
        pending[next_merge].reset();
        ++next_merge;
        if (options.progress) options.progress(next_merge, trials);
      }
    }
  };
  const int hw = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  r.threads = std::clamp(options.threads > 0 ? options.threads : hw, 1, std::max(1, trials));
  {
    std::vector<std::jthread> pool;
    for (int t = 1; t < r.threads; ++t) pool.emplace_back(worker);
    worker();
  }
  if (failure) std::rethrow_exception(failure);
  r.rmse_m.resize(static_cast<std::size_t>(steps + 1));
  for (int k = 0; k <= steps; ++k) {
    double acc = 0.0;
    for (int i = 0; i < n; ++i) acc += std::sqrt(sum_err2[static_cast<std::size_t>(k) * n + i] / trials);
    r.rmse_m[k] = acc / n;
  }
  r.final_rmse_m = r.rmse_m.back();
  r.estimation_rmse_m.resize(sum_est2.size());
  r.estimation_rmse_se_m.resize(sum_est2.size());
  for (std::size_t k = 0; k < sum_est2.size(); ++k) {
    const double mse = sum_est2[k] / trials;
    r.estimation_rmse_m[k] = std::sqrt(mse);
    // SE of the mean of the per-trial MSEs, carried to the RMSE: SE(√m) ≈ SE(m) / (2√m).
    const double var = trials > 1 ? std::max(0.0, (sum_est4[k] / trials - mse * mse) * trials / (trials - 1)) : 0.0;
    r.estimation_rmse_se_m[k] = mse > 0.0 ? std::sqrt(var / trials) / (2.0 * std::sqrt(mse)) : 0.0;
  }
  for (double b : sum_bound) r.bound_rmse_m.push_back(std::sqrt(b / trials));
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

}  // namespace skein
