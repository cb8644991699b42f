// The `ml` and `ekf` estimators of the closed loop (estimator.h).
#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <cmath>

#include "skein/estimator.h"
#include "skein/localizer.h"

namespace skein {
namespace {

/// LOS flags of z's links from a predicted geometry (relative frame) and the obstacle map.
Measurements with_predicted_los(const Measurements& z, const Points& predicted, const RelativeFrame& frame,
                                const std::vector<Box>& obstacles) {
  Measurements m = z;
  if (obstacles.empty()) {
    for (Link& l : m.links) l.los = true;
    return m;
  }
  const Points world = frame.to_world(predicted);
  for (Link& l : m.links) l.los = line_of_sight(world.col(l.i), world.col(l.j), obstacles);
  return m;
}

/// Gauss–Newton normal equations of the whitened measurement residuals at `nodes`:
/// a += Hᵀ H, b −= Hᵀ r over the unknowns; `info` (D × D per node) collects each node's own
/// block of Hᵀ H. Residuals beyond `gate` are left out. Returns the number gated.
/// The gaussian law's σ = σ0 d is evaluated at `reference` (the prediction), as an EKF
/// evaluates R(θ⁻): iterating it with d in the denominator would bias d by (1 + σ0²) — the
/// minimizer of Σ (z_k/d − 1)² is Σz²/Σz, 15 % long at σ0 = 0.39.
template <int D>
int accumulate_residuals(const Points& nodes, const Points& reference, const Measurements& z, const SensorModel& model,
                         const Gauge& gauge, double gate, const Eigen::MatrixXd* p_pred, Eigen::MatrixXd& a,
                         Eigen::VectorXd& b, std::vector<Eigen::MatrixXd>& info) {
  using V = Eigen::Matrix<double, D, 1>;
  using M = Eigen::Matrix<double, D, D>;
  int gated = 0;
  const double sb = model.sigma_bearing_rad;
  // Innovation gate: r² / (1 + gᵀ P⁻ g) > gate² (the whitened residual against its predicted
  // spread, so a filter still far from the truth is not gated blind).
  auto gated_out = [&](int i, int j, const V& g, double r) {
    double spread = 1.0;
    if (p_pred) {
      const int oi = gauge.offset[i], fi = gauge.free[i], oj = gauge.offset[j], fj = gauge.free[j];
      if (fi > 0) spread += g.head(fi).dot(p_pred->block(oi, oi, fi, fi) * g.head(fi));
      if (fj > 0) spread += g.head(fj).dot(p_pred->block(oj, oj, fj, fj) * g.head(fj));
      if (fi > 0 && fj > 0) spread -= 2.0 * g.head(fi).dot(p_pred->block(oi, oj, fi, fj) * g.head(fj));
    }
    return r * r > gate * gate * spread;
  };
  auto add = [&](int i, int j, const V& g, double r) {  // g = ∂r/∂p_i (∂r/∂p_j = −g)
    const M gg = g * g.transpose();
    const int oi = gauge.offset[i], fi = gauge.free[i], oj = gauge.offset[j], fj = gauge.free[j];
    if (fi > 0) {
      a.block(oi, oi, fi, fi) += gg.topLeftCorner(fi, fi);
      b.segment(oi, fi) -= (g * r).head(fi);
    }
    if (fj > 0) {
      a.block(oj, oj, fj, fj) += gg.topLeftCorner(fj, fj);
      b.segment(oj, fj) += (g * r).head(fj);
    }
    if (fi > 0 && fj > 0) {
      a.block(oi, oj, fi, fj) -= gg.topLeftCorner(fi, fj);
      a.block(oj, oi, fj, fi) -= gg.topLeftCorner(fj, fi);
    }
    info[i].template topLeftCorner<D, D>() += gg;
    info[j].template topLeftCorner<D, D>() += gg;
  };
  for (std::size_t l = 0; l < z.links.size(); ++l) {
    const Link& link = z.links[l];
    const auto e = static_cast<Eigen::Index>(l);
    const V delta = nodes.col(link.i).template head<D>() - nodes.col(link.j).template head<D>();
    const double d = delta.norm();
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
        const V g = (dr_dd / d) * delta;
        if (gated_out(link.i, link.j, g, r)) {
          ++gated;
        } else {
          add(link.i, link.j, g, r);
        }
      }
    }
    if (model.bearing() && z.bearing.size() > 0 && link.los) {
      const double rho2 = delta[0] * delta[0] + delta[1] * delta[1];
      if (rho2 < 1e-18) continue;
      const double phi = std::atan2(delta[1], delta[0]);
      const double zb = z.bearing(0, e);
      if (std::isfinite(zb)) {
        const double r = wrap_angle(zb - phi) / sb;
        V g = V::Zero();
        g[0] = delta[1] / (rho2 * sb);  // −(∂φ/∂p_i)/σ_b
        g[1] = -delta[0] / (rho2 * sb);
        if (gated_out(link.i, link.j, g, r)) {
          ++gated;
        } else {
          add(link.i, link.j, g, r);
        }
      }
      if constexpr (D == 3) {
        const double rho = std::sqrt(rho2);
        const double el = std::atan2(delta[2], rho);
        const double ze = z.bearing(1, e);
        if (std::isfinite(ze)) {
          const double r = wrap_angle(ze - el) / sb;
          const double dd = rho2 + delta[2] * delta[2];
          const V g(delta[0] * delta[2] / (rho * dd * sb), delta[1] * delta[2] / (rho * dd * sb), -rho / (dd * sb));
          if (gated_out(link.i, link.j, g, r)) {
            ++gated;
          } else {
            add(link.i, link.j, g, r);
          }
        }
      }
    }
  }
  return gated;
}

