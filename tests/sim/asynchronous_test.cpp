// Asynchronous readings (sim/twr.h, io/measurement_log.h version 3, sim/replay.h): a swarm's
// sequential two-way ranging written as an asynchronous log, tracked in time order with the
// random-walk motion model (and the commands, when a command log is given) and read back at a
// rate of estimates; its errors against the truth at each tick, and their consistency with the
// covariance the tracker claims (NEES).
#include <gtest/gtest.h>

#include <Eigen/Cholesky>

#include <algorithm>
#include <cmath>
#include <iterator>
#include <limits>
#include <utility>
#include <vector>
#include <random>
#include <sstream>
#include <string>

#include "skein/bounds/posterior_crlb.h"
#include "skein/core/frame.h"
#include "skein/io/measurement_log.h"
#include "skein/io/scenario.h"
#include "skein/sim/reference.h"
#include "skein/sim/replay.h"
#include "skein/sim/twr.h"

namespace skein {
namespace {

constexpr double kInfinity = std::numeric_limits<double>::infinity();

/// Ten UAVs with UWB radios (σ = 0.1 m), launched from a 2 m grid beside the user.
Scenario twr_scenario() {
  Scenario s = parse_scenario(
      "uavs:\n  start: {shape: grid, spacing: 2, count: 10, columns: 5}\n  reference: auto\n"
      "sensing:\n  model: ranging\n  ranging: {law: additive, sigma_m: 0.1, sigma_per_m: 0}\n",
      "<twr>");
  resolve_reference(s, "<twr>");
  return s;
}

constexpr double kPairRate = 25.0;
constexpr int kPairs = 55;  // the user and ten UAVs

/// A sample of the tracker's own motion model: every UAV's world position a random walk of
/// q [m/√s] from the launch (the user static), in the relative frame of each instant. Kept on
/// a grid of half the exchange period, so that every exchange and every 0.1 s tick lies on it.
class RandomWalkTruth {
 public:
  RandomWalkTruth(const Points& world, double q, double seconds, std::mt19937_64& rng)
      : step_(0.5 / (kPairs * kPairRate)) {
    std::normal_distribution<double> n01;
    Points p = world;
    const auto count = static_cast<std::size_t>(std::ceil(seconds / step_)) + 1;
    for (std::size_t k = 0; k < count; ++k) {
      relative_.push_back(relative_frame(p)->to_relative(p));
      for (Eigen::Index n = 1; n < p.cols(); ++n)
        for (Eigen::Index d = 0; d < p.rows(); ++d) p(d, n) += q * std::sqrt(step_) * n01(rng);
    }
  }
  const Points& at(double t) const { return relative_.at(static_cast<std::size_t>(std::llround(t / step_))); }

