// The `ekf` estimator of the closed loop (ekf.h): the trajectory window (estimation/window.h)
// with L = 1 on the storage its first step's links choose.
#include "skein/estimation/ekf.h"

#include <algorithm>
#include <stdexcept>

#include "estimation/window.h"

namespace skein {
namespace {

/// The window's options of the filter: its noise, gate, floor, steps and pattern.
SmootherOptions window_options(const EkfOptions& o) {
  SmootherOptions w;
  w.lag = 1;
  w.sparse_lag = 1;
  w.actuation_noise_m = o.actuation_noise_m;
  w.iterations = o.iterations;
  w.tolerance = o.tolerance;
  w.gate_sigma = o.gate_sigma;
  w.sigma_max_m = o.sigma_max_m;
  w.solver = o.solver;
  w.sparse_min_parameters = o.sparse_min_parameters;
  w.pattern = o.pattern;
  w.launch_epochs = o.launch_epochs;
  return w;
}

}  // namespace

EkfEstimator::EkfEstimator(const SensorModel& model, std::vector<Box> obstacles, const EkfOptions& options)
    : model_(model), obstacles_(std::move(obstacles)), options_(options) {
  if (options.iterations < 1) throw std::invalid_argument("ekf: iterations must be ≥ 1");
  if (options.launch_epochs < 0) throw std::invalid_argument("ekf: launch_epochs must be ≥ 0");
  if (!(options.actuation_noise_m >= 0.0)) throw std::invalid_argument("ekf: actuation noise must be ≥ 0");
}
EkfEstimator::~EkfEstimator() = default;
EkfEstimator::EkfEstimator(EkfEstimator&&) noexcept = default;
EkfEstimator& EkfEstimator::operator=(EkfEstimator&&) noexcept = default;

void EkfEstimator::reset(const Points& initial) {
  launch_ = initial;
  w_.reset();
}

/// The storage is chosen at the first step, from its links (takes_sparse_path): dense blocks
/// with the launch window of `launch_epochs` epochs, or the chordal pattern with the launch at
/// the reckoning (the snapshot where `launch_epochs` is 0).
Points EkfEstimator::estimate(const EstimatorInput& in, EstimateInfo* info) {
  if (!w_) {
    sparse_ = takes_chordal_storage(options_.solver, options_.sparse_min_parameters, launch_, in);
    const bool reckoning = sparse_ && options_.launch_epochs > 0;
    const WindowPolicy policy{.lag = 1,
                              .iterations = options_.iterations,
                              .launch = reckoning ? WindowLaunch::reckoning : WindowLaunch::snapshot,
                              .launch_epochs = reckoning ? options_.launch_epochs : 0,
                              .launch_lag = reckoning ? 0 : options_.launch_epochs,
                              .likelihood = false};
    w_ = std::make_unique<TrajectoryWindow>(model_, obstacles_, window_options(options_), policy, sparse_);
    w_->reset(launch_);
  }
  return w_->estimate(in, info);
}

const Eigen::MatrixXd& EkfEstimator::covariance() const {
  static const Eigen::MatrixXd empty;
  return w_ ? w_->covariance() : empty;
}

Eigen::MatrixXd EkfEstimator::node_covariance(int n) const {
  if (w_) return w_->node_covariance(n);
  return Eigen::MatrixXd::Zero(launch_.rows(), launch_.rows());
}

bool EkfEstimator::sparse() const { return w_ && sparse_; }

int EkfEstimator::pattern_choices() const { return w_ ? w_->pattern_choices() : 0; }

}  // namespace skein
