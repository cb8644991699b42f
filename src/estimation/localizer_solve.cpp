// The snapshot localizer's Levenberg–Marquardt (step 2 of skein/estimation/localizer.h, which
// has the mathematics): one loop on the normal equations over θ — the known coordinates (the
// user, UAV 1, in 3-D UAV 2's z: the frame's gauge) held — with a dense or a sparse storage
// of JᵀJ, the residual blocks of localizer_cost.cpp.
#include "estimation/localizer_internal.h"


#include <Eigen/Cholesky>
#include <Eigen/SparseCore>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <memory>

#include "bounds/fisher.h"
#include "linalg/sparse.h"

namespace skein {
namespace localizer {
namespace {

// The step control and stop tests, Ceres' defaults of the same names.
constexpr double kInitialTrustRegionRadius = 1e4;
constexpr double kMaxTrustRegionRadius = 1e16;
constexpr double kMinTrustRegionRadius = 1e-32;
constexpr double kMinLmDiagonal = 1e-6;
constexpr double kMaxLmDiagonal = 1e32;
constexpr double kMinRelativeDecrease = 1e-3;
constexpr double kGradientTolerance = 1e-10;
constexpr double kParameterTolerance = 1e-8;

/// Each term's residuals at y into `sink(t, A, b)`: its D × D block A = J_iᵀ J_i of JᵀJ (its
/// [A −A; −A A] on nodes i and j) and b = J_iᵀ r (+b on node i's Jᵀr, −b on node j's);
/// returns ½ Σ ‖r‖².
template <int D, class Sink>
double assemble_normal_equations(const std::vector<Term>& terms, const Gauge& gauge, const Points& y,
                                 const Sink& sink) {
  using Jac = Eigen::Matrix<double, Eigen::Dynamic, D, Eigen::RowMajor, kMaxResiduals, D>;
  using Sq = Eigen::Matrix<double, D, D>;
  using V = Eigen::Matrix<double, D, 1>;
  double total = 0.0;
  std::array<double, kMaxResiduals> r{};
  Jac ji(kMaxResiduals, D), jj(kMaxResiduals, D);
  for (const Term& t : terms) {
    const int nr = t.cost->num_residuals();
    ji.resize(nr, D);
    jj.resize(nr, D);
    const std::array<const double*, 2> params{y.col(t.i).data(), y.col(t.j).data()};
    std::array<double*, 2> jac{ji.data(), jj.data()};
    t.cost->Evaluate(params.data(), r.data(), jac.data());
    const Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxResiduals, 1>> rv(r.data(), nr);
    total += 0.5 * rv.squaredNorm();
    if (gauge.free[t.i] == 0 && gauge.free[t.j] == 0) continue;
    const Sq a = ji.transpose() * ji;  // ∂r/∂p_j = −∂r/∂p_i
    const V b = ji.transpose() * rv;
    sink(t, a, b);
  }
  return total;
}

/// g += b on node i's free coordinates and −b on node j's.
template <int D>
void add_gradient(const Term& t, const Eigen::Matrix<double, D, 1>& b, const Gauge& gauge, Eigen::VectorXd& g) {
  const int fi = gauge.free[t.i], fj = gauge.free[t.j], oi = gauge.offset[t.i], oj = gauge.offset[t.j];
  if (fi == D) g.template segment<D>(oi) += b;
  else if (fi > 0) g.segment(oi, fi) += b.head(fi);
  if (fj == D) g.template segment<D>(oj) -= b;
  else if (fj > 0) g.segment(oj, fj) -= b.head(fj);
}

/// Dense normal equations: JᵀJ as a dense matrix, the damped system by a dense Cholesky (the
/// nearly complete graphs of an indoor swarm).
template <int D>
class DenseNormal {
  using Sq = Eigen::Matrix<double, D, D>;
  using V = Eigen::Matrix<double, D, 1>;

 public:
  explicit DenseNormal(const Gauge& gauge) : gauge_(gauge), h_(gauge.size, gauge.size), a_(gauge.size, gauge.size), llt_(gauge.size) {}

