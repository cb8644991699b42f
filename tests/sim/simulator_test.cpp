#include "skein/sim/simulator.h"

#include <gtest/gtest.h>
#include <fmt/format.h>

#include <Eigen/Cholesky>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>

#include "skein/core/frame.h"
#include "skein/estimation/estimator.h"
#include "skein/io/scenario.h"
#include "test_util.h"

namespace skein {
namespace {

TEST(Simulator, BitIdenticalWhateverTheThreadCount) {
  Scenario s = test::load_shipped("paper-formation-nlos");
  s.simulation.trials = 6;
  s.simulation.steps = 300;
  for (ControlPolicy policy : {ControlPolicy::paper, ControlPolicy::guarded}) {
    s.control.policy = policy;
    SimulationOptions one, two;
    one.threads = 1;
    two.threads = 2;
    const SimulationResult a = simulate(s, one), b = simulate(s, two);
    EXPECT_EQ(a.threads, 1);
    EXPECT_EQ(b.threads, 2);
    EXPECT_EQ(a.rmse_m, b.rmse_m);  // bit for bit
    EXPECT_EQ(a.min_separation_m, b.min_separation_m);
    EXPECT_EQ(a.min_clearance_m, b.min_clearance_m);
    EXPECT_EQ(a.separation_violations, b.separation_violations);
    EXPECT_EQ(a.unobservable_steps, b.unobservable_steps);
    ASSERT_EQ(a.trajectory.truth.size(), 301u);
    EXPECT_EQ(a.trajectory.truth.back(), b.trajectory.truth.back());
    // A different seed gives a different run.
    Scenario other = s;
    other.simulation.seed = 2;
    EXPECT_NE(simulate(other, one).rmse_m, a.rmse_m);
  }
}

// The smallest swarm, two UAVs (a pair of robots beside the user), in 2-D and 3-D: every
// estimator flies it; the trackers stay within 1.5× their posterior bound and the formation
// is reached.
TEST(SimulatorMonteCarlo, TwoUavsFlyInTwoAndThreeDimensions) {
  for (int dim : {2, 3}) {
    SCOPED_TRACE(std::to_string(dim) + "-D");
    const std::string xyz = dim == 2 ? "" : ", 1";
    const std::string yaml = fmt::format(
        "dimension: {0}\nuser: [0, 0{1}]\nuavs:\n  start: [[3, 0{1}], [2, 2{1}]]\n  target: [[10, 0{2}], [5, 8{2}]]\n"
        "sensing: {{ranging: {{law: additive, sigma_m: 0.1}}}}\nsimulation: {{steps: 200, trials: 40}}\n",
        dim, xyz, dim == 2 ? "" : ", 0");
    Scenario s = parse_scenario(yaml, "<two>");
    for (EstimatorKind e : {EstimatorKind::paper, EstimatorKind::ml, EstimatorKind::ekf, EstimatorKind::smoother}) {
      SCOPED_TRACE(to_string(e));
      s.simulation.estimator = e;
      const SimulationResult r = simulate(s);
      EXPECT_EQ(r.not_converged_trials, 0);
      EXPECT_EQ(r.separation_violations, 0);
      if (!r.bound_rmse_m.empty()) {
        EXPECT_LT(r.estimation_rmse_m.back(), 1.5 * r.bound_rmse_m.back());
      }
    }
  }
}

TEST(Simulator, RmseAtTheStartIsTheMeanDistanceToTheTargets) {
  Scenario s = test::load_shipped("paper-formation-los");
  s.simulation.trials = 3;
  s.simulation.steps = 5;
  const SimulationResult r = simulate(s);
  double expect = 0.0;
  for (int i = 0; i < s.uav_count(); ++i) expect += (s.start.col(i) - s.target.col(i)).norm();
  EXPECT_NEAR(r.rmse_m[0], expect / s.uav_count(), 1e-9);
  EXPECT_EQ(r.rmse_m.size(), 6u);
}

TEST(SimulatorMonteCarlo, GuardedPolicyNeverViolatesOnThePaperScenarios) {
  for (const char* name : {"paper-formation-los", "paper-formation-nlos"}) {
    for (SensingModel m : {SensingModel::ranging, SensingModel::bearing}) {
      Scenario s = test::load_shipped(name);
      s.sensing.model = m;
      s.simulation.trials = 20;
      const SimulationResult r = simulate(s);
      EXPECT_EQ(r.separation_violations, 0) << name << " " << to_string(m);
      EXPECT_EQ(r.clearance_violations, 0) << name << " " << to_string(m);
      EXPECT_GE(r.min_separation_m, s.control.safety_distance - 1e-9);
      if (!s.obstacles.empty()) {
        EXPECT_GE(r.min_clearance_m, s.control.obstacle_distance - 1e-9);
      }
      EXPECT_LT(r.final_rmse_m, 2.0) << name << " " << to_string(m);
      EXPECT_EQ(r.not_converged_trials, 0);
      // Each activated constraint is projected on at most once per step, slides included.
      if (!s.obstacles.empty()) {
        EXPECT_GT(r.control.slides, 0) << name << " " << to_string(m);
      }
      EXPECT_LE(r.control.projected, r.control.activated) << name << " " << to_string(m);
    }
  }
}

/// A scenario in which an obstacle stands on UAV 1's straight path, so the constraints push
/// UAV 1 off its line and the relative frame turns under the swarm.
Scenario detour() {
  Scenario s;
  s.name = "detour";
  s.user = Eigen::Vector2d::Zero();
  s.start.resize(2, 4);
  s.start << 6, 6, 8, 4, 0, -3, 3, 6;
  s.target.resize(2, 4);
  s.target << 40, 0, 10, -15, 0, 30, 35, -20;
  s.obstacles = {{Eigen::Vector2d(15, -4), Eigen::Vector2d(20, 2)}};
  s.control.obstacle_distance = 3.0;
  s.control.actuation_noise_m = 0.0;  // drawn per world axis: not rotation-equivariant
  s.simulation.trials = 8;
  // The closed loop is chaotic: the estimate feeds the next bound, and a last-bit difference
  // (FMA rounding of the rotated coordinates) grows by orders of magnitude every few tens of
  // steps until it reaches the Monte Carlo noise. 120 steps is where UAV 1 has been pushed off
  // its line and the runs still agree to 1e-9.
  s.simulation.steps = 120;
  return s;
}

TEST(Simulator, UavOnePushedOffItsLineGivesTheRmseOfTheRotatedScenario) {
  const Scenario s = detour();
  validate_navigation(s, "detour");
  // Rotating the world by 90° (boxes stay boxes) must not change anything relative.
  Scenario r = s;
  Eigen::Matrix2d rot;
  rot << 0, -1, 1, 0;
  r.start = rot * s.start;
  for (Box& b : r.obstacles) {
    const Eigen::Vector2d a = rot * b.min, c = rot * b.max;
    b.min = a.cwiseMin(c);
    b.max = a.cwiseMax(c);
  }
  validate_navigation(r, "detour-rotated");
  SimulationOptions opt;
  opt.threads = 2;
  const SimulationResult a = simulate(s, opt), b = simulate(r, opt);
  // UAV 1 did leave its line: its world y (x in the rotated copy) moved off zero.
  double off = 0.0;
  for (const Points& p : a.trajectory.truth) off = std::max(off, std::abs(p(1, 0)));
  EXPECT_GT(off, 1.0);
  ASSERT_EQ(a.rmse_m.size(), b.rmse_m.size());
  for (std::size_t k = 0; k < a.rmse_m.size(); ++k) EXPECT_NEAR(a.rmse_m[k], b.rmse_m[k], 1e-9 * (1.0 + a.rmse_m[k]));
  EXPECT_NEAR(a.min_clearance_m, b.min_clearance_m, 1e-6);
}

TEST(Simulator, BoxedInUavIsReportedNotConverged) {
  Scenario s;
  s.name = "boxed";
  s.user = Eigen::Vector2d::Zero();
  s.start = circle_formation(s.user, 5.0, 4);
  s.start.col(3) << 20, 20;  // UAV 4 inside a closed room
  s.target = circle_formation(s.user, 15.0, 4);
  s.control.obstacle_distance = 1.0;
  // Bearings, no actuation error: the free UAVs end well inside the 5 m convergence radius
  // (with ranging at σ0 = 0.39 a free UAV occasionally ends > 5 m off by estimation noise).
  s.sensing.model = SensingModel::bearing;
  s.control.actuation_noise_m = 0.0;
  s.obstacles = {{Eigen::Vector2d(14, 25), Eigen::Vector2d(26, 26)},
                 {Eigen::Vector2d(14, 14), Eigen::Vector2d(26, 15)},
                 {Eigen::Vector2d(14, 15), Eigen::Vector2d(15, 25)},
                 {Eigen::Vector2d(25, 15), Eigen::Vector2d(26, 25)}};
  s.simulation.trials = 4;
  s.simulation.steps = 600;
  validate_navigation(s, "boxed");
  const SimulationResult r = simulate(s);
  EXPECT_EQ(r.not_converged_trials, 4);
  EXPECT_EQ(r.not_converged_uavs, (std::vector<int>{0, 0, 0, 4}));
  EXPECT_EQ(r.clearance_violations, 0);
  EXPECT_TRUE(std::isfinite(r.final_rmse_m));
}

TEST(Simulator, UnsafeScenariosAreRefusedBeforeAnyTrial) {
  auto expect_error = [](const Scenario& s, const std::string& key) {
    try {
      validate_navigation(s, "f.yaml");
      ADD_FAILURE() << "expected an error at " << key;
    } catch (const InputError& e) {
      EXPECT_EQ(e.key(), key) << e.what();
      EXPECT_NE(std::string(e.what()).find("f.yaml"), std::string::npos);
    }
  };
  const Scenario base = test::load_shipped("paper-formation-nlos");
  Scenario s = base;
  s.target.col(5) = s.target.col(4) + Vec::Constant(2, 0.1);  // two targets 0.14 m apart
  expect_error(s, "uavs.target[5]");
  s = base;
  s.target.col(4) << -23, 16;  // within d_O of obstacle 1
  expect_error(s, "uavs.target[4]");
  s = base;
  s.start.col(2) << 2, 0.3;  // 0.3 m from UAV 1
  expect_error(s, "uavs.start[2]");
  s = base;
  s.control.obstacle_distance = 9.0;  // the start grid is 7.2 m from obstacle 2
  expect_error(s, "uavs.start[5]");
  s = base;
  s.target.col(0) << 0, 45;  // UAV 1 off the frame's x-axis
  expect_error(s, "uavs.target[0]");
  s = base;
  s.target.col(1) << 0.2, 0;  // 0.2 m from the user
  expect_error(s, "uavs.target[1]");
}

// A user walking 60 m down a corridor at 0.5 m/s, 9 UAVs holding a 10 m circle around it:
// the relative frame moves with the user and the formation follows it. Its RMSE stays bounded
// while the user walks (no growth from the first to the last third of the walk), settles once
// the user stops, and nobody comes within d_S of the user or d_O of the walls. The EKF knows
// the user's own steps: its formation error stays below 2 m throughout.
TEST(SimulatorMonteCarlo, FormationFollowsAWalkingUser) {
  const Scenario s = parse_scenario(
      "version: 1\nname: corridor-walk\n"
      "user: {path: [[0, 0], [60, 0]], speed: 0.5}\n"
      "uavs:\n  start: {shape: circle, radius: 10, count: 9}\n  target: {shape: circle, radius: 10}\n"
      "obstacles:\n  - {min: [-20, 16], max: [90, 20]}\n  - {min: [-20, -20], max: [90, -16]}\n"
      "sensing: {model: ranging}\n"
      "simulation: {steps: 1500, trials: 8, seed: 3, estimator: crlb}\n",
      "<string>");
  ASSERT_TRUE(s.user_path.moving());
  EXPECT_TRUE(s.user_path.at(60.0).isApprox(Eigen::Vector2d(30.0, 0.0)));
  EXPECT_TRUE(s.user_path.at(1e6).isApprox(Eigen::Vector2d(60.0, 0.0)));
  for (EstimatorKind e : {EstimatorKind::paper, EstimatorKind::ekf}) {
    Scenario run = s;
    run.simulation.estimator = e;
    const SimulationResult r = simulate(run);
    EXPECT_EQ(r.separation_violations, 0) << to_string(e);
    EXPECT_EQ(r.clearance_violations, 0) << to_string(e);
    auto mean = [&](int a, int b) {
      double m = 0.0;
      for (int k = a; k < b; ++k) m += r.rmse_m[static_cast<std::size_t>(k)];
      return m / (b - a);
    };
    // The walk lasts 1200 steps (60 m at 0.05 m per step).
    const double early = mean(300, 600), late = mean(900, 1200), settled = mean(1400, 1501);
    EXPECT_LT(late, 1.3 * early) << to_string(e) << ": the error must not grow while the user walks";
    EXPECT_LT(settled, 1.5) << to_string(e);
    double worst = 0.0;
    for (int k = 100; k <= 1500; ++k) worst = std::max(worst, r.rmse_m[static_cast<std::size_t>(k)]);
    EXPECT_LT(worst, e == EstimatorKind::ekf ? 2.0 : 6.0) << to_string(e);
  }
}

TEST(ClosedLoop, StepsUntilDone) {
  Scenario s = test::load_shipped("paper-formation-los");
  s.simulation.steps = 10;
  ClosedLoop loop(s, 0);
  int steps = 0;
  while (!loop.done()) {
    loop.step();
    ++steps;
    EXPECT_TRUE(loop.world().allFinite());
    EXPECT_NEAR(loop.truth()(1, 1), 0.0, 1e-12);   // UAV 1 on the frame's x-axis
    EXPECT_EQ(loop.estimate().col(1), loop.truth().col(1));  // and known
  }
  EXPECT_EQ(steps, 10);
  EXPECT_EQ(loop.k(), 10);
}

// The loop's time by part: each part that runs is timed, and the parts add up to no more
// than the loop's own time.
TEST(ClosedLoop, TimesEachPart) {
  Scenario s = test::load_shipped("paper-formation-los");
  s.simulation.estimator = EstimatorKind::ekf;
  s.simulation.steps = 5;
  const auto t0 = std::chrono::steady_clock::now();
  ClosedLoop loop(s, 0);
  const LoopTimes launch = loop.times();
  EXPECT_GT(launch.estimate_s, 0.0);
  EXPECT_GT(launch.bound_s, 0.0);
  EXPECT_EQ(launch.control_s, 0.0);  // no step yet
  while (!loop.done()) loop.step();
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const LoopTimes t = loop.times();
  EXPECT_GT(t.measure_s, launch.measure_s);
  EXPECT_GT(t.estimate_s, launch.estimate_s);
  EXPECT_GT(t.bound_s, launch.bound_s);
  EXPECT_GT(t.control_s, 0.0);
  EXPECT_LE(t.measure_s + t.estimate_s + t.bound_s + t.control_s, wall);
  s.simulation.estimator = EstimatorKind::paper;  // the paper's model: no bound beside it
  ClosedLoop paper_loop(s, 0);
  paper_loop.step();
  EXPECT_GT(paper_loop.times().estimate_s, 0.0);
}

// An estimator written here against the interface alone (no truth reaches it): the previous
// estimate moved by the commands (predict_positions), then Gauss–Newton on the step's ranges
// with that prediction as a prior of fixed spread `prior_m` — a fixed-gain range tracker.
// prior_m = ∞ would be a bare least-squares fix; ranges_off = true is dead reckoning.
class RangeTracker final : public Estimator {
 public:
  RangeTracker(double sigma0, double prior_m, bool ranges_off = false)
      : sigma0_(sigma0), prior_m_(prior_m), ranges_off_(ranges_off) {}
  void reset(const Points& initial) override { previous_ = initial; }
  Points estimate(const EstimatorInput& in, EstimateInfo* info) override {
    ++calls;
    const Points hold = Points::Zero(2, previous_.cols() - 1);
    const Points prior = predict_positions(previous_, in.commands ? *in.commands : hold, in.known, in.user_motion);
    Points p = prior;
    const int free = static_cast<int>(p.cols()) - 2;  // 2-D: nodes 2..N, node n at 2(n − 2)
    auto at = [](int n) { return 2 * (n - 2); };
    for (int it = 0; it < (ranges_off_ ? 0 : 5); ++it) {
      Eigen::MatrixXd a = Eigen::MatrixXd::Identity(2 * free, 2 * free) / (prior_m_ * prior_m_);
      Eigen::VectorXd b(2 * free);
      for (int n = 2; n < p.cols(); ++n) b.segment<2>(at(n)) = (prior.col(n) - p.col(n)) / (prior_m_ * prior_m_);
      for (std::size_t l = 0; l < in.z.links.size(); ++l) {
        const int i = in.z.links[l].i, j = in.z.links[l].j;
        const double z = in.z.range[static_cast<Eigen::Index>(l)];
        const Eigen::Vector2d delta = p.col(i) - p.col(j);
        const double d = delta.norm();
        if (!std::isfinite(z) || d < 1e-6) continue;
        const double sigma = sigma0_ * std::max(1e-3, (prior.col(i) - prior.col(j)).norm());
        const Eigen::Vector2d g = delta / (d * sigma);  // ∂(d/σ)/∂p_i
        const double r = (z - d) / sigma;
        const Eigen::Matrix2d gg = g * g.transpose();
        if (i >= 2) a.block<2, 2>(at(i), at(i)) += gg, b.segment<2>(at(i)) += g * r;
        if (j >= 2) a.block<2, 2>(at(j), at(j)) += gg, b.segment<2>(at(j)) -= g * r;
        if (i >= 2 && j >= 2) a.block<2, 2>(at(i), at(j)) -= gg, a.block<2, 2>(at(j), at(i)) -= gg;
      }
      const Eigen::VectorXd delta = a.llt().solve(b);
      for (int n = 2; n < p.cols(); ++n) p.col(n) += delta.segment<2>(at(n));
    }
    if (info) info->unobservable = false;
    previous_ = p;
    return p;
  }
  int calls = 0;

