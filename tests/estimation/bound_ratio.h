#pragma once
// The trackers' Monte Carlo check against the posterior CRLB (ekf_test.cpp, smoother_test.cpp):
// the estimation RMSE of a simulate() run against the bound beside it, step by step.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstddef>

#include <string>

#include "skein/io/scenario.h"
#include "skein/sim/simulator.h"
#include "test_util.h"

namespace skein::test {

/// The lowest and highest RMSE / bound over the steps checked.
struct BoundRatio {
  double low = 1e9, high = 0.0;
};

/// Every `stride`-th step from `from` on: the RMSE above the bound within 3 Monte Carlo
/// standard errors (from the spread over trials) and below `limit` times it; each failure
/// names its step.
inline BoundRatio expect_near_the_bound(const SimulationResult& r, std::size_t from, double limit,
                                        std::size_t stride = 10) {
  EXPECT_EQ(r.bound_rmse_m.size(), r.estimation_rmse_m.size());
  BoundRatio out;
  for (std::size_t k = from; k < r.bound_rmse_m.size(); k += stride) {
    const double est = r.estimation_rmse_m[k], se = r.estimation_rmse_se_m[k], bound = r.bound_rmse_m[k];
    EXPECT_GT(est + 3.0 * se, bound) << "k = " << k;
    EXPECT_LT(est, limit * bound) << "k = " << k;
    out.low = std::min(out.low, est / bound);
    out.high = std::max(out.high, est / bound);
  }
  return out;
}

/// The mean over the steps from `from` on of the NEES per coordinate (SimulationResult::nees).
inline double mean_nees(const SimulationResult& r, std::size_t from) {
  EXPECT_EQ(r.nees.size(), r.estimation_rmse_m.size());
  double sum = 0.0;
  std::size_t count = 0;
  for (std::size_t k = from; k < r.nees.size(); ++k, ++count) sum += r.nees[k];
  return count ? sum / static_cast<double>(count) : 0.0;
}

/// The paper's LOS task (ranges only, σ_a = 0.05 m) with time-of-flight ranging (`law:
/// additive`, σ(d) = 0.25 m + 0.5 % of d, each radio's known range offset ±0.15 m), 200
/// trials of `kind`: a tracker at its bound, where the ratio's Monte Carlo spread decides.
/// `noise`: gaussian, student_t with ν = 4 (heavy tails), or excess (10 % of the readings
/// 0.5 m long on average, σ = 0.25 m flat).
inline Scenario paper_time_of_flight(EstimatorKind kind, int steps, RangingNoise noise = RangingNoise::gaussian) {
  Scenario s = test::load_shipped("paper-formation-los");
  s.sensing.ranging.law = RangingLaw::additive;
  s.sensing.ranging.sigma_m = 0.25;
  s.sensing.ranging.sigma_per_m = noise == RangingNoise::excess ? 0.0 : 0.005;  // the excess law's σ is flat
  s.sensing.ranging.noise = noise;
  s.sensing.ranging.dof = 4.0;
  s.sensing.ranging.excess_probability = 0.1;
  s.sensing.ranging.excess_mean_m = 0.5;
  s.sensing.ranging.offsets_m.resize(static_cast<std::size_t>(s.uav_count()) + 1);
  for (std::size_t n = 0; n < s.sensing.ranging.offsets_m.size(); ++n)
    s.sensing.ranging.offsets_m[n] = n % 2 ? 0.15 : -0.15;
  s.simulation.estimator = kind;
  s.simulation.trials = 200;
  s.simulation.steps = steps;
  return s;
}

}  // namespace skein::test
