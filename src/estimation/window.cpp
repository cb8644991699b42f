// The trajectory window (window.h) over its storage (window_storage.h).
#include "estimation/window.h"

#include <algorithm>
#include <cmath>

#include "bounds/fisher.h"
#include "estimation/residuals.h"
#include "estimation/window_storage.h"
#include "skein/estimation/localizer.h"

namespace skein {

std::vector<char> uncertain_los(const Measurements& z, const Points& predicted, const std::vector<double>& spread,
                                const RelativeFrame& frame, const std::vector<Box>& boxes) {
  constexpr double kLosMargin = 2.0;
  std::vector<char> out(z.links.size(), 0);
  if (boxes.empty()) return out;
  const Points world = frame.to_world(predicted);
  auto grown = [](const Box& b, double m) { return Box{b.min.array() - m, b.max.array() + m}; };
  for (std::size_t l = 0; l < z.links.size(); ++l) {
    const Link& link = z.links[l];
    const double m = kLosMargin * std::max(spread[link.i], spread[link.j]);
    bool meets_grown = false, meets_shrunk = false;
    for (const Box& b : boxes) {
      meets_grown = meets_grown || segment_intersects_box(world.col(link.i), world.col(link.j), grown(b, m));
      const Box inner = grown(b, -m);
      meets_shrunk = meets_shrunk || ((inner.min.array() <= inner.max.array()).all() &&
                                      segment_intersects_box(world.col(link.i), world.col(link.j), inner));
    }
    out[l] = meets_grown && !meets_shrunk;
  }
  return out;
}

bool takes_chordal_storage(LinearSolver solver, int sparse_min_parameters, const Points& launch,
                           const EstimatorInput& first) {
  const Gauge g = Gauge::anchor_free(static_cast<int>(launch.rows()), static_cast<int>(launch.cols()));
  return takes_sparse_path(solver, g.size, sparse_min_parameters, first.z.links.size(), static_cast<int>(launch.cols()));
}

std::vector<Eigen::VectorXd> WindowStorage::minimizer(const WindowEpochs& epochs) {
  const Eigen::Index n = epochs.front().theta.size();
  const Eigen::VectorXd delta = step(epochs, descent(epochs));
  std::vector<Eigen::VectorXd> out(epochs.size());
  for (std::size_t j = 0; j < epochs.size(); ++j)
    out[j] = epochs[j].theta + delta.segment(static_cast<Eigen::Index>(j) * n, n);
  return out;
}

TrajectoryWindow::TrajectoryWindow(const SensorModel& model, std::vector<Box> obstacles, const SmootherOptions& options,
                                   const WindowPolicy& policy, std::unique_ptr<WindowStorage> storage)
    : model_(model), obstacles_(std::move(obstacles)), options_(options), policy_(policy), storage_(std::move(storage)) {}
TrajectoryWindow::TrajectoryWindow(const SensorModel& model, std::vector<Box> obstacles, const SmootherOptions& options,
                                   const WindowPolicy& policy, bool chordal)
    : TrajectoryWindow(model, std::move(obstacles), options, policy,
                       chordal ? make_chordal_storage(model, options) : make_dense_storage(model, options)) {}
TrajectoryWindow::~TrajectoryWindow() = default;
TrajectoryWindow::TrajectoryWindow(TrajectoryWindow&&) noexcept = default;
TrajectoryWindow& TrajectoryWindow::operator=(TrajectoryWindow&&) noexcept = default;

void TrajectoryWindow::reset(const Points& launch) {
  launch_ = launch;
  gauge_ = Gauge::anchor_free(static_cast<int>(launch.rows()), static_cast<int>(launch.cols()));
  epochs_.clear();
  storage_->reset(gauge_);
}

/// The first epoch at the launch formation θ⁽⁰⁾ (UAV 1 where the frame puts it), or at the
/// snapshot ML started there (the snapshot launch; its covariance, the CRLB there, sets the
/// LOS margins). LOS flags from θ⁽⁰⁾.
void TrajectoryWindow::start(const EstimatorInput& in) {
  WindowEpoch e;
  e.reckoned = launch_;
  e.reckoned.col(1) = in.known.col(1);
  e.z = with_predicted_los(in.z, e.reckoned, in.frame, obstacles_);
  std::vector<double> spread(static_cast<std::size_t>(gauge_.node_count()), options_.sigma_max_m);
  // No launch formation (a replay without one): the snapshot ML from its own start.
  if (policy_.launch == WindowLaunch::snapshot || !launch_.allFinite()) {
    const LocalizerResult r = localize_ml(e.z, model_, LocalizerOptions::starting_at(e.reckoned, in.known.col(1)));
    e.nodes = r.positions;
    for (int n = 0; n < gauge_.node_count(); ++n) {
      const int f = gauge_.free[n], o = gauge_.offset[n];
      spread[n] = f == 0                    ? 0.0
                  : r.covariance.size() > 0 ? std::sqrt(r.covariance.block(o, o, f, f).trace())
                                            : options_.sigma_max_m * std::sqrt(static_cast<double>(f));
    }
  } else {
    e.nodes = e.reckoned;
    launch_left_ = policy_.launch_epochs;
  }
  e.theta = pack(e.nodes, gauge_);
  e.predicted = e.nodes;
  e.uncertain = uncertain_los(e.z, e.nodes, spread, in.frame, obstacles_);
  epochs_.assign(1, std::move(e));
  marginalized_ = false;
  storage_->start(epochs_);
  relinearize(0);
}

/// The new epoch: the prediction from the newest (the commands, the frame's turn), the dead
/// reckoning while the launch reads it, its links' LOS predicted; the storage adds the motion, the LOS uncertainty and
/// the gate; then its linearization there.
void TrajectoryWindow::arrive(const EstimatorInput& in) {
  const WindowEpoch& last = epochs_.back();
  const Points hold = Points::Zero(last.nodes.rows(), last.nodes.cols() - 1);
  const Points& commands = in.commands ? *in.commands : hold;
  WindowEpoch e;
  Eigen::MatrixXd rotation;
  e.nodes = predict_positions(last.nodes, commands, in.known, in.user_motion, &rotation);
  e.predicted = e.nodes;
  if (launching()) e.reckoned = predict_positions(last.reckoned, commands, in.known, in.user_motion);
  e.theta = pack(e.nodes, gauge_);
  e.z = with_predicted_los(in.z, e.nodes, in.frame, obstacles_);
  e.exact = policy_.likelihood || launching();
  e.process_sigma = std::max(in.process_sigma_m.value_or(options_.actuation_noise_m), options_.process_noise_floor_m);
  storage_->arrive(e, epochs_, rotation, in.frame, obstacles_);
  epochs_.push_back(std::move(e));
  relinearize(epochs_.size() - 1);
}

void TrajectoryWindow::set(std::size_t j, const Eigen::VectorXd& theta) {
  epochs_[j].theta = theta;
  unpack(theta, gauge_, epochs_[j].nodes);
}

Eigen::VectorXd TrajectoryWindow::stacked_theta() const {
  const Eigen::Index n = gauge_.size;
  Eigen::VectorXd t(n * static_cast<Eigen::Index>(epochs_.size()));
  for (std::size_t j = 0; j < epochs_.size(); ++j) t.segment(static_cast<Eigen::Index>(j) * n, n) = epochs_[j].theta;
  return t;
}

void TrajectoryWindow::set_stacked(const Eigen::VectorXd& theta) {
  const Eigen::Index n = gauge_.size;
  for (std::size_t j = 0; j < epochs_.size(); ++j) set(j, theta.segment(static_cast<Eigen::Index>(j) * n, n));
}

/// Epoch j's measurements at θ_j in the policy's form, unless they are linearized there in it
/// already.
void TrajectoryWindow::relinearize(std::size_t j) {
  WindowEpoch& e = epochs_[j];
  const bool exact = policy_.likelihood || launching();
  if (e.exact == exact && e.at.size() == e.theta.size() && e.at == e.theta) return;
  e.exact = exact;
  storage_->linearize(j, e);
}

void TrajectoryWindow::relinearize_all() {
  for (std::size_t j = 0; j < epochs_.size(); ++j) relinearize(j);
}

double TrajectoryWindow::cost() const {
  double c = storage_->prior_cost(epochs_);
  for (std::size_t j = 0; j < epochs_.size(); ++j) {
    c += epochs_[j].cost;
    if (j > 0) c += storage_->motion_cost(epochs_, j);
  }
  return c;
}

Eigen::VectorXd TrajectoryWindow::descent() const { return storage_->descent(epochs_); }

void TrajectoryWindow::marginalize_oldest() {
  storage_->marginalize_oldest(epochs_);
  epochs_.pop_front();
  marginalized_ = true;
}

/// Gauss–Newton over the whole window, relinearized at every step, with step control (see
/// the header). Returns the final cost.
double TrajectoryWindow::optimize(int iterations) {
  relinearize_all();
  double current = cost();
  const double unknowns = static_cast<double>(gauge_.size) * static_cast<double>(epochs_.size());
  for (int it = 0; it < iterations; ++it) {
    const Eigen::VectorXd r = descent();
    const Eigen::VectorXd delta = storage_->step(epochs_, r);
    const Eigen::VectorXd theta = stacked_theta();
    bool accepted = false;
    double scale = 1.0;
    for (int h = 0; h <= kHalvings && !accepted; ++h, scale *= 0.5) {
      set_stacked(theta + scale * delta);
      relinearize_all();
      const double trial = cost();
      if (trial <= current) {
        accepted = true;
        current = trial;
        oldest_step_ = scale * delta.head(gauge_.size).lpNorm<Eigen::Infinity>();
      }
    }
    if (!accepted) {
      set_stacked(theta);
      relinearize_all();
      break;
    }
    if (delta.dot(r) < options_.tolerance * unknowns) break;
  }
  return current;
}

/// The snapshot launch: the window optimized again from the dead-reckoned trajectory, kept
/// when its cost is lower. The snapshot at k = 0 can fold under ±39 % range noise at 2 m
/// spacing (a local minimum of one epoch's likelihood); a few epochs later the window's
/// likelihood prefers the unfolded basin, which Gauss–Newton from the folded start does not
/// reach.
void TrajectoryWindow::restart_from_reckoning(double cost) {
  const Eigen::VectorXd kept = stacked_theta();
  for (std::size_t j = 0; j < epochs_.size(); ++j) set(j, pack(epochs_[j].reckoned, gauge_));
  const double kept_step = oldest_step_;
  if (optimize(kRestartIterations) < cost) return;
  set_stacked(kept);
  oldest_step_ = kept_step;
  relinearize_all();
  storage_->step(epochs_, descent());  // the factor at the kept estimates, which keep_covariance reads
}

/// Incremental Gauss–Newton once the launch has left the window: the model's minimizer from
/// the factor as it stands; then only the epochs whose estimate moved farther from their
/// linearization point than `relinearize` of the RMS σ are relinearized (iSAM2's fluid
/// relinearization), and the factor recomputed from the oldest of them. Near linear, a step
/// costs the two newest blocks.
void TrajectoryWindow::refine(int iterations) {
  const double threshold = options_.relinearize * storage_->rms_sigma();
  const Eigen::VectorXd oldest = epochs_.front().theta;
  for (int it = 0; it < iterations; ++it) {
    const std::vector<Eigen::VectorXd> theta = storage_->minimizer(epochs_);
    bool moved = false;
    for (std::size_t j = 0; j < epochs_.size(); ++j) {
      set(j, theta[j]);
      if ((theta[j] - epochs_[j].at).lpNorm<Eigen::Infinity>() <= threshold) continue;
      relinearize(j);
      moved = true;
    }
    if (!moved) break;
  }
  oldest_step_ = (epochs_.front().theta - oldest).lpNorm<Eigen::Infinity>();
}

/// One step of the reckoning launch: every epoch linearized at its reckoning, the window's
/// model solved once from there. The first epoch's step may refute θ⁽⁰⁾ (launch_refuted):
/// then the launch is over and the window starts from the snapshot ML.
void TrajectoryWindow::launch_at_reckoning(const EstimatorInput& in) {
  for (std::size_t j = 0; j < epochs_.size(); ++j) {
    set(j, pack(epochs_[j].reckoned, gauge_));
    relinearize(j);
  }
  const Eigen::VectorXd r = descent();
  const Eigen::VectorXd delta = storage_->step(epochs_, r);
  if (launch_left_ == policy_.launch_epochs && (!delta.allFinite() || launch_refuted(delta.dot(r), gauge_.size))) {
    start_from_snapshot(in);
    return;
  }
  set_stacked(stacked_theta() + delta);
  --launch_left_;
}

/// The launch formation refuted: the snapshot ML started from it, then Gauss–Newton.
void TrajectoryWindow::start_from_snapshot(const EstimatorInput& in) {
  launch_left_ = 0;
  WindowEpoch& e = epochs_.front();
  LocalizerOptions opt = LocalizerOptions::starting_at(e.reckoned, in.known.col(1));
  opt.compute_covariance = false;
  const LocalizerResult ml = localize_ml(e.z, model_, opt);
  set(0, pack(ml.positions, gauge_));
  optimize(policy_.iterations);
}

bool TrajectoryWindow::launching() const {
  return policy_.launch == WindowLaunch::snapshot ? !marginalized_ : launch_left_ > 0;
}

int TrajectoryWindow::current_lag() const {
  return policy_.launch == WindowLaunch::snapshot && !marginalized_ ? std::max(policy_.lag, policy_.launch_lag)
                                                                    : policy_.lag;
}

void TrajectoryWindow::step(const EstimatorInput& in) {
  storage_->clear_degenerate();
  if (epochs_.empty()) start(in);
  else arrive(in);
  while (static_cast<int>(epochs_.size()) > current_lag()) marginalize_oldest();
  // Incremental storage, the launch over: an oldest epoch that the last step no longer moves
  // has its final linearization, and is marginalized at once (the window shrinks where the
  // problem is near linear).
  const bool launch = launching();
  const bool incremental = storage_->incremental() && !launch && policy_.lag > 1;
  if (incremental && epochs_.size() > 1 && oldest_step_ < options_.settled * storage_->rms_sigma())
    marginalize_oldest();
  oldest_step_ = kUnmeasured;
  if (incremental)
    refine(policy_.iterations);
  else if (!launch)
    optimize(policy_.iterations);
  else if (policy_.launch == WindowLaunch::snapshot)
    restart_from_reckoning(optimize(policy_.iterations));
  else
    launch_at_reckoning(in);
  storage_->keep_covariance(epochs_);
}

Points TrajectoryWindow::estimate(const EstimatorInput& in, EstimateInfo* info) {
  step(in);
  if (info) info->unobservable = unobservable();
  return epochs_.back().nodes;
}

const Eigen::MatrixXd& TrajectoryWindow::covariance() const {
  static const Eigen::MatrixXd empty;
  const Eigen::MatrixXd* c = storage_->covariance();
  return c ? *c : empty;
}

int TrajectoryWindow::pattern_choices() const { return storage_->pattern_choices(); }

bool TrajectoryWindow::degenerate() const { return storage_->degenerate(); }

bool TrajectoryWindow::unobservable() const {
  return degenerate() || any_weak(epochs_.back().own, gauge_, options_.sigma_max_m);
}

Eigen::MatrixXd TrajectoryWindow::node_covariance(int n) const { return storage_->node_covariance(n); }

}  // namespace skein
