// The trajectory window on its dense storage (src/estimation/window_dense.h): its gradient
// and Hessian against numerical derivatives of its cost, its block factor against a dense
// solve, and the marginalization against the window it replaces.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <random>

#include "estimation/moving_swarm.h"
#include "estimation/residuals.h"
#include "estimation/window.h"
#include "estimation/window_dense.h"
#include "skein/bounds/crlb.h"
#include "skein/core/frame.h"

namespace skein {
namespace {

/// A window of `epochs` epochs on a 6-node swarm that moves (so the frame turns: A ≠ I),
/// every epoch then moved off its optimum and relinearized there.
SmootherOptions moving_options() {
  SmootherOptions o;
  o.actuation_noise_m = 0.05;
  return o;
}

struct DenseFixture {
  SensorModel model = SensorModel::from(Sensing{});
  TrajectoryWindow window{model, {}, moving_options(), WindowPolicy{}, make_dense_storage(model, moving_options())};
  DenseStorage& storage = dynamic_cast<DenseStorage&>(window.storage());

  explicit DenseFixture(int epochs, std::uint64_t seed = 5) { test::fly_moving_swarm(window, model, epochs, seed); }

  /// All epochs' θ stacked.
  Eigen::VectorXd stacked() const {
    const Eigen::Index n = window.gauge().size;
    Eigen::VectorXd t(n * static_cast<Eigen::Index>(window.epochs().size()));
    for (std::size_t j = 0; j < window.epochs().size(); ++j) t.segment(static_cast<Eigen::Index>(j) * n, n) = window.epochs()[j].theta;
    return t;
  }
  void set_stacked(const Eigen::VectorXd& t, bool relinearize) {
    const Eigen::Index n = window.gauge().size;
    for (std::size_t j = 0; j < window.epochs().size(); ++j) {
      window.set(j, t.segment(static_cast<Eigen::Index>(j) * n, n));
      if (relinearize) window.relinearize(j);
    }
  }
};

Eigen::VectorXd stack(const std::vector<Eigen::VectorXd>& parts) {
  Eigen::Index size = 0;
  for (const auto& p : parts) size += p.size();
  Eigen::VectorXd out(size);
  Eigen::Index at = 0;
  for (const auto& p : parts) {
    out.segment(at, p.size()) = p;
    at += p.size();
  }
  return out;
}

// r = −∇cost: central differences of the window's cost, every epoch relinearized at each
// displaced point (the measurements' cost is exact there).
TEST(DenseWindow, DescentIsMinusTheGradientOfTheCost) {
  DenseFixture f(4);
  const Eigen::VectorXd theta = f.stacked();
  const Eigen::VectorXd r = f.window.descent();
  for (Eigen::Index k = 0; k < theta.size(); ++k) {
    const double h = 1e-6;
    Eigen::VectorXd t = theta;
    t[k] += h;
    f.set_stacked(t, true);
    const double plus = f.window.cost();
    t[k] -= 2 * h;
    f.set_stacked(t, true);
    const double minus = f.window.cost();
    const double numeric = -(plus - minus) / (2 * h);
    EXPECT_NEAR(r[k], numeric, 1e-5 * std::max(1.0, std::abs(numeric))) << "unknown " << k;
  }
}

// M − blockdiag(H_j) is the exact Hessian of the prior and the motion (second differences of
// the cost with the measurements' linearization held), and each H_j is the Fisher information
// of its epoch at its estimate.
TEST(DenseWindow, HessianIsTheMotionPriorAndFisher) {
  DenseFixture f(4);
  const Eigen::MatrixXd m = f.storage.hessian(f.window.epochs());
  const Eigen::Index n = f.window.gauge().size;
  // The frame turns between epochs, so A ≠ I and A against Aᵀ is told apart.
  const Eigen::MatrixXd& turn = f.storage.blocks(1).rotation;
  ASSERT_GT((turn - Eigen::MatrixXd::Identity(turn.rows(), turn.cols())).norm(), 1e-3);
  Eigen::MatrixXd quadratic = m;
  for (std::size_t j = 0; j < f.window.epochs().size(); ++j) {
    const WindowEpoch& e = f.window.epochs()[j];
    const Eigen::MatrixXd& h = f.storage.blocks(j).fisher;
    const Eigen::MatrixXd fisher = fisher_information(e.nodes, e.z.links, f.model, f.window.gauge());
    EXPECT_LT((h - fisher).norm(), 1e-9 * fisher.norm()) << "epoch " << j;
    quadratic.block(static_cast<Eigen::Index>(j) * n, static_cast<Eigen::Index>(j) * n, n, n) -= h;
  }
  const Eigen::VectorXd theta = f.stacked();
  auto cost = [&](const Eigen::VectorXd& t) {
    f.set_stacked(t, false);
    return f.window.cost();
  };
  const double h = 1e-3;
  for (Eigen::Index a = 0; a < theta.size(); ++a) {
    for (Eigen::Index b = 0; b <= a; ++b) {
      Eigen::VectorXd pp = theta, pm = theta, mp = theta, mm = theta;
      pp[a] += h, pp[b] += h;
      pm[a] += h, pm[b] -= h;
      mp[a] -= h, mp[b] += h;
      mm[a] -= h, mm[b] -= h;
      const double numeric = (cost(pp) - cost(pm) - cost(mp) + cost(mm)) / (4 * h * h);
      EXPECT_NEAR(quadratic(a, b), numeric, 1e-5 * std::max(1.0, quadratic.lpNorm<Eigen::Infinity>()))
          << "(" << a << ", " << b << ")";
      EXPECT_NEAR(m(a, b), m(b, a), 1e-12 * m.lpNorm<Eigen::Infinity>());
    }
  }
}

// The block factor's minimizer is the dense solve of M θ = b (b = r + M θ), and the newest
// block's inverse is the newest epoch's block of M⁻¹.
TEST(DenseWindow, FactorSolvesTheDenseSystem) {
  DenseFixture f(5);
  f.storage.factor(f.window.epochs());
  const Eigen::MatrixXd m = f.storage.hessian(f.window.epochs());
  const Eigen::VectorXd b = f.window.descent() + m * f.stacked();
  const Eigen::LLT<Eigen::MatrixXd> dense(m);
  ASSERT_EQ(dense.info(), Eigen::Success);
  const Eigen::VectorXd expected = dense.solve(b);
  const Eigen::VectorXd got = stack(f.storage.solve(f.window.epochs()));
  EXPECT_LT((got - expected).norm(), 1e-9 * expected.norm());
  const Eigen::Index n = f.window.gauge().size;
  const Eigen::MatrixXd inverse = dense.solve(Eigen::MatrixXd::Identity(m.rows(), m.cols()));
  const Eigen::MatrixXd newest = f.storage.block_inverse(f.window.epochs().size() - 1);
  EXPECT_LT((newest - inverse.bottomRightCorner(n, n)).norm(), 1e-9 * newest.norm());
}

// Marginalizing the oldest epoch leaves the minimizer of the other epochs and the newest
// covariance as they were.
TEST(DenseWindow, MarginalizationKeepsTheOtherEpochs) {
  DenseFixture f(5);
  f.storage.factor(f.window.epochs());
  const std::vector<Eigen::VectorXd> before = f.storage.solve(f.window.epochs());
  const Eigen::MatrixXd newest = f.storage.block_inverse(f.window.epochs().size() - 1);
  f.window.marginalize_oldest();
  ASSERT_EQ(f.window.epochs().size(), before.size() - 1);
  // Refactor everything from the new prior: the dense system of the smaller window.
  f.window.relinearize(0);
  f.storage.factor(f.window.epochs());
  const std::vector<Eigen::VectorXd> after = f.storage.solve(f.window.epochs());
  for (std::size_t j = 0; j < after.size(); ++j)
    EXPECT_LT((after[j] - before[j + 1]).norm(), 1e-8 * before[j + 1].norm()) << "epoch " << j;
  const Eigen::MatrixXd now = f.storage.block_inverse(f.window.epochs().size() - 1);
  EXPECT_LT((now - newest).norm(), 1e-8 * newest.norm());
}

}  // namespace
}  // namespace skein
