// The shipped UWB scenario (scenarios/uwb-indoor.yaml: time of flight at σ = 0.1 m, 0.3 m
// through a pillar, a positive excess in one reading of ten, calibrated offsets), as shipped
// with 100 trials: each tracker's RMSE within 1.3× the posterior CRLB of the same law at every
// tenth step from k = 20, and the covariance it claims its error's — the NEES per coordinate
// at the last step within the 95 % band of its χ² over the trials.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "bound_ratio.h"
#include "skein/sim/reference.h"
#include "skein/sim/simulator.h"
#include "test_util.h"

namespace skein {
namespace {

TEST(ShippedUwbMonteCarlo, TrackersAreAtTheirBoundAndClaimTheirError) {
  for (EstimatorKind kind : {EstimatorKind::ekf, EstimatorKind::smoother}) {
    SCOPED_TRACE(to_string(kind));
    Scenario s = test::load_shipped("uwb-indoor");
    resolve_reference(s, "uwb-indoor");
    ASSERT_EQ(s.sensing.ranging.noise, RangingNoise::excess);
    s.simulation.estimator = kind;
    s.simulation.trials = 100;
    const SimulationResult r = simulate(s);
    const test::BoundRatio ratio = test::expect_near_the_bound(r, 20, 1.3);
    const double nees = r.nees.back(), half = 1.96 * std::sqrt(2.0 / r.nees_dof.back());
    EXPECT_NEAR(nees, 1.0, half) << "NEES per coordinate at the last step";
    RecordProperty("worst_ratio_" + std::string(to_string(kind)), std::to_string(ratio.high));
    RecordProperty("nees_" + std::string(to_string(kind)), std::to_string(nees));
  }
}

}  // namespace
}  // namespace skein