int normal_equations(const Points& nodes, const Points& reference, const Measurements& z, const SensorModel& model,
                     const Gauge& gauge, double gate, const Eigen::MatrixXd* p_pred, Eigen::MatrixXd& a,
                     Eigen::VectorXd& b, std::vector<Eigen::MatrixXd>& info) {
  a.setZero(gauge.size, gauge.size);
  b.setZero(gauge.size);
  info.assign(static_cast<std::size_t>(gauge.node_count()), Eigen::MatrixXd::Zero(nodes.rows(), nodes.rows()));
  return nodes.rows() == 2 ? accumulate_residuals<2>(nodes, reference, z, model, gauge, gate, p_pred, a, b, info)
                           : accumulate_residuals<3>(nodes, reference, z, model, gauge, gate, p_pred, a, b, info);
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

/// (M)⁻¹ for a symmetric positive definite M, through its Cholesky factor; eigenvalues
/// floored at `floor` when M is not definite.
Eigen::MatrixXd spd_inverse(const Eigen::MatrixXd& m, double floor) {
  Eigen::LLT<Eigen::MatrixXd> llt(m);
  if (llt.info() == Eigen::Success) return llt.solve(Eigen::MatrixXd::Identity(m.rows(), m.cols()));
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(m);
  const Eigen::VectorXd l = eig.eigenvalues().cwiseMax(floor);
  return eig.eigenvectors() * l.cwiseInverse().asDiagonal() * eig.eigenvectors().transpose();
}

/// Process noise of the random-walk model in the relative frame (estimator.h): each UAV's
/// own actuation error σ_a² I, plus the frame's rotation: UAV 1's lateral error w turns the
/// frame by δψ ≈ w/d1, moving every UAV by δψ·p_i⊥ — one common rank-1 term (2-D; in 3-D
/// the rotation about z is kept, the others are small for a near-planar swarm).
Eigen::MatrixXd process_noise(const Points& nodes, const Gauge& g, double sigma_a) {
  const double d1 = std::max(1e-3, nodes.col(1).norm());
  Eigen::MatrixXd q = Eigen::MatrixXd::Identity(g.size, g.size) * (sigma_a * sigma_a);
  Eigen::VectorXd v = Eigen::VectorXd::Zero(g.size);
  for (int n = 0; n < g.node_count(); ++n) {
    if (g.free[n] < 2) continue;
    v[g.offset[n]] = -nodes(1, n);
    v[g.offset[n] + 1] = nodes(0, n);
  }
  q.noalias() += (sigma_a * sigma_a / (d1 * d1)) * v * v.transpose();
  return q;
}

}  // namespace

Points predict_positions(const Points& previous, const Points& commands, const Points& known,
                         const Vec* user_motion) {
  Points p = previous;
  p.rightCols(commands.cols()) += commands;
  if (user_motion) p.col(0) += *user_motion;  // the new frame is centred on the user's new place
  // The new frame: origin the user, +x toward UAV 1's commanded position (and UAV 2 in 3-D).
  if (const auto frame = relative_frame(p)) p = frame->to_relative(p);
  p.col(0) = known.col(0);
  p.col(1) = known.col(1);
  return p;
}

// ---------------------------------------------------------------------------------------

