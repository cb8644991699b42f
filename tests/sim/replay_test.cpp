// Round trip (sim/replay.h): the closed loop with the EKF writes its logs through the writers,
// track() runs over them and gives every in-loop estimate bit for bit — the paper's NLOS
// scenario under ranging and bearing, a walking user, and 3-D.
#include "skein/sim/replay.h"

#include <gtest/gtest.h>

#include <Eigen/LU>

#include <cmath>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include "skein/io/scenario.h"
#include "skein/sim/simulator.h"
#include "test_util.h"

namespace skein {
namespace {

/// Flies trial `trial` of `s` with `estimator` (ekf: track(), ml: localize()), logging it; then
/// runs over the logs and compares.
void expect_round_trip(Scenario s, int trial, EstimatorKind estimator = EstimatorKind::ekf) {
  s.simulation.estimator = estimator;
  std::ostringstream measurements, commands;
  std::vector<Points> in_loop;
  {
    LoopLogWriter logs(measurements, commands);
    ClosedLoop loop(s, trial);
    for (;;) {
      logs.write(loop);
      in_loop.push_back(loop.estimate());
      if (loop.done()) break;
      loop.step();
    }
  }
  std::istringstream m(measurements.str()), c(commands.str());
  MeasurementLogReader log(m, "measurements.csv", ReadingsModel::from(s));
  CommandLogReader sent(c, "commands.csv", s.dimension, s.uav_count());
  std::size_t k = 0;
  long long mismatches = 0;
  const auto run = [&](const std::function<void(const EpochEstimate&)>& f) {
    return estimator == EstimatorKind::ekf ? track(s, log, &sent, f) : localize(s, log, &sent, f);
  };
  const ReplaySummary summary = run([&](const EpochEstimate& e) {
    ASSERT_LT(k, in_loop.size());
    if (estimator == EstimatorKind::ml) {
      EXPECT_GE(e.crlb_rmse_m, 0.0);
    }
    EXPECT_EQ(e.k, static_cast<int>(k));
    if (!(e.estimate.array() == in_loop[k].array()).all()) {
      if (mismatches++ < 3)
        ADD_FAILURE() << s.name << ": epoch " << k << " differs by "
                      << (e.estimate - in_loop[k]).cwiseAbs().maxCoeff() << " m";
    }
    ASSERT_EQ(e.covariance.size(), static_cast<std::size_t>(s.uav_count()));
    EXPECT_TRUE(e.covariance.back().allFinite());
    ++k;
  });
  EXPECT_EQ(mismatches, 0) << s.name;
  EXPECT_EQ(k, in_loop.size());
  EXPECT_EQ(summary.epochs, static_cast<long long>(in_loop.size()));
  EXPECT_EQ(summary.skipped_measurements.count, 0);
  EXPECT_EQ(summary.skipped_commands.count, 0);
}

TEST(Replay, TrackGivesTheInLoopEkfBitForBitOnThePaperNlosScenario) {
  Scenario s = test::load_shipped("paper-formation-nlos");
  for (const SensingModel model : {SensingModel::ranging, SensingModel::bearing}) {
    s.sensing.model = model;
    expect_round_trip(s, 0);
  }
}

TEST(Replay, TrackGivesTheInLoopEkfBitForBitWithAWalkingUserAndIn3D) {
  Scenario walk = test::load_shipped("corridor-walk");
  walk.simulation.steps = 300;
  expect_round_trip(walk, 1);
  Scenario indoor = test::load_shipped("indoor-3d");
  indoor.simulation.steps = 300;
  expect_round_trip(indoor, 0);
}

TEST(Replay, LocalizeGivesTheInLoopMlBitForBit) {
  Scenario s = test::load_shipped("paper-formation-nlos");
  s.simulation.steps = 200;
  for (const SensingModel model : {SensingModel::ranging, SensingModel::bearing}) {
    s.sensing.model = model;
    expect_round_trip(s, 0, EstimatorKind::ml);
  }
}

TEST(Replay, WithoutCommandsTheUavsAreTrackedAsHolding) {
  Scenario s = test::load_shipped("paper-formation-nlos");
  s.simulation.estimator = EstimatorKind::ekf;
  s.simulation.steps = 50;
  std::ostringstream measurements, commands;
  {
    LoopLogWriter logs(measurements, commands);
    ClosedLoop loop(s, 0);
    for (;;) {
      logs.write(loop);
      if (loop.done()) break;
      loop.step();
    }
  }
  std::istringstream m(measurements.str());
  MeasurementLogReader log(m, "measurements.csv", ReadingsModel::from(s));
  long long epochs = 0;
  const ReplaySummary summary = track(s, log, nullptr, [&](const EpochEstimate& e) {
    EXPECT_TRUE(e.estimate.allFinite());
    ++epochs;
  });
  EXPECT_EQ(epochs, 51);
  EXPECT_EQ(summary.epochs, 51);
}

TEST(SigmaEllipse, AxesAndAngleOfTheCovariance) {
  const double a = 0.3;
  Eigen::Matrix2d r;
  r << std::cos(a), -std::sin(a), std::sin(a), std::cos(a);
  const Eigen::Matrix2d c = r * Eigen::Vector2d(4.0, 1.0).asDiagonal() * r.transpose();
  const Ellipse e = sigma_ellipse(c);
  EXPECT_NEAR(e.major_m, 2.0, 1e-12);
  EXPECT_NEAR(e.minor_m, 1.0, 1e-12);
  EXPECT_NEAR(e.angle_rad, a, 1e-12);
  EXPECT_NEAR(sigma_ellipse(Eigen::Vector2d(1.0, 9.0).asDiagonal().toDenseMatrix()).angle_rad, std::numbers::pi / 2, 1e-12);
}

}  // namespace
}  // namespace skein

