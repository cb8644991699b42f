#include "skein/estimator.h"

namespace skein {

CrlbEstimator::CrlbEstimator(const SensorModel& model, std::vector<Box> obstacles, double sigma_max_m)
    : model_(model), obstacles_(std::move(obstacles)), sigma_max_(sigma_max_m) {}

void CrlbEstimator::reset(const Points& initial) {
  previous_ = initial;
  gauge_ = Gauge::anchor_free(static_cast<int>(initial.rows()), static_cast<int>(initial.cols()));
  noise_.resize(gauge_.size);
}

Points CrlbEstimator::estimate(const EstimatorInput& in, std::mt19937_64& rng, EstimateInfo* info) {
  // Geometry and LOS flags of the previous estimate, LOS tested in the world (obstacle map).
  const std::vector<Link> links =
      obstacles_.empty() ? all_links(previous_, {}) : all_links(in.frame.to_world(previous_), obstacles_);
  const FisherFactor factor(fisher_information(previous_, links, model_, gauge_), sigma_max_);
  std::normal_distribution<double> n01;
  for (Eigen::Index k = 0; k < noise_.size(); ++k) noise_[k] = n01(rng);
  const Eigen::VectorXd omega = factor.sample(noise_);
  Points est = in.truth;
  for (int n = 0; n < gauge_.node_count(); ++n)
    for (int c = 0; c < gauge_.free[n]; ++c) est(c, n) += omega[gauge_.offset[n] + c];
  if (info) info->unobservable = !factor.positive_definite();
  previous_ = est;
  return est;
}

std::unique_ptr<Estimator> make_estimator(const Scenario& s) {
  switch (s.simulation.estimator) {
    case EstimatorKind::crlb:
      break;
  }
  return std::make_unique<CrlbEstimator>(SensorModel::from(s.sensing), s.obstacles);
}

}  // namespace skein