  /// ½ Σ ‖r‖² at y; JᵀJ kept, Jᵀr into g.
  double assemble(const std::vector<Term>& terms, const Points& y, Eigen::VectorXd& g) {
    h_.setZero();
    return assemble_normal_equations<D>(terms, gauge_, y, [&](const Term& t, const Sq& a, const V& b) {
      add_block(t, a);
      add_gradient<D>(t, b, gauge_, g);
    });
  }
  bool finite() const { return h_.allFinite(); }
  /// JᵀJ + μ diag(JᵀJ) (diag clamped) factored; false where it is not definite.
  bool factor(double mu) {
    a_ = h_;
    a_.diagonal() += mu * h_.diagonal().cwiseMax(kMinLmDiagonal).cwiseMin(kMaxLmDiagonal);
    llt_.compute(a_);
    return llt_.info() == Eigen::Success;
  }
  Eigen::VectorXd solve(const Eigen::VectorXd& g) const { return llt_.solve(g); }
  /// δᵀ JᵀJ δ.
  double quadratic(const Eigen::VectorXd& delta) const { return delta.dot(h_ * delta); }

 private:
  /// The term's [A −A; −A A] into h_.
  void add_block(const Term& t, const Sq& a) {
    const int fi = gauge_.free[t.i], fj = gauge_.free[t.j], oi = gauge_.offset[t.i], oj = gauge_.offset[t.j];
    if (fi == D) h_.template block<D, D>(oi, oi) += a;
    else if (fi > 0) h_.block(oi, oi, fi, fi) += a.topLeftCorner(fi, fi);
    if (fj == D) h_.template block<D, D>(oj, oj) += a;
    else if (fj > 0) h_.block(oj, oj, fj, fj) += a.topLeftCorner(fj, fj);
    if (fi == D && fj == D) {
      h_.template block<D, D>(oi, oj) -= a;
      h_.template block<D, D>(oj, oi) -= a.transpose();
    } else if (fi > 0 && fj > 0) {
      h_.block(oi, oj, fi, fj) -= a.topLeftCorner(fi, fj);
      h_.block(oj, oi, fj, fi) -= a.topLeftCorner(fj, fi);
    }
  }

  const Gauge& gauge_;
  Eigen::MatrixXd h_;  ///< JᵀJ
  Eigen::MatrixXd a_;  ///< the damped JᵀJ
  Eigen::LLT<Eigen::MatrixXd> llt_;
};

/// Sparse normal equations: JᵀJ on the links' pattern (bounds/fisher.h's assembly), the
/// damped system by the supernodal Cholesky (linalg/sparse.h), its analysis kept while the
/// pattern is (range-limited swarms).
template <int D>
class SparseNormal {
 public:
  explicit SparseNormal(const Gauge& gauge) : gauge_(gauge) {}

  double assemble(const std::vector<Term>& terms, const Points& y, Eigen::VectorXd& g) {
    blocks_.clear();
    const double total = assemble_normal_equations<D>(
        terms, gauge_, y, [&](const Term& t, const Eigen::Matrix<double, D, D>& a, const Eigen::Matrix<double, D, 1>& b) {
          blocks_.push_back({t.i, t.j, a});
          add_gradient<D>(t, b, gauge_, g);
        });
    h_ = assemble_link_information<D>(blocks_, gauge_);
    return total;
  }
  bool finite() const {
    return Eigen::Map<const Eigen::VectorXd>(h_.valuePtr(), h_.nonZeros()).allFinite();
  }
  bool factor(double mu) {
    Eigen::SparseMatrix<double> damping(h_.rows(), h_.cols());
    damping.setIdentity();
    damping.diagonal() = mu * Eigen::VectorXd(h_.diagonal()).cwiseMax(kMinLmDiagonal).cwiseMin(kMaxLmDiagonal);
    a_ = h_ + damping;
    return llt_.factorize(a_);
  }
  Eigen::VectorXd solve(const Eigen::VectorXd& g) const { return llt_.solve(g); }
  double quadratic(const Eigen::VectorXd& delta) const { return delta.dot(h_ * delta); }

