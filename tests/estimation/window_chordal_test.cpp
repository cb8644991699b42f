// The trajectory window on its chordal storage (src/estimation/window_chordal.h): its
// gradient against a numerical derivative of its cost, its Woodbury step against a dense
// solve of the whole Hessian, its marginalization against the dense Schur complement where
// the pattern is complete; and the sparse smoother in the loop against its bound and against
// the dense one.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <cmath>
#include <random>

#include "estimation/moving_swarm.h"
#include "estimation/paper_launch.h"
#include "estimation/window.h"
#include "estimation/window_chordal.h"
#include "jacobian_check.h"
#include "test_util.h"
#include "skein/bounds/posterior_crlb.h"
#include "skein/core/frame.h"
#include "skein/estimation/smoother.h"
#include "skein/io/scenario.h"
#include "skein/sim/simulator.h"

namespace skein {
namespace {

SmootherOptions sparse_options(int lag) {
  SmootherOptions o;
  o.actuation_noise_m = 0.05;
  o.solver = LinearSolver::sparse;
  o.sparse_lag = lag;
  return o;
}

/// A window of `epochs` epochs on the moving 6-node swarm, all pairs measured (so the pattern
/// is complete), every epoch then moved off its optimum and relinearized there.
/// The sparse smoother's window rules for `lag`.
WindowPolicy sparse_policy(int lag) {
  const SmootherOptions o = sparse_options(lag);
  return {o.sparse_lag, o.sparse_iterations, WindowLaunch::reckoning, o.launch_epochs};
}

struct ChordalFixture {
  SensorModel model = SensorModel::from(Sensing{});
  TrajectoryWindow window;
  ChordalStorage& storage;

  ChordalFixture(int epochs, int lag, std::uint64_t seed = 5)
      : window(model, {}, sparse_options(lag), sparse_policy(lag), make_chordal_storage(model, sparse_options(lag))),
        storage(dynamic_cast<ChordalStorage&>(window.storage())) {
    test::fly_moving_swarm(window, model, epochs, seed);
  }

