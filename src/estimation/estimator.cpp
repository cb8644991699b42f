#include "skein/estimation/estimator.h"
#include "linalg/sparse.h"
#include "bounds/fisher.h"

#include <Eigen/SparseCore>
#include <algorithm>
#include <utility>

namespace skein {

namespace {
/// From this length of θ a range-limited J is sampled through its sparse factor (measured:
/// bench/loop_bench, N = 1000 at 20 m range).
constexpr int kSparseSamplingParameters = 400;
}  // namespace

CrlbEstimator::~CrlbEstimator() = default;
CrlbEstimator::CrlbEstimator(CrlbEstimator&&) noexcept = default;
CrlbEstimator& CrlbEstimator::operator=(CrlbEstimator&&) noexcept = default;

CrlbEstimator::CrlbEstimator(const SensorModel& model, std::vector<Box> obstacles, double sigma_max_m,
                             double min_link_m)
    : model_(model), obstacles_(std::move(obstacles)), sigma_max_(sigma_max_m), min_link_m_(min_link_m) {}

void CrlbEstimator::reset(const Points& initial) {
  previous_ = initial;
  gauge_ = Gauge::anchor_free(static_cast<int>(initial.rows()), static_cast<int>(initial.cols()));
  noise_.resize(gauge_.size);
}

Points CrlbEstimator::estimate(const EstimatorInput& in, std::mt19937_64& rng, EstimateInfo* info) {
  // Geometry and LOS flags of the previous estimate, LOS tested in the world (obstacle map).
  const std::vector<Link> links =
      obstacles_.empty() ? links_within(previous_, {}, model_.max_range_m)
                        : links_within(in.frame.to_world(previous_), obstacles_, model_.max_range_m);
  std::normal_distribution<double> n01;
  for (Eigen::Index k = 0; k < noise_.size(); ++k) noise_[k] = n01(rng);
  // Range-limited large swarms: the sparse factor (its sample only, no selected inverse);
  // otherwise the dense one. Same distribution N(0, κ), where J is definite.
  Eigen::VectorXd omega;
  bool definite = true;
  if (gauge_.size >= kSparseSamplingParameters && sparse_links(links.size(), static_cast<int>(previous_.cols()))) {
    const Eigen::SparseMatrix<double> fisher = sparse_fisher_information(previous_, links, model_, gauge_, min_link_m_);
    // The supernodal factor keeps its analysis while J's pattern is unchanged (no pair crossed
    // the range); below the floor or indefinite: the exact pivot-floor path.
    if (!sparse_) sparse_ = std::make_unique<SupernodalCholesky>();
    if (sparse_->factorize(fisher, 1.0 / (sigma_max_ * sigma_max_))) {
      omega = sparse_->sample(noise_);
    } else {
      const SparseCovariance factor(fisher, sigma_max_, false);
      definite = false;
      omega = factor.ok() ? factor.sample(noise_) : Eigen::VectorXd(sigma_max_ * noise_);
    }
  } else {
    const FisherFactor factor(fisher_information(previous_, links, model_, gauge_, min_link_m_), sigma_max_);
    definite = factor.positive_definite();
    omega = factor.sample(noise_);
  }
  Points est = in.truth;
  for (int n = 0; n < gauge_.node_count(); ++n)
    for (int c = 0; c < gauge_.free[n]; ++c) est(c, n) += omega[gauge_.offset[n] + c];
  if (info) info->unobservable = !definite;
  previous_ = est;
  return est;
}

}  // namespace skein
