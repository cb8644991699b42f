// The `smoother` estimator of the closed loop (smoother.h).
#include "skein/estimation/smoother.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <deque>
#include <limits>
#include <stdexcept>

#include "bounds/information_chain.h"
#include "estimation/residuals.h"
#include "skein/estimation/localizer.h"

namespace skein {
namespace {

constexpr double kNoGate = std::numeric_limits<double>::infinity();
constexpr int kRestartIterations = 10;  ///< Gauss–Newton steps of the window from dead reckoning

/// One epoch of the window: its estimate, its measurements (gated residuals NaN), and the
/// motion that leads to it from the epoch before: θ_j = A θ_{j−1} + c + w, A = R on each UAV,
/// w ~ N(0, σ² (I + v vᵀ / d1²)).
struct Epoch {
  Points nodes;              ///< θ̄_j, D × (N+1)
  Points reckoned;           ///< the launch formation moved by the commands alone (dead reckoning)
  Measurements z;
  Eigen::MatrixXd rotation;  ///< R (D × D)
  Eigen::VectorXd offset;    ///< c
  Eigen::VectorXd v;         ///< the frame's rotation direction (information_chain.h)
  double d1 = 1.0;
};

/// A x: R on each node's free coordinates.
Eigen::VectorXd apply_motion(const Epoch& e, const Gauge& g, const Eigen::VectorXd& x) {
  Eigen::VectorXd y(x.size());
  for (int n = 0; n < g.node_count(); ++n) {
    const int f = g.free[n], o = g.offset[n];
    if (f > 0) y.segment(o, f) = e.rotation.topLeftCorner(f, f) * x.segment(o, f);
  }
  return y;
}

/// M A for a dense M: each node's columns times R.
Eigen::MatrixXd times_motion(const Eigen::MatrixXd& m, const Epoch& e, const Gauge& g) {
  Eigen::MatrixXd out(m.rows(), m.cols());
  for (int n = 0; n < g.node_count(); ++n) {
    const int f = g.free[n], o = g.offset[n];
    if (f > 0) out.middleCols(o, f) = m.middleCols(o, f) * e.rotation.topLeftCorner(f, f);
  }
  return out;
}

/// M Aᵀ for a dense M: each node's columns times Rᵀ.
Eigen::MatrixXd times_motion_transpose(const Eigen::MatrixXd& m, const Epoch& e, const Gauge& g) {
  Eigen::MatrixXd out(m.rows(), m.cols());
  for (int n = 0; n < g.node_count(); ++n) {
    const int f = g.free[n], o = g.offset[n];
    if (f > 0) out.middleCols(o, f) = m.middleCols(o, f) * e.rotation.topLeftCorner(f, f).transpose();
  }
  return out;
}

/// Q = σ² (I + v vᵀ / d1²).
Eigen::MatrixXd process_covariance(const Epoch& e, double sigma) {
  Eigen::MatrixXd q = Eigen::MatrixXd::Identity(e.v.size(), e.v.size());
  q.noalias() += e.v * e.v.transpose() / (e.d1 * e.d1);
  return q * (sigma * sigma);
}

/// Q⁻¹ = (I − v vᵀ / (d1² + vᵀv)) / σ² (Sherman–Morrison).
Eigen::MatrixXd process_information(const Epoch& e, double sigma) {
  Eigen::MatrixXd qi = Eigen::MatrixXd::Identity(e.v.size(), e.v.size());
  qi.noalias() -= e.v * e.v.transpose() / (e.d1 * e.d1 + e.v.squaredNorm());
  return qi / (sigma * sigma);
}

/// A P Aᵀ.
Eigen::MatrixXd transported(const Eigen::MatrixXd& p, const Epoch& e, const Gauge& g) {
  const Eigen::MatrixXd pa = times_motion_transpose(p, e, g);                     // P Aᵀ
  return times_motion_transpose(Eigen::MatrixXd(pa.transpose()), e, g).transpose();  // A (P Aᵀ)
}

}  // namespace

struct SmootherEstimator::Window {
  SensorModel model;
  std::vector<Box> obstacles;
  SmootherOptions options;
  Gauge gauge;
  Points launch;                    ///< θ⁽⁰⁾
  std::deque<Epoch> epochs;
  Eigen::VectorXd prior_mean;       ///< μ on the oldest epoch
  Eigen::MatrixXd prior_information;  ///< Y
  Eigen::MatrixXd covariance;       ///< the newest epoch's marginal covariance
  std::vector<Eigen::MatrixXd> newest_own;  ///< each node's block of the newest epoch's HᵀH

