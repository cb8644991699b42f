// The trajectory window's chordal storage (window_chordal.h).
#include "estimation/window_chordal.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace skein {
namespace {

[[noreturn]] void fail(const char* what) { throw std::runtime_error(std::string("smoother (sparse): ") + what); }

/// The links of `off` left out of `z` (NaN): links off the pattern, as the sparse EKF's.
void leave_out(Measurements& z, const std::vector<std::size_t>& off) {
  constexpr double nan = std::numeric_limits<double>::quiet_NaN();
  for (std::size_t l : off) {
    if (z.range.size() > 0) z.range[static_cast<Eigen::Index>(l)] = nan;
    if (z.bearing.size() > 0) z.bearing.col(static_cast<Eigen::Index>(l)).setConstant(nan);
  }
}

/// √tr of each zero-padded node block.
std::vector<double> spread_of(const std::vector<Eigen::Matrix3d>& blocks) {
  std::vector<double> out(blocks.size());
  for (std::size_t n = 0; n < blocks.size(); ++n) out[n] = std::sqrt(std::max(0.0, blocks[n].trace()));
  return out;
}

/// ½ mᵀ Q⁻¹ m with Q⁻¹ = I/σ² − u uᵀ, and Q⁻¹ m.
double motion_misfit(const Eigen::VectorXd& m, const Eigen::VectorXd& u, double sigma, Eigen::VectorXd* qm = nullptr) {
  const double um = u.dot(m);
  if (qm) *qm = m / (sigma * sigma) - u * um;
  return 0.5 * (m.squaredNorm() / (sigma * sigma) - um * um);
}

}  // namespace

ChordalStorage::ChordalStorage(const SensorModel& model, const SmootherOptions& options)
    : model_(model),
      options_(options),
      radius_(model.max_range_m + options.pattern.margin_m) {}

void ChordalStorage::reset(const Gauge& gauge) {
  gauge_ = gauge;
  blocks_.clear();
  chain_ = InformationChain{};
  joint_epochs_ = 0;
  next_prior_set_ = false;
  newest_in_chain_ = false;
  joint_inverse_ = false;
  node_cov_.clear();
}

/// The prior N(θ_0, σ_max² I) — the posterior CRLB's J₀ — on the pattern chosen at the first
/// epoch.
void ChordalStorage::start(WindowEpochs& epochs) {
  const WindowEpoch& e = epochs.front();
  if (!chain_.choose(e.nodes, radius_, e.z.links, gauge_)) fail("the pattern cannot be chosen");
  const double floor = 1.0 / (options_.sigma_max_m * options_.sigma_max_m);
  Eigen::SparseMatrix<double> y(gauge_.size, gauge_.size);
  y.setIdentity();
  prior_ = add_on_pattern(chain_.factor.factor_pattern(), y * floor);
  prior_mean_ = e.theta;
  blocks_.assign(1, ChordalBlocks{});
}

/// Q's rank-one direction at the prediction, its links on F (F chosen again when too many
/// are off it), its LOS flags and gate verdicts against the predicted covariance's blocks.
void ChordalStorage::arrive(WindowEpoch& e, WindowEpochs& epochs, const Eigen::MatrixXd&, const RelativeFrame& frame,
                            const std::vector<Box>& boxes) {
  ChordalBlocks k;
  e.offset = e.theta - epochs.back().theta;
  const Eigen::VectorXd v = rotation_direction(e.nodes, gauge_);
  const double d1 = std::max(1e-3, e.nodes.col(1).norm());
  k.sigma = e.process_sigma;
  k.u = v / (k.sigma * std::sqrt(d1 * d1 + v.squaredNorm()));
  const PredictedBlocks p = predicted_blocks(e.z, e.nodes, k.sigma);
  const std::vector<std::size_t> off = chain_.off_pattern(e.z.links, gauge_);
  if (static_cast<double>(off.size()) > options_.pattern.repattern_fraction * static_cast<double>(e.z.links.size()))
    repattern(e.nodes, e.z.links, epochs);
  else
    leave_out(e.z, off);
  e.uncertain = uncertain_los(e.z, e.nodes, spread_of(p.node), frame, boxes);
  const Measurements z = e.z;
  sparse_normal_equations(e.nodes, e.nodes, z, model_, gauge_, options_.gate_sigma, &p, k.fisher, e.descent, e.own,
                          arrival_form(e));
  blocks_.push_back(std::move(k));
}

