// End-to-end tests of the `skein` command line: exit codes, JSON, reproduce's outputs and
// its all-or-nothing rule.
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "cli/cli_run.h"
#include "test_util.h"

namespace fs = std::filesystem;

namespace {

using skein::test::CliRun;
using skein::test::run;

TEST(Cli, HelpOnEveryCommand) {
  for (const std::string c : {"", "crlb ", "simulate ", "reproduce "}) {
    const CliRun r = run(c + "--help");
    EXPECT_EQ(r.code, 0) << c;
    EXPECT_NE(r.out.find("Usage"), std::string::npos) << c;
  }
}

TEST(Cli, BadArgumentsExitTwo) {
  EXPECT_EQ(run("").code, 2);
  EXPECT_EQ(run("frobnicate").code, 2);
  EXPECT_EQ(run("crlb").code, 2);
  EXPECT_EQ(run("crlb " + skein::test::shipped_path("paper-localization") + " --model sonar").code, 2);
  EXPECT_EQ(run("crlb " + skein::test::shipped_path("paper-localization") + " --xi 3").code, 2);
  EXPECT_EQ(run("reproduce --only fig99").code, 2);
}

TEST(Cli, BadScenarioExitsTwoNamingFileAndKey) {
  const fs::path dir = skein::test::fresh_dir("bad");
  fs::create_directories(dir);
  const fs::path f = dir / "typo.yaml";
  std::ofstream(f) << "uavs:\n  start: {shape: circle, radius: 10, count: 4}\nsensing:\n  modle: ranging\n";
  const CliRun r = run("crlb " + f.string());
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("typo.yaml"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("sensing.modle"), std::string::npos) << r.out;
  const CliRun missing = run("crlb " + (dir / "nope.yaml").string());
  EXPECT_EQ(missing.code, 2);
  EXPECT_NE(missing.out.find("nope.yaml"), std::string::npos);
  fs::remove_all(dir);
}

TEST(Cli, CrlbJson) {
  const CliRun r = run("crlb " + skein::test::shipped_path("paper-localization") + " --json -");
  ASSERT_EQ(r.code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_GT(j["rmse_m"].get<double>(), 0.0);
  EXPECT_TRUE(j["unobservable"].empty());
  EXPECT_GT(j["heading_deg"].get<double>(), 0.0);  // the frame heading's bound (heading_bound_rad)
  ASSERT_EQ(j["uavs"].size(), 8u);
  int id = 2;
  for (const auto& u : j["uavs"]) {
    EXPECT_EQ(u["id"].get<int>(), id++);
    EXPECT_EQ(u["position"].size(), 2u);
    EXPECT_EQ(u["covariance"].size(), 2u);
    const double a = u["ellipse"]["angle_deg"];
    EXPECT_GT(a, -90.0);
    EXPECT_LE(a, 90.0);
    EXPECT_GE(u["ellipse"]["semi_major_m"].get<double>(), u["ellipse"]["semi_minor_m"].get<double>());
  }
  // --xi 0 gives a larger bound, --model bearing another one; the table mode prints the RMSE.
  const auto j0 = nlohmann::json::parse(run("crlb " + skein::test::shipped_path("paper-localization") + " --xi 0 --json -").out);
  EXPECT_GT(j0["rmse_m"].get<double>(), j["rmse_m"].get<double>());
  const CliRun table = run("crlb " + skein::test::shipped_path("paper-formation-nlos") + " --model bearing");
  EXPECT_EQ(table.code, 0);
  EXPECT_NE(table.out.find("RMSE ="), std::string::npos);
}

// With a sensing range, the measurement graph's connectivity is reported and a UAV cut off
// from the rest is unobservable (never a NaN).
TEST(Cli, CrlbReportsConnectivityOfARangeLimitedSwarm) {
  const std::string file = std::string(SKEIN_TEST_DATA) + "/range-limited.yaml";
  const CliRun r = run("crlb " + file + " --json -");
  ASSERT_EQ(r.code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["components"].get<int>(), 2);
  EXPECT_FALSE(j["connected"].get<bool>());
  EXPECT_EQ(j["max_range_m"].get<double>(), 15.0);
  EXPECT_EQ(j["unobservable"], nlohmann::json::array({6}));
  EXPECT_TRUE(std::isfinite(j["rmse_m"].get<double>()));
  EXPECT_TRUE(j["heading_deg"].is_null());  // the turn moves UAV 6 too, which no link fixes
  const CliRun table = run("crlb " + file);
  EXPECT_NE(table.out.find("in 2 components"), std::string::npos) << table.out;
  EXPECT_NE(table.out.find("frame heading: unbounded"), std::string::npos) << table.out;
  EXPECT_NE(table.out.find("unobservable UAVs 1: 6 (J floored"), std::string::npos) << table.out;
}

// Many unobservable UAVs read as a count and runs of ids, the first few: the odd UAVs on a
// 3 m grid by the user, every even one alone, 1 km off and 100 m from the next.
TEST(Cli, CrlbSummarizesManyUnobservableUavs) {
  std::string start = "[[3, 0]";
  for (int k = 2; k <= 24; ++k) {
    const int near = (k - 1) / 2;  // the odd UAVs 1, 3, 5, …: grid places 0, 1, 2, …
    start += k % 2 ? fmt::format(", [{}, {}]", 3 * (1 + near % 4), 3 * (near / 4)) : fmt::format(", [{}, 1000]", 100 * k);
  }
  const fs::path dir = skein::test::fresh_dir("unobservable");
  fs::create_directories(dir);
  const fs::path file = dir / "line.yaml";
  std::ofstream(file) << "uavs:\n  start: " << start << "]\nsensing: {max_range_m: 12}\n";
  const CliRun r = run("crlb " + file.string());
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("unobservable UAVs 12: 2, 4, 6, 8, 10, 12, 14, 16, … and 4 more runs (J floored"),
            std::string::npos)
      << r.out;
  fs::remove_all(dir);
}

std::string first_line(const std::string& text) { return text.substr(0, text.find('\n')); }

TEST(CliMonteCarlo, ReproduceWritesEveryOutput) {
  // Every output with a few trials (the full N_MC = 100 study is `scripts/reproduce.sh`).
  const fs::path out = skein::test::fresh_dir("reproduce");
  const CliRun r = run("reproduce --trials 3 --out " + out.string());
  ASSERT_EQ(r.code, 0) << r.out;
  for (const char* f : {"fig4_ellipses.csv", "fig4_ellipses.png", "fig5_rmse_vs_n.csv", "fig5_rmse_vs_n.png",
                        "fig6_trajectories.png", "fig6_ranging_los.csv", "fig6_bearing_nlos.csv",
                        "fig7_rmse_vs_time.csv", "fig7_rmse_vs_time.png", "fig8_ranging.csv", "fig8_bearing.csv",
                        "fig8_sensor_accuracy.png", "report.md"})
    EXPECT_TRUE(fs::exists(out / f) && fs::file_size(out / f) > 0) << f;
  const std::string fig7 = skein::test::read_text(out / "fig7_rmse_vs_time.csv");
  EXPECT_EQ(first_line(fig7), "k,ranging_los,bearing_los,ranging_nlos,bearing_nlos");
  EXPECT_EQ(std::count(fig7.begin(), fig7.end(), '\n'), 1 + 1201);
  EXPECT_EQ(first_line(skein::test::read_text(out / "fig8_ranging.csv")),
            "k,los_0.5,nlos_0.5,los_1.5,nlos_1.5,los_2.5,nlos_2.5,los_3.5,nlos_3.5,los_4.5,nlos_4.5,los_5.5,nlos_5.5");
  EXPECT_EQ(first_line(skein::test::read_text(out / "fig8_bearing.csv")), "k,los_5,nlos_5,los_10,nlos_10,los_20,nlos_20,los_30,nlos_30");
  EXPECT_EQ(first_line(skein::test::read_text(out / "fig6_ranging_los.csv")), "k,uav,x,y,x_est,y_est,x_target,y_target");
  const std::string fig4 = skein::test::read_text(out / "fig4_ellipses.csv");
  EXPECT_EQ(fig4.substr(0, fig4.find('\n')), "model,uav,x,y,semi_major_m,semi_minor_m,angle_deg");
  EXPECT_EQ(std::count(fig4.begin(), fig4.end(), '\n'), 1 + 3 * 8);
  const std::string fig5 = skein::test::read_text(out / "fig5_rmse_vs_n.csv");
  EXPECT_EQ(fig5.substr(0, fig5.find('\n')), "N,ranging_xi0,ranging_xi1,bearing");
  EXPECT_EQ(std::count(fig5.begin(), fig5.end(), '\n'), 1 + 18);
  const std::string report = skein::test::read_text(out / "report.md");
  EXPECT_NE(report.find("§IV-A"), std::string::npos);
  EXPECT_NE(report.find("§IV-B"), std::string::npos);
  EXPECT_NE(report.find("N_MC = 3"), std::string::npos);
  EXPECT_NE(report.find("| guarded |"), std::string::npos);
  // The report judges the paper's claims only: no verdict against goals of its own.
  EXPECT_EQ(report.find("met**"), std::string::npos);
  EXPECT_EQ(report.find("goal"), std::string::npos);
  // No staging directories left behind.
  for (const auto& e : fs::directory_iterator(out.parent_path()))
    EXPECT_EQ(e.path().filename().string().find("." + out.filename().string() + ".staging"), std::string::npos);
  fs::remove_all(out);
}

TEST(CliMonteCarlo, ReproduceIsAllOrNothing) {
  const fs::path out = skein::test::fresh_dir("atomic");
  // A failing plotter: the run fails with exit 1 and leaves no output directory at all.
  CliRun r = run("reproduce --out " + out.string(), "SKEIN_PYTHON=/bin/false");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_FALSE(fs::exists(out));
  // A complete earlier run is left exactly as it was by a failing one.
  ASSERT_EQ(run("reproduce --only fig4,fig5 --no-plots --out " + out.string()).code, 0);
  const std::string before = skein::test::read_text(out / "report.md");
  std::ofstream(out / "keep.txt") << "mine";
  r = run("reproduce --only fig4 --out " + out.string(), "SKEIN_PYTHON=/bin/false");
  EXPECT_EQ(r.code, 1);
  EXPECT_EQ(skein::test::read_text(out / "report.md"), before);
  EXPECT_EQ(skein::test::read_text(out / "keep.txt"), "mine");
  EXPECT_FALSE(fs::exists(out / "fig4_ellipses.png"));
  // --only replaces its own files and keeps the others.
  ASSERT_EQ(run("reproduce --only fig5 --out " + out.string()).code, 0);
  EXPECT_TRUE(fs::exists(out / "fig5_rmse_vs_n.png"));
  EXPECT_TRUE(fs::exists(out / "fig4_ellipses.csv"));
  EXPECT_EQ(skein::test::read_text(out / "keep.txt"), "mine");
  fs::remove_all(out);
}

TEST(Cli, SimulateWritesSummaryCsvsAndFigure) {
  const fs::path out = skein::test::fresh_dir("simulate");
  const CliRun r = run("simulate " + skein::test::shipped_path("paper-formation-nlos") + " --trials 4 --steps 50 --threads 2 --out " +
                       out.string());
  ASSERT_EQ(r.code, 0) << r.out;
  const auto j = nlohmann::json::parse(skein::test::read_text(out / "summary.json"));
  for (const char* key : {"final_rmse_m", "rmse_m", "min_separation_m", "separation_violations", "min_clearance_m",
                          "clearance_violations", "unobservable_steps", "trials", "steps", "seconds"})
    EXPECT_TRUE(j.contains(key)) << key;
  EXPECT_EQ(j["trials"].get<int>(), 4);
  EXPECT_EQ(j["steps"].get<int>(), 50);
  EXPECT_EQ(j["rmse_m"].size(), 51u);
  EXPECT_EQ(j["policy"].get<std::string>(), "guarded");
  EXPECT_EQ(j["separation_violations"].get<int>(), 0);
  const std::string rmse = skein::test::read_text(out / "rmse.csv");
  EXPECT_EQ(first_line(rmse), "k,rmse_m");
  EXPECT_EQ(std::count(rmse.begin(), rmse.end(), '\n'), 1 + 51);
  const std::string traj = skein::test::read_text(out / "trajectories.csv");
  EXPECT_EQ(first_line(traj), "k,uav,x,y,x_est,y_est,x_target,y_target");
  EXPECT_EQ(std::count(traj.begin(), traj.end(), '\n'), 1 + 51 * 9);
  EXPECT_GT(fs::file_size(out / "trajectories.png"), 0u);
  // The paper policy and another model from the command line.
  const CliRun p = run("simulate " + skein::test::shipped_path("paper-formation-los") + " --trials 2 --steps 20 --policy paper "
                       "--model bearing --no-plots --out " + out.string());
  ASSERT_EQ(p.code, 0) << p.out;
  const auto jp = nlohmann::json::parse(skein::test::read_text(out / "summary.json"));
  EXPECT_EQ(jp["policy"].get<std::string>(), "paper");
  EXPECT_EQ(jp["model"].get<std::string>(), "bearing");
  EXPECT_TRUE(jp["min_clearance_m"].is_null());  // no obstacles
  fs::remove_all(out);
}

// 3-D: the atrium scenario flies with every estimator; trajectories carry z and the figure
// (a 3-D and a top view) is written.
TEST(Cli, SimulateThreeDimensional) {
  const fs::path out = skein::test::fresh_dir("simulate-3d");
  const CliRun r = run("simulate " + skein::test::shipped_path("indoor-3d") + " --trials 2 --steps 120 --threads 2 --out " + out.string());
  ASSERT_EQ(r.code, 0) << r.out;
  const auto j = nlohmann::json::parse(skein::test::read_text(out / "summary.json"));
  EXPECT_EQ(j["separation_violations"].get<int>(), 0);
  EXPECT_EQ(j["clearance_violations"].get<int>(), 0);
  EXPECT_TRUE(std::isfinite(j["final_rmse_m"].get<double>()));
  const std::string traj = skein::test::read_text(out / "trajectories.csv");
  EXPECT_EQ(first_line(traj), "k,uav,x,y,z,x_est,y_est,z_est,x_target,y_target,z_target");
  EXPECT_EQ(std::count(traj.begin(), traj.end(), '\n'), 1 + 121 * 16);
  EXPECT_GT(fs::file_size(out / "trajectories.png"), 0u);
  for (const char* estimator : {"ml", "ekf"}) {
    const CliRun e = run("simulate " + skein::test::shipped_path("indoor-3d") + " --trials 1 --steps 40 --no-plots --estimator " +
                         estimator + " --out " + out.string());
    ASSERT_EQ(e.code, 0) << estimator << ": " << e.out;
    const auto je = nlohmann::json::parse(skein::test::read_text(out / "summary.json"));
    EXPECT_TRUE(std::isfinite(je["final_estimation_rmse_m"].get<double>())) << estimator;
  }
  // Ranging only from the coplanar launch: reported unobservable in z, never a NaN.
  const CliRun c = run("crlb " + skein::test::shipped_path("indoor-3d") + " --model ranging --json -");
  ASSERT_EQ(c.code, 0) << c.out;
  const auto jc = nlohmann::json::parse(c.out);
  EXPECT_EQ(jc["unobservable"].size(), 14u);  // UAVs 3..16 (UAV 2's z is the gauge's)
  EXPECT_TRUE(std::isfinite(jc["rmse_m"].get<double>()));
  fs::remove_all(out);
}

// `--estimator ml` on range-only sensing above the snapshot's noise limit says so when it starts
// (estimation/ml.h); bearings, or ranging at low noise, start without it.
TEST(Cli, SimulateWarnsThatTheSnapshotMlCannotFlyNoisyRanging) {
  const fs::path out = skein::test::fresh_dir("ml-caveat");
  const std::string base = "simulate " + skein::test::shipped_path("paper-formation-los") + " --trials 1 --steps 2 --no-plots --out " +
                           out.string() + " --estimator ml";
  const CliRun noisy = run(base);
  ASSERT_EQ(noisy.code, 0) << noisy.out;
  EXPECT_NE(noisy.out.find("warning: range-only sensing with σ0 = 0.39 (above 0.15)"), std::string::npos) << noisy.out;
  const CliRun bearing = run(base + " --model bearing");
  ASSERT_EQ(bearing.code, 0) << bearing.out;
  EXPECT_EQ(bearing.out.find("warning"), std::string::npos) << bearing.out;
  // The exact likelihood's range shortening: the ML's and the smoother's caveat, not the EKF's.
  const std::string shortening = "warning: the gaussian ranging law with σ0 = 0.39 reads every range short";
  EXPECT_NE(noisy.out.find(shortening + " in its exact likelihood: a lone range's ML is 2z / (1 + √(1 + 4σ0²)) = 0.88 z"),
            std::string::npos)
      << noisy.out;
  const std::string tracking = "simulate " + skein::test::shipped_path("paper-formation-los") + " --trials 1 --steps 2 --no-plots --out " +
                               out.string() + " --estimator ";
  const CliRun smoother = run(tracking + "smoother");
  ASSERT_EQ(smoother.code, 0) << smoother.out;
  EXPECT_NE(smoother.out.find(shortening), std::string::npos) << smoother.out;
  EXPECT_EQ(smoother.out.find("σ0 = 0.39 (above 0.15)"), std::string::npos) << smoother.out;
  const CliRun ekf = run(tracking + "ekf");
  ASSERT_EQ(ekf.code, 0) << ekf.out;
  EXPECT_EQ(ekf.out.find("warning"), std::string::npos) << ekf.out;
  fs::remove_all(out);
}

// `--estimator smoother` on a swarm past the EKF's sparse crossover takes the sparse window
// (estimation/smoother.h) and flies it as the EKF does; its one warning is the exact
// likelihood's range shortening at the paper's σ0 (the EKF's reference form has none).
TEST(Cli, SimulateFliesTheSmootherOnALargeSwarm) {
  const fs::path dir = skein::test::fresh_dir("smoother-large");
  fs::create_directories(dir);
  const fs::path f = dir / "swarm-420.yaml";
  std::ofstream(f) << "uavs:\n  start: {shape: grid, spacing: 5, count: 420, columns: 21}\n"
                      "  target: {shape: grid, spacing: 6, columns: 21}\n  reference: auto\nsensing: {max_range_m: 20}\n";
  const std::string base = "simulate " + f.string() + " --trials 1 --steps 5 --no-plots --out " + (dir / "out").string();
  for (const char* estimator : {"smoother", "ekf"}) {
    SCOPED_TRACE(estimator);
    const CliRun r = run(base + " --estimator " + estimator);
    ASSERT_EQ(r.code, 0) << r.out;
    const std::size_t warning = r.out.find("warning");
    if (std::string(estimator) == "ekf") {
      EXPECT_EQ(warning, std::string::npos) << r.out;
    } else {
      EXPECT_EQ(r.out.find("warning: the gaussian ranging law with σ0 = 0.39 reads every range short"), warning) << r.out;
      EXPECT_EQ(r.out.find("warning", warning + 1), std::string::npos) << r.out;
    }
    EXPECT_TRUE(fs::exists(dir / "out" / "summary.json")) << r.out;
  }
  fs::remove_all(dir);
}

// A UAV 1 next to the user, whose launch bounds the frame's heading kReferenceWarningRatio
// times worse than auto's UAV (sim/reference.h): crlb, simulate and track warn, naming that
// UAV as listed and both bounds. With `reference: auto` none warns, and crlb says which UAV
// auto numbered 1.
TEST(Cli, WarnsOfAUavOneThatBoundsTheHeadingPoorly) {
  const fs::path dir = skein::test::fresh_dir("reference");
  fs::create_directories(dir);
  const std::string grid = "uavs:\n  start: {shape: grid, spacing: 5, count: 100, columns: 10}\n"
                           "  target: {shape: grid, spacing: 6, columns: 10}\n";
  const fs::path listed = dir / "listed.yaml", automatic = dir / "auto.yaml";
  std::ofstream(listed) << grid << "sensing: {max_range_m: 12}\n";
  std::ofstream(automatic) << grid << "  reference: auto\nsensing: {max_range_m: 12}\n";
  const std::string warning = "listed.yaml: warning: uavs.reference: UAV 1 (UAV 1 of the lists) bounds the frame's "
                              "heading at the launch to ";
  const std::string names = " of UAV 77 of the lists; `uavs.reference: auto` numbers it 1";
  const CliRun crlb = run("crlb " + listed.string());
  ASSERT_EQ(crlb.code, 0) << crlb.out;
  EXPECT_NE(crlb.out.find(warning), std::string::npos) << crlb.out;
  EXPECT_NE(crlb.out.find(names), std::string::npos) << crlb.out;
  const CliRun sim = run("simulate " + listed.string() + " --estimator ekf --trials 1 --steps 3 --threads 1 --no-plots "
                         "--out " + (dir / "out").string() + " --log " + (dir / "logs").string());
  ASSERT_EQ(sim.code, 0) << sim.out;
  EXPECT_NE(sim.out.find(warning), std::string::npos) << sim.out;
  const CliRun track = run("track " + (dir / "logs" / "trial-0000" / "measurements.csv").string() + " --scenario " +
                           listed.string() + " --no-plots --out " + (dir / "track").string());
  ASSERT_EQ(track.code, 0) << track.out;
  EXPECT_NE(track.out.find(warning), std::string::npos) << track.out;

  const CliRun chosen = run("crlb " + automatic.string());
  ASSERT_EQ(chosen.code, 0) << chosen.out;
  EXPECT_EQ(chosen.out.find("warning"), std::string::npos) << chosen.out;
  EXPECT_NE(chosen.out.find("(known; uavs.reference: auto numbers UAV 77 of the lists 1)"), std::string::npos)
      << chosen.out;
  const CliRun flown = run("simulate " + automatic.string() + " --trials 1 --steps 2 --no-plots --out " +
                           (dir / "out-auto").string());
  ASSERT_EQ(flown.code, 0) << flown.out;
  EXPECT_EQ(flown.out.find("warning"), std::string::npos) << flown.out;
  fs::remove_all(dir);
}

TEST(Cli, SimulateRefusesAnUnsafeScenarioBeforeRunning) {
  const fs::path dir = skein::test::fresh_dir("unsafe");
  fs::create_directories(dir);
  const fs::path f = dir / "unsafe.yaml";
  std::ofstream(f) << "uavs:\n  start: [[2, 0], [2, 0.3], [4, 0]]\n";
  const CliRun r = run("simulate " + f.string() + " --out " + (dir / "out").string());
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("uavs.start[1]"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("unsafe.yaml"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(dir / "out"));
  fs::remove_all(dir);
}

}  // namespace