 private:
  double step_;
  std::vector<Points> relative_;
};

struct AsyncRun {
  long long readings = 0;
  long long ticks = 0;
  double squared_error = 0.0;  ///< Σ over the ticks from 2 s on and the UAVs 2..N
  double bound = 0.0;          ///< Σ tr J⁻¹ of the posterior CRLB over the same ticks
  double nees = 0.0;           ///< Σ of each UAV's NEES over the same
  long long counted = 0;       ///< UAV estimates in these sums
};

/// One trial: `seconds` of TWR at 25 Hz a pair over a swarm flying the random walk of q,
/// tracked with the same q at 10 Hz, the posterior CRLB of the same model beside it.
AsyncRun track_twr(unsigned seed, double seconds, double q) {
  const Scenario s = twr_scenario();
  const SensorModel model = SensorModel::from(s.sensing);
  std::mt19937_64 rng(seed);
  const RandomWalkTruth truth(s.with_user(s.start), q, seconds, rng);
  std::ostringstream text;
  LogWriterOptions wo;
  wo.asynchronous = true;
  MeasurementLogWriter writer(text, wo);
  TwrOptions twr;
  twr.pair_rate_hz = kPairRate;
  twr.duration_s = seconds;
  AsyncRun run;
  PosteriorCrlb bound(model);
  std::vector<std::pair<double, double>> bounds;  // (t, tr J⁻¹) after each exchange
  std::vector<Reading> one(1);
  simulate_twr(model, {}, [&](double t) { return truth.at(t); }, s.uav_count() + 1, twr, rng,
               [&](double t, const Reading& r) {
                 one[0] = r;
                 writer.write(0, t, one);
                 if (r.kind != ReadingKind::range_m) return;
                 ++run.readings;
                 const double dt = bounds.empty() ? 0.0 : t - bounds.back().first;
                 bounds.emplace_back(t, bound.update(truth.at(t), {Link{r.j, r.i}}, q * std::sqrt(dt)));
               });
  std::istringstream in(text.str());
  MeasurementLogReader log(in, "twr.csv", ReadingsModel::from(s));
  ReplayOptions options;
  options.rate_hz = 10.0;
  options.process_noise_m_per_sqrt_s = q;
  track(s, log, nullptr, [&](const EpochEstimate& e) {
    ++run.ticks;
    if (e.t_s < 2.0) return;
    const Points& p = truth.at(e.t_s);
    // The bound after the last exchange at or before the tick (a tick lies within half an
    // exchange period of it: the random walk's growth since is far below the bound).
    const auto after = std::upper_bound(bounds.begin(), bounds.end(), std::pair{e.t_s, kInfinity});
    run.bound += std::prev(after)->second;
    for (int n = 2; n <= s.uav_count(); ++n) {
      const Eigen::Vector2d d = e.estimate.col(n) - p.col(n);
      const Eigen::Matrix2d c = e.covariance[static_cast<std::size_t>(n - 1)];
      run.squared_error += d.squaredNorm();
      run.nees += d.dot(c.ldlt().solve(d));
      ++run.counted;
    }
  }, options);
  return run;
}

TEST(AsynchronousTrack, EachExchangeIsAReadingAndTheEstimatesComeAtTheRate) {
  const AsyncRun r = track_twr(1, 3.0, 0.3);
  EXPECT_EQ(r.readings, kPairs * 25 * 3);
  EXPECT_EQ(r.ticks, 30);
}

/// How the straight flight's tracker learns the motion.
enum class Motion { none, commands, velocities };

/// The last tick's RMS error over the UAVs 2..N of a swarm whose UAVs n ≥ 2 fly straight at
/// 0.3 m/s (the user and UAV 1 hover), tracked with q = 0.02 m/√s from its TWR log, with the
/// command log of its steps (10 Hz), with each UAV's velocity (velocity_*_mps rows, 10 Hz,
/// σ = 0.02 m/s) in the log, or with neither.
double straight_flight_error(Motion motion) {
  const Scenario s = twr_scenario();
  const SensorModel model = SensorModel::from(s.sensing);
  const Points world = s.with_user(s.start);
  const Points launch = relative_frame(world)->to_relative(world);
  Points velocity = Points::Zero(2, s.uav_count());
  for (int n = 2; n <= s.uav_count(); ++n)
    velocity.col(n - 1) = 0.3 * Eigen::Vector2d(std::cos(n), std::sin(n));
  const auto truth = [&](double t) {
    Points p = launch;
    p.rightCols(s.uav_count()) += velocity * t;
    return p;
  };
  std::ostringstream text, sent;
  LogWriterOptions wo;
  wo.asynchronous = true;
  MeasurementLogWriter writer(text, wo);
  CommandLogWriter commands(sent);
  for (int k = 0; k < 30; ++k) commands.write(k, 0.1 * k, Points(velocity * 0.1));
  const Points world_velocity = relative_frame(world)->rotation.transpose() * velocity;
  std::mt19937_64 rng(5);
  TwrOptions twr;
  twr.duration_s = 3.0;
  std::vector<Reading> one(1);
  int written = 0;  // velocity rows written up to 0.1 · written s
  simulate_twr(model, {}, truth, s.uav_count() + 1, twr, rng, [&](double t, const Reading& r) {
    for (; motion == Motion::velocities && 0.1 * written <= t; ++written)
      for (int n = 1; n <= s.uav_count(); ++n)
        for (int c = 0; c < 2; ++c) {
          one[0] = {n, n, c == 0 ? ReadingKind::velocity_x_mps : ReadingKind::velocity_y_mps,
                    world_velocity(c, n - 1), std::nullopt, 0.02};
          writer.write(0, 0.1 * written, one);
        }
    one[0] = r;
    writer.write(0, t, one);
  });
  std::istringstream in(text.str()), cin(sent.str());
  MeasurementLogReader log(in, "twr.csv", ReadingsModel::from(s));
  CommandLogReader command_log(cin, "commands.csv", s.dimension, s.uav_count());
  ReplayOptions options;
  options.rate_hz = 10.0;
  options.process_noise_m_per_sqrt_s = 0.02;
  double error = 0.0;
  track(s, log, motion == Motion::commands ? &command_log : nullptr, [&](const EpochEstimate& e) {
    const Points p = truth(e.t_s);
    double sum = 0.0;
    for (int n = 2; n <= s.uav_count(); ++n) sum += (e.estimate.col(n) - p.col(n)).squaredNorm();
    error = std::sqrt(sum / (s.uav_count() - 1));
  }, options);
  return error;
}

// With the commands the last tick's error was 0.020 m; without them 0.187 m (a random walk of
// 0.02 m/√s does not follow 0.3 m/s).
TEST(AsynchronousTrack, TheCommandsMoveTheUavsBetweenReadings) {
  const double with = straight_flight_error(Motion::commands), without = straight_flight_error(Motion::none);
  EXPECT_LT(with, 0.05);
  EXPECT_GT(without, 2.0 * with) << with << " m with the commands";
}

// The UAVs' own velocities, without commands, move the estimates as the commands do.
TEST(AsynchronousTrack, VelocityReadingsMoveTheUavsWithoutCommands) {
  const double velocities = straight_flight_error(Motion::velocities);
  const double commands = straight_flight_error(Motion::commands), none = straight_flight_error(Motion::none);
  RecordProperty("error_m", std::to_string(velocities));
  EXPECT_LT(velocities, 0.05);
  EXPECT_LT(velocities, 1.5 * commands) << commands << " m with the commands";
  EXPECT_GT(none, 2.0 * velocities);
}

TEST(AsynchronousTrackMonteCarlo, TheTrackerIsConsistentAndNearThePosteriorBound) {
  AsyncRun all;
  for (unsigned seed = 1; seed <= 8; ++seed) {
    const AsyncRun r = track_twr(seed, 10.0, 0.3);
    all.squared_error += r.squared_error;
    all.bound += r.bound;
    all.nees += r.nees;
    all.counted += r.counted;
  }
  const double uavs = all.counted > 0 ? static_cast<double>(all.counted) : 1.0;
  const double rmse = std::sqrt(all.squared_error / uavs);
  const double pcrlb = std::sqrt(all.bound / (uavs / 9.0) / 9.0);
  const double nees = all.nees / uavs;
  // 8 trials × 80 ticks × 9 UAVs; over seeds 1–48 in sets of 8 the ratio lay in 1.01–1.03
  // and the NEES in 2.04–2.13. A tracker whose q is half the truth's fails both (ratio 1.13,
  // NEES 5.4), one whose q is twice it fails both (1.11, 1.07).
  EXPECT_GT(rmse / pcrlb, 0.95) << rmse << " m against " << pcrlb << " m";
  EXPECT_LT(rmse / pcrlb, 1.10) << rmse << " m against " << pcrlb << " m";
  EXPECT_GT(nees, 1.8);  // D = 2
  EXPECT_LT(nees, 2.4);
}

}  // namespace
}  // namespace skein
