// The `smoother` estimator of the closed loop (smoother.h) and its window (smoother_window.h).
#include "skein/estimation/smoother.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "bounds/fisher.h"
#include "bounds/information_chain.h"
#include "estimation/residuals.h"
#include "estimation/smoother_sparse.h"
#include "estimation/smoother_window.h"
#include "skein/estimation/localizer.h"

namespace skein {
namespace {

constexpr double kUnmeasured = std::numeric_limits<double>::infinity();  ///< no step taken yet
constexpr int kRestartIterations = 10;  ///< Gauss–Newton steps of the window from dead reckoning
constexpr int kHalvings = 4;            ///< step halvings before a Gauss–Newton step is refused

/// A x: R on each node's free coordinates.
Eigen::VectorXd apply_motion(const SmootherEpoch& e, const Gauge& g, const Eigen::VectorXd& x) {
  Eigen::VectorXd y(x.size());
  for (int n = 0; n < g.node_count(); ++n) {
    const int f = g.free[n], o = g.offset[n];
    if (f > 0) y.segment(o, f) = e.rotation.topLeftCorner(f, f) * x.segment(o, f);
  }
  return y;
}

/// M A for a dense M: each node's columns times R.
Eigen::MatrixXd times_motion(const Eigen::MatrixXd& m, const SmootherEpoch& e, const Gauge& g) {
  Eigen::MatrixXd out(m.rows(), m.cols());
  for (int n = 0; n < g.node_count(); ++n) {
    const int f = g.free[n], o = g.offset[n];
    if (f > 0) out.middleCols(o, f) = m.middleCols(o, f) * e.rotation.topLeftCorner(f, f);
  }
  return out;
}

/// M Aᵀ for a dense M: each node's columns times Rᵀ.
Eigen::MatrixXd times_motion_transpose(const Eigen::MatrixXd& m, const SmootherEpoch& e, const Gauge& g) {
  Eigen::MatrixXd out(m.rows(), m.cols());
  for (int n = 0; n < g.node_count(); ++n) {
    const int f = g.free[n], o = g.offset[n];
    if (f > 0) out.middleCols(o, f) = m.middleCols(o, f) * e.rotation.topLeftCorner(f, f).transpose();
  }
  return out;
}

/// Q = σ² (I + v vᵀ / d1²).
Eigen::MatrixXd process_covariance(const SmootherEpoch& e, double sigma) {
  Eigen::MatrixXd q = Eigen::MatrixXd::Identity(e.v.size(), e.v.size());
  q.noalias() += e.v * e.v.transpose() / (e.d1 * e.d1);
  return q * (sigma * sigma);
}

/// Q⁻¹ = (I − v vᵀ / (d1² + vᵀv)) / σ² (Sherman–Morrison).
Eigen::MatrixXd process_information(const SmootherEpoch& e, double sigma) {
  Eigen::MatrixXd qi = Eigen::MatrixXd::Identity(e.v.size(), e.v.size());
  qi.noalias() -= e.v * e.v.transpose() / (e.d1 * e.d1 + e.v.squaredNorm());
  return qi / (sigma * sigma);
}

/// A P Aᵀ.
Eigen::MatrixXd transported(const Eigen::MatrixXd& p, const SmootherEpoch& e, const Gauge& g) {
  const Eigen::MatrixXd pa = times_motion_transpose(p, e, g);                     // P Aᵀ
  return times_motion_transpose(Eigen::MatrixXd(pa.transpose()), e, g).transpose();  // A (P Aᵀ)
}

/// Each node's √tr P_nn of a dense covariance P on θ.
std::vector<double> node_spread(const Eigen::MatrixXd& p, const Gauge& g) {
  std::vector<double> out(static_cast<std::size_t>(g.node_count()), 0.0);
  for (int n = 0; n < g.node_count(); ++n)
    if (g.free[n] > 0) out[n] = std::sqrt(p.block(g.offset[n], g.offset[n], g.free[n], g.free[n]).trace());
  return out;
}

/// θ_j − A θ_{j−1} − c: the motion's misfit into epoch j.
Eigen::VectorXd misfit(const SmootherEpoch& e, const Gauge& g, const Eigen::VectorXd& theta,
                       const Eigen::VectorXd& before) {
  return theta - apply_motion(e, g, before) - e.offset;
}

}  // namespace

std::vector<char> uncertain_los(const Measurements& z, const Points& predicted, const std::vector<double>& spread,
                                const RelativeFrame& frame, const std::vector<Box>& boxes) {
  constexpr double kLosMargin = 2.0;
  std::vector<char> out(z.links.size(), 0);
  if (boxes.empty()) return out;
  const Points world = frame.to_world(predicted);
  auto grown = [](const Box& b, double m) { return Box{b.min.array() - m, b.max.array() + m}; };
  for (std::size_t l = 0; l < z.links.size(); ++l) {
    const Link& link = z.links[l];
    const double m = kLosMargin * std::max(spread[link.i], spread[link.j]);
    bool meets_grown = false, meets_shrunk = false;
    for (const Box& b : boxes) {
      meets_grown = meets_grown || segment_intersects_box(world.col(link.i), world.col(link.j), grown(b, m));
      const Box inner = grown(b, -m);
      meets_shrunk = meets_shrunk || ((inner.min.array() <= inner.max.array()).all() &&
                                      segment_intersects_box(world.col(link.i), world.col(link.j), inner));
    }
    out[l] = meets_grown && !meets_shrunk;
  }
  return out;
}

SmootherWindow::SmootherWindow(const SensorModel& model, std::vector<Box> obstacles, const SmootherOptions& options)
    : model_(model), obstacles_(std::move(obstacles)), options_(options), oldest_step_(kUnmeasured) {}

void SmootherWindow::reset(const Points& launch) {
  launch_ = launch;
  gauge_ = Gauge::anchor_free(static_cast<int>(launch.rows()), static_cast<int>(launch.cols()));
  epochs_.clear();
  covariance_.resize(0, 0);
}

void SmootherWindow::start(const EstimatorInput& in) {
  Points guess = launch_;
  guess.col(1) = in.known.col(1);
  const Measurements z = with_predicted_los(in.z, guess, in.frame, obstacles_);
  // Its covariance (the CRLB at the snapshot) sets the LOS margins.
  const LocalizerResult r = localize_ml(z, model_, LocalizerOptions::starting_at(guess, in.known.col(1)));
  SmootherEpoch e;
  e.nodes = r.positions;
  e.theta = pack(e.nodes, gauge_);
  e.reckoned = guess;
  e.z = z;
  const double s2 = options_.sigma_max_m * options_.sigma_max_m;
  covariance_ = Eigen::MatrixXd::Identity(gauge_.size, gauge_.size) * s2;
  e.uncertain = uncertain_los(e.z, e.nodes, node_spread(r.covariance.size() > 0 ? r.covariance : covariance_, gauge_),
                              in.frame, obstacles_);
  epochs_.assign(1, std::move(e));
  launch_in_window_ = true;
  prior_information_ = Eigen::MatrixXd::Identity(gauge_.size, gauge_.size) / s2;
  prior_linear_ = prior_information_ * epochs_.front().theta;
  dirty_ = 0;
  relinearize(0);
}

/// The new epoch: the prediction from the newest, its motion blocks, its LOS flags, its gate
/// verdicts against the predicted spread (P⁻ = A P Aᵀ + Q), its linearization there.
void SmootherWindow::arrive(const EstimatorInput& in) {
  const SmootherEpoch& last = epochs_.back();
  const Points hold = Points::Zero(last.nodes.rows(), last.nodes.cols() - 1);
  const Points& commands = in.commands ? *in.commands : hold;
  SmootherEpoch e;
  e.nodes = predict_positions(last.nodes, commands, in.known, in.user_motion, &e.rotation);
  e.reckoned = predict_positions(last.reckoned, commands, in.known, in.user_motion);
  e.v = rotation_direction(e.nodes, gauge_);
  e.d1 = std::max(1e-3, e.nodes.col(1).norm());
  e.theta = pack(e.nodes, gauge_);
  e.offset = e.theta - apply_motion(e, gauge_, last.theta);
  const double sigma = std::max(options_.actuation_noise_m, options_.process_noise_floor_m);
  e.qi = process_information(e, sigma);
  e.qi_a = times_motion(e.qi, e, gauge_);
  e.a_qi_a = times_motion(Eigen::MatrixXd(e.qi_a.transpose()), e, gauge_);
  const Eigen::MatrixXd p_pred = transported(covariance_, e, gauge_) + process_covariance(e, sigma);
  e.z = with_predicted_los(in.z, e.nodes, in.frame, obstacles_);
  e.uncertain = uncertain_los(e.z, e.nodes, node_spread(p_pred, gauge_), in.frame, obstacles_);
  // The gate's verdicts only: its normal equations (the reference form) are not the window's.
  Eigen::MatrixXd a;
  Eigen::VectorXd b;
  std::vector<Eigen::MatrixXd> own;
  ResidualForm form;
  form.strike = &e.z;
  const Measurements z = e.z;
  normal_equations(e.nodes, e.nodes, z, model_, gauge_, options_.gate_sigma, &p_pred, a, b, own, form);
  epochs_.push_back(std::move(e));
  dirty_ = std::min(dirty_, epochs_.size() - 2);  // the epoch before gains Aᵀ Q⁻¹ A
  relinearize(epochs_.size() - 1);
}

void SmootherWindow::set(std::size_t j, const Eigen::VectorXd& theta) {
  epochs_[j].theta = theta;
  unpack(theta, gauge_, epochs_[j].nodes);
}

void SmootherWindow::relinearize(std::size_t j) {
  SmootherEpoch& e = epochs_[j];
  normal_equations(e.nodes, e.nodes, e.z, model_, gauge_, kNoGate, nullptr, e.fisher, e.descent, e.own,
                   window_form(&e.cost, &e.uncertain));
  e.at = e.theta;
  dirty_ = std::min(dirty_, j);
}

void SmootherWindow::relinearize_all() {
  for (std::size_t j = 0; j < epochs_.size(); ++j) relinearize(j);
}

Eigen::MatrixXd SmootherWindow::diagonal(std::size_t j) const {
  Eigen::MatrixXd m = epochs_[j].fisher + (j == 0 ? prior_information_ : epochs_[j].qi);
  if (j + 1 < epochs_.size()) m += epochs_[j + 1].a_qi_a;
  return m;
}

/// b_j = H_j θ̄_j + b̄_j + (j = 0 ? η : Q_j⁻¹ c_j) − (Q_{j+1}⁻¹ A_{j+1})ᵀ c_{j+1}: M θ = b is the
/// model's stationary point.
Eigen::VectorXd SmootherWindow::rhs(std::size_t j) const {
  const SmootherEpoch& e = epochs_[j];
  Eigen::VectorXd b = e.descent;
  b.noalias() += e.fisher * e.at;
  if (j == 0) b += prior_linear_;
  else b.noalias() += e.qi * e.offset;
  if (j + 1 < epochs_.size()) b.noalias() -= epochs_[j + 1].qi_a.transpose() * epochs_[j + 1].offset;
  return b;
}

/// A block that is not definite in floating point (it is in exact arithmetic: Y and Q⁻¹ are)
/// takes a ridge of 10⁻¹² tr S / n, ten times larger per retry, and the step is reported.
void SmootherWindow::factor() {
  for (std::size_t j = dirty_; j < epochs_.size(); ++j) {
    SmootherEpoch& e = epochs_[j];
    Eigen::MatrixXd s = diagonal(j);
    Eigen::VectorXd b = rhs(j);
    if (j > 0) {
      const SmootherEpoch& before = epochs_[j - 1];
      e.x = before.lower.triangularView<Eigen::Lower>().solve(Eigen::MatrixXd(-e.qi_a.transpose()));
      s.selfadjointView<Eigen::Lower>().rankUpdate(e.x.transpose(), -1.0);  // LLT reads the lower triangle
      b.noalias() -= e.x.transpose() * before.y;
    }
    Eigen::LLT<Eigen::MatrixXd> llt(s);
    const double ridge = 1e-12 * std::max(s.trace() / static_cast<double>(std::max<Eigen::Index>(1, s.rows())), 1e-300);
    for (double r = ridge; llt.info() != Eigen::Success && std::isfinite(r); r *= 10.0) {
      degenerate_ = true;
      s.diagonal().array() += r;
      llt.compute(s);
    }
    e.lower = llt.matrixL();
    e.y = e.lower.triangularView<Eigen::Lower>().solve(b);
  }
  dirty_ = epochs_.size();
}

Eigen::MatrixXd SmootherWindow::block_inverse(std::size_t j) const {
  const Eigen::MatrixXd x =
      epochs_[j].lower.triangularView<Eigen::Lower>().solve(Eigen::MatrixXd::Identity(gauge_.size, gauge_.size));
  return x.transpose() * x;  // S⁻¹ = L⁻ᵀ L⁻¹
}

std::vector<Eigen::VectorXd> SmootherWindow::solve() const {
  const std::size_t w = epochs_.size();
  std::vector<Eigen::VectorXd> theta(w);
  for (std::size_t j = w; j-- > 0;) {
    Eigen::VectorXd t = epochs_[j].y;
    if (j + 1 < w) t.noalias() -= epochs_[j + 1].x * theta[j + 1];
    theta[j] = epochs_[j].lower.triangularView<Eigen::Lower>().transpose().solve(t);
  }
  return theta;
}

double SmootherWindow::cost() const {
  const Eigen::VectorXd& t0 = epochs_[0].theta;
  double c = 0.5 * t0.dot(prior_information_ * t0) - prior_linear_.dot(t0);
  for (std::size_t j = 0; j < epochs_.size(); ++j) {
    c += epochs_[j].cost;
    if (j == 0) continue;
    const Eigen::VectorXd m = misfit(epochs_[j], gauge_, epochs_[j].theta, epochs_[j - 1].theta);
    c += 0.5 * m.dot(epochs_[j].qi * m);
  }
  return c;
}

std::vector<Eigen::VectorXd> SmootherWindow::descent() const {
  const std::size_t w = epochs_.size();
  std::vector<Eigen::VectorXd> r(w);
  for (std::size_t j = 0; j < w; ++j) {
    r[j] = rhs(j);
    r[j].noalias() -= diagonal(j) * epochs_[j].theta;
    if (j > 0) r[j].noalias() += epochs_[j].qi_a * epochs_[j - 1].theta;
    if (j + 1 < w) r[j].noalias() += epochs_[j + 1].qi_a.transpose() * epochs_[j + 1].theta;
  }
  return r;
}

Eigen::MatrixXd SmootherWindow::hessian() const {
  const Eigen::Index n = gauge_.size;
  const auto w = static_cast<Eigen::Index>(epochs_.size());
  Eigen::MatrixXd m = Eigen::MatrixXd::Zero(w * n, w * n);
  for (Eigen::Index j = 0; j < w; ++j) {
    m.block(j * n, j * n, n, n) = diagonal(static_cast<std::size_t>(j));
    if (j == 0) continue;
    m.block(j * n, (j - 1) * n, n, n) = -epochs_[static_cast<std::size_t>(j)].qi_a;
    m.block((j - 1) * n, j * n, n, n) = -epochs_[static_cast<std::size_t>(j)].qi_a.transpose();
  }
  return m;
}

void SmootherWindow::marginalize_oldest() {
  if (dirty_ <= 1) factor();
  const SmootherEpoch& next = epochs_[1];
  Eigen::MatrixXd y = next.qi;
  y.noalias() -= next.x.transpose() * next.x;
  prior_information_ = 0.5 * (y + y.transpose());
  prior_linear_ = next.qi * next.offset;
  prior_linear_.noalias() -= next.x.transpose() * epochs_[0].y;
  epochs_.pop_front();
  dirty_ -= 1;
  launch_in_window_ = false;
}

double SmootherWindow::rms_sigma() const {
  return gauge_.size > 0 ? std::sqrt(std::max(0.0, covariance_.trace()) / gauge_.size) : 0.0;
}

/// Gauss–Newton over the whole window, relinearized at every step, with step control: a
/// step that raises the cost is halved (at most kHalvings times), else the estimates stay.
/// Returns the final cost; the factor is left at the final linearization.
double SmootherWindow::optimize(int iterations) {
  relinearize_all();
  double current = cost();
  const double unknowns = static_cast<double>(gauge_.size) * static_cast<double>(epochs_.size());
  const std::size_t w = epochs_.size();
  std::vector<Eigen::VectorXd> theta(w), delta(w);
  for (int it = 0; it < iterations; ++it) {
    factor();
    const std::vector<Eigen::VectorXd> target = solve();
    const std::vector<Eigen::VectorXd> r = descent();
    double decrease = 0.0;  // δᵀ r, the step's predicted decrease × 2
    for (std::size_t j = 0; j < w; ++j) {
      theta[j] = epochs_[j].theta;
      delta[j] = target[j] - theta[j];
      decrease += delta[j].dot(r[j]);
    }
    bool accepted = false;
    double scale = 1.0;
    for (int h = 0; h <= kHalvings && !accepted; ++h, scale *= 0.5) {
      for (std::size_t j = 0; j < w; ++j) set(j, theta[j] + scale * delta[j]);
      relinearize_all();
      const double trial = cost();
      if (trial <= current) {
        accepted = true;
        current = trial;
        oldest_step_ = scale * delta.front().lpNorm<Eigen::Infinity>();
      }
    }
    if (!accepted) {
      for (std::size_t j = 0; j < w; ++j) set(j, theta[j]);
      relinearize_all();
      break;
    }
    if (decrease < options_.tolerance * unknowns) break;
  }
  factor();
  return current;
}

/// While the window still holds the launch: the window optimized again from the dead-reckoned
/// trajectory, kept when its cost is lower. The snapshot at k = 0 can fold under ±39 % range
/// noise at 2 m spacing (a local minimum of one epoch's likelihood); a few epochs later the
/// window's likelihood prefers the unfolded basin, which Gauss–Newton from the folded start
/// does not reach.
void SmootherWindow::restart_from_reckoning(double cost) {
  std::vector<Eigen::VectorXd> kept(epochs_.size());
  for (std::size_t j = 0; j < epochs_.size(); ++j) {
    kept[j] = epochs_[j].theta;
    set(j, pack(epochs_[j].reckoned, gauge_));
  }
  const double kept_step = oldest_step_;
  if (optimize(kRestartIterations) < cost) return;
  for (std::size_t j = 0; j < epochs_.size(); ++j) set(j, kept[j]);
  oldest_step_ = kept_step;
  relinearize_all();
  factor();
}

/// Incremental Gauss–Newton once the launch has left the window: the model's minimizer from
/// the factor as it stands; then only the epochs whose estimate moved farther from their
/// linearization point than `relinearize` of the RMS σ are relinearized (iSAM2's fluid
/// relinearization), and the factor recomputed from the oldest of them. Near linear, a step
/// costs the two newest blocks.
void SmootherWindow::refine(int iterations) {
  const double threshold = options_.relinearize * rms_sigma();
  const Eigen::VectorXd oldest = epochs_.front().theta;
  for (int it = 0; it < iterations; ++it) {
    factor();
    const std::vector<Eigen::VectorXd> theta = solve();
    bool moved = false;
    for (std::size_t j = 0; j < epochs_.size(); ++j) {
      set(j, theta[j]);
      if ((theta[j] - epochs_[j].at).lpNorm<Eigen::Infinity>() <= threshold) continue;
      relinearize(j);
      moved = true;
    }
    if (!moved) break;
  }
  factor();
  oldest_step_ = (epochs_.front().theta - oldest).lpNorm<Eigen::Infinity>();
}

void SmootherWindow::step(const EstimatorInput& in) {
  degenerate_ = false;
  if (epochs_.empty()) start(in);
  else arrive(in);
  if (static_cast<int>(epochs_.size()) > options_.lag) marginalize_oldest();
  // Once the launch has left the window, an oldest epoch that the last step no longer moves
  // has its final linearization: marginalized at once (the window shrinks where the problem
  // is near linear).
  if (!launch_in_window_ && epochs_.size() > 1 && oldest_step_ < options_.settled * rms_sigma())
    marginalize_oldest();
  oldest_step_ = kUnmeasured;
  if (launch_in_window_) restart_from_reckoning(optimize(options_.iterations));
  else refine(options_.iterations);
  covariance_ = block_inverse(epochs_.size() - 1);
}

bool SmootherWindow::unobservable() const {
  return degenerate_ || any_weak(epochs_.back().own, gauge_, options_.sigma_max_m);
}

Eigen::MatrixXd SmootherWindow::node_covariance(int n) const {
  Eigen::MatrixXd c = Eigen::MatrixXd::Zero(gauge_.dimension, gauge_.dimension);
  if (covariance_.size() == 0 || n < 0 || n >= gauge_.node_count() || gauge_.free[n] == 0) return c;
  const int o = gauge_.offset[n], f = gauge_.free[n];
  c.topLeftCorner(f, f) = covariance_.block(o, o, f, f);
  return c;
}

SmootherEstimator::SmootherEstimator(const SensorModel& model, std::vector<Box> obstacles,
                                     const SmootherOptions& options)
    : model_(model), obstacles_(std::move(obstacles)), options_(options) {
  if (options.lag < 1 || options.sparse_lag < 1) throw std::invalid_argument("smoother: lag and sparse_lag must be ≥ 1");
  if (options.iterations < 1 || options.sparse_iterations < 1)
    throw std::invalid_argument("smoother: iterations and sparse_iterations must be ≥ 1");
  if (!(options.actuation_noise_m >= 0.0) || !(options.process_noise_floor_m > 0.0))
    throw std::invalid_argument("smoother: actuation noise must be ≥ 0 and its floor > 0");
  if (!(options.settled >= 0.0) || !(options.relinearize >= 0.0))
    throw std::invalid_argument("smoother: settled and relinearize must be ≥ 0");
}
SmootherEstimator::~SmootherEstimator() = default;
SmootherEstimator::SmootherEstimator(SmootherEstimator&&) noexcept = default;
SmootherEstimator& SmootherEstimator::operator=(SmootherEstimator&&) noexcept = default;

void SmootherEstimator::reset(const Points& initial) {
  launch_ = initial;
  w_.reset();
  sparse_.reset();
}

/// The path is chosen at the first step, from its links (the EKF's rule).
Points SmootherEstimator::estimate(const EstimatorInput& in, EstimateInfo* info) {
  if (!w_ && !sparse_) {
    const Gauge g = Gauge::anchor_free(static_cast<int>(launch_.rows()), static_cast<int>(launch_.cols()));
    if (takes_sparse_path(options_.solver, g.size, options_.sparse_min_parameters, in.z.links.size(),
                          static_cast<int>(launch_.cols()))) {
      sparse_ = std::make_unique<SparseSmootherWindow>(model_, obstacles_, options_);
      sparse_->reset(launch_);
    } else {
      w_ = std::make_unique<SmootherWindow>(model_, obstacles_, options_);
      w_->reset(launch_);
    }
  }
  if (sparse_) {
    sparse_->step(in);
    if (info) info->unobservable = sparse_->unobservable();
    return sparse_->epochs().back().nodes;
  }
  w_->step(in);
  if (info) info->unobservable = w_->unobservable();
  return w_->epochs().back().nodes;
}

const Eigen::MatrixXd& SmootherEstimator::covariance() const {
  static const Eigen::MatrixXd empty;
  return w_ ? w_->covariance() : empty;
}

Eigen::MatrixXd SmootherEstimator::node_covariance(int n) const {
  if (sparse_) return sparse_->node_covariance(n);
  if (w_) return w_->node_covariance(n);
  return Eigen::MatrixXd::Zero(launch_.rows(), launch_.rows());
}

int SmootherEstimator::window() const {
  if (sparse_) return static_cast<int>(sparse_->epochs().size());
  return w_ ? static_cast<int>(w_->epochs().size()) : 0;
}

bool SmootherEstimator::sparse() const { return sparse_ != nullptr; }

}  // namespace skein
