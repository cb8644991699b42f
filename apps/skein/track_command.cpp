// `skein track LOG --scenario S [--commands C]`: the EKF over a measurement log (sim/replay.h);
// `skein localize LOG --scenario S`: the ML estimator with the CRLB at its estimates. Both write
// estimates.csv and summary.json into --out, all or nothing.
#include <fmt/format.h>

#include <cmath>
#include <fstream>
#include <numbers>
#include <iterator>
#include <memory>
#include <optional>

#include "commands.h"
#include "flight.h"
#include "replay_command.h"
#include "output.h"
#include "skein/io/measurement_log.h"
#include "skein/sim/replay.h"

namespace fs = std::filesystem;

namespace skein::cli {
namespace {

struct TrackArgs {
  std::string log, commands, scenario, out;
  bool skip_bad = false;
  bool no_plots = false;
  bool animate = false;
  int animate_every = 0;  ///< 0: the doubling stride (flight.h)
  double window_s = 0.0;  ///< an asynchronous log's windows (LogReaderOptions::window_s)
  double start_window_s = 0.5;  ///< LogReaderOptions::first_window_s without a launch formation
  ReplayOptions replay;
};

/// The header of estimates.csv in dimension D (localize: with the CRLB's column).
std::string estimates_header(int dimension, bool crlb) {
  return std::string(dimension == 2
                         ? "k,t_s,uav,x_m,y_m,cov_xx,cov_xy,cov_yy,sigma_major_m,sigma_minor_m,ellipse_angle_rad,unobservable"
                         : "k,t_s,uav,x_m,y_m,z_m,cov_xx,cov_xy,cov_yy,cov_xz,cov_yz,cov_zz,sigma_major_m,sigma_minor_m,"
                           "ellipse_angle_rad,unobservable") +
         ",mirror_margin,ambiguous" + (crlb ? ",heading_bound_deg,crlb_rmse_m\n" : "\n");
}

/// A number of estimates.csv: empty where it is not a number, `inf` where unbounded.
std::string cell(double x) { return std::isnan(x) ? std::string() : std::isinf(x) ? std::string("inf") : fmt::format("{}", x); }

/// One epoch's rows of estimates.csv (positions in shortest round-trip form).
void append_rows(const EpochEstimate& e, std::string& out) {
  auto it = std::back_inserter(out);
  const Eigen::Index dim = e.estimate.rows();
  for (std::size_t u = 0; u < e.covariance.size(); ++u) {
    const Eigen::MatrixXd& c = e.covariance[u];
    const auto col = static_cast<Eigen::Index>(u) + 1;
    fmt::format_to(it, "{},{},{}", e.k, e.t_s, u + 1);
    for (Eigen::Index d = 0; d < dim; ++d) fmt::format_to(it, ",{}", e.estimate(d, col));
    fmt::format_to(it, ",{},{},{}", c(0, 0), c(0, 1), c(1, 1));
    if (dim == 3) fmt::format_to(it, ",{},{},{}", c(0, 2), c(1, 2), c(2, 2));
    const Ellipse el = sigma_ellipse(c.topLeftCorner<2, 2>());
    fmt::format_to(it, ",{},{},{},{}", el.major_m, el.minor_m, el.angle_rad, e.unobservable ? 1 : 0);
    fmt::format_to(it, ",{},{}", cell(e.mirror_margin), e.ambiguous ? 1 : 0);
    if (e.crlb_rmse_m >= 0.0) fmt::format_to(it, ",{},{}", cell(e.heading_bound_rad * 180.0 / std::numbers::pi), e.crlb_rmse_m);
    out += '\n';
  }
}

nlohmann::json skipped_json(const SkippedLines& s) {
  return {{"count", s.count}, {"reasons", s.reasons}};
}

/// The scenario of a replay (sensing, obstacles, the swarm's size), its reference resolved and
/// its caveats for `estimator` given.
Scenario replay_scenario(const std::string& file, EstimatorKind estimator) {
  Scenario s = load_scenario(file, ScenarioUse::replay);
  check_reference(s, file);
  if (const auto caveat = renumbering_caveat(s)) fmt::print(stderr, "{}: warning: {}\n", file, *caveat);
  warn_of_the_model(s, file, estimator);
  return s;
}

/// What a replay says when it is done: how an asynchronous log was read, the ambiguous
/// estimates, the counts.
void print_summary(const TrackArgs& a, bool ml, const MeasurementLogReader& log, const ReplaySummary& summary) {
  if (log.asynchronous())
    fmt::print("{}: an asynchronous log, {}{}\n", a.log,
               a.window_s > 0.0 ? fmt::format("binned into epochs of {} s from its first reading (each pair's ranges "
                                              "in a window merged into their inverse-variance mean)",
                                              a.window_s)
                                : std::string("one epoch per time stamp"),
               a.replay.rate_hz > 0.0 ? fmt::format("; {} estimates at {} Hz", summary.estimates, a.replay.rate_hz)
                                      : std::string());
  if (!summary.ambiguous.empty()) {
    const std::string ks = id_summary(summary.ambiguous);
    fmt::print(stderr,
               "{}: warning: {} estimate(s) ambiguous, at k = {}: the mirror image (y → −y; 3-D: z → −z) lies "
               "within {}σ, so which image is given rests on the estimator's start or prior, not on the readings "
               "(docs/model.md, \"Reflection ambiguity\")\n",
               a.log, summary.ambiguous.size(), ks.substr(ks.find(": ") + 2), kMirrorSigma);
  }
  const bool ticks = log.asynchronous() && !ml && a.replay.rate_hz > 0.0;
  if (log.asynchronous() && !ml) {
    fmt::print("{}: {} updates tracked, {} estimates written, {} of them unobservable; ", a.log, summary.epochs,
               ticks ? summary.estimates : summary.epochs,
               ticks ? summary.unobservable_estimates : summary.unobservable_epochs);
  } else {
    fmt::print("{}: {} epochs {}, {} unobservable; ", a.log, summary.epochs, ml ? "localized" : "tracked",
               summary.unobservable_epochs);
  }
  fmt::print("{} bad measurement line(s) and {} bad command line(s) skipped\n", summary.skipped_measurements.count,
             summary.skipped_commands.count);
}

/// The command's options into `a`.
void add_replay_options(CLI::App* cmd, TrackArgs& a, bool ml, const char* name) {
  cmd->add_option("log", a.log, "measurement log (CSV, docs/logs.md)")->required();
  cmd->add_option("--scenario", a.scenario, "scenario YAML file (swarm, sensing, obstacles)")->required();
  cmd->add_option("--commands", a.commands, "command log (the steps sent after each epoch); without it the UAVs are "
                                            "taken to hold");
  cmd->add_option("--out", a.out, fmt::format("output directory (default: out/{}-<log file stem>)", name));
  cmd->add_flag("--skip-bad", a.skip_bad, "skip bad lines (counted in summary.json) instead of refusing the log");
  cmd->add_flag("--no-plots", a.no_plots, "no estimates.png (no matplotlib needed)");
  cmd->add_option("--window", a.window_s,
                  "an asynchronous log (version 3): epochs of this many seconds from its first reading, each pair's "
                  "ranges in a window merged into their inverse-variance mean (docs/logs.md)")
      ->check(CLI::PositiveNumber);
  if (ml) return;
  cmd->add_option("--rate", a.replay.rate_hz,
                  "an asynchronous log: estimates at this rate [Hz] from its first reading (default: one per "
                  "epoch, i.e. per time stamp)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--start-window", a.start_window_s,
                  "an asynchronous log replayed without a launch formation (uavs.count): the tracker starts from "
                  "the snapshot ML over its first this many seconds")
      ->default_val(a.start_window_s)
      ->check(CLI::PositiveNumber);
  cmd->add_option("--process-noise", a.replay.process_noise_m_per_sqrt_s,
                  "an asynchronous log: each UAV's random walk between readings [m/sqrt(s)]")
      ->default_val(a.replay.process_noise_m_per_sqrt_s)
      ->check(CLI::PositiveNumber);
  cmd->add_flag("--animate", a.animate,
                fmt::format("the tracked flight as a film: flight.csv and flight.gif ({} fps; flight.mp4 too when "
                            "ffmpeg is on PATH; needs python3-matplotlib and python3-pil)", kFilmFps));
  cmd->add_option("--animate-every", a.animate_every,
                  fmt::format("a film frame every N epochs (k a multiple of N), and the last one (default: at most "
                              "{} frames, evenly spaced)", kFilmFrames + 2))
      ->check(CLI::PositiveNumber);
}

/// summary.json of a replay (cli.md).
nlohmann::json summary_json(const TrackArgs& a, bool ml, const Scenario& s, const MeasurementLogReader& log,
                            const ReplaySummary& summary) {
  nlohmann::json j;
  j["log"] = a.log;
  j["commands"] = a.commands.empty() ? nlohmann::json() : nlohmann::json(a.commands);
  j["scenario"] = s.name;
  j["estimator"] = ml ? "ml" : "ekf";
  j["frame"] = "relative";
  j["epochs"] = summary.epochs;
  j["unobservable_epochs"] = summary.unobservable_epochs;
  j["ambiguous_epochs"] = summary.ambiguous.size();
  if (log.asynchronous()) {
    j["asynchronous"] = {{"readings_lines", log.lines()},
                         {"window_s", a.window_s > 0.0 ? nlohmann::json(a.window_s) : nlohmann::json()}};
    if (!ml) {
      j["asynchronous"]["process_noise_m_per_sqrt_s"] = a.replay.process_noise_m_per_sqrt_s;
      j["asynchronous"]["rate_hz"] = a.replay.rate_hz > 0.0 ? nlohmann::json(a.replay.rate_hz) : nlohmann::json();
      j["estimates"] = summary.estimates;
      j["unobservable_estimates"] = summary.unobservable_estimates;
    }
  }
  j["skipped_lines"] = {{"measurements", skipped_json(summary.skipped_measurements)},
                        {"commands", skipped_json(summary.skipped_commands)}};
  return j;
}

/// `skein track` (ml: `localize`) as `a` asks it.
int run_replay(const TrackArgs& a, bool ml, const char* name) {
  const Scenario s = replay_scenario(a.scenario, ml ? EstimatorKind::ml : EstimatorKind::ekf);
  LogReaderOptions options;
  options.skip_bad = a.skip_bad;
  options.window_s = a.window_s;
  if (!ml && !s.launch_known) options.first_window_s = a.start_window_s;
  MeasurementLogReader log(fs::path(a.log), ReadingsModel::from(s), options);
  std::optional<CommandLogReader> commands;
  if (!a.commands.empty()) commands.emplace(fs::path(a.commands), s.dimension, s.uav_count(), options);
  const fs::path out = a.out.empty() ? fs::path("out") / (std::string(name) + "-" + fs::path(a.log).stem().string()) : fs::path(a.out);
  ReplaySummary summary;
  write_all_or_nothing(out, [&](const fs::path& dir) {
    const fs::path file = dir / "estimates.csv";
    std::ofstream csv(file, std::ios::binary);
    std::string rows = estimates_header(s.dimension, ml);
    FilmFrames film(a.animate_every);
    const auto add = [&](const EpochEstimate& e) {
      append_rows(e, rows);
      if (a.animate) film.add(e.k, flight_rows(e, s));
      if (rows.size() > (1u << 16)) {
        csv << rows;
        rows.clear();
      }
    };
    CommandLogReader* sent = commands ? &*commands : nullptr;
    summary = ml ? localize(s, log, sent, add) : track(s, log, sent, add, a.replay);
    csv << rows;
    csv.close();
    if (!csv) throw std::runtime_error(fmt::format("cannot write {}", file.string()));
    write_text(dir / "summary.json", summary_json(a, ml, s, log, summary).dump(2) + "\n");
    if (!a.no_plots)
      run_plot("localize", {file.string(), (dir / "estimates.png").string(), "--title",
                            fmt::format("{} ({}): {} epochs", fs::path(a.log).filename().string(), name, summary.epochs)});
    if (a.animate) {
      write_text(dir / "flight.csv", film.csv(s.dimension));
      plot_flight(dir / "flight.csv", s, fmt::format("{} (track, EKF)", fs::path(a.log).filename().string()));
    }
  });
  print_summary(a, ml, log, summary);
  fmt::print("wrote {}\n", fs::absolute(out).lexically_normal().string());
  return kSuccess;
}

}  // namespace

Command add_replay_command(CLI::App& app, bool ml) {
  auto a = std::make_shared<TrackArgs>();
  const char* name = ml ? "localize" : "track";
  CLI::App* cmd = app.add_subcommand(
      name, ml ? "The ML estimator on each epoch of a measurement log (docs/logs.md): estimates.csv (per epoch and UAV: "
                 "position, covariance, 1-sigma ellipse, the CRLB at the estimate), summary.json and estimates.png into "
                 "--out, all or nothing."
               : "The EKF over a measurement log (docs/logs.md): estimates.csv (per epoch and UAV: position, "
                 "covariance, 1-sigma ellipse), summary.json and estimates.png (--animate: flight.csv/gif/mp4) into "
                 "--out, all or nothing.");
  add_replay_options(cmd, *a, ml, name);
  return [a, ml, name]() -> int { return run_replay(*a, ml, name); };
}

Command add_track_command(CLI::App& app) { return add_replay_command(app, false); }

}  // namespace skein::cli
