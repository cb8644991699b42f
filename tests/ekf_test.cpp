// The ml and ekf estimators of the closed loop (estimator.h).
#include <gtest/gtest.h>

#include <cmath>

#include "skein/estimator.h"
#include "skein/frame.h"
#include "skein/simulator.h"

namespace skein {
namespace {

Scenario paper(const std::string& name) {
  return load_scenario(std::string(SKEIN_SOURCE_DIR) + "/scenarios/" + name + ".yaml");
}

std::string fmt_ratio(double lo, double hi) { return std::to_string(lo) + ".." + std::to_string(hi); }

/// Mean of v over [from, to).
double mean(const std::vector<double>& v, std::size_t from, std::size_t to) {
  double acc = 0.0;
  for (std::size_t k = from; k < to; ++k) acc += v[k];
  return acc / static_cast<double>(to - from);
}

// The tracker's Monte Carlo RMSE stays above its posterior CRLB (within 3 Monte Carlo
// standard errors, measured from the spread over trials) and within 1.5× of it in LOS, once
// the initial transient (the snapshot ML start, flip ambiguities of the 2 m launch grid) is
// over: every 10th step from k = 300 on, the swarm spreading out to the 45 m circle.
TEST(Ekf, RmseBetweenThePosteriorCrlbAndOneAndAHalfTimesIt) {
  for (SensingModel m : {SensingModel::ranging, SensingModel::bearing}) {
    Scenario s = paper("paper-formation-los");  // guarded, σ_a = 0.05 m by default
    s.sensing.model = m;
    s.simulation.estimator = EstimatorKind::ekf;
    s.simulation.trials = 60;
    s.simulation.steps = 700;
    const SimulationResult r = simulate(s);
    ASSERT_EQ(r.bound_rmse_m.size(), r.estimation_rmse_m.size());
    double worst_low = 1e9, worst_high = 0.0;
    for (std::size_t k = 300; k < r.bound_rmse_m.size(); k += 10) {
      const double est = r.estimation_rmse_m[k], se = r.estimation_rmse_se_m[k], bound = r.bound_rmse_m[k];
      EXPECT_GT(est + 3.0 * se, bound) << to_string(m) << " k = " << k;
      EXPECT_LT(est, 1.5 * bound) << to_string(m) << " k = " << k;
      worst_low = std::min(worst_low, est / bound);
      worst_high = std::max(worst_high, est / bound);
    }
    RecordProperty(std::string("ratio_range_") + to_string(m), fmt_ratio(worst_low, worst_high));
    EXPECT_EQ(r.separation_violations, 0);
  }
}

TEST(Ekf, AUavWithoutLinksIsCarriedByThePredictionAndItsCovarianceGrows) {
  Points nodes(2, 5);
  nodes << 0, 20, 10, -10, 5, 0, 0, 15, 12, -14;
  const RelativeFrame frame = *relative_frame(nodes);
  Sensing sensing;
  const SensorModel model = SensorModel::from(sensing);
  EkfOptions opt;
  opt.actuation_noise_m = 0.5;  // Q large enough to see the growth within a few steps
  EkfEstimator ekf(model, {}, opt);
  ekf.reset(nodes);
  std::mt19937_64 rng(3);
  Measurements z = measure(nodes, all_links(nodes, {}), model, rng);
  EstimateInfo info;
  ekf.estimate({nodes, frame, &z}, rng, &info);
  const Gauge g = Gauge::anchor_free(2, 5);
  // Next step: UAV 4 (node 4) is out of reach — no link mentions it.
  Points commands = Points::Zero(2, 4);
  commands.col(3) << 0.1, 0.0;
  const Points before = ekf.estimate({nodes, frame, &z}, rng, nullptr);  // a plain step
  const double var_before = ekf.covariance()(g.offset[4], g.offset[4]);
  Measurements cut;
  for (std::size_t l = 0; l < z.links.size(); ++l)
    if (z.links[l].i != 4 && z.links[l].j != 4) cut.links.push_back(z.links[l]);
  cut = measure(nodes, cut.links, model, rng);
  const Points after = ekf.estimate({nodes, frame, &cut, &commands}, rng, &info);
  EXPECT_TRUE(info.unobservable);
  EXPECT_TRUE(after.allFinite());
  // Kept out of reach for 30 more steps (holding): its variance grows by Q each step once
  // the correlations with the measured UAVs are used up; the others' does not.
  const double var_cut = ekf.covariance()(g.offset[4], g.offset[4]);
  for (int k = 0; k < 30; ++k) {
    cut = measure(nodes, cut.links, model, rng);
    ekf.estimate({nodes, frame, &cut}, rng, &info);
    EXPECT_TRUE(info.unobservable);
  }
  EXPECT_GT(ekf.covariance()(g.offset[4], g.offset[4]), var_cut + 10 * 0.5 * 0.5);
  EXPECT_LT(ekf.covariance()(g.offset[2], g.offset[2]), var_cut);
  // Carried by the prediction (moved by its command; the others' update reaches it only
  // through their correlation), and its variance grows by Q instead of shrinking.
  EXPECT_LT((after.col(4) - (before.col(4) + commands.col(3))).norm(), 3.0 * std::sqrt(var_before));
}

// Bearings at the paper's noise: the snapshot ML in the loop has the error of the CRLB draw
// (the paper model). (Ranging at the paper's σ0 = 0.39 is another story: the snapshot ML is
// 1.7–2× the bound there and biased short — see the localizer's efficiency test and the notes.)
TEST(MlEstimator, InTheLoopTheEstimationErrorIsNearTheSnapshotBound) {
  Scenario s = paper("paper-formation-los");
  s.sensing.model = SensingModel::bearing;
  s.simulation.estimator = EstimatorKind::ml;
  s.simulation.trials = 10;
  s.simulation.steps = 100;
  const SimulationResult r = simulate(s);
  for (double e : r.estimation_rmse_m) EXPECT_TRUE(std::isfinite(e));
  EXPECT_EQ(r.separation_violations, 0);
  // Same trials with the paper model: its estimation error is the CRLB draw itself.
  Scenario c = s;
  c.simulation.estimator = EstimatorKind::crlb;
  const SimulationResult rc = simulate(c);
  const double ml = mean(r.estimation_rmse_m, 0, 100), crlb = mean(rc.estimation_rmse_m, 0, 100);
  EXPECT_LT(ml, 1.5 * crlb);
  EXPECT_GT(ml, 0.7 * crlb);
}

}  // namespace
}  // namespace skein
