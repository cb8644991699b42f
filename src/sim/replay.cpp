#include "skein/sim/replay.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <fmt/format.h>

#include <cmath>
#include <limits>
#include <memory>
#include <numbers>
#include <optional>
#include <stdexcept>

#include "skein/core/error.h"
#include "skein/core/frame.h"
#include "skein/bounds/crlb.h"
#include "skein/estimation/estimator.h"
#include "skein/estimation/ml.h"

namespace skein {

EstimatorInput estimator_input(const Epoch& epoch) {
  EstimatorInput in{epoch.z, epoch.known, epoch.frame};
  if (epoch.commands) in.commands = &*epoch.commands;
  if (epoch.user_motion) in.user_motion = &*epoch.user_motion;
  return in;
}

LoopLogWriter::LoopLogWriter(std::ostream& measurements, std::ostream& commands, LogWriterOptions options)
    : measurements_(measurements, options), commands_(commands, options) {}

void LoopLogWriter::write(const ClosedLoop& loop) {
  const int k = loop.k();
  const double dt = loop.scenario().control.dt;
  if (const Points* sent = loop.commands())
    commands_.write(k - 1, static_cast<double>(k - 1) * dt, *sent, loop.user_motion());
  measurements_.write(k, static_cast<double>(k) * dt, loop.received(), loop.known()(0, 1), loop.frame());
}

Ellipse sigma_ellipse(const Eigen::Matrix2d& covariance) {
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(covariance);
  Ellipse e;
  e.major_m = std::sqrt(std::max(0.0, eig.eigenvalues()[1]));
  e.minor_m = std::sqrt(std::max(0.0, eig.eigenvalues()[0]));
  const Eigen::Vector2d axis = eig.eigenvectors().col(1);
  double angle = std::atan2(axis[1], axis[0]);
  if (angle > std::numbers::pi / 2) angle -= std::numbers::pi;
  if (angle <= -std::numbers::pi / 2) angle += std::numbers::pi;
  e.angle_rad = angle;
  return e;
}

double mirror_margin(const Points& estimate, const std::vector<Eigen::MatrixXd>& covariance) {
  double margin = std::numeric_limits<double>::quiet_NaN();
  const Eigen::Index d = estimate.rows();
  for (std::size_t u = 0; u < covariance.size(); ++u) {
    const Eigen::MatrixXd& p = covariance[u];
    if (p.rows() != d || p.cols() != d) continue;
    const Eigen::LLT<Eigen::MatrixXd> llt(p);
    if (llt.info() != Eigen::Success || !(llt.matrixLLT().diagonal().minCoeff() > 0.0)) continue;
    Eigen::VectorXd delta = Eigen::VectorXd::Zero(d);  // Δ = (0[, 0], −2 p_last)
    delta[d - 1] = -2.0 * estimate(d - 1, static_cast<Eigen::Index>(u) + 1);
    const double m = std::sqrt(delta.dot(llt.solve(delta)));
    if (!(margin >= m)) margin = m;
  }
  return margin;
}

bool variance_beyond_floor(const std::vector<Eigen::MatrixXd>& covariance) {
  const double floor = CrlbOptions{}.sigma_max_m * CrlbOptions{}.sigma_max_m;
  for (const Eigen::MatrixXd& c : covariance)
    if (c.size() > 0 && c.trace() > floor) return true;
  return false;
}

namespace {

/// An asynchronous log's commands in time: row k (sent at its t_s) is a step spread evenly over
/// its interval, until the next row's t_s (the last row: as long as the one before it; a lone
/// row: `interval`), so that the motion over any [a, b] is the sum of each overlapping step
/// times the fraction of its interval that [a, b] covers — the step itself over its whole
/// interval.
class CommandSchedule {
 public:
  CommandSchedule(CommandLogReader& log, int dimension, int uav_count, double interval)
      : log_(log), dimension_(dimension), uav_count_(uav_count), interval_(interval) {
    current_ = read();
    next_ = current_ ? read() : std::nullopt;
  }

