// `skein simulate --animate` and `skein track --animate`: flight.csv, the GIF's frames (read
// back with PIL), the formation RMSE of the last frame, the mp4 when ffmpeg is on PATH.
#include <gtest/gtest.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "cli/cli_run.h"
#include "test_util.h"

namespace fs = std::filesystem;

namespace {

using skein::test::CliRun;
using skein::test::run;

/// The cells of a CSV file's lines (header first).
std::vector<std::vector<std::string>> csv_cells(const fs::path& p) {
  std::ifstream is(p);
  std::vector<std::vector<std::string>> out;
  for (std::string line; std::getline(is, line);) {
    std::vector<std::string> cells;
    std::stringstream ss(line);
    for (std::string c; std::getline(ss, c, ',');) cells.push_back(c);
    if (!line.empty() && line.back() == ',') cells.emplace_back();
    out.push_back(cells);
  }
  return out;
}

std::size_t column(const std::vector<std::string>& header, const std::string& name) {
  for (std::size_t c = 0; c < header.size(); ++c)
    if (header[c] == name) return c;
  ADD_FAILURE() << "no column " << name;
  return 0;
}

/// The distinct k of flight.csv, in file order.
std::vector<int> frame_steps(const std::vector<std::vector<std::string>>& csv) {
  std::vector<int> ks;
  for (std::size_t r = 1; r < csv.size(); ++r) {
    const int k = std::stoi(csv[r][0]);
    if (ks.empty() || ks.back() != k) ks.push_back(k);
  }
  return ks;
}

/// The number of frames of a GIF, as PIL reads it (−1 on failure).
int gif_frames(const fs::path& gif) {
  const std::string cmd = "/usr/bin/python3 -c 'import sys; from PIL import Image; print(Image.open(sys.argv[1]).n_frames)' " +
                          gif.string() + " 2>&1";
  FILE* p = ::popen(cmd.c_str(), "r");
  if (!p) return -1;
  std::array<char, 256> buf{};
  const std::size_t n = std::fread(buf.data(), 1, buf.size() - 1, p);
  ::pclose(p);
  try {
    return std::stoi(std::string(buf.data(), n));
  } catch (...) {
    return -1;
  }
}

bool ffmpeg_on_path() { return std::system("command -v ffmpeg >/dev/null 2>&1") == 0; }

TEST(Film, SimulateAnimateWritesTheFramesTheOptionsSay) {
  const fs::path out = skein::test::fresh_dir("simulate");
  const CliRun r = run("simulate " + skein::test::shipped_path("paper-formation-nlos") +
                       " --trials 1 --steps 60 --animate --animate-every 7 --no-plots --out " + out.string());
  ASSERT_EQ(r.code, 0) << r.out;
  const auto csv = csv_cells(out / "flight.csv");
  ASSERT_GT(csv.size(), 1u);
  const auto& h = csv[0];
  EXPECT_EQ(h.front(), "k");
  EXPECT_EQ(h.back(), "formation_rmse_m");
  // k = 0, 7, …, 56 and the last step 60; ten nodes (user + 9 UAVs) per frame.
  const std::vector<int> expected{0, 7, 14, 21, 28, 35, 42, 49, 56, 60};
  EXPECT_EQ(frame_steps(csv), expected);
  EXPECT_EQ(csv.size(), 1 + expected.size() * 10);
  EXPECT_EQ(gif_frames(out / "flight.gif"), static_cast<int>(expected.size()));
  EXPECT_EQ(fs::exists(out / "flight.mp4"), ffmpeg_on_path());
  // The last frame's formation RMSE is the 1-trial run's RMSE at K (rmse.csv, 6 decimals).
  const auto rmse = csv_cells(out / "rmse.csv");
  ASSERT_EQ(rmse.back()[0], "60");
  const std::size_t c = column(h, "formation_rmse_m");
  EXPECT_NEAR(std::stod(csv.back()[c]), std::stod(rmse.back()[1]), 1e-6);
  // The paper's model keeps a covariance: every UAV row but UAV 1's (known) has an ellipse.
  const std::size_t major = column(h, "sigma_major_m");
  for (std::size_t row = 1; row < csv.size(); ++row) {
    const std::string& uav = csv[row][2];
    if (uav == "0") {
      EXPECT_TRUE(csv[row][major].empty());
    } else if (uav != "1") {
      EXPECT_GT(std::stod(csv[row][major]), 0.0) << "row " << row;
    }
  }
  // The default: frames every ⌈K/150⌉ steps — K = 320: every 3rd, 107 frames and K.
  const CliRun d = run("simulate " + skein::test::shipped_path("paper-formation-nlos") +
                       " --trials 1 --steps 320 --animate --no-plots --out " + out.string());
  ASSERT_EQ(d.code, 0) << d.out;
  const std::vector<int> ks = frame_steps(csv_cells(out / "flight.csv"));
  ASSERT_EQ(ks.size(), 108u);
  EXPECT_EQ(ks[1], 3);
  EXPECT_EQ(ks.back(), 320);
  EXPECT_EQ(gif_frames(out / "flight.gif"), 108);
  fs::remove_all(out);
}

// The film is part of the all-or-nothing output: when it cannot be drawn, nothing changes.
TEST(Film, AFilmThatCannotBeDrawnPublishesNothing) {
  const fs::path out = skein::test::fresh_dir("nothing");
  const std::string args = "simulate " + skein::test::shipped_path("paper-formation-los") + " --trials 1 --no-plots --animate --out " +
                           out.string() + " --steps ";
  const CliRun good = run(args + "12");
  ASSERT_EQ(good.code, 0) << good.out;
  const auto before = csv_cells(out / "flight.csv");
  const CliRun bad = run(args + "20", "SKEIN_PYTHON=/bin/false");
  EXPECT_NE(bad.code, 0) << bad.out;
  EXPECT_NE(bad.out.find("plotting flight failed"), std::string::npos) << bad.out;
  EXPECT_EQ(csv_cells(out / "flight.csv"), before);
  EXPECT_EQ(csv_cells(out / "rmse.csv").size(), 1u + 13u);
  fs::remove_all(out);
}

TEST(Film, TrackAnimateDrawsTheLogWithoutTruth) {
  const fs::path out = skein::test::fresh_dir("track");
  const fs::path logs = out / "logs";
  const CliRun sim = run("simulate " + skein::test::shipped_path("corridor-walk") + " --trials 1 --steps 330 --no-plots --log " +
                         logs.string() + " --out " + (out / "sim").string());
  ASSERT_EQ(sim.code, 0) << sim.out;
  const fs::path trial = logs / "trial-0000";
  const std::string common = "track " + (trial / "measurements.csv").string() + " --scenario " +
                             skein::test::shipped_path("corridor-walk") + " --commands " + (trial / "commands.csv").string() +
                             " --no-plots --animate";
  const CliRun t = run(common + " --animate-every 50 --out " + (out / "track").string());
  ASSERT_EQ(t.code, 0) << t.out;
  const auto csv = csv_cells(out / "track" / "flight.csv");
  const std::vector<int> expected{0, 50, 100, 150, 200, 250, 300, 330};
  EXPECT_EQ(frame_steps(csv), expected);
  EXPECT_EQ(gif_frames(out / "track" / "flight.gif"), static_cast<int>(expected.size()));
  const auto& h = csv[0];
  const std::size_t x = column(h, "x"), rmse = column(h, "formation_rmse_m"), major = column(h, "sigma_major_m");
  for (std::size_t row = 1; row < csv.size(); ++row) {
    EXPECT_TRUE(csv[row][x].empty()) << "a log has no truth (row " << row << ")";
    EXPECT_TRUE(csv[row][rmse].empty()) << "row " << row;
  }
  EXPECT_GT(std::stod(csv.back()[major]), 0.0);  // the EKF's covariance
  // The user walks: its position (the frame's origin) moves from frame to frame.
  const std::size_t xe = column(h, "x_est");
  EXPECT_NE(csv[1][xe], csv[csv.size() - 10][xe]);
  // Without --animate-every: an evenly spaced stride that keeps at most 152 frames.
  const CliRun d = run(common + " --out " + (out / "track-default").string());
  ASSERT_EQ(d.code, 0) << d.out;
  const std::vector<int> ks = frame_steps(csv_cells(out / "track-default" / "flight.csv"));
  ASSERT_GE(ks.size(), 3u);
  EXPECT_LE(ks.size(), 152u);
  EXPECT_EQ(ks.back(), 330);
  const int stride = ks[1];
  for (std::size_t i = 0; i + 1 < ks.size(); ++i) EXPECT_EQ(ks[i], static_cast<int>(i) * stride);
  EXPECT_GT(330 / (stride / 2) + 1, 151) << "a stride of " << stride << " keeps too few frames";
  EXPECT_EQ(gif_frames(out / "track-default" / "flight.gif"), static_cast<int>(ks.size()));
  fs::remove_all(out);
}

}  // namespace
