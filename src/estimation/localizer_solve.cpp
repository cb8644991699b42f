// The snapshot localizer's Levenberg–Marquardt (step 2 of skein/estimation/localizer.h, which
// has the mathematics): skein's dense solver on the normal equations, and the Ceres solve.
//
// The known nodes (user, UAV 1) are constant parameter blocks; in 3-D UAV 2's z is held at 0
// by a SubsetManifold (the frame's gauge). Both solvers use the same residual blocks
// (localizer_cost.cpp) and the same step control and stop tests.
#include "estimation/localizer_internal.h"

#include <ceres/ceres.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <memory>

namespace skein {
namespace localizer {
namespace {

// The step control and stop tests of dense_lm, Ceres' defaults of the same names.
constexpr double kInitialTrustRegionRadius = 1e4;
constexpr double kMaxTrustRegionRadius = 1e16;
constexpr double kMinTrustRegionRadius = 1e-32;
constexpr double kMinLmDiagonal = 1e-6;
constexpr double kMaxLmDiagonal = 1e32;
constexpr double kMinRelativeDecrease = 1e-3;
constexpr double kGradientTolerance = 1e-10;
constexpr double kParameterTolerance = 1e-8;

/// JᵀJ += and Jᵀr += of every term at y (see DenseLm); returns ½ Σ ‖r‖².
template <int D>
double assemble_normal_equations(const std::vector<Term>& terms, const Gauge& gauge, const Points& y,
                                 Eigen::MatrixXd& h, Eigen::VectorXd& g) {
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
    const int fi = gauge.free[t.i], fj = gauge.free[t.j];
    if (fi == 0 && fj == 0) continue;
    const int oi = gauge.offset[t.i], oj = gauge.offset[t.j];
    const Sq a = ji.transpose() * ji;  // ∂r/∂p_j = −∂r/∂p_i
    const V b = ji.transpose() * rv;
    if (fi == D) {
      h.template block<D, D>(oi, oi) += a;
      g.template segment<D>(oi) += b;
    } else if (fi > 0) {
      h.block(oi, oi, fi, fi) += a.topLeftCorner(fi, fi);
      g.segment(oi, fi) += b.head(fi);
    }
    if (fj == D) {
      h.template block<D, D>(oj, oj) += a;
      g.template segment<D>(oj) -= b;
    } else if (fj > 0) {
      h.block(oj, oj, fj, fj) += a.topLeftCorner(fj, fj);
      g.segment(oj, fj) -= b.head(fj);
    }
    if (fi == D && fj == D) {
      h.template block<D, D>(oi, oj) -= a;
      h.template block<D, D>(oj, oi) -= a.transpose();
    } else if (fi > 0 && fj > 0) {
      h.block(oi, oj, fi, fj) -= a.topLeftCorner(fi, fj);
      h.block(oj, oi, fj, fi) -= a.topLeftCorner(fj, fi);
    }
  }
  return total;
}

/// What one Levenberg–Marquardt run reports.
struct LmSummary {
  bool ok = false;         ///< finite start and result
  bool converged = false;  ///< a convergence test held (not the iteration limit)
  int iterations = 0;      ///< steps tried, successful or not
  double cost = 0.0;       ///< final ½ Σ ‖r‖²
};

/// Levenberg–Marquardt on the normal equations, dense, for problems of up to a few hundred
/// unknowns: JᵀJ and Jᵀr are assembled term by term (a term's residuals depend on
/// Δ = p_i − p_j only, so ∂r/∂p_j = −∂r/∂p_i and its three D×D blocks of JᵀJ share one
/// product A = J_iᵀ J_i: +A at (i,i) and (j,j), −A at (i,j)); no Jacobian matrix is stored.
/// Step control as Ceres' LM (so both solvers stop alike): (JᵀJ + μ diag(JᵀJ)) δ = −Jᵀr with
/// diag clamped to [1e-6, 1e32], μ = 1/radius, initial radius 1e4; a step with gain ratio
/// ρ > 1e-3 is taken and radius /= max(1/3, 1 − (2ρ − 1)³), else radius /= ν, ν ← 2ν.
/// Stops at |ΔF| ≤ function_tolerance · F, ‖Jᵀr‖∞ ≤ 1e-10 or ‖δ‖ ≤ 1e-8 (‖θ‖ + 1e-8).
/// The known coordinates of x (gauge.free) are never touched.
class DenseLm {
 public:
  DenseLm(const std::vector<Term>& terms, const Gauge& gauge, Points& x, double function_tolerance)
      : terms_(terms), gauge_(gauge), x_(x), function_tolerance_(function_tolerance), h_(gauge.size, gauge.size),
        g_(gauge.size), a_(gauge.size, gauge.size), llt_(gauge.size) {}