  /// The commanded motion over [a, b] into `steps` (D × N) and `user` (a walking user's own
  /// step; empty without one).
  void motion(double a, double b, Points& steps, std::optional<Vec>& user) {
    steps.setZero(dimension_, uav_count_);
    user.reset();
    while (current_ && end() <= a) shift();
    for (; current_ && current_->t_s < b; shift()) {
      const double from = std::max(a, current_->t_s), to = std::min(b, end());
      if (to > from) add(*current_, (to - from) / (end() - current_->t_s), steps, user);
      if (end() >= b) break;
    }
  }

 private:
  std::optional<CommandEpoch> read() {
    CommandEpoch c;
    return log_.next(c) ? std::optional<CommandEpoch>(std::move(c)) : std::nullopt;
  }
  double end() const {
    if (next_) return next_->t_s > current_->t_s ? next_->t_s : current_->t_s + interval_;
    return current_->t_s + interval_;
  }
  void shift() {
    if (next_ && next_->t_s > current_->t_s) interval_ = next_->t_s - current_->t_s;
    current_ = std::move(next_);
    next_ = current_ ? read() : std::nullopt;
  }
  static void add(const CommandEpoch& c, double fraction, Points& steps, std::optional<Vec>& user) {
    steps += c.steps * fraction;
    if (c.user_step) {
      if (!user) user = Vec::Zero(c.user_step->size());
      *user += *c.user_step * fraction;
    }
  }

  CommandLogReader& log_;
  int dimension_, uav_count_;
  double interval_;
  std::optional<CommandEpoch> current_, next_;
};

/// One replay (see the header): the estimator over the log's epochs, fed as ClosedLoop feeds
/// it, the commands from the command log, an asynchronous log's estimates at the ticks.
class Replay {
 public:
  Replay(const Scenario& s, Estimator& estimator, bool crlb, MeasurementLogReader& log, CommandLogReader* commands,
         const ReplayOptions& options, const std::function<void(const EpochEstimate&)>& on_epoch)
      : s_(s), estimator_(estimator), crlb_(crlb), log_(log), commands_(commands), options_(options),
        on_epoch_(on_epoch), model_(SensorModel::from(s.sensing)), sent_end_(commands == nullptr) {
    if (log.asynchronous() && commands) schedule_.emplace(*commands, s.dimension, s.uav_count(), s.control.dt);
    if (options.rate_hz > 0.0 && !log.asynchronous())
      throw InputError(log.source(), "",
                       "a rate of estimates is for an asynchronous log (version 3); a log of epochs gets one "
                       "estimate per epoch");
  }

  ReplaySummary run() {
    start();
    while (log_.next(epoch_)) {
      take_commands();
      if (ticking() && !first_) emit_ticks_before(epoch_.t_s);
      estimate();
      keep_velocities();
      if (ticking()) newest_ = out_;
      else emit(out_);
      first_ = false;
      previous_k_ = epoch_.k;
      previous_t_ = epoch_.t_s;
    }
    if (ticking() && !first_) emit_ticks_before(std::nextafter(newest_.t_s, kInfinity));
    summary_.skipped_measurements = log_.skipped();
    if (commands_) summary_.skipped_commands = commands_->skipped();
    return summary_;
  }

 private:
  static constexpr double kInfinity = std::numeric_limits<double>::infinity();

  bool ticking() const { return log_.asynchronous() && options_.rate_hz > 0.0; }

  /// Started as ClosedLoop starts it: the launch formation in the launch frame; without one
  /// (a replay scenario's uavs.count) at nothing, so that the first epoch is the snapshot ML.
  void start() {
    if (s_.launch_known) {
      const Points world = s_.with_user(s_.start);
      estimator_.reset(relative_frame(world)->to_relative(world));
    } else {
      estimator_.reset(Points::Constant(s_.dimension, s_.uav_count() + 1, std::numeric_limits<double>::quiet_NaN()));
    }
  }

