// End-to-end tests of the log commands: `skein simulate --log`, `skein track` on its logs, and
// bad input — refused with exit 2 naming file:line and what was expected, or skipped and
// counted with --skip-bad, never a NaN in an estimate.
#include <gtest/gtest.h>

#include <map>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "cli/cli_run.h"
#include "skein/core/frame.h"
#include "skein/io/measurement_log.h"
#include "skein/io/scenario.h"
#include "skein/sim/twr.h"
#include "test_util.h"
#include <vector>

namespace fs = std::filesystem;

namespace {

using skein::test::CliRun;
using skein::test::run;

const std::string kScenario = skein::test::shipped_path("paper-formation-nlos");

void write(const fs::path& p, const std::string& text) {
  std::ofstream os(p);
  os << text;
}

/// A simulated log of 2 trials × 40 steps (ekf), once per test binary run.
const fs::path& simulated_logs() {
  static const fs::path dir = [] {
    const fs::path d = skein::test::fresh_dir("simulated");
    const CliRun r = run("simulate " + kScenario + " --estimator ekf --trials 2 --steps 40 --threads 1 --no-plots --out " +
                         (d / "out").string() + " --log " + (d / "logs").string());
    EXPECT_EQ(r.code, 0) << r.out;
    return d / "logs";
  }();
  return dir;
}

/// The rows of a CSV file without its header.
std::vector<std::string> rows(const fs::path& file) {
  std::istringstream in(skein::test::read_text(file));
  std::vector<std::string> out;
  std::string line;
  std::getline(in, line);
  while (std::getline(in, line)) out.push_back(line);
  return out;
}

TEST(CliLogs, SimulateWritesEachTrialsLogsAndTrackReadsThem) {
  const fs::path& logs = simulated_logs();
  for (const char* trial : {"trial-0000", "trial-0001"}) {
    EXPECT_EQ(skein::test::read_text(logs / trial / "measurements.csv").rfind("# skein measurements 2\nk,t_s,i,j,kind,value,los,sigma\n", 0), 0u);
    EXPECT_EQ(skein::test::read_text(logs / trial / "commands.csv").rfind("# skein commands 1\nk,t_s,uav,dx_m,dy_m,dz_m\n", 0), 0u);
  }
  const fs::path out = skein::test::fresh_dir("track");
  const CliRun r = run("track " + (logs / "trial-0001" / "measurements.csv").string() + " --commands " +
                       (logs / "trial-0001" / "commands.csv").string() + " --scenario " + kScenario + " --no-plots --out " +
                       out.string());
  ASSERT_EQ(r.code, 0) << r.out;
  const nlohmann::json j = nlohmann::json::parse(skein::test::read_text(out / "summary.json"));
  EXPECT_EQ(j["epochs"], 41);
  EXPECT_EQ(j["skipped_lines"]["measurements"]["count"], 0);
  const std::vector<std::string> est = rows(out / "estimates.csv");
  EXPECT_EQ(est.size(), 41u * 9u);
  for (const std::string& row : est) EXPECT_EQ(row.find("nan"), std::string::npos) << row;
  fs::remove_all(out);
}

/// Per (k, uav) the (x, y) of an estimates.csv.
std::map<std::pair<int, int>, std::pair<double, double>> positions(const fs::path& file) {
  std::map<std::pair<int, int>, std::pair<double, double>> out;
  for (const std::string& row : rows(file)) {
    std::istringstream in(row);
    std::string k, t, uav, x, y;
    std::getline(in, k, ',');
    std::getline(in, t, ',');
    std::getline(in, uav, ',');
    std::getline(in, x, ',');
    std::getline(in, y, ',');
    out[{std::stoi(k), std::stoi(uav)}] = {std::stod(x), std::stod(y)};
  }
  return out;
}

// A replay needs only the sensing: `uavs: {count: N}` for a launch formation, and no control
// rule checked (a safety distance the launch grid breaks). Without the launch the first epoch
// is the snapshot ML, whose ranges leave the frame's mirror image open: the track follows
// the launch-started one's mirror image from a few epochs on. The same file does not fly.
TEST(CliLogs, TrackReplaysWithTheSensingAloneUpToTheMirror) {
  const fs::path& logs = simulated_logs();
  const fs::path d = skein::test::fresh_dir("count-only");
  fs::create_directories(d);
  const fs::path scenario = d / "count.yaml";
  std::ofstream(scenario) << "uavs: {count: 9}\nobstacles: [{min: [-26, 4], max: [-20, 12]}, {min: [12, 6], max: [18, 12]}]\n"
                             "sensing: {model: ranging}\ncontrol: {safety_distance: 50}\n";
  const std::string log = (logs / "trial-0000" / "measurements.csv").string();
  const CliRun count = run("track " + log + " --scenario " + scenario.string() + " --out " + (d / "count").string());
  ASSERT_EQ(count.code, 0) << count.out;
  const CliRun full = run("track " + log + " --scenario " + kScenario + " --out " + (d / "full").string());
  ASSERT_EQ(full.code, 0) << full.out;
  const auto a = positions(d / "count" / "estimates.csv"), b = positions(d / "full" / "estimates.csv");
  for (int k = 10; k <= 40; k += 10) {
    double sum = 0.0;
    for (int u = 2; u <= 9; ++u) {
      const auto [x, y] = a.at({k, u});
      const auto [fx, fy] = b.at({k, u});
      sum += (x - fx) * (x - fx) + (y + fy) * (y + fy);
    }
    EXPECT_LT(std::sqrt(sum / 8.0), 0.2) << "k = " << k;
  }
  const CliRun flight = run("simulate " + scenario.string() + " --trials 1 --steps 1 --no-plots --out " + (d / "sim").string());
  EXPECT_EQ(flight.code, 2);
  EXPECT_NE(flight.out.find("uavs.count: unknown key"), std::string::npos) << flight.out;
  // A log with no baseline in its first epoch: there is no launch to take it from.
  const fs::path bare = d / "bare.csv";
  std::ofstream(bare) << "# skein measurements 2\nk,t_s,i,j,kind,value,los,sigma\n0,0,2,1,range_m,3,,\n0,0,3,1,range_m,3,,\n"
                         "0,0,3,2,range_m,3,,\n";
  const CliRun none = run("localize " + bare.string() + " --scenario " + scenario.string() + " --out " + (d / "bare").string());
  EXPECT_EQ(none.code, 2);
  EXPECT_NE(none.out.find("bare.csv: epoch k = 0 gives no baseline"), std::string::npos) << none.out;
  fs::remove_all(d);
}

// An asynchronous log (version 3) of two-way ranging, one exchange at a time: `track` follows
// it at the rate asked (with the sensing alone: from a snapshot of its first half second, up to
// the mirror), `localize` bins it into windows and says how; a rate on a log of epochs and an
// asynchronous log without --window for localize are refused.
TEST(CliLogs, AnAsynchronousLogIsTrackedAtARateAndLocalizedInWindows) {
  const fs::path d = skein::test::fresh_dir("asynchronous");
  fs::create_directories(d);
  const std::string sensing = "sensing:\n  model: ranging\n  ranging: {law: additive, sigma_m: 0.05, sigma_per_m: 0}\n";
  std::ofstream(d / "count.yaml") << "uavs: {count: 6}\n" << sensing;
  const skein::Scenario launch = skein::parse_scenario(
      "uavs:\n  start: [[3, 0], [3, 3], [0, 4], [-3, 3], [-3, -2], [2, -3]]\n" + sensing, "<launch>");
  const skein::Points world = launch.with_user(launch.start);
  const skein::Points truth = skein::relative_frame(world)->to_relative(world);
  {
    std::ofstream log(d / "twr.csv");
    skein::LogWriterOptions o;
    o.asynchronous = true;
    skein::MeasurementLogWriter writer(log, o);
    std::mt19937_64 rng(3);
    skein::TwrOptions twr;
    twr.duration_s = 2.0;
    std::vector<skein::Reading> one(1);
    skein::simulate_twr(skein::SensorModel::from(launch.sensing), {}, [&](double) { return truth; }, 7, twr, rng,
                        [&](double t, const skein::Reading& r) {
                          one[0] = r;
                          writer.write(0, t, one);
                        });
  }
  const std::string log = (d / "twr.csv").string(), scenario = (d / "count.yaml").string();
  const CliRun track = run("track " + log + " --scenario " + scenario + " --rate 5 --process-noise 0.1 --no-plots --out " +
                              (d / "track").string());
  ASSERT_EQ(track.code, 0) << track.out;
  EXPECT_NE(track.out.find("an asynchronous log, one epoch per time stamp; 10 estimates at 5 Hz"), std::string::npos)
      << track.out;
  const nlohmann::json j = nlohmann::json::parse(skein::test::read_text(d / "track" / "summary.json"));
  EXPECT_EQ(j["estimates"], 10);
  EXPECT_EQ(j["asynchronous"]["rate_hz"], 5.0);
  const auto est = positions(d / "track" / "estimates.csv");
  EXPECT_EQ(est.size(), 10u * 6u);
  double sum = 0.0, mirrored = 0.0;
  for (int u = 2; u <= 6; ++u) {
    const auto [x, y] = est.at({9, u});
    sum += std::pow(x - truth(0, u), 2) + std::pow(y - truth(1, u), 2);
    mirrored += std::pow(x - truth(0, u), 2) + std::pow(y + truth(1, u), 2);
  }
  // A hovering swarm tracked with q = 0.1 m/√s: the last estimate's RMS error was 0.085 m
  // with a claimed 1-σ of 0.053 m per UAV (σ = 0.05 m ranges; the frame's heading is the weak
  // direction, UAV 1 3 m from the user).
  EXPECT_LT(std::sqrt(std::min(sum, mirrored) / 5.0), 0.15);
  const CliRun ml = run("localize " + log + " --scenario " + scenario + " --window 0.2 --no-plots --out " + (d / "ml").string());
  ASSERT_EQ(ml.code, 0) << ml.out;
  EXPECT_NE(ml.out.find("binned into epochs of 0.2 s from its first reading"), std::string::npos) << ml.out;
  EXPECT_EQ(nlohmann::json::parse(skein::test::read_text(d / "ml" / "summary.json"))["epochs"], 10);
  const CliRun unbinned = run("localize " + log + " --scenario " + scenario + " --no-plots --out " + (d / "no").string());
  EXPECT_EQ(unbinned.code, 2);
  EXPECT_NE(unbinned.out.find("bin it into windows (skein localize --window SECONDS"), std::string::npos) << unbinned.out;
  const CliRun rated = run("track " + (simulated_logs() / "trial-0000" / "measurements.csv").string() + " --scenario " +
                           kScenario + " --rate 5 --no-plots --out " + (d / "rated").string());
  EXPECT_EQ(rated.code, 2);
  EXPECT_NE(rated.out.find("a rate of estimates is for an asynchronous log"), std::string::npos) << rated.out;
  EXPECT_FALSE(fs::exists(d / "no"));
  EXPECT_FALSE(fs::exists(d / "rated"));
  fs::remove_all(d);
}

// A scenario with uavs.reference logs and reads its UAVs in its own numbering, and `track`
// says which ids that swaps against the lists.
TEST(CliLogs, ARenumberedScenarioTracksItsOwnLogsAndSaysSo) {
  const fs::path d = skein::test::fresh_dir("renumbered");
  fs::create_directories(d);
  std::string text = skein::test::read_text(kScenario);
  const std::size_t at = text.find("uavs:\n");
  ASSERT_NE(at, std::string::npos);
  text.insert(at + 6, "  reference: 7\n");
  write(d / "renumbered.yaml", text);
  const std::string scenario = (d / "renumbered.yaml").string();
  const CliRun sim = run("simulate " + scenario + " --estimator ekf --trials 1 --steps 30 --threads 1 --no-plots --out " +
                         (d / "out").string() + " --log " + (d / "logs").string());
  ASSERT_EQ(sim.code, 0) << sim.out;
  const CliRun r = run("track " + (d / "logs" / "trial-0000" / "measurements.csv").string() + " --commands " +
                       (d / "logs" / "trial-0000" / "commands.csv").string() + " --scenario " + scenario +
                       " --no-plots --out " + (d / "track").string());
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("warning: uavs.reference: 7 numbers the UAV at position 7 of the lists 1"), std::string::npos)
      << r.out;
  for (const std::string& row : rows(d / "track" / "estimates.csv")) EXPECT_EQ(row.find("nan"), std::string::npos) << row;
  fs::remove_all(d);
}

