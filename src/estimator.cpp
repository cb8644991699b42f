#include "skein/estimator.h"

#include <suitesparse/cholmod.h>

#include <Eigen/SparseCore>
#include <algorithm>
#include <utility>

namespace skein {

/// ω ~ N(0, J⁻¹) through CHOLMOD's supernodal factor P J Pᵀ = L Lᵀ: ω = Pᵀ L⁻ᵀ n. The
/// symbolic analysis (METIS ordering, supernodes) is kept while J's sparsity pattern is
/// unchanged (a pair crossing the sensing range changes it). sample() returns false when J is
/// not positive definite; the caller then takes the floored path.
struct CrlbEstimator::SparseSampler {
  cholmod_common common{};
  cholmod_factor* factor = nullptr;
  std::vector<int> pattern_outer, pattern_inner;  ///< the analysed lower triangle's pattern

  SparseSampler() {
    cholmod_start(&common);
    common.supernodal = CHOLMOD_SUPERNODAL;
    common.nmethods = 1;
    common.method[0].ordering = CHOLMOD_METIS;
    common.print = 0;
    common.error_handler = nullptr;
  }
  ~SparseSampler() {
    if (factor) cholmod_free_factor(&factor, &common);
    cholmod_finish(&common);
  }
  SparseSampler(const SparseSampler&) = delete;
  SparseSampler& operator=(const SparseSampler&) = delete;

  bool sample(const Eigen::SparseMatrix<double>& fisher, const Eigen::VectorXd& n, double pivot_floor,
              Eigen::VectorXd& omega) {
    // The lower triangle as a CHOLMOD matrix (stype −1), no copy of the values.
    Eigen::SparseMatrix<double> lower = fisher.triangularView<Eigen::Lower>();
    lower.makeCompressed();
    cholmod_sparse a{};
    a.nrow = a.ncol = static_cast<std::size_t>(lower.rows());
    a.nzmax = static_cast<std::size_t>(lower.nonZeros());
    a.p = lower.outerIndexPtr();
    a.i = lower.innerIndexPtr();
    a.x = lower.valuePtr();
    a.stype = -1;
    a.itype = CHOLMOD_INT;
    a.xtype = CHOLMOD_REAL;
    a.dtype = CHOLMOD_DOUBLE;
    a.sorted = 1;
    a.packed = 1;
    const int* outer = lower.outerIndexPtr();
    const int* inner = lower.innerIndexPtr();
    const bool same = factor && pattern_outer.size() == static_cast<std::size_t>(lower.cols() + 1) &&
                      pattern_inner.size() == static_cast<std::size_t>(lower.nonZeros()) &&
                      std::equal(pattern_outer.begin(), pattern_outer.end(), outer) &&
                      std::equal(pattern_inner.begin(), pattern_inner.end(), inner);
    if (!same) {
      if (factor) cholmod_free_factor(&factor, &common);
      factor = cholmod_analyze(&a, &common);
      pattern_outer.assign(outer, outer + lower.cols() + 1);
      pattern_inner.assign(inner, inner + lower.nonZeros());
      if (!factor) return false;
    }
    if (!cholmod_factorize(&a, factor, &common) || common.status != CHOLMOD_OK || factor->minor < factor->n)
      return false;
    // The dense path floors J where a pivot falls below max(1/σ_max², 1e-13 max J_kk). CHOLMOD's
    // rcond = (min L_kk / max L_kk)² bounds the least pivot by rcond · max J_kk; below the floor
    // the caller takes the exact pivot test (SparseCovariance).
    const double max_diagonal = fisher.diagonal().maxCoeff();
    if (!(cholmod_rcond(factor, &common) * max_diagonal >= std::max(pivot_floor, 1e-13 * max_diagonal)))
      return false;
    cholmod_dense b{};
    b.nrow = static_cast<std::size_t>(n.size());
    b.ncol = 1;
    b.d = b.nzmax = b.nrow;
    b.x = const_cast<double*>(n.data());
    b.xtype = CHOLMOD_REAL;
    b.dtype = CHOLMOD_DOUBLE;
    cholmod_dense* x = cholmod_solve(CHOLMOD_Lt, factor, &b, &common);
    if (!x) return false;
    cholmod_dense* w = cholmod_solve(CHOLMOD_Pt, factor, x, &common);
    cholmod_free_dense(&x, &common);
    if (!w) return false;
    omega = Eigen::Map<const Eigen::VectorXd>(static_cast<const double*>(w->x), n.size());
    cholmod_free_dense(&w, &common);
    return omega.allFinite();
  }
};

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
    if (!sparse_) sparse_ = std::make_unique<SparseSampler>();
    if (!sparse_->sample(fisher, noise_, 1.0 / (sigma_max_ * sigma_max_), omega)) {  // not definite: the pivot floor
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
    case EstimatorKind::crlb:
      break;
  }
  // Estimated links shorter than d_S/2 are artifacts of the previous draw (the true
  // separation is ≥ d_S); with σ = σ0 d they would claim near-infinite information and wreck
  // the conditioning of J (eigenvalue round-off of 1e14-sized entries floors real directions).
  return std::make_unique<CrlbEstimator>(model, s.obstacles, 100.0, 0.5 * s.control.safety_distance);
}

}  // namespace skein