 private:
  const Gauge& gauge_;
  std::vector<LinkInformation<D>> blocks_;
  Eigen::SparseMatrix<double> h_, a_;  ///< JᵀJ, and damped
  SupernodalCholesky llt_;
};

/// What one Levenberg–Marquardt run reports.
struct LmSummary {
  bool ok = false;         ///< finite start and result
  bool converged = false;  ///< a convergence test held (not the iteration limit)
  int iterations = 0;      ///< steps tried, successful or not
  double cost = 0.0;       ///< final ½ Σ ‖r‖²
};

/// Levenberg–Marquardt on the normal equations, dense or sparse (`Normal`): JᵀJ and Jᵀr are
/// assembled term by term (a term's residuals depend on Δ = p_i − p_j only, so
/// ∂r/∂p_j = −∂r/∂p_i and its three D×D blocks of JᵀJ share one product A = J_iᵀ J_i: +A at
/// (i,i) and (j,j), −A at (i,j)); no Jacobian matrix is stored.
/// Step control as Ceres' LM: (JᵀJ + μ diag(JᵀJ)) δ = −Jᵀr with
/// diag clamped to [1e-6, 1e32], μ = 1/radius, initial radius 1e4; a step with gain ratio
/// ρ > 1e-3 is taken and radius /= max(1/3, 1 − (2ρ − 1)³), else radius /= ν, ν ← 2ν.
/// Stops at |ΔF| ≤ function_tolerance · F, ‖Jᵀr‖∞ ≤ 1e-10 or ‖δ‖ ≤ 1e-8 (‖θ‖ + 1e-8).
/// The known coordinates of x (gauge.free) are never touched.
template <class Normal>
class Lm {
 public:
  Lm(const std::vector<Term>& terms, const Gauge& gauge, Points& x, double function_tolerance)
      : terms_(terms), gauge_(gauge), x_(x), function_tolerance_(function_tolerance), normal_(gauge), g_(gauge.size) {}

  LmSummary run(int max_iterations) {
    LmSummary out;
    cost_ = linearize(x_);
    if (!std::isfinite(cost_) || !g_.allFinite() || !normal_.finite()) return out;
    out.ok = true;
    out.cost = cost_;
    if (gauge_.size == 0 || terms_.empty()) {
      out.converged = true;
      return out;
    }
    trial_ = x_;
    for (int it = 0; it < max_iterations; ++it) {
      if (g_.lpNorm<Eigen::Infinity>() <= kGradientTolerance) {
        out.converged = true;
        break;
      }
      ++out.iterations;
      Step s = step();
      if (s == Step::rejected && shrink_radius()) s = Step::converged;
      if (s == Step::converged) out.converged = true;
      if (s == Step::converged || s == Step::stopped) break;
    }
    out.cost = cost_;
    return out;
  }

 private:
  enum class Step {
    taken,      ///< the step lowered the cost
    rejected,   ///< no step or one that did not pay: the trust region shrinks
    converged,  ///< a convergence test held
    stopped,    ///< the cost at the taken step cannot be linearized
  };

  /// ½ Σ ‖r‖² at y, JᵀJ into normal_ and Jᵀr into g_.
  double linearize(const Points& y) {
    g_.setZero();
    const double total = normal_.assemble(terms_, y, g_);
    return std::isfinite(total) ? total : std::numeric_limits<double>::infinity();
  }

  double theta_norm(const Points& y) const {
    double s = 0.0;
    for (int k = 0; k < gauge_.node_count(); ++k) s += y.col(k).head(gauge_.free[k]).squaredNorm();
    return std::sqrt(s);
  }

  /// One iteration: the damped step δ from x_, tried.
  Step step() {
    if (!normal_.factor(1.0 / radius_)) return Step::rejected;
    const Eigen::VectorXd delta = -normal_.solve(g_);
    if (!delta.allFinite()) return Step::rejected;
    if (delta.norm() <= kParameterTolerance * (theta_norm(x_) + kParameterTolerance)) return Step::converged;
    return try_step(delta);
  }