TEST(CliLogs, LocalizeWritesTheEstimatesWithTheirCrlb) {
  const fs::path& logs = simulated_logs();
  const fs::path out = skein::test::fresh_dir("localize");
  const CliRun r = run("localize " + (logs / "trial-0000" / "measurements.csv").string() + " --commands " +
                       (logs / "trial-0000" / "commands.csv").string() + " --scenario " + kScenario + " --out " +
                       out.string());
  ASSERT_EQ(r.code, 0) << r.out;
  // The snapshot ML's caveats, as simulate gives them (paper-formation-nlos: σ0 = 0.39).
  EXPECT_NE(r.out.find("warning: range-only sensing with σ0 = 0.39 (above 0.15)"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("warning: the gaussian ranging law with σ0 = 0.39 reads every range short"), std::string::npos)
      << r.out;
  const nlohmann::json j = nlohmann::json::parse(skein::test::read_text(out / "summary.json"));
  EXPECT_EQ(j["estimator"], "ml");
  EXPECT_GT(fs::file_size(out / "estimates.png"), 10000u);
  EXPECT_EQ(j["epochs"], 41);
  EXPECT_EQ(skein::test::read_text(out / "estimates.csv").rfind("k,t_s,uav,x_m,y_m,cov_xx,", 0), 0u);
  const std::vector<std::string> est = rows(out / "estimates.csv");
  ASSERT_EQ(est.size(), 41u * 9u);
  for (const std::string& row : est) {
    EXPECT_EQ(row.find("nan"), std::string::npos) << row;
    const double crlb = std::stod(row.substr(row.rfind(',') + 1));
    EXPECT_GT(crlb, 0.0) << row;
    EXPECT_TRUE(std::isfinite(crlb)) << row;
  }
  fs::remove_all(out);
}

TEST(CliLogs, SimulateLogRefusesThePaperModelAndWritesNothing) {
  const fs::path d = skein::test::fresh_dir("paper");
  const CliRun r = run("simulate " + kScenario + " --trials 1 --steps 3 --no-plots --out " + (d / "out").string() +
                       " --log " + (d / "logs").string());
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("--log: the paper's estimation model draws no measurements"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(d / "logs"));
  EXPECT_FALSE(fs::exists(d / "out"));
}

/// trial 0's measurement log with `bad` inserted after line `after` (1-based), into `file`.
void corrupt(const fs::path& file, std::size_t after, const std::string& bad) {
  std::istringstream in(skein::test::read_text(simulated_logs() / "trial-0000" / "measurements.csv"));
  std::string text, line;
  for (std::size_t n = 1; std::getline(in, line); ++n) {
    text += line + "\n";
    if (n == after) text += bad;
  }
  write(file, text);
}

TEST(CliLogs, BadLogLinesExitTwoWithFileLineAndWhatWasExpected) {
  const fs::path d = skein::test::fresh_dir("bad");
  fs::create_directories(d);
  const fs::path log = d / "m.csv";
  struct Case {
    std::string bad, text;
  };
  // Line 10 is inside epoch 0 (its 45 pairs, then the baseline and the pose).
  const std::vector<Case> cases = {
      {"0,0,2,1,range_m\n", ":11: expected 8 comma-separated fields"},
      {"0,0,12,1,range_m,2,\n", ":11: i: unknown node id 12: expected 0 (the user) or a UAV 1..9"},
      {"0,0,7,8,range_m,nan,\n", ":11: value: expected a finite range_m value, got nan"},
      {"0,0,2,0,range_m,2,\n", ":11: kind: duplicate pair: (0, 2) already carries a range"},
      {"0,0,0,2,range_m,2,\n", ":11: kind: duplicate pair"},
  };
  for (const Case& c : cases) {
    corrupt(log, 10, c.bad);
    const CliRun r = run("track " + log.string() + " --scenario " + kScenario + " --no-plots --out " + (d / "out").string());
    EXPECT_EQ(r.code, 2) << r.out;
    EXPECT_NE(r.out.find("skein: error: " + log.string() + c.text), std::string::npos) << r.out << "\nexpected " << c.text;
    EXPECT_FALSE(fs::exists(d / "out"));
  }
  // An epoch going backwards: a line of epoch 0 after epoch 1 began (line 2 + 50 + 1 = 53).
  corrupt(log, 53, "0,0,2,1,range_m,2,\n");
  const CliRun r = run("track " + log.string() + " --scenario " + kScenario + " --no-plots --out " + (d / "out").string());
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find(log.string() + ":54: k: epoch going backwards: k = 0 after epoch k = 1"), std::string::npos) << r.out;
  fs::remove_all(d);
}

