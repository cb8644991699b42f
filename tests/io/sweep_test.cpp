// Sweep files (docs/sweeps.md): the expansion of grids into configurations, the order in
// which overrides apply, and an InputError naming the file, the key and the configuration for
// every kind of bad input.
#include "skein/io/sweep.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <string>

namespace skein {
namespace {

namespace fs = std::filesystem;

const fs::path kScenarios = fs::path(SKEIN_SOURCE_DIR) / "scenarios";

SweepPlan parse(const std::string& text) { return parse_sweep(text, "test.yaml", kScenarios); }

/// The InputError of parsing `text` (fails the test when there is none).
InputError sweep_error(const std::string& text) {
  try {
    parse(text);
  } catch (const InputError& e) {
    return e;
  }
  ADD_FAILURE() << "no InputError for:\n" << text;
  return InputError("", "", "");
}

TEST(SweepFile, GridIsTheCartesianProductLastKeyFastest) {
  const SweepPlan p = parse(
      "scenario: paper-formation-los.yaml\n"
      "grid:\n"
      "  sensing.model: [ranging, bearing]\n"
      "  simulation.seed: [1, 2, 3]\n");
  EXPECT_EQ(p.name, "test");
  ASSERT_EQ(p.keys, (std::vector<std::string>{"sensing.model", "simulation.seed"}));
  ASSERT_EQ(p.configurations.size(), 6u);
  const std::vector<std::vector<std::string>> expected = {{"ranging", "1"}, {"ranging", "2"}, {"ranging", "3"},
                                                          {"bearing", "1"}, {"bearing", "2"}, {"bearing", "3"}};
  for (std::size_t c = 0; c < 6; ++c) {
    EXPECT_EQ(p.configurations[c].index, static_cast<int>(c));
    EXPECT_EQ(p.configurations[c].values, expected[c]);
    const Scenario s = configuration_scenario(p.configurations[c]);
    EXPECT_EQ(s.sensing.model, c < 3 ? SensingModel::ranging : SensingModel::bearing);
    EXPECT_EQ(s.simulation.seed, c % 3 + 1);
    EXPECT_EQ(s.name, "paper-formation-los");  // the base's name (its file name)
  }
}

TEST(SweepFile, GridsFollowEachOtherAndKeysAreTheirUnion) {
  const SweepPlan p = parse(
      "scenario: paper-formation-los.yaml\n"
      "grids:\n"
      "  - {sensing.ranging.sigma_sh_db: [0.5, 1.5]}\n"
      "  - {sensing.bearing.sigma_deg: [5], scenario: [paper-formation-nlos.yaml]}\n");
  ASSERT_EQ(p.keys, (std::vector<std::string>{"sensing.ranging.sigma_sh_db", "sensing.bearing.sigma_deg", "scenario"}));
  ASSERT_EQ(p.configurations.size(), 3u);
  EXPECT_EQ(p.configurations[1].values, (std::vector<std::string>{"1.5", "", ""}));
  EXPECT_EQ(p.configurations[2].values, (std::vector<std::string>{"", "5", "paper-formation-nlos.yaml"}));
  EXPECT_DOUBLE_EQ(configuration_scenario(p.configurations[1]).sensing.ranging.sigma_sh_db, 1.5);
  const Scenario nlos = configuration_scenario(p.configurations[2]);
  EXPECT_EQ(nlos.name, "paper-formation-nlos");
  EXPECT_FALSE(nlos.obstacles.empty());
  EXPECT_DOUBLE_EQ(nlos.sensing.bearing.sigma_deg, 5.0);
}

TEST(SweepFile, TrialsThenSetThenGrid) {
  const SweepPlan p = parse(
      "scenario: paper-formation-los.yaml\n"
      "trials: 7\n"
      "set: {simulation.trials: 9, control.policy: paper, simulation.steps: 50}\n"
      "grid: {simulation.steps: [20, 30]}\n");
  const Scenario a = configuration_scenario(p.configurations[0]);
  EXPECT_EQ(a.simulation.trials, 9);   // set wins over trials
  EXPECT_EQ(a.simulation.steps, 20);   // the grid wins over set
  EXPECT_EQ(a.control.policy, ControlPolicy::paper);
}

TEST(SweepFile, SetsNewKeysAndWholeValues) {
  const SweepPlan p = parse(
      "scenario: paper-formation-los.yaml\n"
      "grid:\n"
      "  sensing.max_range_m: [40]\n"
      "  uavs.target: [{shape: circle, radius: 30}]\n");
  EXPECT_EQ(p.configurations[0].values[1], "{shape: circle, radius: 30}");
  const Scenario s = configuration_scenario(p.configurations[0]);
  EXPECT_DOUBLE_EQ(s.sensing.max_range_m, 40.0);
  EXPECT_NEAR(s.target.col(0).norm(), 30.0, 1e-12);
}

TEST(SweepFile, SweepsTheSwarmSizeOfAGenerator) {
  const SweepPlan p = parse("scenario: swarm-1000.yaml\ngrid: {uavs.start.count: [9, 100, 1000]}\n");
  ASSERT_EQ(p.configurations.size(), 3u);
  for (std::size_t c = 0; c < 3; ++c)
    EXPECT_EQ(configuration_scenario(p.configurations[c]).uav_count(), std::stoi(p.configurations[c].values[0]));
}

TEST(SweepFile, ShippedFig8HasTwentyConfigurations) {
  const SweepPlan p = load_sweep(kScenarios / "sweeps" / "fig8.yaml");
  EXPECT_EQ(p.name, "fig8");
  ASSERT_EQ(p.configurations.size(), 20u);
  for (const SweepConfiguration& c : p.configurations) {
    const Scenario s = configuration_scenario(c);
    EXPECT_EQ(s.simulation.trials, 100);
    EXPECT_EQ(s.control.policy, ControlPolicy::paper);
    EXPECT_EQ(s.control.actuation_noise_m, 0.0);
    EXPECT_EQ(s.simulation.estimator, EstimatorKind::paper);
  }
}

TEST(SweepFile, BadInputNamesTheKey) {
  const std::string base = "scenario: paper-formation-los.yaml\n";
  struct Case {
    std::string text, key, fragment;
  };
  const std::vector<Case> cases = {
      {base + "grid: {simulation.seed: [1]}\nbogus: 1\n", "bogus", "unknown key"},
      {base + "version: 2\ngrid: {simulation.seed: [1]}\n", "version", "expected 1"},
      {base, "", "expected `grid`"},
      {base + "grid: {simulation.seed: 3}\n", "grid.simulation.seed", "non-empty list"},
      {base + "grid: {simulation.seed: []}\n", "grid.simulation.seed", "non-empty list"},
      {base + "grid: {\"sensing..model\": [ranging]}\n", "grid", "not a key path"},
      {base + "grid: {\"sensing.\": [ranging]}\n", "grid", "not a key path"},
      {base + "grid: {\".sensing\": [ranging]}\n", "grid", "not a key path"},
      {base + "grid: {\"sensing.2model\": [ranging]}\n", "grid", "not a key path"},
      {base + "grid: {\"sens-ing\": [ranging]}\n", "grid", "not a key path"},
      {base + "grid: {a: [1]}\ngrids: [{b: [1]}]\n", "grids", "not both"},
      {"grid: {simulation.seed: [1]}\n", "scenario", "expected the base scenario"},
      {"scenario: nope.yaml\ngrid: {simulation.seed: [1]}\n", "scenario", "file not found"},
      {base + "grid: {uavs.start.count: [5]}\n", "grid", "`uavs.start` is not a map"},
      {base + "set: [1]\ngrid: {simulation.seed: [1]}\n", "set", "expected a map"},
      // A bad scenario value: the scenario reader's error, in the configuration it comes from.
      {base + "grid: {sensing.ranging.sigma_sh_db: [1, -2]}\n", "sensing.ranging.sigma_sh_db",
       "test.yaml: configuration 1 (sensing.ranging.sigma_sh_db=-2)"},
      {base + "grid: {sensing.bogus: [1]}\n", "sensing.bogus", "configuration 0"},
      {"scenario: paper-formation-los.yaml\ngrid: [oops\n", "", "test.yaml: YAML syntax error at line"},
  };
  for (const Case& c : cases) {
    const InputError e = sweep_error(c.text);
    EXPECT_EQ(e.key(), c.key) << c.text << "\n" << e.what();
    EXPECT_NE(std::string(e.what()).find(c.fragment), std::string::npos) << c.text << "\n" << e.what();
  }
}

TEST(SweepFile, MissingFileIsAnInputError) {
  try {
    load_sweep(kScenarios / "sweeps" / "no-such.yaml");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("no-such.yaml: file not found"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace skein
