// The `ekf` estimator of the closed loop (ekf.h).
#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/SparseCore>
#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>

#include "skein/estimation/ekf.h"
#include "linalg/sparse.h"
#include "bounds/fisher.h"
#include "bounds/information_chain.h"
#include "skein/estimation/localizer.h"
#include "estimation/ekf_information.h"
#include "estimation/frame_turn.h"
#include "estimation/residuals.h"
#include "estimation/window.h"
#include "estimation/window_storage.h"

namespace skein {
namespace {

// ---------------------------------------------------------------------------------------
// The dense storage: the exact filter.

class DenseInformation final : public EkfInformation {
 public:
  DenseInformation(const SensorModel& model, const Gauge& gauge, const EkfOptions& options)
      : model_(model), gauge_(gauge), options_(options),
        floor_(1.0 / (options.sigma_max_m * options.sigma_max_m)) {}

  bool wants_ml_covariance() const override { return true; }
  void start(const Points&, const Measurements&, const Eigen::MatrixXd& ml_covariance) override {
    covariance_ = ml_covariance;
  }
  double start_at(const Points& at, const Measurements& z, Eigen::VectorXd& step,
                  std::vector<Eigen::MatrixXd>& own) override {
    Eigen::VectorXd b;
    normal_equations(at, at, z, model_, gauge_, kNoGate, nullptr, a_, b, own);
    covariance_ = spd_inverse(a_, floor_);
    step = covariance_ * b;
    return step.dot(b);
  }
  void predict(const Points& predicted, Measurements&) override {
    p_pred_ = covariance_ + process_noise(predicted, gauge_, options_.actuation_noise_m);
    y_pred_ = spd_inverse(p_pred_, floor_);
  }
  void turn_prior(double psi, const Measurements&) override {
    turn_information(p_pred_, gauge_, psi);
    turn_information(y_pred_, gauge_, psi);
  }
  bool linearize(const Points& nodes, const Points& predicted, const Measurements& z,
                 const Eigen::VectorXd& from_prediction, Eigen::VectorXd& b,
                 std::vector<Eigen::MatrixXd>& own) override {
    normal_equations(nodes, predicted, z, model_, gauge_, options_.gate_sigma, &p_pred_, a_, b, own);
    b -= y_pred_ * from_prediction;
    a_ += y_pred_;
    llt_.compute(a_);
    return llt_.info() == Eigen::Success;
  }
  Eigen::VectorXd solve(const Eigen::VectorXd& b) const override { return llt_.solve(b); }
  void posterior(bool factored) override {
    covariance_ = factored ? Eigen::MatrixXd(llt_.solve(Eigen::MatrixXd::Identity(a_.rows(), a_.cols())))
                           : spd_inverse(a_, floor_);
  }
  Eigen::MatrixXd covariance_block(int first, int size) const override {
    return covariance_.block(first, first, size, size);
  }
  const Eigen::MatrixXd* covariance() const override { return &covariance_; }
  int pattern_choices() const override { return 0; }

 private:
  SensorModel model_;
  Gauge gauge_;
  EkfOptions options_;
  double floor_;
  Eigen::MatrixXd covariance_, p_pred_, y_pred_, a_;
  Eigen::LLT<Eigen::MatrixXd> llt_;
};

// ---------------------------------------------------------------------------------------
// The chordal storage: the information kept on a chordal pattern (the fill of the
// range-limited pairs under a METIS ordering). Each prediction replaces the exact
// (Y⁻¹ + Q)⁻¹, which is dense, by the information of the maximum-determinant completion of
// (Y⁻¹ + Q) on the pattern: every covariance entry the pattern holds — each UAV's own block,
// each measured pair's cross block — is exact for one prediction; the approximation is the
// conditional independence of pairs off the pattern.

class ChordalInformation final : public EkfInformation {
 public:
  ChordalInformation(const SensorModel& model, const Gauge& gauge, const EkfOptions& options)
      : model_(model), gauge_(gauge), options_(options),
        floor_(1.0 / (options.sigma_max_m * options.sigma_max_m)),
        radius_(model.max_range_m + options.pattern.margin_m) {}