namespace skein {
namespace {

TEST(MirrorMargin, IsTheLargestUavDistanceToItsMirrorInItsOwnCovariance) {
  Points est(2, 4);
  est << 0, 3, 2, 1,
         0, 0, 1, -0.1;
  // UAV 2: P = diag(0.04, 0.25) → 2 |y| / σ_y = 2 · 1 / 0.5 = 4; UAV 3: 2 · 0.1 / 0.1 = 2.
  std::vector<Eigen::MatrixXd> cov{Eigen::MatrixXd::Zero(2, 2), Eigen::Vector2d(0.04, 0.25).asDiagonal().toDenseMatrix(),
                                   Eigen::Vector2d(1.0, 0.01).asDiagonal().toDenseMatrix()};
  EXPECT_NEAR(mirror_margin(est, cov), 4.0, 1e-12);
  // A correlated block: Δᵀ P⁻¹ Δ with Δ = (0, −2y).
  cov[1] << 0.04, 0.03, 0.03, 0.25;
  const Eigen::Vector2d d(0.0, -2.0);
  EXPECT_NEAR(mirror_margin(est, cov), std::sqrt(d.dot(cov[1].inverse() * d)), 1e-12);
  EXPECT_TRUE(std::isnan(mirror_margin(est, {})));  // no covariance
  // 3-D: across the xy-plane; UAV 2's z known (its block singular) is skipped.
  Points e3 = Points::Zero(3, 4);
  e3(2, 2) = 0.5;
  e3(2, 3) = 0.2;
  std::vector<Eigen::MatrixXd> c3{Eigen::MatrixXd::Zero(3, 3), Eigen::Vector3d(0.1, 0.1, 0.0).asDiagonal().toDenseMatrix(),
                                  Eigen::Vector3d(0.1, 0.1, 0.04).asDiagonal().toDenseMatrix()};
  EXPECT_NEAR(mirror_margin(e3, c3), 2.0 * 0.2 / 0.2, 1e-12);
}

TEST(MirrorMargin, ASwarmAlongTheBaselineIsAmbiguousAndASpreadOneIsNot) {
  // Range-only snapshots of four UAVs: along the user's baseline (y = ±0.1 m) the mirror image
  // lies within 3σ (its margin 0.32σ); spread over ±3 m it does not (161σ).
  for (const double y : {0.1, 3.0}) {
    const Scenario s = parse_scenario("uavs: {count: 4}\nsensing:\n  model: ranging\n  ranging: {law: additive, "
                                      "sigma_m: 0.05, sigma_per_m: 0}\n",
                                      "<mirror>", ScenarioUse::replay);
    Points truth(2, 5);
    truth << 0, 4, 2, 6, 8,
             0, 0, y, -y, y;
    std::ostringstream text;
    MeasurementLogWriter writer(text);
    Received z;
    for (int a = 0; a < 5; ++a)
      for (int b = a + 1; b < 5; ++b) z.links.push_back({a, b, std::nullopt, std::nullopt});
    z.range.resize(static_cast<Eigen::Index>(z.links.size()));
    for (std::size_t l = 0; l < z.links.size(); ++l)
      z.range[static_cast<Eigen::Index>(l)] = (truth.col(z.links[l].i) - truth.col(z.links[l].j)).norm();
    writer.write(0, 0.0, z, 4.0, RelativeFrame{});
    std::istringstream in(text.str());
    MeasurementLogReader log(in, "mirror.csv", ReadingsModel::from(s));
    const ReplaySummary summary = localize(s, log, nullptr, [&](const EpochEstimate& e) {
      EXPECT_EQ(e.ambiguous, y < 1.0) << "y = " << y << ": margin " << e.mirror_margin;
      EXPECT_GT(e.heading_bound_rad, 0.0);
    });
    EXPECT_EQ(summary.ambiguous.size(), y < 1.0 ? 1u : 0u);
  }
}

}  // namespace
}  // namespace skein
