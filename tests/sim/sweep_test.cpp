// Running a sweep (sim/sweep.h): each configuration's result is simulate()'s, bit for bit,
// whatever the threads and the order in which records arrive; records survive their byte
// encoding; a cancel stops the sweep.
#include "skein/sim/sweep.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <random>

namespace skein {
namespace {

namespace fs = std::filesystem;

/// Four short configurations of the paper's NLOS scenario, with the EKF and its bound in one.
SweepPlan small_plan() {
  return parse_sweep(
      "scenario: paper-formation-nlos.yaml\n"
      "trials: 3\n"
      "set: {simulation.steps: 40}\n"
      "grids:\n"
      "  - {sensing.model: [ranging, bearing], control.policy: [paper]}\n"
      "  - {simulation.estimator: [ekf], sensing.ranging.sigma_sh_db: [2, 3]}\n",
      "small.yaml", fs::path(SKEIN_SOURCE_DIR) / "scenarios");
}

void expect_same(const SimulationResult& a, const SimulationResult& b) {
  EXPECT_EQ(a.rmse_m, b.rmse_m);
  EXPECT_EQ(a.estimation_rmse_m, b.estimation_rmse_m);
  EXPECT_EQ(a.estimation_rmse_se_m, b.estimation_rmse_se_m);
  EXPECT_EQ(a.bound_rmse_m, b.bound_rmse_m);
  EXPECT_EQ(a.min_separation_m, b.min_separation_m);
  EXPECT_EQ(a.separation_violations, b.separation_violations);
  EXPECT_EQ(a.min_clearance_m, b.min_clearance_m);
  EXPECT_EQ(a.clearance_violations, b.clearance_violations);
  EXPECT_EQ(a.unobservable_steps, b.unobservable_steps);
  EXPECT_EQ(a.not_converged_uavs, b.not_converged_uavs);
  EXPECT_EQ(a.control.activated, b.control.activated);
  EXPECT_EQ(a.control.projected, b.control.projected);
}

TEST(Sweep, EachConfigurationIsSimulateBitForBit) {
  const SweepPlan plan = small_plan();
  const std::vector<Scenario> scenarios = sweep_scenarios(plan);
  ASSERT_EQ(scenarios.size(), 4u);
  SweepOptions one;
  one.threads = 1;
  SweepOptions two;
  two.threads = 2;
  const SweepResult a = run_sweep(scenarios, one);
  const SweepResult b = run_sweep(scenarios, two);
  EXPECT_EQ(sweep_steps_csv(plan, a.results), sweep_steps_csv(plan, b.results));
  EXPECT_EQ(sweep_summary_csv(plan, a.results), sweep_summary_csv(plan, b.results));
  for (std::size_t c = 0; c < scenarios.size(); ++c) {
    SimulationOptions o;
    o.record_trajectory = false;
    expect_same(a.results[c], simulate(scenarios[c], o));
  }
  EXPECT_FALSE(a.results[2].bound_rmse_m.empty());  // the EKF runs its posterior CRLB
  EXPECT_TRUE(a.results[0].bound_rmse_m.empty());
}

TEST(Sweep, RecordsInAnyOrderThroughTheirBytesGiveTheSameResult) {
  const SweepPlan plan = small_plan();
  const std::vector<Scenario> scenarios = sweep_scenarios(plan);
  std::vector<std::pair<int, std::string>> bytes;
  for (std::size_t c = 0; c < scenarios.size(); ++c)
    for (int m = 0; m < scenarios[c].simulation.trials; ++m)
      bytes.emplace_back(static_cast<int>(c), encode_trial_record(run_trial(scenarios[c], m)));
  std::mt19937 rng(7);
  std::shuffle(bytes.begin(), bytes.end(), rng);
  SweepReducer reducer(scenarios);
  for (const auto& [c, b] : bytes) reducer.add(c, decode_trial_record(b));
  EXPECT_EQ(reducer.merged(), reducer.total());
  const std::vector<SimulationResult> shuffled = reducer.finish();
  SweepOptions o;
  o.threads = 1;
  const SweepResult direct = run_sweep(scenarios, o);
  EXPECT_EQ(sweep_steps_csv(plan, shuffled), sweep_steps_csv(plan, direct.results));
  EXPECT_EQ(sweep_summary_csv(plan, shuffled), sweep_summary_csv(plan, direct.results));
}

TEST(Sweep, RecordEncodingRoundTripsAndRejectsOtherBytes) {
  const SweepPlan plan = small_plan();
  const Scenario s = configuration_scenario(plan.configurations[2]);
  const TrialRecord t = run_trial(s, 1);
  const std::string b = encode_trial_record(t);
  const TrialRecord u = decode_trial_record(b);
  EXPECT_EQ(u.trial, 1);
  EXPECT_EQ(u.err2, t.err2);
  EXPECT_EQ(u.est2, t.est2);
  EXPECT_EQ(u.bound, t.bound);
  EXPECT_EQ(u.not_converged, t.not_converged);
  EXPECT_EQ(u.min_clearance_m, t.min_clearance_m);
  EXPECT_EQ(u.control.activated, t.control.activated);
  EXPECT_EQ(encode_trial_record(u), b);
  EXPECT_THROW(decode_trial_record(b.substr(0, b.size() - 1)), std::invalid_argument);
  EXPECT_THROW(decode_trial_record(b + "x"), std::invalid_argument);
  EXPECT_THROW(decode_trial_record("SKTQ" + b.substr(4)), std::invalid_argument);
  EXPECT_THROW(decode_trial_record(""), std::invalid_argument);
}

TEST(Sweep, ReducerRefusesDuplicatesAndUnfinishedSweeps) {
  const std::vector<Scenario> scenarios = sweep_scenarios(small_plan());
  SweepReducer reducer(scenarios);
  reducer.add(1, run_trial(scenarios[1], 1));
  EXPECT_EQ(reducer.merged(), 0);  // waits for trial 0
  EXPECT_THROW(reducer.add(1, run_trial(scenarios[1], 1)), std::invalid_argument);
  EXPECT_THROW(reducer.add(9, run_trial(scenarios[1], 0)), std::invalid_argument);
  EXPECT_THROW(reducer.add(1, run_trial(scenarios[1], 5)), std::invalid_argument);
  reducer.add(1, run_trial(scenarios[1], 0));
  EXPECT_EQ(reducer.merged(), 2);
  EXPECT_THROW(reducer.finish(), std::logic_error);
}

TEST(Sweep, CancelStopsTheSweep) {
  std::vector<Scenario> scenarios = sweep_scenarios(small_plan());
  std::atomic<bool> cancel{false};
  SweepOptions o;
  o.threads = 2;
  o.cancel = &cancel;
  long seen = 0;
  o.progress = [&](long done, long) {
    seen = done;
    if (done >= 2) cancel = true;  // merged counts can jump: records wait for their predecessors
  };
  EXPECT_THROW(run_sweep(scenarios, o), SweepCancelled);
  EXPECT_LT(seen, 12);
}

}  // namespace
}  // namespace skein
