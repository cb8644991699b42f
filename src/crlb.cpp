#include "skein/crlb.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <numbers>

namespace skein {
namespace {

/// Adds the per-link information M (w.r.t. p_i; p_j enters with −g) to the free
/// coordinates of nodes i and j.
template <int D>
void scatter(const Eigen::Matrix<double, D, D>& m, int i, int j, const Gauge& gauge, Eigen::MatrixXd& fisher) {
  const int oi = gauge.offset[i], fi = gauge.free[i];
  const int oj = gauge.offset[j], fj = gauge.free[j];
  if (fi > 0) fisher.block(oi, oi, fi, fi) += m.topLeftCorner(fi, fi);
  if (fj > 0) fisher.block(oj, oj, fj, fj) += m.topLeftCorner(fj, fj);
  if (fi > 0 && fj > 0) {
    fisher.block(oi, oj, fi, fj) -= m.topLeftCorner(fi, fj);
    fisher.block(oj, oi, fj, fi) -= m.topLeftCorner(fj, fi);
  }
}

template <int D>
void accumulate(const Points& nodes, const std::vector<Link>& links, const SensorModel& model, const Gauge& gauge,
                double tolerance, Eigen::MatrixXd& fisher, int& skipped) {
  using V = Eigen::Matrix<double, D, 1>;
  using M = Eigen::Matrix<double, D, D>;
  const double inv_sb2 = model.bearing() ? 1.0 / (model.sigma_bearing_rad * model.sigma_bearing_rad) : 0.0;
  for (const Link& link : links) {
    if (gauge.free[link.i] == 0 && gauge.free[link.j] == 0) continue;  // both known: no information on θ
    const V delta = nodes.col(link.i).template head<D>() - nodes.col(link.j).template head<D>();
    const double d2 = delta.squaredNorm();
    if (d2 < tolerance * tolerance) {
      ++skipped;
      continue;
    }
    M info = M::Zero();
    if (model.ranging()) {
      const double s0 = model.sigma0(link.los);
      // A g gᵀ with g = Δ/d and A = (1 + 2ξσ0²)/(σ0 d)² (erratum 1).
      const double a = (1.0 + 2.0 * model.xi * s0 * s0) / (s0 * s0 * d2);
      info.noalias() += (a / d2) * delta * delta.transpose();
    }
    if (model.bearing() && link.los) {
      const double rho2 = delta[0] * delta[0] + delta[1] * delta[1];
      if (rho2 > tolerance * tolerance) {
        V g_az = V::Zero();
        g_az[0] = -delta[1] / rho2;
        g_az[1] = delta[0] / rho2;
        info.noalias() += inv_sb2 * g_az * g_az.transpose();
        if constexpr (D == 3) {
          const double rho = std::sqrt(rho2);
          const double dd = rho2 + delta[2] * delta[2];
          const V g_el(-delta[0] * delta[2] / (rho * dd), -delta[1] * delta[2] / (rho * dd), rho / dd);
          info.noalias() += inv_sb2 * g_el * g_el.transpose();
        }
      }
    }
    scatter<D>(info, link.i, link.j, gauge, fisher);
  }
}

constexpr Eigen::Index kInverseBlock = 64;

}  // namespace

ErrorEllipse error_ellipse(const Eigen::MatrixXd& cov, double scale) {
  const Eigen::Index dim = cov.rows();
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(cov);
  ErrorEllipse e;
  e.semi_axes_m.resize(dim);
  e.axes.resize(dim, dim);
  for (Eigen::Index k = 0; k < dim; ++k) {  // eigenvalues ascending → largest first
    const Eigen::Index src = dim - 1 - k;
    e.semi_axes_m[k] = scale * std::sqrt(std::max(0.0, eig.eigenvalues()[src]));
    e.axes.col(k) = eig.eigenvectors().col(src);
  }
  e.semi_major_m = e.semi_axes_m[0];
  e.semi_minor_m = e.semi_axes_m[dim - 1];
  // Major axis of the xy-projection (the whole ellipse in 2-D), angle in (−90°, 90°].
  Eigen::Vector2d major;
  if (dim == 2) {
    major = e.axes.col(0);
  } else {
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> xy(cov.topLeftCorner<2, 2>());
    major = xy.eigenvectors().col(1);
  }
  double angle = std::atan2(major[1], major[0]) * 180.0 / std::numbers::pi;
  if (angle > 90.0) angle -= 180.0;
  if (angle <= -90.0) angle += 180.0;
  e.angle_deg = std::abs(angle) < 1e-9 ? 0.0 : angle;  // no "−0.0" in tables
  return e;
}

Eigen::MatrixXd fisher_information(const Points& nodes, const std::vector<Link>& links, const SensorModel& model,
                                   const Gauge& gauge, double coincident_tolerance_m, int* skipped_out) {
  Eigen::MatrixXd fisher = Eigen::MatrixXd::Zero(gauge.size, gauge.size);
  int skipped = 0;
  if (nodes.rows() == 2)
    accumulate<2>(nodes, links, model, gauge, coincident_tolerance_m, fisher, skipped);
  else
    accumulate<3>(nodes, links, model, gauge, coincident_tolerance_m, fisher, skipped);
  if (skipped_out) *skipped_out = skipped;
  return fisher;
}

void invert_lower_triangular(Eigen::Ref<Eigen::MatrixXd> lower) {
  const Eigen::Index n = lower.rows();
  if (n <= kInverseBlock) {
    Eigen::MatrixXd inv = Eigen::MatrixXd::Identity(n, n);
    lower.triangularView<Eigen::Lower>().solveInPlace(inv);
    lower = inv.triangularView<Eigen::Lower>();
    return;
  }
  // [A 0; B C]⁻¹ = [A⁻¹ 0; −C⁻¹ B A⁻¹  C⁻¹]
  const Eigen::Index n1 = n / 2, n2 = n - n1;
  invert_lower_triangular(lower.topLeftCorner(n1, n1));
  invert_lower_triangular(lower.bottomRightCorner(n2, n2));
  Eigen::MatrixXd t = lower.bottomRightCorner(n2, n2).triangularView<Eigen::Lower>() * lower.bottomLeftCorner(n2, n1);
  lower.bottomLeftCorner(n2, n1).noalias() = -(t * lower.topLeftCorner(n1, n1).triangularView<Eigen::Lower>());
  lower.topRightCorner(n1, n2).setZero();
}

FisherFactor::FisherFactor(Eigen::MatrixXd fisher, double sigma_max_m, bool force_floor)
    : floor_(1.0 / (sigma_max_m * sigma_max_m)),
      storage_(std::move(fisher)),
      diagonal_(storage_.diagonal()),
      weak_(Eigen::VectorXd::Zero(storage_.rows())) {
  if (storage_.rows() == 0) return;
  if (!force_floor) {
    // In place: only the lower triangle is read and overwritten with L.
    Eigen::LLT<Eigen::Ref<Eigen::MatrixXd>, Eigen::Lower> llt(storage_);
    if (llt.info() == Eigen::Success) {
      // A pivot L_kk² bounds λ_min(J) from above: a small one means J is (numerically) singular.
      const double scale = diagonal_.maxCoeff();
      const double min_pivot = storage_.diagonal().array().square().minCoeff();
      if (min_pivot >= std::max(floor_, 1e-12 * scale)) return;
    }
    storage_ = fisher_from_upper();
  }
  floor_eigenvalues();
}

Eigen::MatrixXd FisherFactor::fisher_from_upper() const {
  Eigen::MatrixXd j = storage_.triangularView<Eigen::StrictlyUpper>();
  j.triangularView<Eigen::StrictlyLower>() = j.transpose();
  j.diagonal() = diagonal_;
  return j;
}

void FisherFactor::floor_eigenvalues() {
  floored_ = true;
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(storage_);
  Eigen::VectorXd lambda = eig.eigenvalues();
  floored_count_ = 0;
  for (Eigen::Index k = 0; k < lambda.size(); ++k) {
    if (!(lambda[k] >= floor_)) {  // also catches a NaN eigenvalue
      lambda[k] = floor_;
      ++floored_count_;
      weak_ += eig.eigenvectors().col(k).cwiseAbs2();
    }
  }
  // R = Λ^{-1/2} Vᵀ, κ = Rᵀ R = V Λ⁻¹ Vᵀ.
  storage_ = lambda.cwiseSqrt().cwiseInverse().asDiagonal() * eig.eigenvectors().transpose();
}

Eigen::VectorXd FisherFactor::sample(const Eigen::VectorXd& standard_normal) const {
  if (floored_) return storage_.transpose() * standard_normal;
  // Lᵀ ω = n  ⇒  ω = L⁻ᵀ n
  return storage_.triangularView<Eigen::Lower>().transpose().solve(standard_normal);
}

Eigen::MatrixXd FisherFactor::covariance_factor() const& { return FisherFactor(*this).covariance_factor(); }

Eigen::MatrixXd FisherFactor::covariance_factor() && {
  if (!floored_) invert_lower_triangular(storage_);  // also zeroes the strict upper triangle
  return std::move(storage_);
}

CrlbResult anchor_free_crlb(const Points& nodes, const std::vector<Link>& links, const SensorModel& model,
                            const CrlbOptions& options) {
  const int dim = static_cast<int>(nodes.rows());
  const int count = static_cast<int>(nodes.cols());
  const Gauge gauge = Gauge::anchor_free(dim, count);
  CrlbResult result;
  result.parameters = gauge.size;
  Eigen::MatrixXd fisher =
      fisher_information(nodes, links, model, gauge, options.coincident_tolerance_m, &result.skipped_links);
  const double max_variance = options.sigma_max_m * options.sigma_max_m;

  // Fills result from the factor (consumed); true when some UAV's bound exceeds σ_max.
  auto evaluate = [&](FisherFactor&& factor) {
    const bool pd = factor.positive_definite();
    const int floored = factor.floored_eigenvalues();
    const Eigen::VectorXd weak_weight = factor.unobservable_weight();
    const Eigen::MatrixXd r = std::move(factor).covariance_factor();
    result.uavs.clear();
    result.unobservable.clear();
    bool too_wide = false;
    for (int n = 2; n < count; ++n) {
      UavBound b;
      b.id = n;
      b.position = nodes.col(n);
      b.covariance = Eigen::MatrixXd::Zero(dim, dim);
      const int o = gauge.offset[n], f = gauge.free[n];
      const auto cols = r.middleCols(o, f);
      b.covariance.topLeftCorner(f, f).noalias() = cols.transpose() * cols;
      b.ellipse = error_ellipse(b.covariance, options.confidence_scale);
      const double weak = weak_weight.segment(o, f).sum();
      const double widest = b.ellipse.semi_axes_m[0] / options.confidence_scale;
      too_wide = too_wide || widest * widest > max_variance;
      b.observable = weak < 1e-3 && widest * widest <= max_variance * (1.0 + 1e-9);
      if (!b.observable) result.unobservable.push_back(n);
      result.uavs.push_back(std::move(b));
    }
    result.positive_definite = pd;
    result.floored_eigenvalues = floored;
    const int unknown_uavs = std::max(1, count - 2);
    result.rmse_m = std::sqrt(r.squaredNorm() / unknown_uavs);
    return too_wide;
  };

  FisherFactor factor(std::move(fisher), options.sigma_max_m);
  const bool was_definite = factor.positive_definite();
  if (evaluate(std::move(factor)) && was_definite) {
    // Numerically definite, yet a UAV's bound exceeds σ_max: floor J after all (rare; J
    // is rebuilt rather than kept, so the common path holds one n × n matrix).
    evaluate(FisherFactor(fisher_information(nodes, links, model, gauge, options.coincident_tolerance_m),
                          options.sigma_max_m, true));
  }
  return result;
}

}  // namespace skein