/// P⁻ = P + Q of the new epoch on the blocks the gate reads: the newest epoch's covariance
/// (newest_covariance) and Q = σ² I + (σ/d1)² v vᵀ at `predicted`.
PredictedBlocks ChordalStorage::predicted_blocks(const Measurements& z, const Points& predicted, double sigma) const {
  const Eigen::VectorXd v = rotation_direction(predicted, gauge_);
  const double d1 = std::max(1e-3, predicted.col(1).norm());
  const double s2 = sigma * sigma, c = s2 / (d1 * d1);
  auto block = [&](int i, int j) {
    Eigen::Matrix3d out = Eigen::Matrix3d::Zero();
    const int fi = gauge_.free[i], fj = gauge_.free[j], oi = gauge_.offset[i], oj = gauge_.offset[j];
    for (int r = 0; r < fi; ++r)
      for (int k = 0; k < fj; ++k)
        out(r, k) = (i == j ? node_cov_[i](r, k) : newest_covariance(oi + r, oj + k)) + c * v[oi + r] * v[oj + k] +
                    (i == j && r == k ? s2 : 0.0);
    return out;
  };
  PredictedBlocks p;
  p.node.resize(static_cast<std::size_t>(gauge_.node_count()));
  for (int n = 0; n < gauge_.node_count(); ++n) p.node[n] = block(n, n);
  p.cross.resize(z.links.size());
  for (std::size_t l = 0; l < z.links.size(); ++l) p.cross[l] = block(z.links[l].i, z.links[l].j);
  return p;
}

/// Entry (r, c) of θ of the newest epoch's marginal covariance after keep_covariance() (0 off
/// its pattern): the forward pass's (chain_), or, for a window of one epoch (no motion, so
/// M = M_s), M_s's selected inverse.
double ChordalStorage::newest_covariance(Eigen::Index r, Eigen::Index c) const {
  return (newest_in_chain_ ? chain_.factor : window_factor()).inverse(r, c);
}

/// F chosen again at `nodes` for `links`: the prior moved onto it through the selected
/// inverse of a factor holding both patterns, as the sparse EKF's information; the window's
/// epochs leave out the links the new F does not hold.
void ChordalStorage::repattern(const Points& nodes, const std::vector<Link>& links, WindowEpochs& epochs) {
  chain_.information = prior_;
  if (!chain_.choose(nodes, radius_, links, gauge_) || !chain_.factor.complete()) fail("the pattern cannot be re-chosen");
  prior_ = chain_.factor.product();
  for (std::size_t j = 0; j < epochs.size(); ++j) {
    leave_out(epochs[j].z, chain_.off_pattern(epochs[j].z.links, gauge_));
    linearize(j, epochs[j]);
  }
}

void ChordalStorage::linearize(std::size_t j, WindowEpoch& e) {
  sparse_normal_equations(e.nodes, epoch_reference(e), e.z, model_, gauge_, kNoGate, nullptr, blocks_[j].fisher,
                          e.descent, e.own, epoch_form(e));
  e.at = e.theta;
  if (j == 0) next_prior_set_ = false;  // forward_pass carried the old linearization
}