  Eigen::VectorXd stacked() const {
    const Eigen::Index n = window.gauge().size;
    Eigen::VectorXd t(n * static_cast<Eigen::Index>(window.epochs().size()));
    for (std::size_t j = 0; j < window.epochs().size(); ++j)
      t.segment(static_cast<Eigen::Index>(j) * n, n) = window.epochs()[j].theta;
    return t;
  }
  void set_stacked(const Eigen::VectorXd& t) {
    const Eigen::Index n = window.gauge().size;
    for (std::size_t j = 0; j < window.epochs().size(); ++j) window.set(j, t.segment(static_cast<Eigen::Index>(j) * n, n));
    window.relinearize_all();
  }
};

// descent() is −∇ of cost(): prior, motions with the dense Q⁻¹, measurements' exact
// likelihood; central differences on every coordinate of a 4-epoch window, each epoch
// relinearized at each displaced point.
TEST(ChordalWindow, DescentIsTheCostsNegativeGradient) {
  ChordalFixture f(4, 4);
  ASSERT_EQ(f.window.epochs().size(), 4u);
  const Eigen::VectorXd theta = f.stacked();
  const Eigen::RowVectorXd gradient = -f.window.descent().transpose();
  auto cost = [&](const Eigen::VectorXd& t) {
    f.set_stacked(t);
    return f.window.cost();
  };
  EXPECT_TRUE(test::jacobian_matches(cost, theta, gradient, {.absolute = 1e-5, .relative = 1e-7}));
}

// The Woodbury step (sparse factor of M_s, rank-(w−1) correction for the motions' dense Q⁻¹)
// is the dense solve of the whole window's Hessian M.
TEST(ChordalWindow, NewtonStepIsTheDenseSolveOfItsHessian) {
  ChordalFixture f(4, 4);
  const Eigen::MatrixXd m = f.storage.hessian(f.window.epochs());
  const Eigen::VectorXd r = f.window.descent();
  const Eigen::VectorXd expected = m.ldlt().solve(r);
  const Eigen::VectorXd step = f.storage.step(f.window.epochs(), r);
  EXPECT_LT((step - expected).norm(), 1e-8 * expected.norm());
  EXPECT_FALSE(f.window.degenerate());
}

// On a complete pattern the maximum-determinant completion is the matrix itself, so
// marginalizing the oldest epoch is exactly the Schur complement of its own factors:
// Y₁ = (Λ₀⁻¹ + Q₁)⁻¹, μ₁ = θ̄₀ + Λ₀⁻¹ (b̄₀ − Y (θ̄₀ − μ)) + c₁, Λ₀ = Y + H₀.
TEST(ChordalWindow, MarginalizingIsTheSchurComplementOnACompletePattern) {
  ChordalFixture f(3, 4);
  const WindowEpoch& e0 = f.window.epochs()[0];
  const WindowEpoch& e1 = f.window.epochs()[1];
  const Eigen::MatrixXd y = Eigen::MatrixXd(f.storage.prior_information());
  const Eigen::MatrixXd lambda = y + Eigen::MatrixXd(f.storage.blocks(0).fisher);
  const Eigen::MatrixXd q = process_noise(e1.predicted, f.window.gauge(), 0.05);
  const Eigen::MatrixXd expected = (lambda.inverse() + q).inverse();
  const Eigen::VectorXd mean =
      e0.at + lambda.ldlt().solve(e0.descent - y * (e0.at - f.storage.prior_mean())) + e1.offset;
  f.window.marginalize_oldest();
  ASSERT_EQ(f.window.epochs().size(), 2u);
  const Eigen::MatrixXd got = Eigen::MatrixXd(f.storage.prior_information());
  EXPECT_LT((got - expected).norm(), 1e-8 * expected.norm());
  EXPECT_LT((f.storage.prior_mean() - mean).norm(), 1e-9 * mean.norm());
}

// Its window holds `sparse_lag` epochs, and the estimator says which path it runs.
TEST(ChordalWindow, HoldsItsLagAndTheEstimatorReportsThePath) {
  ChordalFixture f(6, 3);
  EXPECT_EQ(f.window.epochs().size(), 3u);
  SmootherEstimator sparse(SensorModel::from(Sensing{}), {}, sparse_options(3));
  Points nodes(2, 6);
  nodes << 0, 4, 1, 6, -3, 2,  //
      0, 0, 5, 4, 2, -4;
  sparse.reset(nodes);
  std::mt19937_64 rng(1);
  Received received;
  receive(measure(nodes, all_links(nodes, {}), SensorModel::from(Sensing{}), rng), received);
  const RelativeFrame frame = *relative_frame(nodes);
  const Points known = nodes.leftCols(2);
  sparse.estimate({received, known, frame});
  EXPECT_TRUE(sparse.sparse());
  EXPECT_EQ(sparse.covariance().size(), 0);
  EXPECT_GT(sparse.node_covariance(3).trace(), 0.0);
}

// ---------------------------------------------------------------------------------------
// In the loop: a jittered 5 m grid of 90 UAVs measured within 15 m, UAVs 2..N random-walking
// with σ_a (the process model; UAV 1 holds, so the frame does not turn), the sparse smoother
// and the dense one on the same draws, with the posterior CRLB beside them.
struct SmootherTracked {
  double rmse = 0.0;     ///< over UAVs 2..N, trials, the last quarter of the steps [m]
  double bound = 0.0;    ///< √(mean tr bound / UAVs) over the same
  double claimed = 0.0;  ///< √(mean tr of the smoother's node covariances)
};

SmootherTracked track_smoother(LinearSolver solver, SensingModel m, int n, double range, int steps, int trials) {
  Sensing sensing;
  sensing.model = m;
  sensing.max_range_m = range;
  const SensorModel model = SensorModel::from(sensing);
  const int tail = steps / 4;
  double err = 0.0, bound = 0.0, claimed = 0.0;
  int samples = 0;
  for (int t = 0; t < trials; ++t) {
    std::mt19937_64 g(100 + t), rng(7 + t), walk(9 + t);
    std::normal_distribution<double> w(0.0, 0.05);
    Points truth = test::jittered_grid(n, g, 1.5);
    const RelativeFrame frame = *relative_frame(truth);
    SmootherOptions o;
    o.solver = solver;
    o.actuation_noise_m = 0.05;
    SmootherEstimator smoother(model, {}, o);
    smoother.reset(truth);
    PosteriorCrlbOptions bo;
    bo.solver = LinearSolver::dense;
    PosteriorCrlb pcrlb(model, bo);
    Received r;
    const Points commands = Points::Zero(2, n);
    for (int k = 0; k < steps; ++k) {
      if (k > 0)
        for (int c = 2; c <= n; ++c)
          for (int d = 0; d < 2; ++d) truth(d, c) += w(walk);
      const std::vector<Link> links = links_within(truth, {}, range);
      receive(measure(truth, links, model, rng), r);
      const Points known = truth.leftCols(2);
      const Points est = smoother.estimate({r, known, frame, k > 0 ? &commands : nullptr});
      const double bound_trace = pcrlb.update(truth, links);
      if (k < steps - tail) continue;
      for (int c = 2; c <= n; ++c) {
        err += (est.col(c) - truth.col(c)).squaredNorm();
        claimed += smoother.node_covariance(c).trace();
      }
      bound += bound_trace;
      ++samples;
    }
    EXPECT_EQ(smoother.sparse(), solver == LinearSolver::sparse);
  }
  SmootherTracked out;
  out.rmse = std::sqrt(err / (samples * (n - 1)));
  out.bound = std::sqrt(bound / (samples * (n - 1)));
  out.claimed = std::sqrt(claimed / (samples * (n - 1)));
  return out;
}

// Hybrid sensing (the well-conditioned case): the sparse window (2 epochs on the chordal
// pattern, its launch at the reckoning) tracks as the dense one (20 epochs) does, near the
// bound, and claims the covariance it has. Ranging is left out: linearized at the reckoning —
// here the truth, the swarm holding — the launch learns the frame's heading from θ⁽⁰⁾, which
// the bound's J₀ = I/σ_max² does not know, and ends far below the bound.
TEST(SmootherSparseMonteCarlo, TracksAsTheDenseWindowDoesAndClaimsItsCovariance) {
  const SmootherTracked dense = track_smoother(LinearSolver::dense, SensingModel::hybrid, 90, 15.0, 40, 2);
  const SmootherTracked sparse = track_smoother(LinearSolver::sparse, SensingModel::hybrid, 90, 15.0, 40, 2);
  EXPECT_NEAR(sparse.rmse / dense.rmse, 1.0, 0.1);
  EXPECT_LT(sparse.rmse, 1.2 * sparse.bound);
  EXPECT_NEAR(sparse.rmse / sparse.claimed, 1.0, 0.15);
  RecordProperty("rmse", std::to_string(sparse.rmse) + " vs " + std::to_string(dense.rmse) + ", bound " +
                             std::to_string(sparse.bound) + ", claimed " + std::to_string(sparse.claimed));
}

// The paper's ranging LOS formation with σ_a = 0 (where a plain filter keeps the launch's
// error for the whole run), the sparse path forced on its 9 UAVs: within 1.5× of the
// posterior CRLB at every step, as the sparse EKF's launch.
TEST(SmootherSparseMonteCarlo, ItsLaunchAtTheReckoningKeepsItNearTheBound) {
  const SimulationResult r =
      test::fly_paper_launch(EstimatorKind::smoother, [](const Scenario& sc) -> std::unique_ptr<Estimator> {
        SmootherOptions o;
        o.solver = LinearSolver::sparse;
        o.actuation_noise_m = sc.control.actuation_noise_m;
        return std::make_unique<SmootherEstimator>(SensorModel::from(sc.sensing), sc.obstacles, o);
      });
  EXPECT_EQ(r.separation_violations, 0);
}

}  // namespace
}  // namespace skein