  double sigma() const { return std::max(options.actuation_noise_m, options.process_noise_floor_m); }
  void start(const EstimatorInput& in);
  void arrive(const EstimatorInput& in);
  void marginalize_oldest();
  struct Linearization {
    std::vector<Eigen::MatrixXd> diag, off;  ///< the blocks (j, j) and (j, j−1)
    std::vector<Eigen::VectorXd> rhs, theta;
    std::vector<Eigen::MatrixXd> newest_own;
    double cost = 0.0;
  };
  void linearize(Linearization& lin) const;
  bool solve(const Linearization& lin, std::vector<Eigen::VectorXd>& delta, Eigen::MatrixXd& newest_covariance) const;
  double optimize(int iterations);
  void restart_from_reckoning(double cost);
  bool launch_in_window = true;  ///< no epoch marginalized yet
  double oldest_step = kNoGate;  ///< the oldest epoch's largest move in the last Gauss–Newton step [m]
};

void SmootherEstimator::Window::start(const EstimatorInput& in) {
  Points guess = launch;
  guess.col(1) = in.known.col(1);
  const Measurements z = with_predicted_los(in.z, guess, in.frame, obstacles);
  LocalizerOptions opt;
  opt.compute_covariance = false;
  const LocalizerResult r = localize_ml(z, model, static_cast<int>(in.known.rows()), static_cast<int>(guess.cols()),
                                        in.known.col(1), &guess, &guess, opt);
  Epoch e;
  e.nodes = r.positions;
  e.reckoned = guess;
  e.z = z;
  epochs.assign(1, std::move(e));
  launch_in_window = true;
  prior_mean = pack(epochs.front().nodes, gauge);
  prior_information = Eigen::MatrixXd::Identity(gauge.size, gauge.size) / (options.sigma_max_m * options.sigma_max_m);
  covariance = Eigen::MatrixXd::Identity(gauge.size, gauge.size) * (options.sigma_max_m * options.sigma_max_m);
}

/// The new epoch: the prediction from the newest, its LOS flags, its gate verdicts against
/// the predicted spread (P⁻ = A P Aᵀ + Q).
void SmootherEstimator::Window::arrive(const EstimatorInput& in) {
  const Epoch& last = epochs.back();
  const Points hold = Points::Zero(last.nodes.rows(), last.nodes.cols() - 1);
  Epoch e;
  e.nodes = predict_positions(last.nodes, in.commands ? *in.commands : hold, in.known, in.user_motion, &e.rotation);
  e.reckoned = predict_positions(last.reckoned, in.commands ? *in.commands : hold, in.known, in.user_motion);
  e.v = rotation_direction(e.nodes, gauge);
  e.d1 = std::max(1e-3, e.nodes.col(1).norm());
  e.offset = pack(e.nodes, gauge) - apply_motion(e, gauge, pack(last.nodes, gauge));
  const Eigen::MatrixXd p_pred = transported(covariance, e, gauge) + process_covariance(e, sigma());
  const Measurements z = with_predicted_los(in.z, e.nodes, in.frame, obstacles);
  e.z = z;
  Eigen::MatrixXd a;
  Eigen::VectorXd b;
  ResidualForm form;
  form.strike = &e.z;
  normal_equations(e.nodes, e.nodes, z, model, gauge, options.gate_sigma, &p_pred, a, b, newest_own, form);
  epochs.push_back(std::move(e));
}

void SmootherEstimator::Window::marginalize_oldest() {
  const Epoch& old = epochs[0];
  const Epoch& next = epochs[1];
  Eigen::MatrixXd h;
  Eigen::VectorXd b;
  std::vector<Eigen::MatrixXd> own;
  ResidualForm form;
  form.likelihood = true;
  normal_equations(old.nodes, old.nodes, old.z, model, gauge, kNoGate, nullptr, h, b, own, form);
  const Eigen::VectorXd theta = pack(old.nodes, gauge);
  h += prior_information;
  b -= prior_information * (theta - prior_mean);
  const Eigen::MatrixXd p = spd_inverse(h, 1.0 / (options.sigma_max_m * options.sigma_max_m));
  const Eigen::VectorXd m = theta + p * b;
  prior_mean = apply_motion(next, gauge, m) + next.offset;
  prior_information = spd_inverse(transported(p, next, gauge) + process_covariance(next, sigma()), 0.0);
  epochs.pop_front();
  launch_in_window = false;
}

/// The window's normal equations at its current estimates: measurement blocks (the exact
/// likelihood), prior, motion; and the cost they linearize.
void SmootherEstimator::Window::linearize(Linearization& lin) const {
  const auto w = epochs.size();
  lin.diag.resize(w);
  lin.off.resize(w);
  lin.rhs.resize(w);
  lin.theta.resize(w);
  lin.cost = 0.0;
  std::vector<Eigen::MatrixXd> own;
  ResidualForm form;
  form.likelihood = true;
  for (std::size_t j = 0; j < w; ++j) {
    const Epoch& e = epochs[j];
    double cost = 0.0;
    form.cost = &cost;
    lin.theta[j] = pack(e.nodes, gauge);
    normal_equations(e.nodes, e.nodes, e.z, model, gauge, kNoGate, nullptr, lin.diag[j], lin.rhs[j], own, form);
    lin.cost += cost;
    if (j + 1 == w) lin.newest_own = own;
  }
  const Eigen::VectorXd from_prior = lin.theta[0] - prior_mean;
  lin.diag[0] += prior_information;
  lin.rhs[0] -= prior_information * from_prior;
  lin.cost += 0.5 * from_prior.dot(prior_information * from_prior);
  for (std::size_t j = 1; j < w; ++j) {
    const Epoch& e = epochs[j];
    const Eigen::MatrixXd qi = process_information(e, sigma());
    const Eigen::MatrixXd qi_a = times_motion(qi, e, gauge);  // Q⁻¹ A
    const Eigen::VectorXd misfit = lin.theta[j] - apply_motion(e, gauge, lin.theta[j - 1]) - e.offset;
    const Eigen::VectorXd weighted = qi * misfit;
    lin.diag[j] += qi;
    lin.diag[j - 1] += times_motion(Eigen::MatrixXd(qi_a.transpose()), e, gauge);  // Aᵀ Q⁻¹ A
    lin.off[j] = -qi_a;
    lin.rhs[j] -= weighted;
    lin.rhs[j - 1] += qi_a.transpose() * misfit;
    lin.cost += 0.5 * misfit.dot(weighted);
  }
}

/// The Gauss–Newton step δ of `lin` (block-tridiagonal normal equations, block Cholesky:
/// S_j = diag_j − X_jᵀ X_j, X_j = L_{j−1}⁻¹ off_jᵀ; forward y, back δ), and the newest
/// epoch's marginal covariance S_last⁻¹. False when a block is not definite.
bool SmootherEstimator::Window::solve(const Linearization& lin, std::vector<Eigen::VectorXd>& delta,
                                      Eigen::MatrixXd& newest_covariance) const {
  const auto w = epochs.size();
  std::vector<Eigen::LLT<Eigen::MatrixXd>> llt(w);
  std::vector<Eigen::MatrixXd> x(w);
  std::vector<Eigen::VectorXd> y(w);
  for (std::size_t j = 0; j < w; ++j) {
    Eigen::MatrixXd s = lin.diag[j];
    Eigen::VectorXd r = lin.rhs[j];
    if (j > 0) {
      x[j] = llt[j - 1].matrixL().solve(Eigen::MatrixXd(lin.off[j].transpose()));
      s.selfadjointView<Eigen::Lower>().rankUpdate(x[j].transpose(), -1.0);  // LLT reads the lower triangle
      r.noalias() -= x[j].transpose() * y[j - 1];
    }
    llt[j].compute(s);
    if (llt[j].info() != Eigen::Success) return false;
    y[j] = llt[j].matrixL().solve(r);
  }
  delta.resize(w);
  for (std::size_t j = w; j-- > 0;) {
    Eigen::VectorXd t = y[j];
    if (j + 1 < w) t.noalias() -= x[j + 1] * delta[j + 1];
    delta[j] = llt[j].matrixU().solve(t);
    if (!delta[j].allFinite()) return false;
  }
  newest_covariance = llt[w - 1].solve(Eigen::MatrixXd::Identity(gauge.size, gauge.size));
  return true;
}

/// Gauss–Newton over the window with step control: a step that raises the cost is halved
/// (at most `kHalvings` times), else the estimates stay. Returns the final cost.
double SmootherEstimator::Window::optimize(int iterations) {
  constexpr int kHalvings = 4;
  Linearization lin, trial;
  linearize(lin);
  std::vector<Eigen::VectorXd> delta;
  const double unknowns = static_cast<double>(gauge.size) * static_cast<double>(epochs.size());
  for (int it = 0; it < iterations; ++it) {
    Eigen::MatrixXd cov;
    if (!solve(lin, delta, cov)) break;
    covariance = std::move(cov);
    double decrease = 0.0;  // δᵀ b, the step's predicted decrease ×2
    for (std::size_t j = 0; j < delta.size(); ++j) decrease += delta[j].dot(lin.rhs[j]);
    bool accepted = false;
    double scale = 1.0;
    for (int h = 0; h <= kHalvings && !accepted; ++h, scale *= 0.5) {
      for (std::size_t j = 0; j < delta.size(); ++j) unpack(lin.theta[j] + scale * delta[j], gauge, epochs[j].nodes);
      linearize(trial);
      accepted = trial.cost <= lin.cost;
    }
    if (!accepted) {
      for (std::size_t j = 0; j < delta.size(); ++j) unpack(lin.theta[j], gauge, epochs[j].nodes);
      break;
    }
    std::swap(lin, trial);
    oldest_step = scale * delta.front().lpNorm<Eigen::Infinity>();
    if (decrease < options.tolerance * unknowns) break;
  }
  newest_own = std::move(lin.newest_own);
  return lin.cost;
}

/// While the window still holds the launch: the window optimized again from the dead-reckoned
/// trajectory, kept when its cost is lower. The snapshot at k = 0 can fold under ±39 % range
/// noise at 2 m spacing (a local minimum of one epoch's likelihood); a few epochs later the
/// window's likelihood prefers the unfolded basin, which Gauss–Newton from the folded start
/// does not reach.
void SmootherEstimator::Window::restart_from_reckoning(double cost) {
  std::vector<Points> kept(epochs.size());
  for (std::size_t j = 0; j < epochs.size(); ++j) {
    kept[j] = epochs[j].nodes;
    epochs[j].nodes = epochs[j].reckoned;
  }
  const Eigen::MatrixXd kept_covariance = covariance;
  const std::vector<Eigen::MatrixXd> kept_own = newest_own;
  if (optimize(kRestartIterations) < cost) return;
  for (std::size_t j = 0; j < epochs.size(); ++j) epochs[j].nodes = std::move(kept[j]);
  covariance = kept_covariance;
  newest_own = kept_own;
}

SmootherEstimator::SmootherEstimator(const SensorModel& model, std::vector<Box> obstacles,
                                     const SmootherOptions& options)
    : w_(std::make_unique<Window>()) {
  if (options.lag < 1) throw std::invalid_argument("smoother: lag must be ≥ 1");
  if (options.iterations < 1) throw std::invalid_argument("smoother: iterations must be ≥ 1");
  if (!(options.actuation_noise_m >= 0.0) || !(options.process_noise_floor_m > 0.0))
    throw std::invalid_argument("smoother: actuation noise must be ≥ 0 and its floor > 0");
  w_->model = model;
  w_->obstacles = std::move(obstacles);
  w_->options = options;
}
SmootherEstimator::~SmootherEstimator() = default;
SmootherEstimator::SmootherEstimator(SmootherEstimator&&) noexcept = default;
SmootherEstimator& SmootherEstimator::operator=(SmootherEstimator&&) noexcept = default;

void SmootherEstimator::reset(const Points& initial) {
  w_->launch = initial;
  w_->gauge = Gauge::anchor_free(static_cast<int>(initial.rows()), static_cast<int>(initial.cols()));
  w_->epochs.clear();
  w_->covariance.resize(0, 0);
}

Points SmootherEstimator::estimate(const EstimatorInput& in, EstimateInfo* info) {
  Window& w = *w_;
  if (w.epochs.empty()) w.start(in);
  else w.arrive(in);
  if (static_cast<int>(w.epochs.size()) > w.options.lag) w.marginalize_oldest();
  // Once the launch has left the window, an oldest epoch that the last relinearization no
  // longer moves has its final linearization: marginalized at once (the window shrinks where
  // the problem is near linear).
  if (!w.launch_in_window && w.epochs.size() > 1 && w.gauge.size > 0 &&
      w.oldest_step < w.options.settled * std::sqrt(w.covariance.trace() / w.gauge.size))
    w.marginalize_oldest();
  w.oldest_step = kNoGate;
  const double cost = w.optimize(w.options.iterations);
  if (w.launch_in_window) w.restart_from_reckoning(cost);
  if (info)
    info->unobservable = any_weak(w.newest_own, w.gauge, w.options.sigma_max_m);
  return w.epochs.back().nodes;
}

const Eigen::MatrixXd& SmootherEstimator::covariance() const { return w_->covariance; }

Eigen::MatrixXd SmootherEstimator::node_covariance(int n) const {
  const int dim = w_->launch.rows() > 0 ? static_cast<int>(w_->launch.rows()) : 2;
  Eigen::MatrixXd c = Eigen::MatrixXd::Zero(dim, dim);
  const Gauge& g = w_->gauge;
  if (w_->covariance.size() == 0 || n < 0 || n >= g.node_count() || g.free[n] == 0) return c;
  c.topLeftCorner(g.free[n], g.free[n]) = w_->covariance.block(g.offset[n], g.offset[n], g.free[n], g.free[n]);
  return c;
}

int SmootherEstimator::window() const { return static_cast<int>(w_->epochs.size()); }

}  // namespace skein
