// The recorded trajectory of trial 0 (sim/simulator.h, Trajectory): targets where each step's
// frame puts them, the user where it walks, the trial's formation RMSE, world covariances.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <cmath>
#include <numbers>
#include <vector>

#include "skein/core/frame.h"
#include "skein/io/scenario.h"
#include "skein/sim/simulator.h"
#include "test_util.h"

namespace skein {
namespace {

/// Runs one trial, recording with the covariances; `frames` gets each step's frame of trial 0.
SimulationResult fly_trial(const Scenario& s, std::vector<RelativeFrame>* frames = nullptr, double convergence_m = 5.0) {
  SimulationOptions o;
  o.threads = 1;
  o.convergence_m = convergence_m;
  o.record_covariance = true;
  o.on_step = [frames](int trial, const ClosedLoop& loop) {
    if (frames && trial == 0) frames->push_back(loop.frame());
  };
  return simulate(s, o);
}

TEST(Trajectory, TargetsAreWhereEachStepsFramePutsThem) {
  Scenario s = test::load_shipped("corridor-walk");
  s.simulation.trials = 1;
  s.simulation.steps = 80;
  std::vector<RelativeFrame> frames;
  const SimulationResult r = fly_trial(s, &frames);
  const Trajectory& t = r.trajectory;
  ASSERT_EQ(frames.size(), 81u);
  ASSERT_EQ(t.target.size(), 81u);
  ASSERT_EQ(t.user.size(), 81u);
  for (std::size_t k = 0; k < frames.size(); ++k) {
    EXPECT_TRUE(t.target[k].isApprox(frames[k].to_world(s.target), 1e-12)) << "k = " << k;
    EXPECT_TRUE(t.user[k].isApprox(frames[k].origin, 1e-12)) << "k = " << k;
  }
  // The user walks 0.5 m/s for 8 s, and the targets move with it.
  EXPECT_NEAR((t.user.back() - t.user.front()).norm(), 0.5 * 80 * s.control.dt, 1e-9);
  EXPECT_GT((t.target.back() - r.targets_world).colwise().norm().minCoeff(), 3.0);
  // One trial: the formation RMSE of the trajectory is the run's RMSE⁽ᵏ⁾.
  ASSERT_EQ(t.formation_rmse_m.size(), r.rmse_m.size());
  for (std::size_t k = 0; k < r.rmse_m.size(); ++k) EXPECT_NEAR(t.formation_rmse_m[k], r.rmse_m[k], 1e-12);
  // The EKF's covariances, D·D × N per step, symmetric with the relative block's trace.
  ASSERT_EQ(t.covariance.size(), 81u);
  EXPECT_EQ(t.covariance.back().rows(), 4);
  EXPECT_EQ(t.covariance.back().cols(), 9);
}

// indoor-3d: the frame drifts as the swarm flies, so the start frame's targets are off the
// converged formation (by more than 1 m in the RMS, each UAV's farther than the final frame's;
// the drift is a turn about the user, so the UAVs near it move least); the final step's frame
// puts them under it.
TEST(Trajectory, FinalTargetsLieUnderAConvergedFormation) {
  Scenario s = test::load_shipped("indoor-3d");
  s.simulation.trials = 1;
  const double convergence = 1.0;  // [m]
  const SimulationResult r = fly_trial(s, nullptr, convergence);
  ASSERT_EQ(r.not_converged_trials, 0);
  const Points& truth = r.trajectory.truth.back();
  const Eigen::VectorXd final_off = (r.trajectory.target.back() - truth).colwise().norm();
  const Eigen::VectorXd start_off = (r.targets_world - truth).colwise().norm();
  EXPECT_LT(final_off.maxCoeff(), convergence);
  EXPECT_GT(std::sqrt(start_off.squaredNorm() / static_cast<double>(start_off.size())), convergence);
  EXPECT_TRUE((start_off.array() > final_off.array()).all()) << start_off.transpose() << " / " << final_off.transpose();
  EXPECT_NEAR(final_off.mean(), r.final_rmse_m, 1e-9);
}

// The paper's model draws θ̂ = θ + ω, ω ~ N(0, κ): in the world the error is Rᵀ ω with
// covariance Rᵀ κ R, so the recorded Σ_w whitens the world errors (mean NEES = D). The swarm
// is turned by 60° so that the frame's rotation is far from the identity (a wrong turn of the
// covariance fails).
TEST(TrajectoryMonteCarlo, WorldCovarianceOfThePaperModelWhitensItsErrors) {
  Scenario s = test::load_shipped("paper-formation-los");
  s.simulation.trials = 1;
  s.simulation.steps = 300;
  const double a = std::numbers::pi / 3;
  Eigen::Matrix2d turn;
  turn << std::cos(a), -std::sin(a), std::sin(a), std::cos(a);
  s.start = (turn * (s.start.colwise() - s.user)).colwise() + s.user;
  const SimulationResult r = fly_trial(s);
  const Trajectory& t = r.trajectory;
  double nees = 0.0;
  int count = 0;
  for (std::size_t k = 1; k < t.truth.size(); ++k)
    for (Eigen::Index i = 1; i < t.truth[k].cols(); ++i) {  // UAVs 2..N
      ASSERT_EQ(t.covariance[k].rows(), 4) << "k = " << k;
      const Eigen::Map<const Eigen::Matrix2d> c(t.covariance[k].col(i).data());
      const Eigen::Vector2d e = t.estimate[k].col(i) - t.truth[k].col(i);
      nees += e.dot(c.ldlt().solve(e));
      ++count;
    }
  EXPECT_NEAR(nees / count, 2.0, 0.25) << count << " errors";
}

}  // namespace
}  // namespace skein
