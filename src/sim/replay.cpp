#include "skein/sim/replay.h"

#include <Eigen/Eigenvalues>
#include <fmt/format.h>

#include <cmath>
#include <limits>
#include <memory>
#include <numbers>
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

namespace {

/// `estimator` over the log's epochs (see the header); `crlb`: the CRLB at each estimate.
ReplaySummary replay(const Scenario& s, Estimator& estimator, bool crlb, MeasurementLogReader& log,
                     CommandLogReader* commands, const std::function<void(const EpochEstimate&)>& on_epoch) {
  // Started as ClosedLoop starts it: the launch formation in the launch frame; without one
  // (a replay scenario's uavs.count) at nothing, so that the first epoch is the snapshot ML.
  if (s.launch_known) {
    const Points world = s.with_user(s.start);
    estimator.reset(relative_frame(world)->to_relative(world));
  } else {
    estimator.reset(Points::Constant(s.dimension, s.uav_count() + 1, std::numeric_limits<double>::quiet_NaN()));
  }
  const SensorModel model = SensorModel::from(s.sensing);
  const int n = s.uav_count();
  ReplaySummary summary;
  Epoch epoch;
  EpochEstimate out;
  CommandEpoch sent;
  bool sent_read = false, sent_end = commands == nullptr;
  bool first = true;
  int previous_k = 0;
  while (log.next(epoch)) {
    if (!first && commands) {
      // The commands sent after the previous epoch: its row set, or zero steps.
      while (!sent_end && (!sent_read || sent.k < previous_k)) {
        sent_read = commands->next(sent);
        sent_end = !sent_read;
      }
      if (sent_read && sent.k == previous_k) {
        epoch.commands = sent.steps;
        if (sent.user_step) epoch.user_motion = sent.user_step;
      } else {
        epoch.commands = Points::Zero(s.dimension, n);
      }
    }
    if (!(epoch.baseline_m > 0.0))
      throw InputError(log.source(), "",
                       fmt::format("epoch k = {} gives no baseline (baseline_m, or a (0, 1) range) and the scenario "
                                   "no launch formation (uavs.start) to take it from",
                                   epoch.k));
    EstimateInfo info;
    out.estimate = estimator.estimate(estimator_input(epoch), &info);
    if (!out.estimate.allFinite())
      throw std::runtime_error(fmt::format("the estimate of epoch k = {} is not finite", epoch.k));
    out.k = epoch.k;
    out.t_s = epoch.t_s;
    out.unobservable = info.unobservable;
    out.frame = epoch.frame;
    out.covariance.resize(static_cast<std::size_t>(n));
    for (int i = 1; i <= n; ++i) out.covariance[static_cast<std::size_t>(i - 1)] = estimator.node_covariance(i);
    if (crlb) {
      const Measurements z = with_predicted_los(epoch.z, out.estimate, epoch.frame, s.obstacles);
      out.crlb_rmse_m = anchor_free_crlb(out.estimate, z.links, model).rmse_m;
    }
    ++summary.epochs;
    summary.unobservable_epochs += info.unobservable;
    on_epoch(out);
    first = false;
    previous_k = epoch.k;
  }
  summary.skipped_measurements = log.skipped();
  if (commands) summary.skipped_commands = commands->skipped();
  return summary;
}

}  // namespace

ReplaySummary track(const Scenario& scenario, MeasurementLogReader& log, CommandLogReader* commands,
                    const std::function<void(const EpochEstimate&)>& on_epoch) {
  Scenario s = scenario;
  s.simulation.estimator = EstimatorKind::ekf;
  const std::unique_ptr<Estimator> ekf = make_estimator(s);
  return replay(s, *ekf, false, log, commands, on_epoch);
}

ReplaySummary localize(const Scenario& s, MeasurementLogReader& log, CommandLogReader* commands,
                       const std::function<void(const EpochEstimate&)>& on_epoch) {
  MlOptions options;
  options.covariance = true;
  MlEstimator ml(SensorModel::from(s.sensing), s.obstacles, options);
  return replay(s, ml, true, log, commands, on_epoch);
}

}  // namespace skein
