#include "skein/estimation/paper_model.h"

#include <Eigen/SparseCore>
#include <utility>
#include <vector>

#include "bounds/fisher.h"
#include "linalg/sparse.h"

namespace skein {

PaperModel::~PaperModel() = default;
PaperModel::PaperModel(PaperModel&&) noexcept = default;
PaperModel& PaperModel::operator=(PaperModel&&) noexcept = default;

PaperModel::PaperModel(const SensorModel& model, std::vector<Box> obstacles, const PaperModelOptions& options)
    : model_(model), obstacles_(std::move(obstacles)), options_(options) {}

void PaperModel::reset(const Points& initial) {
  previous_ = initial;
  gauge_ = Gauge::anchor_free(static_cast<int>(initial.rows()), static_cast<int>(initial.cols()));
  noise_.resize(gauge_.size);
  dense_drawn_ = false;
  covariance_factor_.resize(0, 0);
}

Points PaperModel::draw(const Points& truth, const RelativeFrame& frame, std::mt19937_64& rng, EstimateInfo* info) {
  Points est;
  draw(truth, frame, rng, est, info);
  return est;
}

void PaperModel::draw(const Points& truth, const RelativeFrame& frame, std::mt19937_64& rng, Points& est,
                      EstimateInfo* info) {
  const double sigma_max = options_.sigma_max_m;
  // Geometry and LOS flags of the previous estimate, LOS tested in the world (obstacle map).
  if (obstacles_.empty()) {
    links_within(previous_, obstacles_, model_.max_range_m, links_);
  } else {
    frame.to_world(previous_, previous_world_);
    links_within(previous_world_, obstacles_, model_.max_range_m, links_);
  }
  std::normal_distribution<double> n01;
  for (Eigen::Index k = 0; k < noise_.size(); ++k) noise_[k] = n01(rng);
  // Range-limited large swarms: the sparse factor (its sample only, no selected inverse);
  // otherwise the dense one. Same distribution N(0, κ), where J is definite.
  bool definite = true;
  dense_drawn_ = false;
  covariance_factor_.resize(0, 0);
  if (takes_sparse_path(LinearSolver::automatic, gauge_.size, options_.sparse_min_parameters, links_.size(),
                        static_cast<int>(previous_.cols()))) {
    const Eigen::SparseMatrix<double> fisher =
        sparse_fisher_information(previous_, links_, model_, gauge_, options_.min_link_m);
    // The supernodal factor keeps its analysis while J's pattern is unchanged (no pair crossed
    // the range); below the floor or indefinite: the same factor with the failing pivots
    // ridged (the pivot floor, linalg/sparse.h).
    if (!sparse_) sparse_ = std::make_unique<SupernodalCholesky>();
    const double floor = 1.0 / (sigma_max * sigma_max);
    if (sparse_->factorize(fisher, floor)) {
      omega_ = sparse_->sample(noise_);
    } else {
      std::vector<SupernodalCholesky::Ridge> ridges;
      definite = false;
      omega_ = sparse_->factorize_floored(fisher, floor, ridges) ? sparse_->sample(noise_)
                                                                  : Eigen::VectorXd(sigma_max * noise_);
    }
  } else {
    if (!dense_) dense_ = std::make_unique<FisherFactor>();
    fisher_information(previous_, links_, model_, gauge_, options_.min_link_m, dense_->fisher());
    dense_->factorize(sigma_max);
    definite = dense_->positive_definite();
    dense_->sample(noise_, omega_);
    dense_drawn_ = true;
  }
  est = truth;
  for (int n = 0; n < gauge_.node_count(); ++n)
    for (int c = 0; c < gauge_.free[n]; ++c) est(c, n) += omega_[gauge_.offset[n] + c];
  if (info) info->unobservable = !definite;
  previous_ = est;
}

Eigen::MatrixXd PaperModel::node_covariance(int n) const {
  if (!dense_drawn_) return {};
  if (covariance_factor_.size() == 0) covariance_factor_ = dense_->covariance_factor();
  const int dim = static_cast<int>(previous_.rows());
  Eigen::MatrixXd c = Eigen::MatrixXd::Zero(dim, dim);
  const int o = gauge_.offset[n], f = gauge_.free[n];
  if (f > 0) {
    const auto r = covariance_factor_.middleCols(o, f);
    c.topLeftCorner(f, f).noalias() = r.transpose() * r;
  }
  return c;
}

}  // namespace skein