  /// x_ + δ, taken when its gain ratio ρ pays; the trust region then grows.
  Step try_step(const Eigen::VectorXd& delta) {
    for (int k = 0; k < gauge_.node_count(); ++k)
      if (gauge_.free[k] > 0)
        trial_.col(k).head(gauge_.free[k]) =
            x_.col(k).head(gauge_.free[k]) + delta.segment(gauge_.offset[k], gauge_.free[k]);
    const double model_decrease = -(g_.dot(delta) + 0.5 * normal_.quadratic(delta));
    const double trial_cost = total_cost(terms_, trial_);
    const double rho = (cost_ - trial_cost) / model_decrease;
    if (!(std::isfinite(trial_cost) && model_decrease > 0.0 && rho > kMinRelativeDecrease)) return Step::rejected;
    const double change = cost_ - trial_cost;
    x_.swap(trial_);
    trial_ = x_;
    cost_ = linearize(x_);
    radius_ = std::min(kMaxTrustRegionRadius, radius_ / std::max(1.0 / 3.0, 1.0 - std::pow(2.0 * rho - 1.0, 3)));
    nu_ = 2.0;
    if (!std::isfinite(cost_) || !g_.allFinite()) {  // cannot happen after a finite trial; be safe
      cost_ = trial_cost;
      return Step::stopped;
    }
    if (std::abs(change) <= function_tolerance_ * (cost_ + change)) return Step::converged;
    return Step::taken;
  }

  /// After a rejected step: radius /= ν, ν ← 2ν; returns whether the radius fell below its
  /// minimum (converged, as Ceres' min_trust_region_radius).
  bool shrink_radius() {
    radius_ /= nu_;
    nu_ *= 2.0;
    return radius_ < kMinTrustRegionRadius;
  }

  const std::vector<Term>& terms_;
  const Gauge& gauge_;
  Points& x_;
  const double function_tolerance_;
  Normal normal_;      ///< JᵀJ at x_, and its damped factor
  Eigen::VectorXd g_;  ///< Jᵀr at x_
  Points trial_;
  double cost_ = 0.0;  ///< ½ Σ ‖r‖² at x_
  double radius_ = kInitialTrustRegionRadius;
  double nu_ = 2.0;
};

/// One Levenberg–Marquardt run on `Normal` from x.
template <class Normal>
LmSummary run_lm(const Problem& p, Points& x) {
  return Lm<Normal>(p.terms, p.gauge, x, p.options.function_tolerance).run(std::max(0, p.options.max_iterations));
}

}  // namespace

Solve::Solve(const Problem& p, const Points& init) : p_(p), x_(init) {
  const LinearSolver solver = p.options.solver;
  sparse_ = solver == LinearSolver::sparse ||
            (solver == LinearSolver::automatic && p.gauge.size > p.options.dense_max_unknowns);
}

Solve::~Solve() = default;

/// The run's estimate, or its start where LM fails (never a NaN).
Run Solve::operator()(Points start) {
  Run run;
  run.start = std::move(start);
  run.estimate = run.start;
  if (p_.terms.empty()) return run;
  x_ = run.start;
  const bool two = p_.gauge.dimension == 2;
  const LmSummary summary = sparse_ ? (two ? run_lm<SparseNormal<2>>(p_, x_) : run_lm<SparseNormal<3>>(p_, x_))
                                    : (two ? run_lm<DenseNormal<2>>(p_, x_) : run_lm<DenseNormal<3>>(p_, x_));
  run.iterations = summary.iterations;
  if (summary.ok && x_.allFinite()) {
    run.estimate = x_;
    run.converged = summary.converged;
    run.cost = summary.cost;
  } else {
    run.cost = total_cost(p_.terms, run.start);
  }
  pin_known(run.estimate, p_.u1, p_.gauge);
  return run;
}

}  // namespace localizer
}  // namespace skein
