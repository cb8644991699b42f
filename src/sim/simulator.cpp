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
#include "skein/io/readings.h"
#include "skein/core/frame.h"
#include "skein/sensing/measurement.h"

namespace skein {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

/// Trial m's generator: a function of (seed, m) only.
std::mt19937_64 trial_rng(std::uint64_t seed, int trial) {
  std::seed_seq seq{static_cast<std::uint32_t>(seed), static_cast<std::uint32_t>(seed >> 32),
                    static_cast<std::uint32_t>(trial), 0x5eedu};
  return std::mt19937_64(seq);
}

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
    const Points& world = loop.world();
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
    if (record) {
      out.trajectory.truth.push_back(world.rightCols(n));
      out.trajectory.estimate.push_back(loop.frame().to_world(loop.estimate()).rightCols(n));
    }
    if (loop.done()) break;
    loop.step();
  }
  out.control = loop.control_stats();
  const double* last = out.err2.data() + static_cast<std::size_t>(steps) * n;
  const double convergence_m = options.convergence_m;
  for (int i = 0; i < n; ++i) out.not_converged[i] = last[i] > convergence_m * convergence_m;
  return out;
}

/// The controller of a scenario; a walking user's step widens its d_S constraint.
ControllerOptions controller_options(const Scenario& s) {
  ControllerOptions o = ControllerOptions::from(s.control);
  if (s.user_path.moving()) o.user_step_m = s.user_path.speed_mps * s.control.dt;
  return o;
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
      controller_(controller ? std::move(controller)
                             : std::make_unique<Controller>(controller_options(scenario_), scenario_.uav_count())),
      rng_(trial_rng(scenario_.simulation.seed, trial)),
      estimator_(estimator ? std::move(estimator) : make_estimator(scenario_)),
      world_(scenario_.with_user(scenario_.start)),
      nominal_(scenario_.dimension, scenario_.uav_count()),
      frame_(*relative_frame(world_)),
      sensor_(SensorModel::from(scenario_.sensing)),
      steps_(scenario_.simulation.steps) {
  const Points initial = frame_.to_relative(world_);
  if (estimator_) {
    estimator_->reset(initial);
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

void ClosedLoop::observe() {
  // UAV 1 cannot reach the user under the constraints; if it did, keep the last frame.
  if (relative_frame(world_, next_frame_)) std::swap(frame_, next_frame_);
  frame_.to_relative(world_, truth_);
  if (estimator_ || bound_) links_within(world_, scenario_.obstacles, sensor_.max_range_m, links_);
  EstimateInfo info;
  if (estimator_) {
    // Measured in the relative frame (the swarm shares its heading), with the true LOS flags;
    // delivered without them.
    z_ = measure(truth_, links_, sensor_, rng_);
    receive(z_, received_);
    // The known nodes exactly as the user knows them: its baseline d₁ to UAV 1, nothing else.
    known_ = known_nodes(scenario_.dimension, truth_(0, 1));
    EstimatorInput in{received_, known_, frame_, commands(), user_motion()};
    estimate_ = estimator_->estimate(in, &info);
  } else {
    paper_->draw(truth_, frame_, rng_, estimate_, &info);
  }
  unobservable_ = info.unobservable;
  if (bound_) bound_trace_ = bound_->update(truth_, links_);
}

void ClosedLoop::step() {
  const Scenario& s = scenario_;
  const int n = s.uav_count();
  for (int i = 1; i <= n; ++i)
    nominal_step(estimate_.col(i), s.target.col(i - 1), controller_->options().step_m, nominal_.col(i - 1));
  // Commands are expressed in the relative frame; the UAVs share its heading.
  nominal_world_.noalias() = frame_.rotation.transpose() * nominal_;
  controller_->steps(nominal_world_, world_, s.obstacles, u_, &stats_);
  const Points& u = u_;
  world_.rightCols(n) += u;
  if (s.control.actuation_noise_m > 0.0) {
    std::normal_distribution<double> n01;
    for (Eigen::Index c = 1; c < world_.cols(); ++c)
      for (Eigen::Index d = 0; d < world_.rows(); ++d) world_(d, c) += s.control.actuation_noise_m * n01(rng_);
  }
  commands_.noalias() = frame_.rotation * u;  // what the user sent, in its frame
  if (s.user_path.moving()) {  // the user walks on; it knows its own step
    const Vec next = s.user_path.at(static_cast<double>(k_ + 1) * s.control.dt);
    user_motion_ = frame_.rotation * (next - world_.col(0));
    world_.col(0) = next;
  }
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