  bool wants_ml_covariance() const override { return false; }
  /// Y₀ = Hᵀ H at the snapshot (no gate), with the 1/σ_max² floor where it is not definite.
  void start(const Points& nodes, const Measurements& z, const Eigen::MatrixXd&) override {
    Eigen::VectorXd step;
    std::vector<Eigen::MatrixXd> own;
    start_at(nodes, z, step, own);
  }
  double start_at(const Points& at, const Measurements& z, Eigen::VectorXd& step,
                  std::vector<Eigen::MatrixXd>& own) override {
    Eigen::VectorXd b;
    h_ = normal_equations_sparse(at, at, z, false, b, own);
    step = b;
    if (!chain_.choose(at, radius_, z.links, gauge_) || !chain_.set_information(h_, floor_, &step))
      fail("the initial information cannot be factored");
    return step.dot(b);
  }
  /// Links off the pattern (a pair closed in beyond the margin): a few are left out of this
  /// update; beyond `repattern_fraction` of the links the pattern is chosen again. Then the
  /// predicted covariance's blocks for the gate (node blocks, each link's cross block off the
  /// selected inverse) and the predicted information.
  void predict(const Points& predicted, Measurements& z) override {
    const std::vector<std::size_t> off = chain_.off_pattern(z.links, gauge_);
    if (static_cast<double>(off.size()) > options_.pattern.repattern_fraction * static_cast<double>(z.links.size())) {
      if (!chain_.choose(predicted, radius_, z.links, gauge_)) fail("the pattern cannot be re-chosen");
    } else {
      constexpr double nan = std::numeric_limits<double>::quiet_NaN();
      for (std::size_t l : off) {
        if (z.range.size() > 0) z.range[static_cast<Eigen::Index>(l)] = nan;
        if (z.bearing.size() > 0) z.bearing.col(static_cast<Eigen::Index>(l)).setConstant(nan);
      }
    }
    chain_.add_process_noise(options_.actuation_noise_m, predicted, gauge_);
    p_pred_.node = chain_.node_cov;
    p_pred_.cross.assign(z.links.size(), Eigen::Matrix3d::Zero());
    for (std::size_t l = 0; l < z.links.size(); ++l) {
      const int i = z.links[l].i, j = z.links[l].j, fi = gauge_.free[i], fj = gauge_.free[j];
      if (fi == 0 || fj == 0) continue;
      Eigen::Matrix3d& c = p_pred_.cross[l];
      for (int r = 0; r < fi; ++r)
        for (int k = 0; k < fj; ++k) c(r, k) = chain_.factor.inverse(gauge_.offset[i] + r, gauge_.offset[j] + k);
    }
    y_pred_ = &chain_.predicted_information(gauge_);
  }
  /// Y⁻ by B_ψ on its pattern (which holds whole node blocks), and the gate's blocks of P⁻
  /// by each node's turn.
  void turn_prior(double psi, const Measurements& z) override {
    if (y_pred_ != &y_turned_) {
      y_turned_ = *y_pred_;
      y_pred_ = &y_turned_;
    }
    if (!turn_information(y_turned_, gauge_, psi)) fail("the pattern splits a node's block");
    const Eigen::Matrix3d r = turn_block(psi);
    auto turn_of = [&](int n) -> Eigen::Matrix3d { return turns(gauge_, n) ? r : Eigen::Matrix3d::Identity(); };
    for (int n = 0; n < gauge_.node_count(); ++n)
      p_pred_.node[n] = turn_of(n) * p_pred_.node[n] * turn_of(n).transpose();
    for (std::size_t l = 0; l < z.links.size(); ++l)
      p_pred_.cross[l] = turn_of(z.links[l].i) * p_pred_.cross[l] * turn_of(z.links[l].j).transpose();
  }
  bool linearize(const Points& nodes, const Points& predicted, const Measurements& z,
                 const Eigen::VectorXd& from_prediction, Eigen::VectorXd& b,
                 std::vector<Eigen::MatrixXd>& own) override {
    h_ = normal_equations_sparse(nodes, predicted, z, true, b, own);
    b -= *y_pred_ * from_prediction;
    add_on_pattern(*y_pred_, h_, chain_.information);
    return chain_.factor.factorize(chain_.information, floor_);
  }
  Eigen::VectorXd solve(const Eigen::VectorXd& b) const override { return chain_.factor.solve(b); }
  void posterior(bool factored) override {
    if (factored)
      chain_.factor.selected_inverse();
    else if (!chain_.set_information(*y_pred_, h_, floor_))
      fail("the posterior information cannot be factored");
  }
  Eigen::MatrixXd covariance_block(int first, int size) const override {
    return chain_.factor.inverse_block(first, size);
  }
  const Eigen::MatrixXd* covariance() const override { return nullptr; }
  int pattern_choices() const override { return chain_.choices; }

