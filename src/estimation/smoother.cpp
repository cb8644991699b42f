// The `smoother` estimator of the closed loop (smoother.h): the trajectory window
// (estimation/window.h) on the storage its first step's links choose.
#include "skein/estimation/smoother.h"

#include <stdexcept>

#include "estimation/window.h"

namespace skein {

SmootherEstimator::SmootherEstimator(const SensorModel& model, std::vector<Box> obstacles,
                                     const SmootherOptions& options)
    : model_(model), obstacles_(std::move(obstacles)), options_(options) {
  if (options.lag < 1 || options.sparse_lag < 1) throw std::invalid_argument("smoother: lag and sparse_lag must be ≥ 1");
  if (options.iterations < 1 || options.sparse_iterations < 1)
    throw std::invalid_argument("smoother: iterations and sparse_iterations must be ≥ 1");
  if (!(options.actuation_noise_m >= 0.0) || !(options.process_noise_floor_m > 0.0))
    throw std::invalid_argument("smoother: actuation noise must be ≥ 0 and its floor > 0");
  if (!(options.settled >= 0.0) || !(options.relinearize >= 0.0))
    throw std::invalid_argument("smoother: settled and relinearize must be ≥ 0");
}
SmootherEstimator::~SmootherEstimator() = default;
SmootherEstimator::SmootherEstimator(SmootherEstimator&&) noexcept = default;
SmootherEstimator& SmootherEstimator::operator=(SmootherEstimator&&) noexcept = default;

void SmootherEstimator::reset(const Points& initial) {
  launch_ = initial;
  w_.reset();
}

/// The storage is chosen at the first step, from its links (the EKF's rule): dense blocks
/// with the snapshot launch and the incremental refinement, or the chordal pattern with the
/// reckoning launch and `sparse_lag`, `sparse_iterations`.
Points SmootherEstimator::estimate(const EstimatorInput& in, EstimateInfo* info) {
  if (!w_) {
    sparse_ = takes_chordal_storage(options_.solver, options_.sparse_min_parameters, launch_, in);
    const WindowPolicy policy =
        sparse_ ? WindowPolicy{options_.sparse_lag, options_.sparse_iterations, WindowLaunch::reckoning,
                               options_.launch_epochs}
                : WindowPolicy{options_.lag, options_.iterations, WindowLaunch::snapshot, 0};
    w_ = std::make_unique<TrajectoryWindow>(model_, obstacles_, options_, policy, sparse_);
    w_->reset(launch_);
  }
  return w_->estimate(in, info);
}

const Eigen::MatrixXd& SmootherEstimator::covariance() const {
  static const Eigen::MatrixXd empty;
  return w_ ? w_->covariance() : empty;
}

Eigen::MatrixXd SmootherEstimator::node_covariance(int n) const {
  if (w_) return w_->node_covariance(n);
  return Eigen::MatrixXd::Zero(launch_.rows(), launch_.rows());
}

int SmootherEstimator::window() const { return w_ ? static_cast<int>(w_->epochs().size()) : 0; }

bool SmootherEstimator::sparse() const { return w_ && sparse_; }

}  // namespace skein