MlEstimator::MlEstimator(const SensorModel& model, std::vector<Box> obstacles)
    : model_(model), obstacles_(std::move(obstacles)) {}

void MlEstimator::reset(const Points& initial) { previous_ = initial; }

Points MlEstimator::estimate(const EstimatorInput& in, std::mt19937_64& /*rng*/, EstimateInfo* info) {
  const Points start = in.commands ? predict_positions(previous_, *in.commands, in.truth, in.user_motion) : [&] {
    Points p = previous_;
    p.col(1) = in.truth.col(1);
    return p;
  }();
  const Measurements z = with_predicted_los(*in.z, start, in.frame, obstacles_);
  LocalizerOptions opt;
  opt.compute_covariance = false;
  const LocalizerResult r = localize_ml(z, model_, static_cast<int>(start.rows()), static_cast<int>(start.cols()),
                                        in.truth.col(1), &start, &start, opt);
  if (info) info->unobservable = !r.unobservable.empty();
  previous_ = r.positions;
  return r.positions;
}

// ---------------------------------------------------------------------------------------

EkfEstimator::EkfEstimator(const SensorModel& model, std::vector<Box> obstacles, const EkfOptions& options)
    : model_(model), obstacles_(std::move(obstacles)), options_(options) {}

void EkfEstimator::reset(const Points& initial) {
  prior_ = initial;
  gauge_ = Gauge::anchor_free(static_cast<int>(initial.rows()), static_cast<int>(initial.cols()));
  started_ = false;
}

Points EkfEstimator::estimate(const EstimatorInput& in, std::mt19937_64& /*rng*/, EstimateInfo* info) {
  const double floor = 1.0 / (options_.sigma_max_m * options_.sigma_max_m);
  const Eigen::Index dim = in.truth.rows();
  if (!started_) {
    // Initialization: the snapshot ML started from the launch formation θ⁽⁰⁾ (the user knows
    // where it launched the swarm: the paper's θ̂⁽⁻¹⁾ = θ⁽⁰⁾), LOS flags from it.
    Points guess = prior_;
    guess.col(1) = in.truth.col(1);
    const Measurements z = with_predicted_los(*in.z, guess, in.frame, obstacles_);
    const LocalizerResult r = localize_ml(z, model_, static_cast<int>(dim), static_cast<int>(guess.cols()),
                                          in.truth.col(1), &guess, &guess);
    state_ = r.positions;
    covariance_ = r.covariance;
    if (info) info->unobservable = !r.unobservable.empty();
    if (options_.track_bound) {
      bound_ = fisher_information(in.truth, links_within(in.frame.to_world(in.truth), obstacles_, model_.max_range_m), model_, gauge_);
      if (info) info->bound_trace = spd_inverse(bound_, floor).trace();
    }
    started_ = true;
    return state_;
  }
  // Predict (no commands: the UAVs were told to hold).
  const Points hold = Points::Zero(state_.rows(), state_.cols() - 1);
  const Points predicted = predict_positions(state_, in.commands ? *in.commands : hold, in.truth, in.user_motion);
  const Eigen::MatrixXd p_pred = covariance_ + process_noise(predicted, gauge_, options_.actuation_noise_m);
  const Eigen::MatrixXd y_pred = spd_inverse(p_pred, floor);
  // Update: Gauss–Newton on the MAP cost.
  const Measurements z = with_predicted_los(*in.z, predicted, in.frame, obstacles_);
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
  bool weak = false;
  for (int n = 0; n < gauge_.node_count(); ++n) {
    const int f = gauge_.free[n];
    if (f == 0) continue;
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> e(own[n].topLeftCorner(f, f));
    weak = weak || e.eigenvalues().minCoeff() < floor;
  }
  covariance_ = spd_inverse(a + y_pred, floor);
  state_ = nodes;
  if (info) info->unobservable = weak;
  if (options_.track_bound) {
    // Posterior CRLB: J_k = (Q + J_{k−1}⁻¹)⁻¹ + J_z(θ_k) at the truth, true LOS flags.
    Eigen::MatrixXd prior_cov = spd_inverse(bound_, floor);
    prior_cov += process_noise(in.truth, gauge_, options_.actuation_noise_m);
    bound_ = spd_inverse(prior_cov, floor) +
             fisher_information(in.truth, links_within(in.frame.to_world(in.truth), obstacles_, model_.max_range_m), model_, gauge_);
    if (info) info->bound_trace = spd_inverse(bound_, floor).trace();
  }
  return state_;
}

}  // namespace skein
