#pragma once
// Sweep files: YAML, version 1 (docs/sweeps.md). A sweep is a set of configurations of the
// closed loop, each a scenario (io/scenario.h) with some keys set, flown for its trials.
//
//   version: 1                  # optional; must be 1
//   name: fig8                  # optional; default the file's name without extension
//   scenario: ../paper-formation-los.yaml   # the base scenario, relative to this file
//   trials: 100                 # optional: simulation.trials of every configuration
//   set: {control.policy: paper}            # optional: keys set in every configuration
//   grid:                       # key path → non-empty list of values; the configurations are
//     sensing.ranging.sigma_sh_db: [0.5, 1.5]   # the Cartesian product, the last key fastest
//     scenario: [a.yaml, b.yaml]            # `scenario` may itself be swept (paths)
//   grids: [{…}, {…}]           # instead of grid: several grids, their configurations in turn
//
// A key path names a scenario key with dots (`uavs.start.count`, `simulation.estimator`); a
// value is any YAML value and replaces the base's. Order of application: the base file, then
// `trials`, then `set`, then the grid's values. Each configuration is a whole scenario document
// (its YAML text), checked by the scenario reader when the plan is read: a bad value is an
// InputError naming the sweep file, the configuration and the scenario key.
#include <filesystem>
#include <string>
#include <vector>

#include "skein/io/scenario.h"

namespace skein {

/// One configuration of a sweep.
struct SweepConfiguration {
  int index = 0;                    ///< 0, 1, … in the order of the file
  std::vector<std::string> values;  ///< per SweepPlan::keys, the value as written ("" if not swept here)
  std::string scenario_yaml;        ///< the configuration's scenario document
  std::string source;               ///< names it in errors: "FILE: configuration I (key=value, …)"
  std::string scenario_name;        ///< its scenario's `name`
};

struct SweepPlan {
  std::string name;
  std::string file;                 ///< the sweep file, as given
  std::vector<std::string> keys;    ///< the swept key paths, in order of first appearance
  std::vector<SweepConfiguration> configurations;
};

/// At most this many configurations in one sweep.
inline constexpr int kMaxSweepConfigurations = 100000;

/// Reads a sweep file and checks every configuration's scenario. Throws InputError.
SweepPlan load_sweep(const std::filesystem::path& file);
/// Same, from text; `source` names it in errors, `base_dir` resolves scenario paths.
SweepPlan parse_sweep(const std::string& yaml_text, const std::string& source, const std::filesystem::path& base_dir);
/// The scenario of a configuration (validated). Throws InputError naming its source.
Scenario configuration_scenario(const SweepConfiguration& configuration);

}  // namespace skein