  /// The commands sent after the previous epoch: its row set, or zero steps; an asynchronous
  /// log's, the commanded motion since the previous epoch's time. Without a command log, the
  /// nodes' newest velocities (velocity_*_mps) held since the previous epoch: v Δt in its frame.
  void take_commands() {
    if (first_) return;
    if (!commands_) return take_velocities();
    if (schedule_) {
      Points steps;
      std::optional<Vec> user;
      schedule_->motion(previous_t_, epoch_.t_s, steps, user);
      epoch_.commands = std::move(steps);
      epoch_.user_motion = std::move(user);
      return;
    }
    while (!sent_end_ && (!sent_read_ || sent_.k < previous_k_)) {
      sent_read_ = commands_->next(sent_);
      sent_end_ = !sent_read_;
    }
    if (sent_read_ && sent_.k == previous_k_) {
      epoch_.commands = sent_.steps;
      if (sent_.user_step) epoch_.user_motion = sent_.user_step;
    } else {
      epoch_.commands = Points::Zero(s_.dimension, s_.uav_count());
    }
  }

  void take_velocities() {
    velocity_sigma_.reset();
    if (!velocity_) return;
    const double dt = epoch_.t_s - previous_t_;
    const Points steps = previous_frame_.rotation * (velocity_->array().isFinite().select(*velocity_, 0.0) * dt).matrix();
    epoch_.commands = steps.rightCols(s_.uav_count());
    if (velocity_->col(0).allFinite()) epoch_.user_motion = steps.col(0);
    // The random walk of the motion since: the largest σ_v Δt the velocities give.
    for (Eigen::Index n = 0; n < velocity_sigma_m_.size(); ++n)
      if (std::isfinite(velocity_sigma_m_[n]) && !(velocity_sigma_ >= velocity_sigma_m_[n] * dt))
        velocity_sigma_ = velocity_sigma_m_[n] * dt;
  }

  /// The epoch's velocities, held from its time on.
  void keep_velocities() {
    previous_frame_ = epoch_.frame;
    if (!epoch_.velocities) return;
    if (!velocity_) {
      velocity_ = Points::Constant(s_.dimension, s_.uav_count() + 1, kNan);
      velocity_sigma_m_ = Eigen::VectorXd::Constant(s_.uav_count() + 1, kNan);
    }
    for (Eigen::Index n = 0; n < velocity_->cols(); ++n)
      if (epoch_.velocities->col(n).allFinite()) {
        velocity_->col(n) = epoch_.velocities->col(n);
        velocity_sigma_m_[n] = epoch_.velocity_sigma[n];
      }
  }

  void estimate() {
    if (!(epoch_.baseline_m > 0.0))
      throw InputError(log_.source(), "",
                       fmt::format("epoch k = {} gives no baseline (baseline_m, or a (0, 1) range) and the scenario "
                                   "no launch formation (uavs.start) to take it from",
                                   epoch_.k));
    EstimatorInput in = estimator_input(epoch_);
    if (log_.asynchronous() && !first_)
      in.process_sigma_m = options_.process_noise_m_per_sqrt_s * std::sqrt(epoch_.t_s - previous_t_);
    if (velocity_sigma_) in.process_sigma_m = velocity_sigma_;
    EstimateInfo info;
    out_.estimate = estimator_.estimate(in, &info);
    if (!out_.estimate.allFinite())
      throw std::runtime_error(fmt::format("the estimate of epoch k = {} is not finite", epoch_.k));
    out_.k = epoch_.k;
    out_.t_s = epoch_.t_s;
    out_.unobservable = info.unobservable;
    out_.frame = epoch_.frame;
    const int n = s_.uav_count();
    out_.covariance.resize(static_cast<std::size_t>(n));
    for (int i = 1; i <= n; ++i) out_.covariance[static_cast<std::size_t>(i - 1)] = estimator_.node_covariance(i);
    if (crlb_) {
      const Measurements z = with_predicted_los(epoch_.z, out_.estimate, epoch_.frame, s_.obstacles);
      out_.crlb_rmse_m = anchor_free_crlb(out_.estimate, z.links, model_).rmse_m;
      out_.heading_bound_rad = heading_bound_rad(out_.estimate, z.links, model_);
    }
    // An asynchronous log's update holds a reading or a few, which fix no UAV on their own: its
    // estimate is unobservable where the covariance says so.
    if (log_.asynchronous()) out_.unobservable = variance_beyond_floor(out_.covariance);
    flag_mirror(out_);
    ++summary_.epochs;
    summary_.unobservable_epochs += out_.unobservable;
  }

