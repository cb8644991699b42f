#include "skein/estimation/ml.h"

#include <fmt/format.h>

#include <utility>

#include "skein/estimation/localizer.h"

namespace skein {

std::optional<std::string> snapshot_ml_caveat(const SensorModel& model) {
  if (model.model != SensingModel::ranging || !(model.range_los.relative > kSnapshotMlMaxSigma0)) return std::nullopt;
  return fmt::format(
      "range-only sensing with σ0 = {:.2f} (above {:.2f}): the snapshot ML folds and the formation does not "
      "converge at this noise (docs/model.md, \"Estimation\"); estimator ekf or smoother tracks it",
      model.range_los.relative, kSnapshotMlMaxSigma0);
}

std::optional<std::string> range_shortening_caveat(const SensorModel& model) {
  const range_law::Spread& s = model.range_los;
  if (!model.ranging() || model.noise != RangingNoise::gaussian || s.sigma_m != 0.0) return std::nullopt;
  const double factor = 2.0 / (1.0 + std::sqrt(1.0 + 4.0 * s.relative * s.relative));
  if (!(factor < kRangeShorteningMin)) return std::nullopt;
  return fmt::format(
      "the gaussian ranging law with σ0 = {:.2f} reads every range short in its exact likelihood: a lone range's ML "
      "is 2z / (1 + √(1 + 4σ0²)) = {:.2f} z (docs/model.md); the EKF's reference form is unbiased, and "
      "sensing.ranging.noise: lognormal is the physical RSS law",
      s.relative, factor);
}

MlEstimator::MlEstimator(const SensorModel& model, std::vector<Box> obstacles, const MlOptions& options)
    : model_(model), obstacles_(std::move(obstacles)), options_(options) {}

void MlEstimator::reset(const Points& initial) {
  previous_ = initial;
  gauge_ = Gauge::anchor_free(static_cast<int>(initial.rows()), static_cast<int>(initial.cols()));
  covariance_.resize(0, 0);
}

Points MlEstimator::estimate(const EstimatorInput& in, EstimateInfo* info) {
  const Points start = in.commands ? predict_positions(previous_, *in.commands, in.known, in.user_motion) : [&] {
    Points p = previous_;
    p.col(1) = in.known.col(1);
    return p;
  }();
  const Measurements z = with_predicted_los(in.z, start, in.frame, obstacles_);
  LocalizerOptions opt = LocalizerOptions::starting_at(start, in.known.col(1));
  opt.compute_covariance = options_.covariance;
  LocalizerResult r = localize_ml(z, model_, opt);
  if (info) info->unobservable = !r.unobservable.empty();
  covariance_ = std::move(r.covariance);
  previous_ = r.positions;
  return r.positions;
}

Eigen::MatrixXd MlEstimator::node_covariance(int n) const {
  if (covariance_.size() == 0) return {};
  const int dim = static_cast<int>(previous_.rows());
  Eigen::MatrixXd c = Eigen::MatrixXd::Zero(dim, dim);
  const int o = gauge_.offset[n], f = gauge_.free[n];
  if (f > 0) c.topLeftCorner(f, f) = covariance_.block(o, o, f, f);
  return c;
}

}  // namespace skein
