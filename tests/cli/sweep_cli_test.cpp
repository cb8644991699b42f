// End-to-end tests of `skein sweep`: the shipped Fig. 8 sweep prints the numbers of
// `skein reproduce --only fig8`; a bad sweep file is refused with exit 2 naming the key; a
// sweep interrupted with Ctrl-C (SIGINT) exits 130 and leaves nothing behind.
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "cli/cli_run.h"

namespace fs = std::filesystem;

namespace {

using skein::test::run;

const fs::path kFig8 = fs::path(SKEIN_SOURCE_DIR) / "scenarios" / "sweeps" / "fig8.yaml";

/// An empty directory for the test's outputs.
fs::path made_dir(const std::string& name) {
  const fs::path d = skein::test::fresh_dir("sweep-" + name);
  fs::create_directories(d);
  return d;
}

/// Rows of a CSV as column → cell maps.
std::vector<std::map<std::string, std::string>> csv_rows(const fs::path& p) {
  std::ifstream in(p);
  std::string line;
  std::vector<std::string> header;
  std::vector<std::map<std::string, std::string>> rows;
  auto split = [](const std::string& l) {
    std::vector<std::string> cells;
    std::stringstream ss(l);
    std::string c;
    while (std::getline(ss, c, ',')) cells.push_back(c);
    if (!l.empty() && l.back() == ',') cells.emplace_back();
    return cells;
  };
  if (std::getline(in, line)) header = split(line);
  while (std::getline(in, line)) {
    const auto cells = split(line);
    std::map<std::string, std::string> row;
    for (std::size_t i = 0; i < header.size() && i < cells.size(); ++i) row[header[i]] = cells[i];
    rows.push_back(row);
  }
  return rows;
}

TEST(SweepCli, Fig8SweepPrintsTheNumbersOfReproduce) {
  const fs::path d = made_dir("fig8");
  const auto sweep = run(fmt::format("sweep {} --trials 3 --no-plots --out {}", kFig8.string(), (d / "sweep").string()));
  ASSERT_EQ(sweep.code, 0) << sweep.out;
  const auto repro = run(fmt::format("reproduce --only fig8 --trials 3 --no-plots --out {}", (d / "repro").string()));
  ASSERT_EQ(repro.code, 0) << repro.out;
  const auto steps = csv_rows(d / "sweep" / "steps.csv");
  const auto ranging = csv_rows(d / "repro" / "fig8_ranging.csv");
  const auto bearing = csv_rows(d / "repro" / "fig8_bearing.csv");
  ASSERT_EQ(steps.size(), 20u * 1201u);
  int compared = 0;
  for (const auto& r : steps) {
    const bool is_ranging = r.at("sensing.model") == "ranging";
    const std::string los = r.at("scenario").find("nlos") != std::string::npos ? "nlos" : "los";
    const double sigma = std::stod(is_ranging ? r.at("sensing.ranging.sigma_sh_db") : r.at("sensing.bearing.sigma_deg"));
    const auto& table = is_ranging ? ranging : bearing;
    const std::size_t k = std::stoul(r.at("k"));
    ASSERT_LT(k, table.size());
    const std::string column = fmt::format("{}_{:g}", los, sigma);
    ASSERT_TRUE(table[k].count(column)) << column;
    EXPECT_EQ(fmt::format("{:.6f}", std::stod(r.at("rmse_m"))), table[k].at(column)) << column << " k=" << k;
    ++compared;
  }
  EXPECT_EQ(compared, 24020);
  fs::remove_all(d);
}

TEST(SweepCli, WritesTablesAndAFigurePerSweptKey) {
  const fs::path d = made_dir("figures");
  const fs::path file = d / "s.yaml";
  std::ofstream(file) << fmt::format(
      "scenario: {}\ntrials: 2\nset: {{simulation.steps: 30}}\n"
      "grid: {{sensing.ranging.sigma_sh_db: [1, 3], sensing.model: [ranging, bearing]}}\n",
      (fs::path(SKEIN_SOURCE_DIR) / "scenarios" / "paper-formation-los.yaml").string());
  const auto r = run(fmt::format("sweep {} --out {}", file.string(), (d / "out").string()));
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("s: 4 configuration(s)"), std::string::npos) << r.out;
  EXPECT_EQ(csv_rows(d / "out" / "summary.csv").size(), 4u);
  EXPECT_EQ(csv_rows(d / "out" / "steps.csv").size(), 4u * 31u);
  EXPECT_GT(fs::file_size(d / "out" / "sweep-sensing.ranging.sigma_sh_db.png"), 1000u);
  EXPECT_GT(fs::file_size(d / "out" / "sweep-sensing.model.png"), 1000u);
  fs::remove_all(d);
}

TEST(SweepCli, BadSweepFileIsRefusedNamingTheKey) {
  const fs::path d = made_dir("bad");
  const fs::path file = d / "bad.yaml";
  std::ofstream(file) << "scenario: " << (fs::path(SKEIN_SOURCE_DIR) / "scenarios" / "paper-formation-los.yaml").string()
                      << "\ngrid: {control.speed: [1, -1]}\n";
  const auto r = run(fmt::format("sweep {} --out {}", file.string(), (d / "out").string()));
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("bad.yaml: configuration 1 (control.speed=-1): control.speed:"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(d / "out"));
  fs::remove_all(d);
}

TEST(SweepCli, InterruptedSweepLeavesNothing) {
  const fs::path d = made_dir("interrupt");
  const std::string out = (d / "out").string();
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    std::freopen("/dev/null", "w", stdout);
    std::freopen("/dev/null", "w", stderr);
    ::execl(SKEIN_CLI, SKEIN_CLI, "sweep", kFig8.c_str(), "--no-plots", "--out", out.c_str(), nullptr);
    ::_exit(127);
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));  // the fig8 sweep takes far longer
  ::kill(pid, SIGINT);
  int status = 0;
  ::waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 130);
  EXPECT_TRUE(fs::is_empty(d)) << "something was written into " << d;
  fs::remove_all(d);
}

}  // namespace
