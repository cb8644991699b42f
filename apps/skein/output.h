#pragma once
// Helpers of the skein CLI: all-or-nothing output directories, exit codes, JSON of results.
#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>

#include "skein/bounds/crlb.h"
#include "skein/io/scenario.h"
#include "skein/sim/reference.h"
#include "skein/sim/simulator.h"

namespace skein::cli {

/// Exit codes of every command.
enum Exit : int { kSuccess = 0, kInternal = 1, kBadInput = 2 };

/// Runs `produce(staging_dir)` and, only when it returns normally, publishes what it wrote
/// into `out`: files already in `out` that this run does not produce are kept, the ones it
/// produces are replaced, and the swap is two renames of whole directories. When produce
/// throws, nothing in `out` changes and the staging directory is removed.
void write_all_or_nothing(const std::filesystem::path& out,
                          const std::function<void(const std::filesystem::path&)>& produce);

/// Writes text to a file (via a temporary and a rename), throwing std::runtime_error on failure.
void write_text(const std::filesystem::path& file, const std::string& text);

/// Resolves the scenario's `uavs.reference: auto` (sim/reference.h; call it after the command
/// line's overrides of the sensing, which the choice reads) and prints to stderr, as
/// "FILE: warning: …", the warning of a UAV 1 whose heading bound at the launch is
/// kReferenceWarningRatio times auto's or worse.
ReferenceChoice check_reference(Scenario& scenario, const std::string& file);

/// JSON of a bound as documented for `skein crlb --json`; `heading_rad` the frame heading's bound
/// (heading_bound_rad), null in the JSON when infinite.
nlohmann::json crlb_json(const CrlbResult& result, const SensorModel& model, double heading_rad);

/// The model's caveats for `estimator` on stderr, each "FILE: warning: …": the snapshot ML's
/// noise limit (ml), the exact likelihood's range shortening (ml, smoother).
void warn_of_the_model(const Scenario& s, const std::string& file, EstimatorKind estimator);

/// Node ids for a person to read at any swarm size: their count and runs of consecutive ids,
/// the first `runs` of them ("12: 3–9, 15, 200–203"; "9012: 2–9, 11, … and 840 more runs").
std::string id_summary(std::vector<int> ids, std::size_t runs = 8);

/// Runs the plotting script `skein_plot.py FIGURE ARGS…` with Debian's python3 (override with
/// SKEIN_PYTHON); throws std::runtime_error when it fails. The script is the installed
/// `<prefix>/share/skein/skein_plot.py` beside the executable's `<prefix>/bin`, else the source
/// tree's `scripts/skein_plot.py`.
void run_plot(const std::string& figure, const std::vector<std::string>& args);

/// The Python interpreter skein runs (plots, the sweep's cluster runner): SKEIN_PYTHON, else
/// Debian's /usr/bin/python3, else python3 on PATH.
std::string python_interpreter();

/// The directory that holds skein's Python package (`skein/`): SKEIN_PYTHONPATH, else the
/// installed site directory when the executable runs from an installed tree, else the build tree's.
std::filesystem::path python_package_path();

/// The directory of the shipped scenarios: SKEIN_SCENARIOS, else the installed
/// `<prefix>/share/skein/scenarios` beside the executable's `<prefix>/bin`, else the source tree's.
std::filesystem::path scenario_dir();

}  // namespace skein::cli

namespace skein::cli {

/// `k,uav,x,y,x_est,y_est,x_target,y_target` rows of a recorded trajectory (world frame; 3-D
/// with z, z_est, z_target): true and estimated positions, the target where step k's frame puts it.
std::string trajectory_csv(const Trajectory& t);
/// `k,rmse_m` rows.
std::string rmse_csv(const std::vector<double>& rmse);
/// Obstacles as the plotting script takes them: "x0,y0,x1,y1;…" (or "-" for none).
std::string obstacles_arg(const std::vector<Box>& obstacles);
/// Points as "x,y;x,y;…" (first two coordinates).
std::string points_arg(const Points& p);
/// A progress callback drawing a bar on stderr when it is a terminal (else none).
std::function<void(int, int)> progress_bar(const std::string& label);

}  // namespace skein::cli