TEST(CliLogs, SkipBadSkipsAndCountsTheBadLines) {
  const fs::path d = skein::test::fresh_dir("skip");
  fs::create_directories(d);
  const fs::path log = d / "m.csv";
  corrupt(log, 10, "0,0,2,1,range_m\n0,0,12,1,range_m,2,\n0,0,7,8,range_m,nan,\n0,0,2,0,range_m,2,\nrubbish\n");
  const CliRun r = run("track " + log.string() + " --scenario " + kScenario + " --skip-bad --no-plots --out " + (d / "out").string());
  ASSERT_EQ(r.code, 0) << r.out;
  const nlohmann::json j = nlohmann::json::parse(skein::test::read_text(d / "out" / "summary.json"));
  EXPECT_EQ(j["epochs"], 41);
  EXPECT_EQ(j["skipped_lines"]["measurements"]["count"], 5);
  ASSERT_EQ(j["skipped_lines"]["measurements"]["reasons"].size(), 5u);
  EXPECT_NE(j["skipped_lines"]["measurements"]["reasons"][1].get<std::string>().find(":12: i: unknown node id 12"),
            std::string::npos);
  for (const std::string& row : rows(d / "out" / "estimates.csv")) EXPECT_EQ(row.find("nan"), std::string::npos) << row;
  fs::remove_all(d);
}

