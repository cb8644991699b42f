// The `ekf` estimator of the closed loop (ekf.h).
#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/SparseCore>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "skein/estimation/ekf.h"
#include "linalg/sparse.h"
#include "bounds/fisher.h"
#include "bounds/information_chain.h"
#include "skein/estimation/localizer.h"

namespace skein {
namespace {

/// Gauss–Newton normal equations of the whitened measurement residuals at `nodes`:
/// Hᵀ H over the unknowns goes to `sink(i, j, g gᵀ)` per residual (g = ∂r/∂p_i, ∂r/∂p_j = −g),
/// b −= Hᵀ r; `info` (D × D per node) collects each node's own block of Hᵀ H. Residuals beyond
/// `gate` are left out: r² > gate² · spread(l, i, j, g), spread = 1 + g_fᵀ P⁻ g_f over the free
/// coordinates (the whitened residual against its predicted spread, so a filter still far
/// from the truth is not gated blind). Returns the number gated.
/// The gaussian law's σ = σ0 d is evaluated at `reference` (the prediction), as an EKF
/// evaluates R(θ⁻): iterating it with d in the denominator would bias d by (1 + σ0²) — the
/// minimizer of Σ (z_k/d − 1)² is Σz²/Σz, 15 % long at σ0 = 0.39.
template <int D, class Spread, class Sink>
int accumulate_residuals(const Points& nodes, const Points& reference, const Measurements& z, const SensorModel& model,
                         const Gauge& gauge, double gate, const Spread& spread, const Sink& sink, Eigen::VectorXd& b,
                         std::vector<Eigen::MatrixXd>& info) {
  using V = Eigen::Matrix<double, D, 1>;
  using M = Eigen::Matrix<double, D, D>;
  int gated = 0;
  const double sb = model.sigma_bearing_rad;
  auto add = [&](std::size_t l, int i, int j, const V& g, double r) {
    if (r * r > gate * gate * spread(l, i, j, g)) {
      ++gated;
      return;
    }
    const M gg = g * g.transpose();
    const int oi = gauge.offset[i], fi = gauge.free[i], oj = gauge.offset[j], fj = gauge.free[j];
    if (fi > 0) b.segment(oi, fi) -= (g * r).head(fi);
    if (fj > 0) b.segment(oj, fj) += (g * r).head(fj);
    sink(i, j, gg);
    info[i].template topLeftCorner<D, D>() += gg;
    info[j].template topLeftCorner<D, D>() += gg;
  };
  using G = Eigen::Matrix<double, 1, D>;
  for (std::size_t l = 0; l < z.links.size(); ++l) {
    const Link& link = z.links[l];
    const auto e = static_cast<Eigen::Index>(l);
    const V delta = nodes.col(link.i).template head<D>() - nodes.col(link.j).template head<D>();
    G jacobian;  // ∂h/∂p_i of the observation (observation.h); the whitened row is ∂r/∂p_i = −J/σ
    const double d = range(delta, model.ranging() ? &jacobian : nullptr);
    if (!(d > 1e-9)) continue;
    if (model.ranging() && z.range.size() > 0) {
      const double zr = z.range[e];
      if (std::isfinite(zr) && zr > 0.0) {
        const double s0 = model.sigma0(link.los);
        double r, dr_dd;
        if (model.noise == RangingNoise::gaussian) {
          const double d_ref = std::max(1e-9, (reference.col(link.i) - reference.col(link.j)).norm());
          r = (zr - d) / (s0 * d_ref);
          dr_dd = -1.0 / (s0 * d_ref);
        } else {
          r = (std::log(zr) - std::log(d)) / s0;
          dr_dd = -1.0 / (s0 * d);
        }
        add(l, link.i, link.j, V(dr_dd * jacobian.transpose()), r);
      }
    }
    if (model.bearing() && z.bearing.size() > 0 && link.los) {
      if (!bearing_defined(delta, 1e-9)) continue;
      const double phi = azimuth(delta, &jacobian);
      const double zb = z.bearing(0, e);
      if (std::isfinite(zb)) add(l, link.i, link.j, V(jacobian.transpose() / -sb), wrap_angle(zb - phi) / sb);
      if constexpr (D == 3) {
        const double el = elevation(delta, &jacobian);
        const double ze = z.bearing(1, e);
        if (std::isfinite(ze)) add(l, link.i, link.j, V(jacobian.transpose() / -sb), wrap_angle(ze - el) / sb);
      }
    }
  }
  return gated;
}

/// The dense normal equations: a = Hᵀ H, gated against the dense P⁻ (null: no gate spread).
int normal_equations(const Points& nodes, const Points& reference, const Measurements& z, const SensorModel& model,
                     const Gauge& gauge, double gate, const Eigen::MatrixXd* p_pred, Eigen::MatrixXd& a,
                     Eigen::VectorXd& b, std::vector<Eigen::MatrixXd>& info) {
  a.setZero(gauge.size, gauge.size);
  b.setZero(gauge.size);
  info.assign(static_cast<std::size_t>(gauge.node_count()), Eigen::MatrixXd::Zero(nodes.rows(), nodes.rows()));
  auto run = [&]<int D>(std::integral_constant<int, D>) {
    using V = Eigen::Matrix<double, D, 1>;
    using M = Eigen::Matrix<double, D, D>;
    auto spread = [&](std::size_t, int i, int j, const V& g) {
      double s = 1.0;
      if (!p_pred) return s;
      const int oi = gauge.offset[i], fi = gauge.free[i], oj = gauge.offset[j], fj = gauge.free[j];
      if (fi > 0) s += g.head(fi).dot(p_pred->block(oi, oi, fi, fi) * g.head(fi));
      if (fj > 0) s += g.head(fj).dot(p_pred->block(oj, oj, fj, fj) * g.head(fj));
      if (fi > 0 && fj > 0) s -= 2.0 * g.head(fi).dot(p_pred->block(oi, oj, fi, fj) * g.head(fj));
      return s;
    };
    auto sink = [&](int i, int j, const M& gg) {
      const int oi = gauge.offset[i], fi = gauge.free[i], oj = gauge.offset[j], fj = gauge.free[j];
      if (fi > 0) a.block(oi, oi, fi, fi) += gg.topLeftCorner(fi, fi);
      if (fj > 0) a.block(oj, oj, fj, fj) += gg.topLeftCorner(fj, fj);
      if (fi > 0 && fj > 0) {
        a.block(oi, oj, fi, fj) -= gg.topLeftCorner(fi, fj);
        a.block(oj, oi, fj, fi) -= gg.topLeftCorner(fj, fi);
      }
    };
    return accumulate_residuals<D>(nodes, reference, z, model, gauge, gate, spread, sink, b, info);
  };
  return nodes.rows() == 2 ? run(std::integral_constant<int, 2>{}) : run(std::integral_constant<int, 3>{});
}

Eigen::VectorXd pack(const Points& nodes, const Gauge& g) {
  Eigen::VectorXd t(g.size);
  for (int n = 0; n < g.node_count(); ++n)
    for (int c = 0; c < g.free[n]; ++c) t[g.offset[n] + c] = nodes(c, n);
  return t;
}

void unpack(const Eigen::VectorXd& t, const Gauge& g, Points& nodes) {
  for (int n = 0; n < g.node_count(); ++n)
    for (int c = 0; c < g.free[n]; ++c) nodes(c, n) = t[g.offset[n] + c];
}

/// Whether some node's own information block (`own`, from the normal equations) has an
/// eigenvalue below `floor`: the step's links do not fix it.
bool any_weak(const std::vector<Eigen::MatrixXd>& own, const Gauge& gauge, double floor) {
  for (int n = 0; n < gauge.node_count(); ++n) {
    const int f = gauge.free[n];
    if (f == 0) continue;
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> e(own[n].topLeftCorner(f, f));
    if (e.eigenvalues().minCoeff() < floor) return true;
  }
  return false;
}

}  // namespace

// ---------------------------------------------------------------------------------------

struct EkfEstimator::Sparse {
  InformationChain filter;
};

EkfEstimator::EkfEstimator(const SensorModel& model, std::vector<Box> obstacles, const EkfOptions& options)
    : model_(model), obstacles_(std::move(obstacles)), options_(options) {}
EkfEstimator::~EkfEstimator() = default;
EkfEstimator::EkfEstimator(EkfEstimator&&) noexcept = default;
EkfEstimator& EkfEstimator::operator=(EkfEstimator&&) noexcept = default;

int EkfEstimator::pattern_choices() const { return sparse_ ? sparse_->filter.choices : 0; }

Eigen::MatrixXd EkfEstimator::node_covariance(int n) const {
  const int dim = static_cast<int>(state_.rows());
  Eigen::MatrixXd c = Eigen::MatrixXd::Zero(dim, dim);
  const int o = gauge_.offset[n], f = gauge_.free[n];
  if (f == 0 || !started_) return c;
  c.topLeftCorner(f, f) = sparse_ ? sparse_->filter.factor.inverse_block(o, f) : covariance_.block(o, o, f, f);
  return c;
}

void EkfEstimator::reset(const Points& initial) {
  prior_ = initial;
  gauge_ = Gauge::anchor_free(static_cast<int>(initial.rows()), static_cast<int>(initial.cols()));
  started_ = false;
  sparse_.reset();
}

Points EkfEstimator::estimate(const EstimatorInput& in, EstimateInfo* info) {
  const double floor = 1.0 / (options_.sigma_max_m * options_.sigma_max_m);
  const Eigen::Index dim = in.known.rows();
  if (!started_) {
    // Initialization: the snapshot ML started from the launch formation θ⁽⁰⁾ (the user knows
    // where it launched the swarm: the paper's θ̂⁽⁻¹⁾ = θ⁽⁰⁾), LOS flags from it.
    Points guess = prior_;
    guess.col(1) = in.known.col(1);
    const Measurements z = with_predicted_los(in.z, guess, in.frame, obstacles_);
    const bool go_sparse =
        options_.solver == EkfSolver::sparse ||
        (options_.solver == EkfSolver::automatic && gauge_.size >= options_.sparse_min_parameters &&
         sparse_links(z.links.size(), static_cast<int>(guess.cols())));
    if (go_sparse) {
      sparse_ = std::make_unique<Sparse>();
      return estimate_sparse(in, info);
    }
    const LocalizerResult r = localize_ml(z, model_, static_cast<int>(dim), static_cast<int>(guess.cols()),
                                          in.known.col(1), &guess, &guess);
    state_ = r.positions;
    covariance_ = r.covariance;
    if (info) info->unobservable = !r.unobservable.empty();
    started_ = true;
    return state_;
  }
  if (sparse_) return estimate_sparse(in, info);
  // Predict (no commands: the UAVs were told to hold).
  const Points hold = Points::Zero(state_.rows(), state_.cols() - 1);
  const Points predicted = predict_positions(state_, in.commands ? *in.commands : hold, in.known, in.user_motion);
  const Eigen::MatrixXd p_pred = covariance_ + process_noise(predicted, gauge_, options_.actuation_noise_m);
  const Eigen::MatrixXd y_pred = spd_inverse(p_pred, floor);
  // Update: Gauss–Newton on the MAP cost.
  const Measurements z = with_predicted_los(in.z, predicted, in.frame, obstacles_);
  const Eigen::VectorXd theta_pred = pack(predicted, gauge_);
  Points nodes = predicted;
  Eigen::VectorXd theta = theta_pred;
  Eigen::MatrixXd a;
  Eigen::VectorXd b;
  std::vector<Eigen::MatrixXd> own;
  for (int it = 0; it < options_.iterations; ++it) {
    normal_equations(nodes, predicted, z, model_, gauge_, options_.gate_sigma, &p_pred, a, b, own);
    b -= y_pred * (theta - theta_pred);
    a += y_pred;
    Eigen::LLT<Eigen::MatrixXd> llt(a);
    if (llt.info() != Eigen::Success) break;
    const Eigen::VectorXd delta = llt.solve(b);
    if (!delta.allFinite()) break;
    theta += delta;
    unpack(theta, gauge_, nodes);
    if (delta.norm() < 1e-6) break;
  }
  normal_equations(nodes, predicted, z, model_, gauge_, options_.gate_sigma, &p_pred, a, b, own);
  const bool weak = any_weak(own, gauge_, floor);
  covariance_ = spd_inverse(a + y_pred, floor);
  state_ = nodes;
  if (info) info->unobservable = weak;
  return state_;
}

// ---------------------------------------------------------------------------------------
// The sparse path: the same filter with its information kept on a chordal pattern (the fill
// of the range-limited pairs under a METIS ordering). Each prediction replaces the exact
// (Y⁻¹ + Q)⁻¹, which is dense, by the information of the maximum-determinant completion of
// (Y⁻¹ + Q) on the pattern: every covariance entry the pattern holds — each UAV's own block,
// each measured pair's cross block — is exact for one prediction; the approximation is the
// conditional independence of pairs off the pattern. The update is the dense path's, on
// sparse matrices.

Points EkfEstimator::estimate_sparse(const EstimatorInput& in, EstimateInfo* info) {
  Sparse& sp = *sparse_;
  const double floor = 1.0 / (options_.sigma_max_m * options_.sigma_max_m);
  const double radius = model_.max_range_m + options_.pattern.margin_m;
  const int dim = static_cast<int>(in.known.rows());
  const int count = static_cast<int>(prior_.cols());
  const double sa = options_.actuation_noise_m;
  // Normal equations with a sparse Hᵀ H; the gate spread from the predicted covariance's
  // blocks (node blocks and each link's cross block, read off the selected inverse).
  std::vector<Eigen::MatrixXd> own;
  auto normal = [&]<int D>(std::integral_constant<int, D>, const Points& nodes, const Points& reference,
                           const Measurements& z, const std::vector<Eigen::Matrix3d>* node_p,
                           const std::vector<Eigen::Matrix3d>* cross_p, Eigen::VectorXd& b) {
    using V = Eigen::Matrix<double, D, 1>;
    using M = Eigen::Matrix<double, D, D>;
    std::vector<LinkInformation<D>> blocks;
    blocks.reserve(z.links.size() * (model_.ranging() && model_.bearing() ? 2 : 1));
    b.setZero(gauge_.size);
    own.assign(static_cast<std::size_t>(count), Eigen::MatrixXd::Zero(dim, dim));
    auto spread = [&](std::size_t l, int i, int j, const V& g) {
      double s = 1.0;
      if (!node_p) return s;
      const int fi = gauge_.free[i], fj = gauge_.free[j];
      if (fi > 0) s += g.head(fi).dot((*node_p)[i].topLeftCorner(fi, fi) * g.head(fi));
      if (fj > 0) s += g.head(fj).dot((*node_p)[j].topLeftCorner(fj, fj) * g.head(fj));
      if (fi > 0 && fj > 0) s -= 2.0 * g.head(fi).dot((*cross_p)[l].topLeftCorner(fi, fj) * g.head(fj));
      return s;
    };
    auto sink = [&](int i, int j, const M& gg) { blocks.push_back({i, j, gg}); };
    accumulate_residuals<D>(nodes, reference, z, model_, gauge_, node_p ? options_.gate_sigma : 1e300, spread, sink, b,
                            own);
    return assemble_link_information<D>(blocks, gauge_);
  };
  auto normal_equations_sparse = [&](const Points& nodes, const Points& reference, const Measurements& z,
                                     const std::vector<Eigen::Matrix3d>* node_p,
                                     const std::vector<Eigen::Matrix3d>* cross_p, Eigen::VectorXd& b) {
    return dim == 2 ? normal(std::integral_constant<int, 2>{}, nodes, reference, z, node_p, cross_p, b)
                    : normal(std::integral_constant<int, 3>{}, nodes, reference, z, node_p, cross_p, b);
  };
  auto fail = [&](const char* what) {
    throw std::runtime_error(std::string("ekf (sparse): ") + what);
  };

  if (!started_) {
    Points guess = prior_;
    guess.col(1) = in.known.col(1);
    const Measurements z = with_predicted_los(in.z, guess, in.frame, obstacles_);
    LocalizerOptions opt;
    opt.compute_covariance = false;
    const LocalizerResult r =
        localize_ml(z, model_, dim, count, in.known.col(1), &guess, &guess, opt);
    state_ = r.positions;
    // Y₀ = Hᵀ H at the snapshot (no gate), with the 1/σ_max² floor where it is not definite.
    Eigen::VectorXd b;
    const Eigen::SparseMatrix<double> h = normal_equations_sparse(state_, state_, z, nullptr, nullptr, b);
    if (!sp.filter.choose(state_, radius, z.links, gauge_) || !sp.filter.set_information(h, floor))
      fail("the initial information cannot be factored");
    if (info) info->unobservable = !r.unobservable.empty();
    started_ = true;
    return state_;
  }

  const Points hold = Points::Zero(state_.rows(), state_.cols() - 1);
  const Points predicted = predict_positions(state_, in.commands ? *in.commands : hold, in.known, in.user_motion);
  Measurements z = with_predicted_los(in.z, predicted, in.frame, obstacles_);
  // Links off the pattern (a pair closed in beyond the margin): a few are left out of this
  // update; beyond `repattern_fraction` of the links the pattern is chosen again.
  {
    const std::vector<std::size_t> off = sp.filter.off_pattern(z.links, gauge_);
    if (static_cast<double>(off.size()) > options_.pattern.repattern_fraction * static_cast<double>(z.links.size())) {
      if (!sp.filter.choose(predicted, radius, z.links, gauge_)) fail("the pattern cannot be re-chosen");
    } else {
      for (std::size_t l : off) {
        if (z.range.size() > 0) z.range[static_cast<Eigen::Index>(l)] = std::numeric_limits<double>::quiet_NaN();
        if (z.bearing.size() > 0) z.bearing.col(static_cast<Eigen::Index>(l)).setConstant(std::numeric_limits<double>::quiet_NaN());
      }
    }
  }
  // The predicted covariance's blocks for the gate, then the predicted information.
  std::vector<Eigen::Matrix3d> cross_p;  // each link's cross block (zero-padded)
  const std::vector<Eigen::Matrix3d>& node_p = sp.filter.node_cov;
  const Eigen::SparseMatrix<double>& y_pred = [&]() -> const Eigen::SparseMatrix<double>& {
    sp.filter.add_process_noise(sa, predicted, gauge_);
    cross_p.assign(z.links.size(), Eigen::Matrix3d::Zero());
    for (std::size_t l = 0; l < z.links.size(); ++l) {
      const int i = z.links[l].i, j = z.links[l].j, fi = gauge_.free[i], fj = gauge_.free[j];
      if (fi == 0 || fj == 0) continue;
      Eigen::Matrix3d& c = cross_p[l];
      for (int r = 0; r < fi; ++r)
        for (int k = 0; k < fj; ++k) c(r, k) = sp.filter.factor.inverse(gauge_.offset[i] + r, gauge_.offset[j] + k);
    }
    return sp.filter.predicted_information(gauge_);
  }();
  const Eigen::VectorXd theta_pred = pack(predicted, gauge_);
  Points nodes = predicted;
  Eigen::VectorXd theta = theta_pred;
  // Gauss–Newton, stopped once a step moves θ by less than 0.03 σ in the RMS (δᵀ A δ / n
  // < 1e-3, A the information it was solved with); the factor of the last A is the
  // posterior's (the IEKF's covariance takes the Jacobian of the last iterate).
  Eigen::VectorXd b;
  Eigen::SparseMatrix<double>& a = sp.filter.information;  // the posterior's, when factored
  bool factored = false;
  for (int it = 0; it < options_.iterations; ++it) {
    const Eigen::SparseMatrix<double> h = normal_equations_sparse(nodes, predicted, z, &node_p, &cross_p, b);
    b -= y_pred * (theta - theta_pred);
    add_on_pattern(y_pred, h, a);
    factored = sp.filter.factor.factorize(a, floor);
    if (!factored) break;
    const Eigen::VectorXd delta = sp.filter.factor.solve(b);
    if (!delta.allFinite()) break;
    theta += delta;
    unpack(theta, gauge_, nodes);
    if (delta.dot(b) < 1e-3 * static_cast<double>(gauge_.size)) break;
  }
  if (factored) {
    sp.filter.factor.selected_inverse();
  } else {
    const Eigen::SparseMatrix<double> h = normal_equations_sparse(nodes, predicted, z, &node_p, &cross_p, b);
    if (!sp.filter.set_information(y_pred, h, floor)) fail("the posterior information cannot be factored");
  }
  state_ = nodes;
  if (info) info->unobservable = any_weak(own, gauge_, floor);
  return state_;
}

}  // namespace skein