/// Epoch 0's own factors — the prior and its measurements at θ̄_0 — into the prior of epoch 1
/// (see the header). A window of one epoch (the filter) factors on F itself: where the pattern
/// was kept since, its last step left Λ_0⁻¹ at that step's linearization in the chain, and
/// the estimate θ_0 is that model's minimizer (where the step was taken whole) — the EKF's
/// posterior, taken as it is instead of refactoring at θ_0.
/// Where the last keep_covariance() marginalized epoch 0 in its forward pass and the pattern
/// was kept since, that prior is taken as it is.
void ChordalStorage::marginalize_oldest(const WindowEpochs& epochs) {
  const WindowEpoch& oldest = epochs[0];
  const WindowEpoch& next = epochs[1];
  if (next_prior_set_ && next_choice_ == chain_.choices) {
    prior_ = std::move(next_prior_);
    prior_mean_ = std::move(next_mean_);
  } else if (single() && joint_inverse_ && joint_choice_ == chain_.choices) {
    prior_mean_ = oldest.theta + next.offset;
    carry_noise(next, prior_);
  } else {
    carry(oldest, next, blocks_[0].fisher, prior_, prior_mean_, prior_, prior_mean_);
  }
  next_prior_set_ = false;
  joint_inverse_ = false;
  blocks_.pop_front();
}

/// The prior (y, mu) of `e` with e's own measurements (H = `fisher`) into the prior
/// (y_next, mu_next) of `next` (which may be y and mu): Λ = y + H on F, mean
/// e.at + Λ⁻¹ (b̄ − y (e.at − mu)) moved by next's offset, then carry_noise. Leaves Λ⁻¹'s
/// selected inverse plus Q in chain_.
void ChordalStorage::carry(const WindowEpoch& e, const WindowEpoch& next, const Eigen::SparseMatrix<double>& fisher,
                           const Eigen::SparseMatrix<double>& y, const Eigen::VectorXd& mu,
                           Eigen::SparseMatrix<double>& y_next, Eigen::VectorXd& mu_next) {
  Eigen::VectorXd shift = e.descent - y * (e.at - mu);
  const double floor = 1.0 / (options_.sigma_max_m * options_.sigma_max_m);
  if (!chain_.set_information(y, fisher, floor, &shift)) fail("the oldest epoch cannot be marginalized");
  mu_next = e.at + shift + next.offset;
  carry_noise(next, y_next);
}

/// The chain's covariance plus the process noise Q into `next`, and its information on F
/// (the maximum-determinant completion) into y.
void ChordalStorage::carry_noise(const WindowEpoch& next, Eigen::SparseMatrix<double>& y) {
  chain_.add_process_noise(next.process_sigma, next.predicted, gauge_);
  y = chain_.predicted_information(gauge_);
}

double ChordalStorage::prior_cost(const WindowEpochs& epochs) const {
  const Eigen::VectorXd d0 = epochs[0].theta - prior_mean_;
  return 0.5 * d0.dot(prior_ * d0);
}

double ChordalStorage::motion_cost(const WindowEpochs& epochs, std::size_t j) const {
  return motion_misfit(epochs[j].theta - epochs[j - 1].theta - epochs[j].offset, blocks_[j].u, blocks_[j].sigma);
}

Eigen::VectorXd ChordalStorage::descent(const WindowEpochs& epochs) const {
  const Eigen::Index n = gauge_.size;
  Eigen::VectorXd r(n * static_cast<Eigen::Index>(epochs.size()));
  for (std::size_t j = 0; j < epochs.size(); ++j) r.segment(static_cast<Eigen::Index>(j) * n, n) = epochs[j].descent;
  r.head(n) -= prior_ * (epochs[0].theta - prior_mean_);
  for (std::size_t j = 1; j < epochs.size(); ++j) {
    Eigen::VectorXd qm;
    motion_misfit(epochs[j].theta - epochs[j - 1].theta - epochs[j].offset, blocks_[j].u, blocks_[j].sigma, &qm);
    r.segment(static_cast<Eigen::Index>(j) * n, n) -= qm;
    r.segment(static_cast<Eigen::Index>(j - 1) * n, n) += qm;
  }
  return r;
}

