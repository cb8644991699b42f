#pragma once
// The trackers' launch check (ekf_test.cpp, window_chordal_test.cpp): the paper's ranging LOS
// formation with σ_a = 0 — where a plain filter keeps the launch's error for the whole run —
// 30 trials × 300 steps, each tracker on its sparse path forced on the 9 UAVs.
#include <gtest/gtest.h>

#include <algorithm>
#include <functional>
#include <memory>
#include <string>

#include "skein/io/scenario.h"
#include "skein/sim/simulator.h"
#include "test_util.h"

namespace skein::test {

/// Flies the check with `kind`'s estimator made by `make` (the scenario's σ_a passed on),
/// expects the estimation RMSE under 1.5× the posterior CRLB at every step, and records the
/// worst ratio.
inline SimulationResult fly_paper_launch(EstimatorKind kind,
                                         const std::function<std::unique_ptr<Estimator>(const Scenario&)>& make) {
  Scenario s = test::load_shipped("paper-formation-los");
  s.simulation.estimator = kind;
  s.simulation.trials = 30;
  s.simulation.steps = 300;
  s.control.actuation_noise_m = 0.0;
  SimulationOptions so;
  so.estimator = make;
  const SimulationResult r = simulate(s, so);
  EXPECT_EQ(r.bound_rmse_m.size(), r.estimation_rmse_m.size());
  double worst = 0.0;
  for (std::size_t k = 0; k < std::min(r.bound_rmse_m.size(), r.estimation_rmse_m.size()); ++k) {
    EXPECT_LT(r.estimation_rmse_m[k], 1.5 * r.bound_rmse_m[k]) << "k = " << k;
    worst = std::max(worst, r.estimation_rmse_m[k] / r.bound_rmse_m[k]);
  }
  ::testing::Test::RecordProperty("worst_ratio", std::to_string(worst));
  return r;
}

}  // namespace skein::test
