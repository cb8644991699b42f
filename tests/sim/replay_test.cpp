// Round trip (sim/replay.h): the closed loop with the EKF writes its logs through the writers,
// track() runs over them and gives every in-loop estimate bit for bit — the paper's NLOS
// scenario under ranging and bearing, a walking user, and 3-D.
#include "skein/sim/replay.h"

#include <gtest/gtest.h>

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
