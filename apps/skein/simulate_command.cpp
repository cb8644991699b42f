// `skein simulate SCENARIO`: the closed loop, N_MC Monte Carlo trials, into one directory.
#include <fmt/format.h>

#include <fstream>
#include <iostream>
#include <memory>
#include <optional>

#include "commands.h"
#include "flight.h"
#include "output.h"
#include "skein/core/frame.h"
#include "skein/estimation/ml.h"
#include "skein/estimation/smoother.h"
#include "skein/sim/replay.h"
#include "skein/sim/simulator.h"

namespace fs = std::filesystem;

namespace skein::cli {
namespace {

struct SimulateArgs {
  std::string scenario;
  std::optional<int> trials, steps, threads;
  std::optional<std::uint64_t> seed;
  std::string policy, model, estimator, out, log;
  double convergence = 5.0;
  bool no_plots = false;
  bool animate = false;
  int animate_every = 0;  ///< 0: ⌈K / kFilmFrames⌉ (flight.h)
};

/// One trial's two log files, open while the trial runs.
struct TrialLogs {
  std::ofstream measurements, commands;
  LoopLogWriter writer;
  explicit TrialLogs(const fs::path& dir)
      : measurements(open(dir, "measurements.csv")), commands(open(dir, "commands.csv")),
        writer(measurements, commands) {}
  static std::ofstream open(const fs::path& dir, const char* name) {
    fs::create_directories(dir);
    std::ofstream f(dir / name, std::ios::binary);
    if (!f) throw std::runtime_error(fmt::format("cannot write {}", (dir / name).string()));
    return f;
  }
  /// Closes both files; a failure to write them is an error of the run.
  void finish(const fs::path& dir) {
    measurements.close();
    commands.close();
    if (!measurements || !commands) throw std::runtime_error(fmt::format("cannot write the logs in {}", dir.string()));
  }
};

void add_simulate_options(CLI::App& cmd, SimulateArgs& a) {
  cmd.add_option("scenario", a.scenario, "scenario YAML file")->required();
  cmd.add_option("--trials", a.trials, "override simulation.trials (N_MC)")->check(CLI::PositiveNumber);
  cmd.add_option("--steps", a.steps, "override simulation.steps (K)")->check(CLI::PositiveNumber);
  cmd.add_option("--seed", a.seed, "override simulation.seed");
  cmd.add_option("--threads", a.threads, "worker threads (default: all cores)")->check(CLI::PositiveNumber);
  cmd.add_option("--policy", a.policy, "override control.policy")->check(CLI::IsMember({"paper", "guarded"}));
  cmd.add_option("--model", a.model, "override sensing.model")->check(CLI::IsMember({"ranging", "bearing", "hybrid"}));
  cmd.add_option("--estimator", a.estimator, "override simulation.estimator (paper: the paper's model, alias crlb; ml; ekf; smoother)")
      ->check(CLI::IsMember({"paper", "crlb", "ml", "ekf", "smoother"}));
  cmd.add_option("--convergence", a.convergence,
                 "a UAV has converged when it ends within this distance of its target [m]")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd.add_option("--out", a.out, "output directory (default: out/simulate-<scenario name>)");
  cmd.add_flag("--no-plots", a.no_plots, "no trajectories.png (no matplotlib needed)");
  cmd.add_flag("--animate", a.animate,
               fmt::format("the flight of trial 0 as a film: flight.csv and flight.gif ({} fps; flight.mp4 too when "
                           "ffmpeg is on PATH; needs python3-matplotlib and python3-pil)", kFilmFps));
  cmd.add_option("--animate-every", a.animate_every,
                 fmt::format("a film frame every N steps, and the last one (default: every ceil(K/{})-th, at most {} "
                             "frames)", kFilmFrames, kFilmFrames + 2))
      ->check(CLI::PositiveNumber);
  cmd.add_option("--log", a.log,
                 "each trial's measurement and command logs into DIR/trial-NNNN/{measurements,commands}.csv "
                 "(docs/logs.md; needs an estimator of the measurements: ml, ekf or smoother), all or nothing");
}

/// The scenario with the command line's overrides.
Scenario simulated_scenario(const SimulateArgs& a) {
  Scenario s = load_scenario(a.scenario);
  if (a.trials) s.simulation.trials = *a.trials;
  if (a.steps) s.simulation.steps = *a.steps;
  if (a.seed) s.simulation.seed = *a.seed;
  if (!a.policy.empty()) s.control.policy = parse_control_policy(a.policy, "--policy", "--policy");
  if (!a.model.empty()) s.sensing.model = parse_sensing_model(a.model, "--model", "--model");
  if (!a.estimator.empty()) s.simulation.estimator = parse_estimator(a.estimator, "--estimator", "--estimator");
  if (!a.log.empty() && s.simulation.estimator == EstimatorKind::paper)
    throw InputError("--log", "",
                     "the paper's estimation model draws no measurements to log; expected an estimator of the "
                     "measurements (simulation.estimator or --estimator: ml, ekf or smoother)");
  check_reference(s, a.scenario);
  warn_of_the_model(s, a.scenario, s.simulation.estimator);
  return s;
}

/// The trials, each one's logs into `log_dir`/trial-NNNN (none when empty).
SimulationResult simulate_logged(const Scenario& s, const SimulateArgs& a, const fs::path& log_dir) {
  SimulationOptions opt;
  opt.threads = a.threads.value_or(0);
  opt.convergence_m = a.convergence;
  opt.record_covariance = a.animate;
  opt.progress = progress_bar(s.name);
  std::vector<std::unique_ptr<TrialLogs>> logs(static_cast<std::size_t>(s.simulation.trials));
  if (!log_dir.empty())
    opt.on_step = [&](int trial, const ClosedLoop& loop) {
      auto& t = logs[static_cast<std::size_t>(trial)];  // each trial runs on one thread
      const fs::path dir = log_dir / fmt::format("trial-{:04}", trial);
      if (!t) t = std::make_unique<TrialLogs>(dir);
      t->writer.write(loop);
      if (loop.done()) {
        t->finish(dir);
        t.reset();
      }
    };
  return simulate(s, opt);
}

void write_simulation(const fs::path& dir, const Scenario& s, const SimulationResult& r, const SimulateArgs& a) {
  write_text(dir / "summary.json", simulation_summary_json(s, r) + "\n");
  write_text(dir / "rmse.csv", rmse_csv(r.rmse_m));
  write_text(dir / "trajectories.csv", trajectory_csv(r.trajectory));
  if (!a.no_plots)
    run_plot("trajectories", {(dir / "trajectories.csv").string(), (dir / "trajectories.png").string(), "--user",
                              points_arg(s.user), "--obstacles", obstacles_arg(s.obstacles),
                              "--targets", points_arg(r.targets_world), "--title",
                              fmt::format("{}: {} / {} policy, trial 0", s.name, to_string(s.sensing.model),
                                          to_string(s.control.policy))});
  if (a.animate) {
    write_text(dir / "flight.csv", flight_csv(r.trajectory, s, a.animate_every));
    plot_flight(dir / "flight.csv", s,
                fmt::format("{}: {} / {}, trial 0", s.name, to_string(s.sensing.model),
                            to_string(s.simulation.estimator)));
  }
}

void print_simulation(const Scenario& s, const SimulationResult& r) {
  fmt::print("{}: {} trials × {} steps on {} thread(s) in {:.2f} s\n", s.name, r.trials, r.steps, r.threads, r.seconds);
  fmt::print("final RMSE {:.3f} m; min separation {:.3f} m ({} violating steps); ", r.final_rmse_m, r.min_separation_m,
             r.separation_violations);
  if (std::isfinite(r.min_clearance_m))
    fmt::print("min clearance {:.3f} m ({} violating steps); ", r.min_clearance_m, r.clearance_violations);
  fmt::print("{} unobservable steps; {} trial(s) not converged\n", r.unobservable_steps, r.not_converged_trials);
  fmt::print("estimator {}: final estimation RMSE {:.3f} m", to_string(s.simulation.estimator),
             r.estimation_rmse_m.back());
  if (!r.bound_rmse_m.empty()) fmt::print(" (posterior CRLB {:.3f} m)", r.bound_rmse_m.back());
  if (!r.nees.empty() && r.nees_dof.back() > 0.0) {
    const double half = 1.96 * std::sqrt(2.0 / r.nees_dof.back());
    fmt::print("; NEES per coordinate {:.3f} (χ² 95 % band {:.3f}–{:.3f})", r.nees.back(), 1.0 - half, 1.0 + half);
  }
  fmt::print("\n");
}

}  // namespace

Command add_simulate_command(CLI::App& app) {
  auto a = std::make_shared<SimulateArgs>();
  CLI::App* cmd = app.add_subcommand("simulate",
                                     "Closed-loop localization and formation control, Monte Carlo over trials: "
                                     "summary.json, rmse.csv, trajectories.csv/png (trial 0; --animate: "
                                     "flight.csv/gif/mp4) into --out, all or nothing.");
  add_simulate_options(*cmd, *a);
  return [a]() -> int {
    const Scenario s = simulated_scenario(*a);
    const fs::path out = a->out.empty() ? fs::path("out") / ("simulate-" + s.name) : fs::path(a->out);
    SimulationResult r;
    // With --log both directories are published only when the whole run succeeded.
    if (!a->log.empty()) write_all_or_nothing(a->log, [&](const fs::path& log_dir) { r = simulate_logged(s, *a, log_dir); });
    else r = simulate_logged(s, *a, {});
    write_all_or_nothing(out, [&](const fs::path& dir) { write_simulation(dir, s, r, *a); });
    print_simulation(s, r);
    fmt::print("wrote {}\n", fs::absolute(out).lexically_normal().string());
    if (!a->log.empty()) fmt::print("wrote {}\n", fs::absolute(a->log).lexically_normal().string());
    return kSuccess;
  };
}

}  // namespace skein::cli