/// M_s: Y + Σ H_j on the diagonal blocks, the motions' I/σ² on both epochs and −I/σ² between,
/// written straight into the joint pattern's values. Its column j n + c holds, rows ascending,
/// the coupling to epoch j − 1 (j > 0), F's column c shifted to epoch j, the coupling to epoch
/// j + 1 (j < w − 1); Y has F's structure and each H_j a part of it.
const Eigen::SparseMatrix<double>& ChordalStorage::sparse_hessian(std::size_t epochs) {
  const int n = gauge_.size;
  const auto w = static_cast<int>(epochs);
  const auto q = [&](int j) { return 1.0 / (blocks_[static_cast<std::size_t>(j)].sigma * blocks_[static_cast<std::size_t>(j)].sigma); };
  const Eigen::SparseMatrix<double>& f = chain_.factor.factor_pattern();
  if (prior_.nonZeros() != f.nonZeros()) fail("the prior is off the pattern");
  Eigen::SparseMatrix<double>& m = joint_matrix_;
  if (m.nonZeros() != joint_pattern_.nonZeros() || m.rows() != joint_pattern_.rows()) m = joint_pattern_;
  double* value = m.valuePtr();
  const int* outer = m.outerIndexPtr();
  const int* f_outer = f.outerIndexPtr();
  const int* f_inner = f.innerIndexPtr();
  for (int j = 0; j < w; ++j) {
    const Eigen::SparseMatrix<double>& h = blocks_[static_cast<std::size_t>(j)].fisher;
    for (int c = 0; c < n; ++c) {
      int p = outer[j * n + c];
      if (j > 0) value[p++] = -q(j);
      const int first = p, length = f_outer[c + 1] - f_outer[c];
      std::fill(value + first, value + first + length, 0.0);
      if (j == 0) std::copy(prior_.valuePtr() + f_outer[c], prior_.valuePtr() + f_outer[c + 1], value + first);
      int k = 0;
      for (Eigen::SparseMatrix<double>::InnerIterator it(h, c); it; ++it) {
        while (k < length && f_inner[f_outer[c] + k] < it.row()) ++k;
        if (k == length || f_inner[f_outer[c] + k] != it.row()) fail("a link is off the pattern");
        value[first + k] += it.value();
      }
      const int diagonal = static_cast<int>(std::lower_bound(f_inner + f_outer[c], f_inner + f_outer[c + 1], c) -
                                            (f_inner + f_outer[c]));
      value[first + diagonal] += (j > 0 ? q(j) : 0.0) + (j + 1 < w ? q(j + 1) : 0.0);
      if (j + 1 < w) value[first + length] = -q(j + 1);
    }
  }
  return m;
}

Eigen::VectorXd ChordalStorage::motion_direction(std::size_t j, std::size_t w) const {
  const Eigen::Index n = gauge_.size;
  Eigen::VectorXd b = Eigen::VectorXd::Zero(n * static_cast<Eigen::Index>(w));
  b.segment(static_cast<Eigen::Index>(j) * n, n) = blocks_[j].u;
  b.segment(static_cast<Eigen::Index>(j - 1) * n, n) = -blocks_[j].u;
  return b;
}

Eigen::MatrixXd ChordalStorage::hessian(const WindowEpochs& epochs) const {
  const Eigen::Index n = gauge_.size;
  const auto w = static_cast<Eigen::Index>(epochs.size());
  Eigen::MatrixXd m = Eigen::MatrixXd::Zero(n * w, n * w);
  m.topLeftCorner(n, n) = Eigen::MatrixXd(prior_);
  for (Eigen::Index j = 0; j < w; ++j) {
    m.block(j * n, j * n, n, n) += Eigen::MatrixXd(blocks_[static_cast<std::size_t>(j)].fisher);
    if (j == 0) continue;
    const ChordalBlocks& b = blocks_[static_cast<std::size_t>(j)];
    Eigen::MatrixXd qi = Eigen::MatrixXd::Identity(n, n) / (b.sigma * b.sigma) - b.u * b.u.transpose();  // Q_j⁻¹
    m.block(j * n, j * n, n, n) += qi;
    m.block((j - 1) * n, (j - 1) * n, n, n) += qi;
    m.block(j * n, (j - 1) * n, n, n) -= qi;
    m.block((j - 1) * n, j * n, n, n) -= qi;
  }
  return m;
}

