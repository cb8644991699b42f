// The streaming log readers (io/measurement_log.h): the writers' logs read back bit for bit,
// the format's leniencies (comments, blank lines, CRLF, a missing trailing los), every refusal
// with FILE:LINE, the column and what was expected, --skip-bad counting, and a 10⁷-line log
// read from a generator in constant memory.
#include "skein/io/measurement_log.h"

#include <gtest/gtest.h>

#include <charconv>
#include <cmath>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>
#include <streambuf>
#include <string>
#include <vector>

#include "skein/core/error.h"
#include "skein/io/readings.h"
#include "skein/io/scenario.h"

namespace skein {
namespace {

const char* kHead = "# skein measurements 1\nk,t_s,i,j,kind,value,los\n";
const char* kCommandHead = "# skein commands 1\nk,t_s,uav,dx_m,dy_m,dz_m\n";

Scenario log_scenario(const std::string& model = "ranging") {
  return parse_scenario("uavs:\n  start: [[2, 0], [2, -2], [2, 2], [4, 0]]\nsensing: {model: " + model + "}\n", "<test>");
}

std::vector<Epoch> read_all(const std::string& text, const std::string& model = "ranging", bool skip_bad = false,
                            SkippedLines* skipped = nullptr) {
  std::istringstream in(text);
  LogReaderOptions o;
  o.skip_bad = skip_bad;
  MeasurementLogReader log(in, "m.csv", ReadingsModel::from(log_scenario(model)), o);
  std::vector<Epoch> epochs;
  for (Epoch e; log.next(e);) epochs.push_back(e);
  if (skipped) *skipped = log.skipped();
  return epochs;
}

const char* kTimedHead = "# skein measurements 3\nt_s,i,j,kind,value,los,sigma\n";

/// An asynchronous log's epochs, read at each time stamp (window 0) or in windows.
std::vector<Epoch> read_timed(const std::string& body, double window_s = 0.0, bool skip_bad = false,
                              SkippedLines* skipped = nullptr) {
  std::istringstream in(kTimedHead + body);
  LogReaderOptions o;
  o.window_s = window_s;
  o.skip_bad = skip_bad;
  MeasurementLogReader log(in, "m.csv", ReadingsModel::from(log_scenario()), o);
  EXPECT_TRUE(log.asynchronous());
  std::vector<Epoch> epochs;
  for (Epoch e; log.next(e);) epochs.push_back(e);
  if (skipped) *skipped = log.skipped();
  return epochs;
}

/// The InputError of reading `text` strictly ("" if it reads).
std::string log_refusal(const std::string& text, const std::string& model = "ranging") {
  try {
    read_all(text, model);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(MeasurementLogReader, ReadsBackWhatTheWriterWroteBitForBit) {
  const Scenario s = log_scenario("hybrid");
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n01;
  std::vector<Received> written;
  std::vector<RelativeFrame> frames;
  std::ostringstream out;
  MeasurementLogWriter w(out);
  for (int k = 0; k < 20; ++k) {
    Received z;
    for (int a = 0; a <= 4; ++a)
      for (int b = a + 1; b <= 4; ++b)
        if (rng() % 4 != 0) z.links.push_back({a, b, rng() % 2 ? std::nullopt : std::optional<bool>(rng() % 2 == 0), std::nullopt});
    const auto l = static_cast<Eigen::Index>(z.links.size());
    z.range = Eigen::VectorXd::NullaryExpr(l, [&] { return std::exp(n01(rng)); });
    z.bearing = Eigen::MatrixXd::NullaryExpr(1, l, [&] { return std::remainder(n01(rng) * 3.0, 6.283185307179586); });
    RelativeFrame f;
    f.origin = Vec::NullaryExpr(2, [&] { return n01(rng) * 100.0; });
    const double a = n01(rng);
    f.rotation.resize(2, 2);
    f.rotation << std::cos(a), std::sin(a), -std::sin(a), std::cos(a);
    w.write(k * 3, 0.1 * k, z, 2.0 + n01(rng) * 1e-3, f);
    written.push_back(z);
    frames.push_back(f);
  }
  std::istringstream in(out.str());
  MeasurementLogReader log(in, "m.csv", ReadingsModel::from(s));
  Epoch e;
  for (std::size_t k = 0; k < written.size(); ++k) {
    ASSERT_TRUE(log.next(e));
    EXPECT_EQ(e.k, static_cast<int>(3 * k));
    EXPECT_EQ(e.t_s, 0.1 * static_cast<double>(k));
    ASSERT_EQ(e.z.links.size(), written[k].links.size());
    for (std::size_t l = 0; l < e.z.links.size(); ++l) {
      EXPECT_EQ(e.z.links[l].i, written[k].links[l].i);
      EXPECT_EQ(e.z.links[l].j, written[k].links[l].j);
      EXPECT_EQ(e.z.links[l].reported_los, written[k].links[l].reported_los);
    }
    EXPECT_EQ(e.z.range, written[k].range);
    EXPECT_EQ(e.z.bearing, written[k].bearing);
    EXPECT_EQ(e.frame.origin, frames[k].origin);
    EXPECT_EQ(e.frame.rotation, frames[k].rotation);
  }
  EXPECT_FALSE(log.next(e));
  EXPECT_EQ(log.epochs(), 20);
  EXPECT_EQ(log.skipped().count, 0);
}

TEST(MeasurementLogReader, CommentsBlankLinesCrlfAndAMissingLosField) {
  const std::vector<Epoch> e = read_all(std::string(kHead) +
                                        "# a comment\n"
                                        "\n"
                                        "0,0,2,1,range_m,4.5,\r\n"
                                        "0,0,3,1,range_m,2.5,nlos\r\n"
                                        "0, 0 ,0,2,range_m,+1.5\n"
                                        "# between epochs\n"
                                        "1,0.1,2,1,range_m,4.25,los");  // no final newline
  ASSERT_EQ(e.size(), 2u);
  ASSERT_EQ(e[0].z.links.size(), 3u);
  EXPECT_EQ(e[0].z.range[0], 4.5);
  EXPECT_EQ(e[0].z.links[1].reported_los, std::optional<bool>(false));
  EXPECT_EQ(e[0].z.range[2], 1.5);
  EXPECT_FALSE(e[0].z.links[2].reported_los);
  EXPECT_EQ(e[1].z.range[0], 4.25);
  EXPECT_EQ(e[1].z.links[0].reported_los, std::optional<bool>(true));
}

// The (0, 1) range stands in for the baseline only when positive: a gaussian-law reading of
// 0 m or less is kept as a range, and the epoch keeps the previous baseline (the launch's 2 m
// here), so its frame is defined (found by the log fuzzer).
// Version 2: a range's own σ in the sigma column reaches the estimator's input; version 1
// (kHead) has none.
TEST(MeasurementLogReader, VersionTwoCarriesEachRangesOwnSigma) {
  const char* head = "# skein measurements 2\nk,t_s,i,j,kind,value,los,sigma\n";
  const std::vector<Epoch> e = read_all(std::string(head) +
                                        "0,0,2,1,range_m,4.5,,0.12\n"
                                        "0,0,3,1,range_m,2.5,nlos,\n"
                                        "0,0,3,2,range_m,2.25\n");
  ASSERT_EQ(e.size(), 1u);
  ASSERT_EQ(e[0].z.links.size(), 3u);
  EXPECT_EQ(e[0].z.links[0].sigma_m, std::optional<double>(0.12));
  EXPECT_FALSE(e[0].z.links[1].sigma_m);
  EXPECT_FALSE(e[0].z.links[2].sigma_m);
  EXPECT_EQ(e[0].z.links[1].reported_los, std::optional<bool>(false));
  struct Case {
    std::string lines, model, where, text;
  };
  const std::vector<Case> bad = {
      {"0,0,2,1,range_m,1,,x\n", "ranging", "m.csv:3: sigma: ", "expected an empty field or a standard deviation"},
      {"0,0,2,1,range_m,1,,0\n", "ranging", "m.csv:3: sigma: ", "greater than 0, got 0"},
      {"0,0,2,1,range_m,1,,-0.1\n", "ranging", "m.csv:3: sigma: ", "greater than 0"},
      {"0,0,2,1,range_m,1,,inf\n", "ranging", "m.csv:3: sigma: ", "greater than 0"},
      {"0,0,2,1,azimuth_rad,1,,0.1\n", "bearing", "m.csv:3: sigma: ", "only a range_m reading (m) or a velocity row (m/s) carries a sigma, got one on a row of kind azimuth_rad"},
      {"0,0,0,1,baseline_m,2,,0.1\n", "ranging", "m.csv:3: sigma: ", "got one on a row of kind baseline_m"},
      {"0,0,2,1,range_m,1,,0.1,9\n", "ranging", "m.csv:3: ", "expected 8 comma-separated fields"},
  };
  for (const Case& c : bad) {
    const std::string what = log_refusal(head + c.lines, c.model);
    EXPECT_EQ(what.find(c.where), 0u) << what << "\n  expected at " << c.where;
    EXPECT_NE(what.find(c.text), std::string::npos) << what << "\n  expected: " << c.text;
  }
  // A version-1 line has no eighth field.
  EXPECT_NE(log_refusal(std::string(kHead) + "0,0,2,1,range_m,1,,0.1\n").find("m.csv:3: expected 7 comma-separated fields"),
            std::string::npos);
}

TEST(MeasurementLogReader, ANonPositiveRangeToUavOneKeepsThePreviousBaseline) {
  const std::vector<Epoch> e = read_all(std::string(kHead) +
                                        "0,0,1,0,range_m,0,\n"
                                        "0,0,2,1,range_m,2.5,\n"
                                        "1,0.1,0,1,range_m,-0.5,\n"
                                        "2,0.2,0,1,range_m,2.25,\n");
  ASSERT_EQ(e.size(), 3u);
  EXPECT_EQ(e[0].baseline_m, 2.0);
  EXPECT_EQ(e[0].z.range[0], 0.0);
  EXPECT_EQ(e[1].baseline_m, 2.0);
  EXPECT_EQ(e[1].z.range[0], -0.5);
  EXPECT_EQ(e[2].baseline_m, 2.25);
}

TEST(MeasurementLogReader, AnAsynchronousLogIsOneEpochPerTimeStampAndBothDirectionsAreTwoReadings) {
  // Both directions of (2, 1) at one time: two epochs at that time; a pose and a baseline
  // alone are carried to the next reading, not an epoch of their own.
  const std::vector<Epoch> e = read_timed(
      "0.00,2,1,range_m,2.0,,\n"
      "0.00,1,2,range_m,2.2,,0.1\n"
      "0.00,3,0,range_m,3.0,,\n"
      "0.04,0,1,baseline_m,2.5,,\n"
      "0.05,4,3,range_m,1.5,nlos,\n");
  ASSERT_EQ(e.size(), 3u);
  EXPECT_EQ(e[0].k, 0);
  EXPECT_EQ(e[1].k, 1);
  EXPECT_EQ(e[0].t_s, 0.0);
  EXPECT_EQ(e[1].t_s, 0.0);
  ASSERT_EQ(e[0].z.links.size(), 1u);
  ASSERT_EQ(e[1].z.links.size(), 2u);  // (1, 2) again, then (0, 3) at the same time
  EXPECT_EQ(e[0].z.range[0], 2.0);
  EXPECT_EQ(e[1].z.range[0], 2.2);
  EXPECT_EQ(e[1].z.links[0].sigma_m, 0.1);
  EXPECT_EQ(e[2].t_s, 0.05);
  EXPECT_EQ(e[2].k, 3);  // the baseline's run was epoch 2
  EXPECT_EQ(e[2].baseline_m, 2.5);
  EXPECT_EQ(e[2].z.links[0].reported_los, false);
}

TEST(MeasurementLogReader, AnAsynchronousLogInWindowsMergesEachPairsRanges) {
  // Window 0.1 s from t₀ = 1: (1, 2) three times with σ in the first window → the
  // inverse-variance mean; (3, 0) twice without σ → their mean, no σ; the next window at 1.2.
  const std::vector<Epoch> e = read_timed(
      "1.00,2,1,range_m,2.0,,0.1\n"
      "1.02,1,2,range_m,2.3,,0.2\n"
      "1.03,3,0,range_m,3.0,,\n"
      "1.05,0,3,range_m,3.4,,\n"
      "1.09,2,1,range_m,2.1,,0.1\n"
      "1.25,4,1,range_m,1.0,,\n",
      0.1);
  ASSERT_EQ(e.size(), 2u);
  EXPECT_EQ(e[0].k, 0);
  EXPECT_EQ(e[0].t_s, 1.0);
  ASSERT_EQ(e[0].z.links.size(), 2u);
  const double w1 = 100.0, w2 = 25.0;
  EXPECT_NEAR(e[0].z.range[0], (w1 * 2.0 + w2 * 2.3 + w1 * 2.1) / (2 * w1 + w2), 1e-12);
  EXPECT_NEAR(*e[0].z.links[0].sigma_m, 1.0 / std::sqrt(2 * w1 + w2), 1e-12);
  EXPECT_NEAR(e[0].z.range[1], 3.2, 1e-12);
  EXPECT_FALSE(e[0].z.links[1].sigma_m.has_value());
  EXPECT_EQ(e[1].k, 2);
  EXPECT_NEAR(e[1].t_s, 1.2, 1e-12);
}

TEST(MeasurementLogReader, AnAsynchronousLogRefusesTimeGoingBackwardsAndAWindowOnEpochs) {
  std::string what;
  try {
    read_timed("0.5,2,1,range_m,2.0,,\n0.4,3,1,range_m,2.0,,\n");
  } catch (const InputError& x) {
    what = x.what();
  }
  EXPECT_NE(what.find("m.csv:4: t_s: time going backwards: t_s = 0.4 after 0.5"), std::string::npos) << what;
  SkippedLines skipped;
  EXPECT_EQ(read_timed("0.5,2,1,range_m,2.0,,\n0.4,3,1,range_m,2.0,,\n0.6,3,1,range_m,2.0,,\n", 0.0, true, &skipped).size(), 2u);
  EXPECT_EQ(skipped.count, 1);
  // Conflicting verdicts on one pair in one window.
  try {
    what.clear();
    read_timed("0.0,2,1,range_m,2.0,los,\n0.01,1,2,range_m,2.0,nlos,\n", 0.1);
  } catch (const InputError& x) {
    what = x.what();
  }
  EXPECT_NE(what.find("m.csv:4: los: conflicting LOS flags: the pair (1, 2)"), std::string::npos) << what;
  std::istringstream in(std::string(kHead) + "0,0,2,1,range_m,2,\n");
  LogReaderOptions o;
  o.window_s = 0.1;
  try {
    what.clear();
    MeasurementLogReader log(in, "m.csv", ReadingsModel::from(log_scenario()), o);
  } catch (const InputError& x) {
    what = x.what();
  }
  EXPECT_NE(what.find("m.csv: a window of 0.1 s bins an asynchronous log (version 3"), std::string::npos) << what;
}

TEST(MeasurementLogReader, RefusesAFileThatIsNotALogOfThisVersion) {
  EXPECT_NE(log_refusal("").find("m.csv: empty file; expected a measurement log starting with `# skein measurements 2`"),
            std::string::npos);
  EXPECT_NE(log_refusal("# skein measurements 4\nk,t_s,i,j,kind,value,los,sigma\n").find("m.csv:1: unsupported version `4`"),
            std::string::npos);
  // Each version with its own header: version 1 has no sigma column, version 2 has it.
  EXPECT_NE(log_refusal("# skein measurements 2\nk,t_s,i,j,kind,value,los\n").find("m.csv:2: expected the header"),
            std::string::npos);
  EXPECT_NE(log_refusal("# skein measurements 1\nk,t_s,i,j,kind,value,los,sigma\n").find("m.csv:2: expected the header"),
            std::string::npos);
  EXPECT_NE(log_refusal("k,t_s,i,j,kind,value,los\n").find("m.csv:1: expected the version line"), std::string::npos);
  EXPECT_NE(log_refusal("# skein measurements 1\nk,t,i,j,kind,value,los\n").find("m.csv:2: expected the header"),
            std::string::npos);
  EXPECT_NE(log_refusal("# skein measurements 1\n").find("ends before the header"), std::string::npos);
  // Even a lenient reader refuses these: they are no logs.
  EXPECT_THROW(read_all("# skein commands 1\nk,t_s,uav,dx_m,dy_m,dz_m\n", "ranging", true), InputError);
}

TEST(MeasurementLogReader, EveryBadLineNamesFileLineColumnAndWhatWasExpected) {
  struct Case {
    std::string lines, where, text;
  };
  const std::vector<Case> cases = {
      {"0,0,2,1,range_m\n", "m.csv:3: ", "expected 7 comma-separated fields (k,t_s,i,j,kind,value,los), got 5"},
      {"0,0,2,1,range_m,1,,\n", "m.csv:3: ", "got 8"},
      {"x,0,2,1,range_m,1,\n", "m.csv:3: k: ", "expected an epoch number"},
      {"-1,0,2,1,range_m,1,\n", "m.csv:3: k: ", "expected an epoch number"},
      {"0,now,2,1,range_m,1,\n", "m.csv:3: t_s: ", "expected a time in s, got `now`"},
      {"0,0,2.5,1,range_m,1,\n", "m.csv:3: i: ", "expected a node id 0..4"},
      {"0,0,2,1,range,1,\n", "m.csv:3: kind: ", "unknown kind `range`; expected one of range_m, rss_dbm"},
      {"0,0,2,1,range_m,1m,\n", "m.csv:3: value: ", "expected a number, got `1m`"},
      {"0,0,2,1,range_m,1,yes\n", "m.csv:3: los: ", "expected an empty field, 1 or los, 0 or nlos, got `yes`"},
      {"0,0,7,1,range_m,1,\n", "m.csv:3: i: ", "unknown node id 7"},
      {"0,0,2,1,range_m,nan,\n", "m.csv:3: value: ", "finite"},
      {"0,0,2,1,range_m,inf,\n", "m.csv:3: value: ", "finite"},
      {"0,0,2,1,range_m,1,\n0,0,1,2,range_m,1,\n", "m.csv:4: kind: ", "duplicate pair"},
      {"0,0,2,1,range_m,1,\n0,0.5,3,1,range_m,1,\n", "m.csv:4: t_s: ", "expected t_s = 0 on every line of epoch k = 0"},
      {"1,0,2,1,range_m,1,\n0,0,3,1,range_m,1,\n", "m.csv:4: k: ", "epoch going backwards: k = 0 after epoch k = 1"},
      {"0,0,2,1,range_m,1,\n1,1,2,1,range_m,1,\n0,2,2,1,range_m,1,\n", "m.csv:5: k: ", "epoch going backwards"},
      {"0,1,2,1,range_m,1,\n1,0.5,2,1,range_m,1,\n", "m.csv:4: t_s: ", "time going backwards"},
      {"0,0,2,1,azimuth_deg,10,\n", "m.csv:3: kind: ", "ranges only"},
  };
  for (const Case& c : cases) {
    const std::string what = log_refusal(kHead + c.lines);
    EXPECT_EQ(what.find(c.where), 0u) << what << "\n  expected at " << c.where;
    EXPECT_NE(what.find(c.text), std::string::npos) << what << "\n  expected: " << c.text;
  }
  // An incomplete hybrid pair is located at its first line.
  const std::string incomplete = log_refusal(std::string(kHead) + "0,0,3,1,range_m,1,\n0,0,2,1,range_m,1,\n"
                                                              "0,0,2,1,azimuth_rad,1,\n",
                                         "hybrid");
  EXPECT_EQ(incomplete.find("m.csv:3: incomplete pair: (1, 3)"), 0u) << incomplete;
  // A line beyond the length limit.
  EXPECT_NE(log_refusal(kHead + std::string(5000, '0') + "\n").find("m.csv:3: line longer than 4096 bytes"),
            std::string::npos);
}

TEST(MeasurementLogReader, SkipBadCountsTheSkippedLinesAndKeepsTheRest) {
  SkippedLines skipped;
  const std::vector<Epoch> e = read_all(std::string(kHead) +
                                            "0,0,2,1,range_m,4.5,\n"       // 3 kept
                                            "0,0,2,1,range_m,4.6,\n"       // 4 duplicate
                                            "0,0,9,1,range_m,4.6,\n"       // 5 unknown id
                                            "0,0,3,1,range_m,nan,\n"       // 6 not finite
                                            "0,0,3,1,range_m,2,\n"         // 7 kept
                                            "garbage\n"                    // 8 malformed
                                            "0,0.5,4,1,range_m,2,\n"       // 9 other time
                                            "2,0.2,2,1,range_m,4.25,\n"    // 10 epoch 2
                                            "1,0.3,2,1,range_m,4.25,\n"    // 11 backwards
                                            "1,0.3,3,1,range_m,4.25,\n"    // 12 backwards
                                            "3,0.3,2,1,range_m," + std::string(5000, '1') + "\n"  // 13 too long
                                            "3,0.3,3,1,range_m,1,\n",      // 14 epoch 3
                                        "ranging", true, &skipped);
  ASSERT_EQ(e.size(), 3u);
  EXPECT_EQ(e[0].z.links.size(), 2u);
  EXPECT_EQ(e[0].z.range[1], 2.0);
  EXPECT_EQ(e[1].k, 2);
  EXPECT_EQ(e[2].k, 3);
  ASSERT_EQ(e[2].z.links.size(), 1u);
  EXPECT_EQ(e[2].z.links[0].j, 3);
  EXPECT_EQ(skipped.count, 8);
  ASSERT_EQ(skipped.reasons.size(), 8u);
  EXPECT_EQ(skipped.reasons[0].find("m.csv:4: kind: duplicate pair"), 0u) << skipped.reasons[0];
  EXPECT_EQ(skipped.reasons[3].find("m.csv:8: expected 7 comma-separated fields"), 0u) << skipped.reasons[3];
  EXPECT_EQ(skipped.reasons[7].find("m.csv:13: line longer"), 0u) << skipped.reasons[7];
  // An incomplete pair: all its lines skipped, its reason kept once.
  const std::vector<Epoch> h = read_all(std::string(kHead) + "0,0,3,1,range_m,1,\n0,0,2,1,range_m,1,\n"
                                                              "0,0,2,1,azimuth_rad,1,\n0,0,1,3,rss_dbm,-3,\n",
                                        "hybrid", true, &skipped);
  ASSERT_EQ(h.size(), 1u);
  EXPECT_EQ(h[0].z.links.size(), 1u);
  EXPECT_EQ(skipped.count, 2);  // the rss line for want of a calibration, the range of (1, 3)
  ASSERT_EQ(skipped.reasons.size(), 2u);
  EXPECT_EQ(skipped.reasons[1].find("m.csv:3: incomplete pair: (1, 3)"), 0u) << skipped.reasons[1];
}

TEST(MeasurementLogReader, OpensFilesAndNamesTheOnesItCannot) {
  const std::filesystem::path file = std::filesystem::temp_directory_path() / "skein-readings-test.csv";
  {
    std::ofstream out(file);
    out << kHead << "0,0,2,1,range_m,1,\n";
  }
  MeasurementLogReader log(file, ReadingsModel::from(log_scenario()));
  Epoch e;
  EXPECT_TRUE(log.next(e));
  EXPECT_FALSE(log.next(e));
  std::filesystem::remove(file);
  try {
    MeasurementLogReader missing(file, ReadingsModel::from(log_scenario()));
    ADD_FAILURE() << "opened a missing file";
  } catch (const InputError& err) {
    EXPECT_NE(std::string(err.what()).find("cannot open"), std::string::npos) << err.what();
  }
}

TEST(CommandLogReader, ReadsBackWhatTheWriterWroteAndZeroStepsForMissingRows) {
  std::ostringstream out;
  CommandLogWriter w(out);
  Points u(2, 4);
  u << 0.1, -0.2, 0.3, 1e-300, 0.5, 0.6, -0.7, 0.8;
  const Vec user = (Vec(2) << 0.01, -0.02).finished();
  w.write(0, 0.0, u, &user);
  w.write(1, 0.1, u);
  std::istringstream in(out.str() + "5,0.5,3,1,2,\n");
  CommandLogReader log(in, "c.csv", 2, 4);
  CommandEpoch c;
  ASSERT_TRUE(log.next(c));
  EXPECT_EQ(c.k, 0);
  EXPECT_EQ(c.steps, u);
  ASSERT_TRUE(c.user_step);
  EXPECT_EQ(*c.user_step, user);
  ASSERT_TRUE(log.next(c));
  EXPECT_EQ(c.t_s, 0.1);
  EXPECT_FALSE(c.user_step);
  ASSERT_TRUE(log.next(c));
  EXPECT_EQ(c.k, 5);
  Points expected = Points::Zero(2, 4);
  expected.col(2) << 1.0, 2.0;
  EXPECT_EQ(c.steps, expected);
  EXPECT_FALSE(log.next(c));
}

TEST(CommandLogReader, RefusesBadLinesWithFileLineAndColumn) {
  struct Case {
    std::string lines, where, text;
  };
  const std::vector<Case> cases = {
      {"0,0,5,1,2,\n", "c.csv:3: uav: ", "expected 0 (the user's own step) or a UAV id 1..4"},
      {"0,0,1,1,nan,\n", "c.csv:3: dy_m: ", "finite step"},
      {"0,0,1,1,2,3\n", "c.csv:3: dz_m: ", "empty dz_m in 2-D"},
      {"0,0,1,1\n", "c.csv:3: ", "expected 6 comma-separated fields"},
      {"0,0,1,1,2,\n0,0,1,1,2,\n", "c.csv:4: uav: ", "duplicate row"},
      {"1,0,1,1,2,\n0,0,2,1,2,\n", "c.csv:4: k: ", "epoch going backwards"},
  };
  for (const Case& c : cases) {
    std::string what;
    try {
      std::istringstream in(kCommandHead + c.lines);
      CommandLogReader log(in, "c.csv", 2, 4);
      for (CommandEpoch e; log.next(e);) {
      }
    } catch (const InputError& e) {
      what = e.what();
    }
    EXPECT_EQ(what.find(c.where), 0u) << what << "\n  expected at " << c.where;
    EXPECT_NE(what.find(c.text), std::string::npos) << what << "\n  expected: " << c.text;
  }
  std::istringstream in(std::string(kCommandHead) + "0,0,5,1,2,\n0,0,1,1,2,\n");
  LogReaderOptions o;
  o.skip_bad = true;
  CommandLogReader log(in, "c.csv", 2, 4, o);
  CommandEpoch e;
  ASSERT_TRUE(log.next(e));
  EXPECT_EQ(e.steps(1, 0), 2.0);
  EXPECT_EQ(log.skipped().count, 1);
}

/// A measurement log of `lines` lines made on the fly, one epoch at a time (9 UAVs, every pair
/// ranging, then the baseline and the pose): nothing of it is ever stored whole.
class GeneratedLog : public std::streambuf {
 public:
  explicit GeneratedLog(long long lines) : remaining_(lines) {
    for (int a = 0; a <= 9; ++a)
      for (int b = a + 1; b <= 9; ++b) {
        char value[32];
        *std::to_chars(value, value + sizeof value - 1, 1.0 + 0.001 * (a + b)).ptr = '\0';
        char row[64];
        std::snprintf(row, sizeof row, ",%d,%d,range_m,%s,\n", b, a, value);
        rows_.emplace_back(row);
      }
    for (const char* row : {",0,1,baseline_m,2,\n", ",0,0,origin_x_m,0,\n", ",0,0,origin_y_m,0,\n", ",0,0,axis_x_x,1,\n",
                            ",0,0,axis_x_y,0,\n"})
      rows_.emplace_back(row);
    text_ = kHead;
    setg(text_.data(), text_.data(), text_.data() + text_.size());
  }
  long long epochs() const { return k_; }

 protected:
  int_type underflow() override {
    if (remaining_ <= 0) return traits_type::eof();
    text_.clear();
    char prefix[64];
    char* p = std::to_chars(prefix, prefix + 32, k_).ptr;
    *p++ = ',';
    p = std::to_chars(p, prefix + sizeof prefix, 0.1 * static_cast<double>(k_)).ptr;
    for (std::size_t r = 0; r < rows_.size() && remaining_ > 0; ++r, --remaining_) {
      text_.append(prefix, p);
      text_ += rows_[r];
    }
    ++k_;
    setg(text_.data(), text_.data(), text_.data() + text_.size());
    return traits_type::to_int_type(text_[0]);
  }

 private:
  long long remaining_;
  long long k_ = 0;
  std::vector<std::string> rows_;  ///< each line of an epoch after its "k,t_s"
  std::string text_;
};

#if defined(__SANITIZE_ADDRESS__)
constexpr bool kAddressSanitizer = true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
constexpr bool kAddressSanitizer = true;
#else
constexpr bool kAddressSanitizer = false;
#endif
#else
constexpr bool kAddressSanitizer = false;
#endif

/// The process's resident set [kB] (Linux /proc/self/status VmRSS).
long resident_kb() {
  std::ifstream status("/proc/self/status");
  std::string key;
  long kb = -1;
  while (status >> key) {
    if (key == "VmRSS:") {
      status >> kb;
      break;
    }
    status.ignore(std::numeric_limits<std::streamsize>::max(), '\n');
  }
  return kb;
}

// 10⁷ lines (≈ 0.5 GB of text) read in constant memory: the resident set does not grow with
// the log (it would by the log's size if lines or epochs were kept). Prints the read rate.
TEST(MeasurementLogReader, TenMillionLinesInConstantMemory) {
  constexpr long long kLines = 10'000'000;
  const Scenario s = parse_scenario("uavs:\n  start: {shape: grid, spacing: 2, count: 9}\n", "<generated>");
  GeneratedLog generator(kLines);
  std::istream in(&generator);
  MeasurementLogReader log(in, "<generated>", ReadingsModel::from(s));
  Epoch e;
  long long links = 0;
  // Warm up (the first epochs size the reused storage), then measure.
  for (int n = 0; n < 100 && log.next(e); ++n) links += static_cast<long long>(e.z.links.size());
  const long before = resident_kb();
  const auto t0 = std::chrono::steady_clock::now();
  long long epochs = 100;
  while (log.next(e)) {
    links += static_cast<long long>(e.z.links.size());
    ++epochs;
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const long after = resident_kb();
  EXPECT_EQ(log.lines(), kLines + 2);
  EXPECT_EQ(epochs, generator.epochs());
  EXPECT_EQ(links, epochs * 45 - (kLines % 50 == 0 ? 0 : 45));
  EXPECT_EQ(log.skipped().count, 0);
  ASSERT_GT(before, 0);
  // AddressSanitizer keeps freed blocks in its quarantine (up to 256 MB), so there the resident
  // set grows with the allocations made, not with what is kept: the bound is checked without it.
  if (!kAddressSanitizer) {
    EXPECT_LT(after - before, 4 * 1024) << "resident set grew from " << before << " kB to " << after << " kB";
  }
  std::printf("[ rate     ] %lld lines in %.2f s: %.2f M lines/s (%lld epochs); resident %ld → %ld kB\n", kLines, seconds,
              static_cast<double>(kLines) / seconds / 1e6, epochs, before, after);
}

}  // namespace
}  // namespace skein