  LmSummary run(int max_iterations) {
    LmSummary out;
    cost_ = linearize(x_);
    if (!std::isfinite(cost_) || !g_.allFinite() || !h_.allFinite()) return out;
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

  /// ½ Σ ‖r‖² at y, JᵀJ into h_ and Jᵀr into g_.
  double linearize(const Points& y) {
    h_.setZero();
    g_.setZero();
    const double total = gauge_.dimension == 2 ? assemble_normal_equations<2>(terms_, gauge_, y, h_, g_)
                                               : assemble_normal_equations<3>(terms_, gauge_, y, h_, g_);
    return std::isfinite(total) ? total : std::numeric_limits<double>::infinity();
  }

  double theta_norm(const Points& y) const {
    double s = 0.0;
    for (int k = 0; k < gauge_.node_count(); ++k) s += y.col(k).head(gauge_.free[k]).squaredNorm();
    return std::sqrt(s);
  }

  /// One iteration: the damped step δ from x_, tried.
  Step step() {
    a_ = h_;
    a_.diagonal() += (1.0 / radius_) * h_.diagonal().cwiseMax(kMinLmDiagonal).cwiseMin(kMaxLmDiagonal);
    llt_.compute(a_);
    if (llt_.info() != Eigen::Success) return Step::rejected;
    const Eigen::VectorXd delta = -llt_.solve(g_);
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
    const double model_decrease = -(g_.dot(delta) + 0.5 * delta.dot(h_ * delta));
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
  Eigen::MatrixXd h_;  ///< JᵀJ at x_
  Eigen::VectorXd g_;  ///< Jᵀr at x_
  Eigen::MatrixXd a_;  ///< the damped JᵀJ
  Eigen::LLT<Eigen::MatrixXd> llt_;
  Points trial_;
  double cost_ = 0.0;  ///< ½ Σ ‖r‖² at x_
  double radius_ = kInitialTrustRegionRadius;
  double nu_ = 2.0;
};

/// Ceres' problem options: the residual blocks stay the Problem's.
ceres::Problem::Options problem_options() {
  ceres::Problem::Options o;
  o.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  o.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  o.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  o.disable_all_safety_checks = true;
  return o;
}

/// Ceres' solver options for `unknowns` unknowns: LM, dense normal Cholesky for small
/// problems, sparse normal Cholesky (SuiteSparse, else Eigen's) for large ones.
ceres::Solver::Options solver_options(int unknowns, const LocalizerOptions& options) {
  constexpr int kCeresDenseMax = 64;  // Ceres' own dense/sparse crossover (bench/localizer_bench)
  ceres::Solver::Options so;
  so.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  if (unknowns <= kCeresDenseMax) {
    so.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
  } else if (ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::SUITE_SPARSE)) {
    so.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
    so.sparse_linear_algebra_library_type = ceres::SUITE_SPARSE;
  } else if (ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::EIGEN_SPARSE)) {
    so.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
    so.sparse_linear_algebra_library_type = ceres::EIGEN_SPARSE;
  } else {
    so.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
  }
  so.num_threads = 1;
  so.max_num_iterations = std::max(0, options.max_iterations);
  so.function_tolerance = options.function_tolerance;
  so.logging_type = ceres::SILENT;
  so.minimizer_progress_to_stdout = false;
  return so;
}

}  // namespace

/// Ceres' problem over the columns of x (one parameter block per node; the known ones
/// constant, 3-D UAV 2 with its z held) and its solver options.
struct Solve::Ceres {
  Ceres(const Problem& p, Points& x) : problem(problem_options()), options(solver_options(p.gauge.size, p.options)) {
    for (const Term& t : p.terms)
      problem.AddResidualBlock(t.cost.get(), nullptr, x.col(t.i).data(), x.col(t.j).data());
    for (int n = 0; n < p.gauge.node_count(); ++n) {
      double* block = x.col(n).data();
      if (!problem.HasParameterBlock(block)) continue;
      if (p.gauge.free[n] == 0)
        problem.SetParameterBlockConstant(block);
      else if (p.gauge.free[n] < p.gauge.dimension)
        problem.SetManifold(block, &z_fixed);
    }
  }

  ceres::SubsetManifold z_fixed{3, {2}};  ///< a 3-D block with coordinate 2 (z) held
  ceres::Problem problem;
  ceres::Solver::Options options;
};

Solve::Solve(const Problem& p, const Points& init) : p_(p), x_(init) {
  const LocalizerOptions::Solver solver = p.options.solver;
  if (solver == LocalizerOptions::Solver::ceres ||
      (solver == LocalizerOptions::Solver::automatic && p.gauge.size > p.options.dense_max_unknowns))
    ceres_ = std::make_unique<Ceres>(p, x_);
}

Solve::~Solve() = default;

Run Solve::operator()(Points start) {
  Run run;
  run.start = std::move(start);
  run.estimate = run.start;
  if (p_.terms.empty()) return run;
  x_ = run.start;
  if (ceres_)
    run_ceres(run);
  else
    run_dense(run);
  pin_known(run.estimate, p_.u1, p_.gauge);
  return run;
}

void Solve::run_ceres(Run& run) {
  ceres::Solver::Summary summary;
  ceres::Solve(ceres_->options, &ceres_->problem, &summary);
  run.iterations = std::max(0, summary.num_successful_steps) + std::max(0, summary.num_unsuccessful_steps);
  if (x_.allFinite() && std::isfinite(summary.final_cost) && summary.termination_type != ceres::FAILURE) {
    run.estimate = x_;
    run.converged = summary.termination_type == ceres::CONVERGENCE;
    run.cost = summary.final_cost;
  } else {
    run.cost = total_cost(p_.terms, run.start);
  }
}

void Solve::run_dense(Run& run) {
  const LmSummary summary =
      DenseLm(p_.terms, p_.gauge, x_, p_.options.function_tolerance).run(std::max(0, p_.options.max_iterations));
  run.iterations = summary.iterations;
  if (summary.ok && x_.allFinite()) {
    run.estimate = x_;
    run.converged = summary.converged;
    run.cost = summary.cost;
  } else {
    run.cost = total_cost(p_.terms, run.start);
  }
}

}  // namespace localizer
}  // namespace skein