/// The joint pattern for the window's length and F (F on each diagonal block, the couplings'
/// diagonals), analysed again when either changed.
void ChordalStorage::analyze_window(std::size_t w) {
  if (joint_epochs_ == w && joint_choice_ == chain_.choices) return;
  const Eigen::Index n = gauge_.size;
  std::vector<Eigen::Triplet<double>> t;
  const Eigen::SparseMatrix<double>& f = chain_.factor.factor_pattern();
  for (Eigen::Index j = 0; j < static_cast<Eigen::Index>(w); ++j) {
    for (int c = 0; c < f.outerSize(); ++c)
      for (Eigen::SparseMatrix<double>::InnerIterator it(f, c); it; ++it)
        t.emplace_back(static_cast<int>(j * n + it.row()), static_cast<int>(j * n + c), 0.0);
    for (Eigen::Index k = 0; k < n && j > 0; ++k) {
      t.emplace_back(static_cast<int>(j * n + k), static_cast<int>((j - 1) * n + k), 0.0);
      t.emplace_back(static_cast<int>((j - 1) * n + k), static_cast<int>(j * n + k), 0.0);
    }
  }
  joint_pattern_.resize(n * static_cast<Eigen::Index>(w), n * static_cast<Eigen::Index>(w));
  joint_pattern_.setFromTriplets(t.begin(), t.end());
  joint_matrix_ = joint_pattern_;
  // The pivot order: F's, each unknown taking its w epochs in turn. The window's graph is F's
  // with every node repeated along the chain, and F's nested dissection carried over keeps
  // each separator's epochs together (F's ordering is already computed; METIS on the joint
  // pattern is not needed).
  std::vector<int> order;
  order.reserve(static_cast<std::size_t>(n) * w);
  for (int p : chain_.factor.ordering())
    for (std::size_t j = 0; j < w; ++j) order.push_back(static_cast<int>(static_cast<Eigen::Index>(j) * n + p));
  if (!single() && !joint_.analyze(joint_pattern_, &order)) fail("the window's pattern cannot be analysed");
  joint_epochs_ = w;
  joint_choice_ = chain_.choices;
}

/// M⁻¹ r by Woodbury (see the header). M_s takes a ridge of 1/σ_max² where it is not
/// definite, and S⁻¹ is left out where S is not: the step is then reported degenerate.
Eigen::VectorXd ChordalStorage::step(const WindowEpochs& epochs, const Eigen::VectorXd& r) {
  const std::size_t w = epochs.size();
  joint_inverse_ = false;
  analyze_window(w);
  const Eigen::SparseMatrix<double>& m = sparse_hessian(w);
  SupernodalCholesky& factor = window_factor();
  if (!factor.factorize(m)) {
    degenerate_ = true;
    const double floor = 1.0 / (options_.sigma_max_m * options_.sigma_max_m);
    Eigen::SparseMatrix<double> ridged = m;
    for (Eigen::Index k = 0; k < m.rows(); ++k) ridged.coeffRef(k, k) += floor;
    if (!factor.factorize(ridged)) fail("the window's information cannot be factored");
  }
  Eigen::VectorXd delta = factor.solve(r);
  if (w == 1) return delta;
  const auto motions = static_cast<Eigen::Index>(w) - 1;
  Eigen::MatrixXd b(r.size(), motions), g(r.size(), motions);  // B and G = M_s⁻¹ B
  for (std::size_t j = 1; j < w; ++j) {
    b.col(static_cast<Eigen::Index>(j) - 1) = motion_direction(j, w);
    g.col(static_cast<Eigen::Index>(j) - 1) = factor.solve(b.col(static_cast<Eigen::Index>(j) - 1));
  }
  const Eigen::MatrixXd s = Eigen::MatrixXd::Identity(motions, motions) - b.transpose() * g;
  Eigen::LLT<Eigen::MatrixXd> llt(s);
  if (llt.info() != Eigen::Success) {
    degenerate_ = true;
    return delta;
  }
  const Eigen::MatrixXd gs = g * llt.solve(Eigen::MatrixXd::Identity(motions, motions));  // G S⁻¹
  delta += gs * (g.transpose() * r);
  return delta;
}