 private:
  double sigma0_, prior_m_;
  bool ranges_off_;
  Points previous_;
};

// The closed loop flies the paper's LOS formation with the estimator above: every UAV reaches
// its place on the 45 m circle and nobody comes within d_S; its estimation error at the end
// is below 0.8 of dead reckoning's (the same tracker with its ranges ignored), so the ranges it
// receives carry the fix.
TEST(ClosedLoopMonteCarlo, FliesWithAnEstimatorOfTheCaller) {
  Scenario s = test::load_shipped("paper-formation-los");
  s.simulation.steps = 800;
  s.simulation.trials = 6;
  const double sigma0 = SensorModel::from(s.sensing).range_los.relative;
  SimulationOptions with_ranges, dead_reckoning;
  with_ranges.estimator = [&](const Scenario&) { return std::make_unique<RangeTracker>(sigma0, 1.0); };
  dead_reckoning.estimator = [&](const Scenario&) { return std::make_unique<RangeTracker>(sigma0, 1.0, true); };
  const SimulationResult r = simulate(s, with_ranges), d = simulate(s, dead_reckoning);
  EXPECT_EQ(r.not_converged_trials, 0);
  EXPECT_LT(r.final_rmse_m, 2.0);
  EXPECT_EQ(r.separation_violations, 0);
  EXPECT_TRUE(r.bound_rmse_m.empty());  // the scenario's estimator is the paper's: no PCRLB
  RecordProperty("final_rmse", std::to_string(r.final_rmse_m));
  RecordProperty("estimation_rmse", std::to_string(r.estimation_rmse_m.back()) + " vs dead reckoning " +
                                        std::to_string(d.estimation_rmse_m.back()));
  EXPECT_LT(r.estimation_rmse_m.back(), 0.8 * d.estimation_rmse_m.back());
  // One step by hand: the loop owns its scenario (the temporary is gone) and calls the
  // caller's estimator, whose estimate is what it flies on.
  auto tracker = std::make_unique<RangeTracker>(sigma0, 0.3);
  RangeTracker* seen = tracker.get();
  ClosedLoop loop(test::load_shipped("paper-formation-los"), 0, std::move(tracker));
  loop.step();
  EXPECT_EQ(seen->calls, 2);
  // UAV 1 is the known node (d₁, 0): the truth's, up to the rounding of its frame coordinates.
  EXPECT_EQ(loop.estimate().col(1), loop.known().col(1));
  EXPECT_EQ(loop.known()(0, 1), loop.truth()(0, 1));
  EXPECT_EQ(loop.known()(1, 1), 0.0);
  EXPECT_NEAR(loop.truth()(1, 1), 0.0, 1e-12);
  EXPECT_LT((loop.estimate() - loop.truth()).norm(), 5.0);
}

}  // namespace
}  // namespace skein