// Epochs without links: the EKF carries its prediction, the epochs are reported unobservable,
// and no estimate is a NaN.
TEST(CliLogs, EpochsThatFixNoUavAreReportedNotNaN) {
  const fs::path d = skein::test::fresh_dir("empty");
  fs::create_directories(d);
  std::string text = "# skein measurements 1\nk,t_s,i,j,kind,value,los\n";
  for (int k = 0; k < 5; ++k) text += std::to_string(k) + "," + std::to_string(0.1 * k) + ",0,1,baseline_m,2,\n";
  write(d / "m.csv", text);
  const CliRun r = run("track " + (d / "m.csv").string() + " --scenario " + kScenario + " --no-plots --out " + (d / "out").string());
  ASSERT_EQ(r.code, 0) << r.out;
  const nlohmann::json j = nlohmann::json::parse(skein::test::read_text(d / "out" / "summary.json"));
  EXPECT_EQ(j["epochs"], 5);
  EXPECT_EQ(j["unobservable_epochs"], 5);
  for (const std::string& row : rows(d / "out" / "estimates.csv")) {
    EXPECT_EQ(row.find("nan"), std::string::npos) << row;
    EXPECT_EQ(row.back(), '1') << row;
  }
  fs::remove_all(d);
}

}  // namespace