/// The newest epoch's node blocks of M⁻¹ from the last factor (the linearization before the
/// last step, as the EKF's); M_s's selected inverse stays in window_factor() for the next arrival's
/// gate.
void ChordalStorage::keep_covariance(const WindowEpochs& epochs) {
  newest_in_chain_ = epochs.size() > 1;
  if (newest_in_chain_) forward_pass(epochs);
  else {
    window_factor().selected_inverse();
    joint_inverse_ = true;
  }
  node_cov_.assign(static_cast<std::size_t>(gauge_.node_count()), Eigen::Matrix3d::Zero());
  for (int n = 0; n < gauge_.node_count(); ++n) {
    const int f = gauge_.free[n], o = gauge_.offset[n];
    for (int r = 0; r < f; ++r)
      for (int c = 0; c < f; ++c) node_cov_[n](r, c) = newest_covariance(o + r, o + c);
  }
}

/// The newest epoch's marginal covariance of a window of w > 1 epochs by the forward
/// (filtering) pass: each epoch j < w − 1 with its measurements carried into the prior of
/// j + 1 (carry), the first of them kept for the next marginalize_oldest(); then the newest's
/// own information, Y_{w−1} + H_{w−1}, factored on F and its selected inverse left in chain_.
/// Of a linear chain the newest epoch's marginal is its filtered posterior; each carried prior
/// is the completion on F, whose covariance is exact on F.
void ChordalStorage::forward_pass(const WindowEpochs& epochs) {
  carry(epochs[0], epochs[1], blocks_[0].fisher, prior_, prior_mean_, next_prior_, next_mean_);
  next_prior_set_ = true;
  next_choice_ = chain_.choices;
  const Eigen::SparseMatrix<double>* y = &next_prior_;
  const Eigen::VectorXd* mu = &next_mean_;
  Eigen::SparseMatrix<double> later;
  Eigen::VectorXd later_mean;
  for (std::size_t j = 1; j + 1 < epochs.size(); ++j) {
    carry(epochs[j], epochs[j + 1], blocks_[j].fisher, *y, *mu, later, later_mean);
    y = &later;
    mu = &later_mean;
  }
  const double floor = 1.0 / (options_.sigma_max_m * options_.sigma_max_m);
  if (!chain_.set_information(*y, blocks_[epochs.size() - 1].fisher, floor))
    fail("the newest epoch's information cannot be factored");
}

double ChordalStorage::rms_sigma() const {
  double trace = 0.0;
  for (const Eigen::Matrix3d& b : node_cov_) trace += b.trace();
  return gauge_.size > 0 ? std::sqrt(std::max(0.0, trace) / gauge_.size) : 0.0;
}

Eigen::MatrixXd ChordalStorage::node_covariance(int n) const {
  Eigen::MatrixXd c = Eigen::MatrixXd::Zero(gauge_.dimension, gauge_.dimension);
  if (node_cov_.empty() || n < 0 || n >= gauge_.node_count() || gauge_.free[n] == 0) return c;
  const int f = gauge_.free[n];
  c.topLeftCorner(f, f) = node_cov_[n].topLeftCorner(f, f);
  return c;
}

std::unique_ptr<WindowStorage> make_chordal_storage(const SensorModel& model, const SmootherOptions& options) {
  return std::make_unique<ChordalStorage>(model, options);
}

}  // namespace skein