  static void flag_mirror(EpochEstimate& e) {
    e.mirror_margin = mirror_margin(e.estimate, e.covariance);
    e.ambiguous = e.mirror_margin < kMirrorSigma;
  }

  void emit(const EpochEstimate& e) {
    if (e.ambiguous) summary_.ambiguous.push_back(e.k);
    on_epoch_(e);
  }

  /// The ticks t₀ + m / rate before `t`, each the newest estimate moved to its time: the
  /// random walk grows each unknown coordinate's variance by q² (τ − t_e); a tick counts as
  /// unobservable where a UAV's variance exceeds σ_max² (beyond_floor).
  void emit_ticks_before(double t) {
    const double q2 = options_.process_noise_m_per_sqrt_s * options_.process_noise_m_per_sqrt_s;
    if (!first_tick_) first_tick_ = newest_.t_s;
    for (double tau = tick_time(); tau < t; tau = tick_time()) {
      EpochEstimate e = newest_;
      e.k = static_cast<int>(tick_);
      e.t_s = tau;
      for (Eigen::MatrixXd& c : e.covariance)
        for (Eigen::Index d = 0; d < c.rows(); ++d)
          if (c(d, d) > 0.0) c(d, d) += q2 * (tau - newest_.t_s);
      e.unobservable = variance_beyond_floor(e.covariance);
      flag_mirror(e);
      summary_.unobservable_estimates += e.unobservable;
      ++summary_.estimates;
      emit(e);
      ++tick_;
    }
  }
  double tick_time() const { return *first_tick_ + static_cast<double>(tick_) / options_.rate_hz; }

  const Scenario& s_;
  Estimator& estimator_;
  bool crlb_;
  MeasurementLogReader& log_;
  CommandLogReader* commands_;
  ReplayOptions options_;
  const std::function<void(const EpochEstimate&)>& on_epoch_;
  SensorModel model_;
  ReplaySummary summary_;
  Epoch epoch_;
  EpochEstimate out_;
  EpochEstimate newest_;  ///< ticking: the newest epoch's estimate
  CommandEpoch sent_;
  bool sent_read_ = false, sent_end_ = true;
  std::optional<CommandSchedule> schedule_;  ///< an asynchronous log's commands
  static constexpr double kNan = std::numeric_limits<double>::quiet_NaN();
  std::optional<Points> velocity_;    ///< D × (N+1): each node's newest velocity in the map (NaN: none yet)
  Eigen::VectorXd velocity_sigma_m_;  ///< N+1: its σ per axis [m/s] (NaN: none)
  std::optional<double> velocity_sigma_;  ///< this update's σ of the motion from the velocities
  RelativeFrame previous_frame_;      ///< the previous epoch's frame (the velocities' steps are in it)
  bool first_ = true;
  int previous_k_ = 0;
  double previous_t_ = 0.0;
  std::optional<double> first_tick_;
  long long tick_ = 0;
};

}  // namespace

ReplaySummary track(const Scenario& scenario, MeasurementLogReader& log, CommandLogReader* commands,
                    const std::function<void(const EpochEstimate&)>& on_epoch, const ReplayOptions& options) {
  Scenario s = scenario;
  s.simulation.estimator = EstimatorKind::ekf;
  const std::unique_ptr<Estimator> ekf = make_estimator(s);
  return Replay(s, *ekf, false, log, commands, options, on_epoch).run();
}

ReplaySummary localize(const Scenario& s, MeasurementLogReader& log, CommandLogReader* commands,
                       const std::function<void(const EpochEstimate&)>& on_epoch) {
  if (log.asynchronous() && !log.windowed())
    throw InputError(log.source(), "",
                     "the snapshot ML takes an epoch's readings together, and an asynchronous log (version 3) "
                     "has none: bin it into windows (skein localize --window SECONDS, LogReaderOptions::window_s)");
  MlOptions options;
  options.covariance = true;
  MlEstimator ml(SensorModel::from(s.sensing), s.obstacles, options);
  return Replay(s, ml, true, log, commands, ReplayOptions{}, on_epoch).run();
}

}  // namespace skein
