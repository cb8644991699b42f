// The trajectory window's dense storage (window_dense.h).
#include "estimation/window_dense.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>

#include "bounds/information_chain.h"
#include "estimation/residuals.h"

namespace skein {
namespace {

/// A x: R on each node's free coordinates.
Eigen::VectorXd apply_motion(const DenseBlocks& e, const Gauge& g, const Eigen::VectorXd& x) {
  Eigen::VectorXd y(x.size());
  for (int n = 0; n < g.node_count(); ++n) {
    const int f = g.free[n], o = g.offset[n];
    if (f > 0) y.segment(o, f) = e.rotation.topLeftCorner(f, f) * x.segment(o, f);
  }
  return y;
}

/// M A for a dense M: each node's columns times R.
Eigen::MatrixXd times_motion(const Eigen::MatrixXd& m, const DenseBlocks& e, const Gauge& g) {
  Eigen::MatrixXd out(m.rows(), m.cols());
  for (int n = 0; n < g.node_count(); ++n) {
    const int f = g.free[n], o = g.offset[n];
    if (f > 0) out.middleCols(o, f) = m.middleCols(o, f) * e.rotation.topLeftCorner(f, f);
  }
  return out;
}

/// M Aᵀ for a dense M: each node's columns times Rᵀ.
Eigen::MatrixXd times_motion_transpose(const Eigen::MatrixXd& m, const DenseBlocks& e, const Gauge& g) {
  Eigen::MatrixXd out(m.rows(), m.cols());
  for (int n = 0; n < g.node_count(); ++n) {
    const int f = g.free[n], o = g.offset[n];
    if (f > 0) out.middleCols(o, f) = m.middleCols(o, f) * e.rotation.topLeftCorner(f, f).transpose();
  }
  return out;
}

/// Q = σ² (I + v vᵀ / d1²).
Eigen::MatrixXd process_covariance(const DenseBlocks& e, double sigma) {
  Eigen::MatrixXd q = Eigen::MatrixXd::Identity(e.v.size(), e.v.size());
  q.noalias() += e.v * e.v.transpose() / (e.d1 * e.d1);
  return q * (sigma * sigma);
}

/// Q⁻¹ = (I − v vᵀ / (d1² + vᵀv)) / σ² (Sherman–Morrison).
Eigen::MatrixXd process_information(const DenseBlocks& e, double sigma) {
  Eigen::MatrixXd qi = Eigen::MatrixXd::Identity(e.v.size(), e.v.size());
  qi.noalias() -= e.v * e.v.transpose() / (e.d1 * e.d1 + e.v.squaredNorm());
  return qi / (sigma * sigma);
}

/// A P Aᵀ.
Eigen::MatrixXd transported(const Eigen::MatrixXd& p, const DenseBlocks& e, const Gauge& g) {
  const Eigen::MatrixXd pa = times_motion_transpose(p, e, g);                        // P Aᵀ
  return times_motion_transpose(Eigen::MatrixXd(pa.transpose()), e, g).transpose();  // A (P Aᵀ)
}

/// Each node's √tr P_nn of a dense covariance P on θ.
std::vector<double> node_spread(const Eigen::MatrixXd& p, const Gauge& g) {
  std::vector<double> out(static_cast<std::size_t>(g.node_count()), 0.0);
  for (int n = 0; n < g.node_count(); ++n)
    if (g.free[n] > 0) out[n] = std::sqrt(p.block(g.offset[n], g.offset[n], g.free[n], g.free[n]).trace());
  return out;
}

}  // namespace

DenseStorage::DenseStorage(const SensorModel& model, const SmootherOptions& options)
    : model_(model), options_(options) {}

void DenseStorage::reset(const Gauge& gauge) {
  gauge_ = gauge;
  blocks_.clear();
  covariance_.resize(0, 0);
  posterior_kept_ = false;
}

void DenseStorage::start(WindowEpochs& epochs) {
  const double s2 = options_.sigma_max_m * options_.sigma_max_m;
  covariance_ = Eigen::MatrixXd::Identity(gauge_.size, gauge_.size) * s2;
  prior_information_ = Eigen::MatrixXd::Identity(gauge_.size, gauge_.size) / s2;
  prior_linear_ = prior_information_ * epochs.front().theta;
  blocks_.assign(1, DenseBlocks{});
  dirty_ = 0;
}

/// Its motion (the information of Q made on first use, motion()), its LOS flags and its gate
/// verdicts against the predicted spread (P⁻ = A P Aᵀ + Q).
void DenseStorage::arrive(WindowEpoch& e, WindowEpochs& epochs, const Eigen::MatrixXd& rotation,
                          const RelativeFrame& frame, const std::vector<Box>& boxes) {
  DenseBlocks k;
  k.rotation = rotation;
  k.v = rotation_direction(e.nodes, gauge_);
  k.d1 = std::max(1e-3, e.nodes.col(1).norm());
  k.sigma = e.process_sigma;
  e.offset = e.theta - apply_motion(k, gauge_, epochs.back().theta);
  predicted_covariance_ = transported(covariance_, k, gauge_) + process_covariance(k, k.sigma);
  e.uncertain = uncertain_los(e.z, e.nodes, node_spread(predicted_covariance_, gauge_), frame, boxes);
  const Measurements z = e.z;
  normal_equations(e.nodes, e.nodes, z, model_, gauge_, options_.gate_sigma, &predicted_covariance_, k.fisher,
                   e.descent, e.own, arrival_form(e));
  blocks_.push_back(std::move(k));
  dirty_ = std::min(dirty_, epochs.size() - 1);  // the epoch before gains Aᵀ Q⁻¹ A
}

void DenseStorage::linearize(std::size_t j, WindowEpoch& e) {
  normal_equations(e.nodes, epoch_reference(e), e.z, model_, gauge_, kNoGate, nullptr, blocks_[j].fisher, e.descent,
                   e.own, epoch_form(e));
  e.at = e.theta;
  dirty_ = std::min(dirty_, j);
}

const DenseBlocks::Information& DenseStorage::motion(std::size_t j) const {
  const DenseBlocks& k = blocks_[j];
  if (!k.information) {
    DenseBlocks::Information i;
    i.qi = process_information(k, k.sigma);
    i.qi_a = times_motion(i.qi, k, gauge_);
    i.a_qi_a = times_motion(Eigen::MatrixXd(i.qi_a.transpose()), k, gauge_);
    k.information = std::move(i);
  }
  return *k.information;
}

Eigen::MatrixXd DenseStorage::diagonal(std::size_t j) const {
  Eigen::MatrixXd m = blocks_[j].fisher + (j == 0 ? prior_information_ : motion(j).qi);
  if (j + 1 < blocks_.size()) m += motion(j + 1).a_qi_a;
  return m;
}

/// b_j (see the header): M θ = b is the model's stationary point.
Eigen::VectorXd DenseStorage::rhs(const WindowEpochs& epochs, std::size_t j) const {
  const WindowEpoch& e = epochs[j];
  Eigen::VectorXd b = e.descent;
  b.noalias() += blocks_[j].fisher * e.at;
  if (j == 0) b += prior_linear_;
  else b.noalias() += motion(j).qi * e.offset;
  if (j + 1 < epochs.size()) b.noalias() -= motion(j + 1).qi_a.transpose() * epochs[j + 1].offset;
  return b;
}

/// A block that is not definite in floating point (it is in exact arithmetic: Y and Q⁻¹ are)
/// takes a ridge of 10⁻¹² tr S / n, ten times larger per retry.
void DenseStorage::factor(const WindowEpochs& epochs) {
  for (std::size_t j = dirty_; j < epochs.size(); ++j) {
    DenseBlocks& e = blocks_[j];
    Eigen::MatrixXd s = diagonal(j);
    Eigen::VectorXd b = rhs(epochs, j);
    if (j > 0) {
      const DenseBlocks& before = blocks_[j - 1];
      e.x = before.lower.triangularView<Eigen::Lower>().solve(Eigen::MatrixXd(-motion(j).qi_a.transpose()));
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
  dirty_ = epochs.size();
}

Eigen::MatrixXd DenseStorage::block_inverse(std::size_t j) const {
  const Eigen::MatrixXd x =
      blocks_[j].lower.triangularView<Eigen::Lower>().solve(Eigen::MatrixXd::Identity(gauge_.size, gauge_.size));
  return x.transpose() * x;  // S⁻¹ = L⁻ᵀ L⁻¹
}

std::vector<Eigen::VectorXd> DenseStorage::solve(const WindowEpochs& epochs) const {
  const std::size_t w = epochs.size();
  std::vector<Eigen::VectorXd> theta(w);
  for (std::size_t j = w; j-- > 0;) {
    Eigen::VectorXd t = blocks_[j].y;
    if (j + 1 < w) t.noalias() -= blocks_[j + 1].x * theta[j + 1];
    theta[j] = blocks_[j].lower.triangularView<Eigen::Lower>().transpose().solve(t);
  }
  return theta;
}

std::vector<Eigen::VectorXd> DenseStorage::minimizer(const WindowEpochs& epochs) {
  factor(epochs);
  return solve(epochs);
}

/// The minimizer less the estimates: the same step as M⁻¹ r, from the factor's b.
Eigen::VectorXd DenseStorage::step(const WindowEpochs& epochs, const Eigen::VectorXd& r) {
  const std::vector<Eigen::VectorXd> target = minimizer(epochs);
  Eigen::VectorXd delta(r.size());
  for (std::size_t j = 0; j < epochs.size(); ++j)
    delta.segment(static_cast<Eigen::Index>(j) * gauge_.size, gauge_.size) = target[j] - epochs[j].theta;
  return delta;
}

double DenseStorage::prior_cost(const WindowEpochs& epochs) const {
  const Eigen::VectorXd& t0 = epochs[0].theta;
  return 0.5 * t0.dot(prior_information_ * t0) - prior_linear_.dot(t0);
}

double DenseStorage::motion_cost(const WindowEpochs& epochs, std::size_t j) const {
  const Eigen::VectorXd m = epochs[j].theta - apply_motion(blocks_[j], gauge_, epochs[j - 1].theta) - epochs[j].offset;
  return 0.5 * m.dot(motion(j).qi * m);
}

Eigen::VectorXd DenseStorage::descent(const WindowEpochs& epochs) const {
  const std::size_t w = epochs.size();
  const Eigen::Index n = gauge_.size;
  Eigen::VectorXd out(n * static_cast<Eigen::Index>(w));
  for (std::size_t j = 0; j < w; ++j) {
    Eigen::VectorXd r = rhs(epochs, j);
    r.noalias() -= diagonal(j) * epochs[j].theta;
    if (j > 0) r.noalias() += motion(j).qi_a * epochs[j - 1].theta;
    if (j + 1 < w) r.noalias() += motion(j + 1).qi_a.transpose() * epochs[j + 1].theta;
    out.segment(static_cast<Eigen::Index>(j) * n, n) = r;
  }
  return out;
}

Eigen::MatrixXd DenseStorage::hessian(const WindowEpochs& epochs) const {
  const Eigen::Index n = gauge_.size;
  const auto w = static_cast<Eigen::Index>(epochs.size());
  Eigen::MatrixXd m = Eigen::MatrixXd::Zero(w * n, w * n);
  for (Eigen::Index j = 0; j < w; ++j) {
    m.block(j * n, j * n, n, n) = diagonal(static_cast<std::size_t>(j));
    if (j == 0) continue;
    m.block(j * n, (j - 1) * n, n, n) = -motion(static_cast<std::size_t>(j)).qi_a;
    m.block((j - 1) * n, j * n, n, n) = -motion(static_cast<std::size_t>(j)).qi_a.transpose();
  }
  return m;
}

/// A window of one epoch (the filter, `lag` 1) marginalizes it as the EKF predicts: its
/// posterior — the last step's factor, kept by keep_covariance — moved, P⁻ = A P Aᵀ + Q (the
/// gate's), the mean the motion of the estimate. Any other, through its block of the factor
/// (see the header).
void DenseStorage::marginalize_oldest(const WindowEpochs& epochs) {
  if (posterior_kept_) {
    Eigen::LLT<Eigen::MatrixXd> llt(predicted_covariance_);
    if (llt.info() == Eigen::Success) {
      prior_information_ = llt.solve(Eigen::MatrixXd::Identity(gauge_.size, gauge_.size));
      prior_linear_ = prior_information_ * (apply_motion(blocks_[1], gauge_, epochs[0].theta) + epochs[1].offset);
      posterior_kept_ = false;
      blocks_.pop_front();
      dirty_ = 0;
      return;
    }
  }
  posterior_kept_ = false;
  if (dirty_ <= 1) factor(epochs);
  const DenseBlocks& next = blocks_[1];
  Eigen::MatrixXd y = motion(1).qi;
  y.noalias() -= next.x.transpose() * next.x;
  prior_information_ = 0.5 * (y + y.transpose());
  prior_linear_ = motion(1).qi * epochs[1].offset;
  prior_linear_.noalias() -= next.x.transpose() * blocks_[0].y;
  blocks_.pop_front();
  dirty_ -= 1;
}

/// A window of one epoch (the filter) keeps the last step's factor (the linearization before
/// its last step, the IEKF's covariance); any other refactors at the estimates.
void DenseStorage::keep_covariance(const WindowEpochs& epochs) {
  posterior_kept_ = options_.lag == 1 && epochs.size() == 1 && blocks_[0].lower.size() > 0;
  if (!posterior_kept_) factor(epochs);
  covariance_ = block_inverse(epochs.size() - 1);
}

double DenseStorage::rms_sigma() const {
  return gauge_.size > 0 ? std::sqrt(std::max(0.0, covariance_.trace()) / gauge_.size) : 0.0;
}

Eigen::MatrixXd DenseStorage::node_covariance(int n) const {
  Eigen::MatrixXd c = Eigen::MatrixXd::Zero(gauge_.dimension, gauge_.dimension);
  if (covariance_.size() == 0 || n < 0 || n >= gauge_.node_count() || gauge_.free[n] == 0) return c;
  const int o = gauge_.offset[n], f = gauge_.free[n];
  c.topLeftCorner(f, f) = covariance_.block(o, o, f, f);
  return c;
}

std::unique_ptr<WindowStorage> make_dense_storage(const SensorModel& model, const SmootherOptions& options) {
  return std::make_unique<DenseStorage>(model, options);
}

}  // namespace skein