 private:
  [[noreturn]] static void fail(const char* what) { throw std::runtime_error(std::string("ekf (sparse): ") + what); }

  /// Normal equations with a sparse Hᵀ H; gated (`gate`) against the predicted covariance's
  /// node blocks and each link's cross block.
  Eigen::SparseMatrix<double> normal_equations_sparse(const Points& nodes, const Points& reference,
                                                      const Measurements& z, bool gate, Eigen::VectorXd& b,
                                                      std::vector<Eigen::MatrixXd>& own) const {
    Eigen::SparseMatrix<double> a;
    sparse_normal_equations(nodes, reference, z, model_, gauge_, gate ? options_.gate_sigma : kNoGate,
                            gate ? &p_pred_ : nullptr, a, b, own);
    return a;
  }

  SensorModel model_;
  Gauge gauge_;
  EkfOptions options_;
  double floor_, radius_;
  InformationChain chain_;
  PredictedBlocks p_pred_;  ///< P⁻'s node blocks and each link's cross block
  const Eigen::SparseMatrix<double>* y_pred_ = nullptr;  ///< Y⁻ on the pattern (chain_'s, or y_turned_)
  Eigen::SparseMatrix<double> y_turned_;  ///< Y⁻ turned with the estimate (turn_prior)
  Eigen::SparseMatrix<double> h_;  ///< Hᵀ W H of the last linearization
};

}  // namespace

std::unique_ptr<EkfInformation> make_dense_information(const SensorModel& model, const Gauge& gauge,
                                                       const EkfOptions& options) {
  return std::make_unique<DenseInformation>(model, gauge, options);
}
std::unique_ptr<EkfInformation> make_chordal_information(const SensorModel& model, const Gauge& gauge,
                                                         const EkfOptions& options) {
  return std::make_unique<ChordalInformation>(model, gauge, options);
}

// ---------------------------------------------------------------------------------------
// The filter, over either storage.

EkfEstimator::EkfEstimator(const SensorModel& model, std::vector<Box> obstacles, const EkfOptions& options)
    : model_(model), obstacles_(std::move(obstacles)), options_(options) {
  if (options.iterations < 1) throw std::invalid_argument("ekf: iterations must be ≥ 1");
  if (options.launch_epochs < 0) throw std::invalid_argument("ekf: launch_epochs must be ≥ 0");
  if (!(options.actuation_noise_m >= 0.0)) throw std::invalid_argument("ekf: actuation noise must be ≥ 0");
}
EkfEstimator::~EkfEstimator() = default;
EkfEstimator::EkfEstimator(EkfEstimator&&) noexcept = default;
EkfEstimator& EkfEstimator::operator=(EkfEstimator&&) noexcept = default;

bool EkfEstimator::sparse() const { return !launch_ && information_ && !information_->covariance(); }
int EkfEstimator::pattern_choices() const { return information_ ? information_->pattern_choices() : 0; }

const Eigen::MatrixXd& EkfEstimator::covariance() const {
  static const Eigen::MatrixXd empty;
  if (launch_) return *launch_->storage().covariance();
  const Eigen::MatrixXd* c = information_ ? information_->covariance() : nullptr;
  return c ? *c : empty;
}

Eigen::MatrixXd EkfEstimator::node_covariance(int n) const {
  if (launch_) return launch_->node_covariance(n);
  const int dim = static_cast<int>(state_.rows());
  Eigen::MatrixXd c = Eigen::MatrixXd::Zero(dim, dim);
  const int o = gauge_.offset[n], f = gauge_.free[n];
  if (f == 0 || !information_) return c;
  c.topLeftCorner(f, f) = information_->covariance_block(o, f);
  return c;
}

void EkfEstimator::reset(const Points& initial) {
  prior_ = initial;
  gauge_ = Gauge::anchor_free(static_cast<int>(initial.rows()), static_cast<int>(initial.cols()));
  information_.reset();
  launch_.reset();
  reckoned_.reset();
}

Points EkfEstimator::start(const EstimatorInput& in, EstimateInfo* info) {
  // The snapshot ML started from the launch formation θ⁽⁰⁾ (the user knows where it launched
  // the swarm: the paper's θ̂⁽⁻¹⁾ = θ⁽⁰⁾), LOS flags from it.
  Points guess = prior_;
  guess.col(1) = in.known.col(1);
  const Measurements z = with_predicted_los(in.z, guess, in.frame, obstacles_);
  const bool chordal = takes_sparse_path(options_.solver, gauge_.size, options_.sparse_min_parameters,
                                         z.links.size(), static_cast<int>(guess.cols()));
  if (!chordal && options_.launch_epochs > 0) {
    SmootherOptions launch;
    launch.lag = options_.launch_epochs;
    launch.actuation_noise_m = options_.actuation_noise_m;
    launch.gate_sigma = options_.gate_sigma;
    launch.sigma_max_m = options_.sigma_max_m;
    const WindowPolicy policy{launch.lag, launch.iterations, WindowLaunch::snapshot, 0};
    launch_ = std::make_unique<TrajectoryWindow>(model_, obstacles_, launch, policy, make_dense_storage(model_, launch));
    launch_->reset(prior_);
    return this->launch(in, info);
  }
  std::unique_ptr<EkfInformation> information = chordal ? make_chordal_information(model_, gauge_, options_)
                                                         : make_dense_information(model_, gauge_, options_);
  if (chordal && options_.launch_epochs > 0 && start_at_reckoning(guess, z, information, info)) return state_;
  LocalizerOptions opt = LocalizerOptions::starting_at(guess, in.known.col(1));
  opt.compute_covariance = information->wants_ml_covariance();
  const LocalizerResult r = localize_ml(z, model_, opt);
  information->start(r.positions, z, r.covariance);
  information_ = std::move(information);
  state_ = r.positions;
  if (info) info->unobservable = !r.unobservable.empty();
  return state_;
}

/// The sparse path's launch from the reckoning (see the header): the first epoch's
/// measurements alone linearized at θ⁽⁰⁾. False where the step refutes it.
bool EkfEstimator::start_at_reckoning(const Points& launch, const Measurements& z,
                                      std::unique_ptr<EkfInformation>& information, EstimateInfo* info) {
  Eigen::VectorXd step;
  std::vector<Eigen::MatrixXd> own;
  const double moved = information->start_at(launch, z, step, own);
  if (!step.allFinite() || launch_refuted(moved, gauge_.size)) return false;
  reckoned_ = launch;
  launch_left_ = options_.launch_epochs - 1;
  information_ = std::move(information);
  state_ = launch;
  unpack(pack(launch, gauge_) + step, gauge_, state_);
  if (info) info->unobservable = any_weak(own, gauge_, options_.sigma_max_m);
  if (launch_left_ == 0) reckoned_.reset();
  return true;
}

/// One epoch of the sparse path's launch: the update linearized at the reckoning moved by
/// the commands, after predict(). False, the reckoning dropped, where the update cannot be
/// solved there: the caller's Gauss–Newton update follows.
bool EkfEstimator::update_at_reckoning(const EstimatorInput& in, const Points& commands, const Points& predicted,
                                       const Measurements& z, EstimateInfo* info) {
  *reckoned_ = predict_positions(*reckoned_, commands, in.known, in.user_motion);
  const Eigen::VectorXd at = pack(*reckoned_, gauge_);
  Eigen::VectorXd b;
  std::vector<Eigen::MatrixXd> own;
  const bool kept = information_->linearize(*reckoned_, *reckoned_, z, at - pack(predicted, gauge_), b, own);
  const Eigen::VectorXd delta = kept ? information_->solve(b) : Eigen::VectorXd();
  if (!kept || !delta.allFinite()) {
    reckoned_.reset();
    return false;
  }
  information_->posterior(true);
  state_ = *reckoned_;
  unpack(at + delta, gauge_, state_);
  if (info) info->unobservable = any_weak(own, gauge_, options_.sigma_max_m);
  if (--launch_left_ == 0) reckoned_.reset();
  return true;
}

/// One epoch of the launch window; after the last, the dense filter starts from the newest
/// epoch's estimate and marginal covariance.
Points EkfEstimator::launch(const EstimatorInput& in, EstimateInfo* info) {
  launch_->step(in);
  const WindowEpoch& newest = launch_->epochs().back();
  state_ = newest.nodes;
  if (info) info->unobservable = launch_->unobservable();
  // The window's lag is launch_epochs and nothing is marginalized before it is full: it
  // holds one epoch per step of the launch.
  if (static_cast<int>(launch_->epochs().size()) == options_.launch_epochs) {
    information_ = make_dense_information(model_, gauge_, options_);
    information_->start(state_, newest.z, *launch_->storage().covariance());
    launch_.reset();
  }
  return state_;
}

Points EkfEstimator::estimate(const EstimatorInput& in, EstimateInfo* info) {
  if (launch_) return launch(in, info);
  if (!information_) start(in, info);
  else update(in, info);
  return state_;
}

void EkfEstimator::update(const EstimatorInput& in, EstimateInfo* info) {
  // Predict (no commands: the UAVs were told to hold).
  const Points hold = Points::Zero(state_.rows(), state_.cols() - 1);
  const Points& commands = in.commands ? *in.commands : hold;
  const Points predicted = predict_positions(state_, commands, in.known, in.user_motion);
  Measurements z = with_predicted_los(in.z, predicted, in.frame, obstacles_);
  information_->predict(predicted, z);
  if (reckoned_ && update_at_reckoning(in, commands, predicted, z, info)) return;
  // Update: Gauss–Newton on the MAP cost, at most `iterations` steps, stopped once a step
  // moves θ by less than √tolerance σ in the RMS (δᵀ A δ / n < tolerance; A δ = b). The
  // posterior takes the factor of the last linearization (the IEKF's covariance takes the
  // Jacobian of the last iterate); where that failed, A at the final θ with the floor.
  const Eigen::VectorXd theta_pred = pack(predicted, gauge_);
  Points nodes = predicted;
  Eigen::VectorXd theta = theta_pred, b;
  std::vector<Eigen::MatrixXd> own;
  bool factored = false;
  // Each linearization takes the prior carried along the iterate's turn (frame_turn.h).
  double turn = 0.0;
  Eigen::VectorXd prior_mean = theta_pred;
  auto carry_prior = [&] {
    const double psi = turn_between(predicted, nodes);
    if (psi == turn) return;
    information_->turn_prior(psi - turn, z);
    turn = psi;
    prior_mean = turned_mean(predicted, gauge_, psi);
  };
  for (int it = 0; it < options_.iterations; ++it) {
    carry_prior();
    factored = information_->linearize(nodes, predicted, z, theta - prior_mean, b, own);
    if (!factored) break;
    const Eigen::VectorXd delta = information_->solve(b);
    if (!delta.allFinite()) break;
    theta += delta;
    unpack(theta, gauge_, nodes);
    if (delta.dot(b) < options_.tolerance * static_cast<double>(gauge_.size)) break;
  }
  if (!factored) {
    carry_prior();
    factored = information_->linearize(nodes, predicted, z, theta - prior_mean, b, own);
  }
  information_->posterior(factored);
  state_ = nodes;
  if (info) info->unobservable = any_weak(own, gauge_, options_.sigma_max_m);
}

}  // namespace skein
