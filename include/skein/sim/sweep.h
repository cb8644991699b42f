#pragma once
// Running a sweep (io/sweep.h): every configuration × its trials through the closed loop
// (sim/simulator.h), into one result per configuration and two tidy tables.
//
// The unit of work is one trial of one configuration, run_trial(scenario, m): it depends only
// on the configuration's scenario (its simulation.seed among the keys) and m, so configurations
// share their random streams unless the seed is swept (common random numbers: differences
// between configurations are not masked by independent noise). Each configuration's records are
// reduced in trial order (TrialReducer), so a result is bit-identical however the trials were
// distributed: threads here, or processes of a Dask cluster (python/skein/sweeps.py), whose
// records cross processes as encode_trial_record bytes.
#include <atomic>
#include <cstdint>
#include <functional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "skein/io/sweep.h"
#include "skein/sim/simulator.h"

namespace skein {

/// Thrown by run_sweep when SweepOptions::cancel is set: nothing of the sweep is returned.
class SweepCancelled : public std::runtime_error {
 public:
  SweepCancelled() : std::runtime_error("sweep cancelled") {}
};

struct SweepOptions {
  int threads = 0;             ///< worker threads; 0 = all cores
  double convergence_m = 5.0;  ///< SimulationOptions::convergence_m of every configuration
  /// Called after each merged trial with (merged, total) over the whole sweep; serialized.
  std::function<void(long, long)> progress;
  /// Polled between trials: when it reads true the sweep stops (SweepCancelled). Null: never.
  const std::atomic<bool>* cancel = nullptr;
};

struct SweepResult {
  std::vector<SimulationResult> results;  ///< per configuration, in the plan's order
  double seconds = 0.0;                   ///< wall time
  int workers = 1;                        ///< threads (or cluster workers) used
};

/// Merges (configuration, trial) records arriving in any order into per-configuration results.
class SweepReducer {
 public:
  explicit SweepReducer(const std::vector<Scenario>& scenarios);
  /// The record goes to its configuration's TrialReducer (kept until the trials before it have
  /// arrived). std::invalid_argument for an unknown configuration, a trial out of range or one
  /// already received.
  void add(int configuration, TrialRecord record);
  long merged() const { return merged_; }
  long total() const { return total_; }
  /// The results; std::logic_error unless every trial was merged. Call once.
  std::vector<SimulationResult> finish();

 private:
  std::vector<TrialReducer> reducers_;
  long merged_ = 0, total_ = 0;
};

/// The scenarios of the plan's configurations, in order, `uavs.reference: auto` resolved.
std::vector<Scenario> sweep_scenarios(const SweepPlan& plan);

/// Every (configuration, trial) of the scenarios (sweep_scenarios, possibly edited) on this
/// machine's threads. A cancel set while a trial runs stops it at its next step.
SweepResult run_sweep(const std::vector<Scenario>& scenarios, const SweepOptions& options = {});

/// One row per configuration and step: configuration, the swept keys, k, rmse_m,
/// estimation_rmse_m, estimation_rmse_se_m, bound_rmse_m (empty without the bound).
std::string sweep_steps_csv(const SweepPlan& plan, const std::vector<SimulationResult>& results);
/// One row per configuration: configuration, the swept keys, scenario_name, trials, steps, final_rmse_m,
/// final_estimation_rmse_m, final_bound_rmse_m, min_separation_m, separation_violations,
/// min_clearance_m (empty without obstacles), clearance_violations, unobservable_steps,
/// not_converged_trials.
std::string sweep_summary_csv(const SweepPlan& plan, const std::vector<SimulationResult>& results);

/// A record as bytes (versioned, little-endian; the trajectory is not carried) and back;
/// decode throws std::invalid_argument for bytes that are not such a record.
std::string encode_trial_record(const TrialRecord& record);
TrialRecord decode_trial_record(std::string_view bytes);

}  // namespace skein
