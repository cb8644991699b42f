// Scenario reader (docs/scenario-format.md): the canonical files value by value, the circle
// generator, the documented defaults, and every malformed file under tests/data/bad/.
//
// Each bad file states what it expects in its leading comments:
//   # expect-key: uavs.start[2]        (the exact InputError::key(); empty for file-level errors)
//   # expect-text: inside obstacle     (optional: a fragment of what())
#include "skein/io/scenario.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include "skein/core/frame.h"
#include "skein/sensing/measurement.h"

namespace skein {
namespace {

namespace fs = std::filesystem;

constexpr double kTol = 1e-12;

fs::path canonical(const std::string& name) { return fs::path(SKEIN_SOURCE_DIR) / "scenarios" / (name + ".yaml"); }

std::string read_text(const fs::path& p) {
  std::ifstream in(p);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

/// The 3×3 start grid of the canonical formation scenarios (docs/scenario-format.md), in its order.
Points paper_grid() {
  Points p(2, 9);
  p << 2, 2, 2, 4, 4, 4, 6, 6, 6,  //
      0, -2, 2, 0, -2, 2, 0, -2, 2;
  return p;
}

/// 9 places on the circle of radius 45 m around the origin, UAV i at 2π(i−1)/9.
Points paper_circle() {
  Points p(2, 9);
  for (int i = 0; i < 9; ++i) {
    const double a = 2.0 * std::numbers::pi * i / 9.0;
    p(0, i) = 45.0 * std::cos(a);
    p(1, i) = 45.0 * std::sin(a);
  }
  return p;
}

void expect_points_near(const Points& actual, const Points& expected, double tol = kTol) {
  ASSERT_EQ(actual.rows(), expected.rows());
  ASSERT_EQ(actual.cols(), expected.cols());
  for (Eigen::Index j = 0; j < actual.cols(); ++j) {
    for (Eigen::Index r = 0; r < actual.rows(); ++r) {
      EXPECT_NEAR(actual(r, j), expected(r, j), tol) << "column " << j << " (UAV " << j + 1 << "), row " << r;
    }
  }
}

/// Values shared by the three canonical scenarios (docs/scenario-format.md).
void expect_paper_parameters(const Scenario& s) {
  EXPECT_EQ(s.dimension, 2);
  ASSERT_EQ(s.user.size(), 2);
  EXPECT_EQ(s.user, Vec::Zero(2));
  EXPECT_EQ(s.uav_count(), 9);
  EXPECT_EQ(s.sensing.model, SensingModel::ranging);
  EXPECT_DOUBLE_EQ(s.sensing.ranging.sigma_sh_db, 3.4);
  EXPECT_DOUBLE_EQ(s.sensing.ranging.path_loss_exponent, 2.0);
  EXPECT_DOUBLE_EQ(s.sensing.ranging.nlos_bias_db, 3.0);
  EXPECT_EQ(s.sensing.ranging.noise, RangingNoise::gaussian);
  EXPECT_DOUBLE_EQ(s.sensing.bearing.sigma_deg, 10.0);
  EXPECT_EQ(s.sensing.xi, 1);
  // σ0 = ln10/(10 α) σ_sh ≈ 0.3914 (docs/model.md).
  EXPECT_NEAR(std::log(10.0) / (10.0 * s.sensing.ranging.path_loss_exponent) * s.sensing.ranging.sigma_sh_db, 0.3914,
              1e-4);
  EXPECT_DOUBLE_EQ(s.control.speed, 1.0);
  EXPECT_DOUBLE_EQ(s.control.dt, 0.1);
  EXPECT_DOUBLE_EQ(s.control.safety_distance, 0.5);
  EXPECT_DOUBLE_EQ(s.control.obstacle_distance, 5.0);
  EXPECT_EQ(s.control.policy, ControlPolicy::guarded);
  EXPECT_EQ(s.simulation.steps, 1200);
  EXPECT_EQ(s.simulation.trials, 100);
  EXPECT_EQ(s.simulation.seed, 1u);
  EXPECT_EQ(s.simulation.estimator, EstimatorKind::paper);
  // Targets: the 45 m circle, UAV 1 at (45, 0).
  ASSERT_EQ(s.target.cols(), 9);
  EXPECT_NEAR(s.target(0, 0), 45.0, kTol);
  EXPECT_NEAR(s.target(1, 0), 0.0, kTol);
  for (Eigen::Index i = 0; i < 9; ++i) EXPECT_NEAR(s.target.col(i).norm(), 45.0, 1e-9) << "UAV " << i + 1;
  expect_points_near(s.target, paper_circle());
}

// ---------------------------------------------------------------------------------------
// Canonical scenarios.

TEST(CanonicalScenario, PaperLocalization) {
  const Scenario s = load_scenario(canonical("paper-localization"));
  EXPECT_EQ(s.name, "paper-localization");
  expect_paper_parameters(s);
  EXPECT_TRUE(s.obstacles.empty());
  expect_points_near(s.start, paper_circle());
  EXPECT_NEAR(s.start(0, 0), 45.0, kTol);
  EXPECT_NEAR(s.start(1, 0), 0.0, kTol);
  expect_points_near(s.target, s.start);
}

TEST(CanonicalScenario, PaperFormationLos) {
  const Scenario s = load_scenario(canonical("paper-formation-los"));
  EXPECT_EQ(s.name, "paper-formation-los");
  expect_paper_parameters(s);
  EXPECT_TRUE(s.obstacles.empty());
  expect_points_near(s.start, paper_grid(), 0.0);
}

TEST(CanonicalScenario, PaperFormationNlos) {
  const Scenario s = load_scenario(canonical("paper-formation-nlos"));
  EXPECT_EQ(s.name, "paper-formation-nlos");
  expect_paper_parameters(s);
  expect_points_near(s.start, paper_grid(), 0.0);
  ASSERT_EQ(s.obstacles.size(), 2u);
  EXPECT_EQ(s.obstacles[0].min, (Vec(2) << -26, 4).finished());
  EXPECT_EQ(s.obstacles[0].max, (Vec(2) << -20, 12).finished());
  EXPECT_EQ(s.obstacles[1].min, (Vec(2) << 12, 6).finished());
  EXPECT_EQ(s.obstacles[1].max, (Vec(2) << 18, 12).finished());
}

TEST(CanonicalScenario, NlosDiffersFromLosOnlyByObstacles) {
  const Scenario los = load_scenario(canonical("paper-formation-los"));
  const Scenario nlos = load_scenario(canonical("paper-formation-nlos"));
  EXPECT_EQ(los.start, nlos.start);
  EXPECT_EQ(los.target, nlos.target);
  EXPECT_EQ(los.sensing.ranging.sigma_sh_db, nlos.sensing.ranging.sigma_sh_db);
  EXPECT_EQ(los.control.obstacle_distance, nlos.control.obstacle_distance);
  EXPECT_TRUE(los.obstacles.empty());
  EXPECT_EQ(nlos.obstacles.size(), 2u);
}

TEST(CanonicalScenario, Swarm1000) {
  const Scenario s = load_scenario(canonical("swarm-1000"));
  EXPECT_EQ(s.uav_count(), 1000);
  EXPECT_EQ(s.reference_rule, ReferenceRule::unresolved);  // `reference: auto` (tests/sim/reference_test.cpp)
  EXPECT_EQ(s.sensing.max_range_m, 20.0);
  EXPECT_TRUE(s.start.col(0).isApprox(Eigen::Vector2d(5.0, 0.0)));
  EXPECT_TRUE(s.target.col(0).isApprox(Eigen::Vector2d(6.0, 0.0)));
  const Points world = s.with_user(s.start);
  const auto links = links_within(world, s.obstacles, s.sensing.max_range_m);
  EXPECT_GT(links.size(), 15000u);
  EXPECT_LT(links.size(), 30000u);  // sparse: ≈ 4 % of the 500 500 pairs
  const std::vector<int> component = link_components(static_cast<int>(world.cols()), links);
  EXPECT_EQ(*std::max_element(component.begin(), component.end()), 0) << "the measurement graph is connected";
}

TEST(CanonicalScenario, Indoor3d) {
  const Scenario s = load_scenario(canonical("indoor-3d"));
  EXPECT_EQ(s.dimension, 3);
  EXPECT_EQ(s.uav_count(), 16);
  EXPECT_GE(s.obstacles.size(), 4u);
  EXPECT_EQ(s.sensing.model, SensingModel::hybrid);
  // UAV 1 on +x and UAV 2 in the xy-plane of the relative frame; two rings 4 m apart.
  EXPECT_GT(s.target(0, 0), 0.0);
  EXPECT_EQ(s.target(1, 0), 0.0);
  EXPECT_EQ(s.target(2, 0), 0.0);
  EXPECT_EQ(s.target(2, 1), 0.0);
  EXPECT_NEAR(s.target.row(2).maxCoeff() - s.target.row(2).minCoeff(), 4.0, 1e-12);
}

TEST(CanonicalScenario, EveryKeyIsWrittenOut) {
  const std::vector<std::string> keys = {
      "version:", "name:",        "dimension:",   "user:",          "uavs:",           "start:",
      "target:",  "obstacles:",   "sensing:",     "model:",         "ranging:",        "sigma_sh_db:",
      "path_loss_exponent:",      "nlos_bias_db:", "noise:",        "bearing:",        "sigma_deg:",
      "xi:",      "control:",     "speed:",       "dt:",            "safety_distance:", "obstacle_distance:",
      "policy:",  "simulation:",  "steps:",       "trials:",        "seed:",           "estimator:"};
  for (const char* name : {"paper-localization", "paper-formation-los", "paper-formation-nlos", "swarm-1000", "indoor-3d", "corridor-walk"}) {
    const std::string text = read_text(canonical(name));
    ASSERT_FALSE(text.empty()) << name;
    EXPECT_EQ(text.rfind("#", 0), 0u) << name << " should open with a comment header";
    for (const std::string& k : keys) EXPECT_NE(text.find(k), std::string::npos) << name << " lacks " << k;
  }
}

// ---------------------------------------------------------------------------------------
// Circle generator.

TEST(CircleFormation, AnglesAndRadius) {
  const Points p = circle_formation(Vec::Zero(2), 10.0, 4);
  ASSERT_EQ(p.rows(), 2);
  ASSERT_EQ(p.cols(), 4);
  Points expected(2, 4);
  expected << 10, 0, -10, 0,  //
      0, 10, 0, -10;
  expect_points_near(p, expected, 1e-12);
}

TEST(CircleFormation, AroundCenterFromPlusX) {
  const Vec c = (Vec(2) << 3.0, -7.0).finished();
  const int n = 7;
  const Points p = circle_formation(c, 2.5, n);
  for (int i = 0; i < n; ++i) {
    const Vec d = p.col(i) - c;
    EXPECT_NEAR(std::hypot(d[0], d[1]), 2.5, 1e-12);
    const double expected_angle = 2.0 * std::numbers::pi * i / n;
    EXPECT_NEAR(std::remainder(std::atan2(d[1], d[0]) - expected_angle, 2.0 * std::numbers::pi), 0.0, 1e-12)
        << "UAV " << i + 1;
  }
}

TEST(CircleFormation, ThreeDimensionalLiesInThePlaneOfTheCenter) {
  const Vec c = (Vec(3) << 1.0, 2.0, 5.0).finished();
  const Points p = circle_formation(c, 4.0, 5);
  ASSERT_EQ(p.rows(), 3);
  for (Eigen::Index i = 0; i < p.cols(); ++i) {
    EXPECT_DOUBLE_EQ(p(2, i), 5.0);
    EXPECT_NEAR((p.col(i) - c).norm(), 4.0, 1e-12);
  }
  EXPECT_NEAR(p(0, 0), 5.0, 1e-12);
  EXPECT_NEAR(p(1, 0), 2.0, 1e-12);
}

// The start is in the world (around the user's position); the target is a formation in the
// relative frame, so its generator is centered on the origin — the user in that frame.
TEST(CircleFormation, StartAroundTheUserTargetInTheRelativeFrame) {
  const Scenario s = parse_scenario(
      "user: [1, 2]\n"
      "uavs:\n"
      "  start: {shape: circle, radius: 10, count: 5}\n"
      "  target: {shape: circle, radius: 30, count: 5}\n",
      "<string>");
  const Vec user = (Vec(2) << 1, 2).finished();
  expect_points_near(s.start, circle_formation(user, 10.0, 5));
  expect_points_near(s.target, circle_formation(Vec::Zero(2), 30.0, 5));
}

// A 3-D target generator is turned about +x into the relative frame: UAV 1 on +x, UAV 2 in
// the xy-plane (y ≥ 0), the shape itself unchanged (every pairwise distance kept).
TEST(Generators, ThreeDimensionalTargetsInTheRelativeFrame) {
  const Scenario s = parse_scenario(
      "version: 1\ndimension: 3\nuser: [0, 0, 1]\nuavs:\n  start: {shape: grid, spacing: 3, count: 16, columns: 4, rows: 4}\n"
      "  target: {shape: helix, radius: 12, pitch: 4, turns: 2}\n",
      "<string>");
  const Points helix = helix_formation(Vec::Zero(3), 12.0, 4.0, 2.0, 16);
  EXPECT_NEAR(s.target(1, 0), 0.0, 1e-12);
  EXPECT_NEAR(s.target(2, 0), 0.0, 1e-12);
  EXPECT_NEAR(s.target(2, 1), 0.0, 1e-12);
  EXPECT_GT(s.target(1, 1), 0.0);
  for (int i = 0; i < 16; ++i) {
    EXPECT_NEAR(s.target.col(i).norm(), helix.col(i).norm(), 1e-9);
    for (int j = i + 1; j < 16; ++j)
      EXPECT_NEAR((s.target.col(i) - s.target.col(j)).norm(), (helix.col(i) - helix.col(j)).norm(), 1e-9);
  }
}

// ---------------------------------------------------------------------------------------
// Defaults.

// The grid, sphere and helix generators: UAV 1 on +x of the user, the documented layout,
// no two points closer than the generator's own scale.
TEST(Generators, GridSphereHelix) {
  const Vec u2 = Eigen::Vector2d(1.0, -2.0), u3 = Eigen::Vector3d(1.0, -2.0, 3.0);
  const Points g2 = grid_formation(u2, 5.0, 10);  // 4 columns
  EXPECT_EQ(g2.cols(), 10);
  EXPECT_TRUE(g2.col(0).isApprox(u2 + Eigen::Vector2d(5.0, 0.0)));
  EXPECT_TRUE(g2.col(1).isApprox(u2 + Eigen::Vector2d(5.0, 5.0)));
  EXPECT_TRUE(g2.col(4).isApprox(u2 + Eigen::Vector2d(10.0, 0.0)));
  EXPECT_TRUE(g2.col(9).isApprox(u2 + Eigen::Vector2d(15.0, 5.0)));
  const Points g3 = grid_formation(u3, 2.0, 27, 3, 3);
  EXPECT_TRUE(g3.col(1).isApprox(u3 + Eigen::Vector3d(2.0, 2.0, 0.0)));
  EXPECT_TRUE(g3.col(26).isApprox(u3 + Eigen::Vector3d(6.0, 4.0, 4.0)));
  // Both frames are defined by a grid start: UAV 2 is off the user–UAV 1 line.
  Points with_user(3, g3.cols() + 1);
  with_user << u3, g3;
  EXPECT_TRUE(relative_frame(with_user).has_value());
  const Points sp = sphere_formation(u3, 20.0, 50);
  EXPECT_TRUE(sp.col(0).isApprox(u3 + Eigen::Vector3d(20.0, 0.0, 0.0)));
  for (Eigen::Index k = 0; k < sp.cols(); ++k) EXPECT_NEAR((sp.col(k) - u3).norm(), 20.0, 1e-9);
  const Points hx = helix_formation(u3, 10.0, 4.0, 2.0, 16);
  EXPECT_TRUE(hx.col(0).isApprox(u3 + Eigen::Vector3d(10.0, 0.0, 0.0)));
  EXPECT_NEAR(hx(2, 8) - u3[2], 4.0, 1e-12);  // one turn up after half the points
  for (const Points* p : {&g2, &g3, &sp, &hx})
    for (Eigen::Index i = 0; i < p->cols(); ++i)
      for (Eigen::Index j = i + 1; j < p->cols(); ++j) EXPECT_GT((p->col(i) - p->col(j)).norm(), 1.0);
}

TEST(Generators, FromTheFile) {
  const Scenario s = parse_scenario(
      "version: 1\ndimension: 3\nuser: [0, 0, 2]\nuavs:\n  start: {shape: grid, spacing: 3, count: 12, columns: 4, rows: 3}\n"
      "  target: {shape: helix, radius: 15, pitch: 6, turns: 1.5}\n",
      "<string>");
  EXPECT_EQ(s.start.cols(), 12);
  EXPECT_TRUE(s.start.col(0).isApprox(Eigen::Vector3d(3.0, 0.0, 2.0)));
  EXPECT_NEAR((s.target.col(5) - s.target.col(9)).norm(),
              (helix_formation(Vec::Zero(3), 15.0, 6.0, 1.5, 12).col(5) - helix_formation(Vec::Zero(3), 15.0, 6.0, 1.5, 12).col(9)).norm(), 1e-9);
  const Scenario t = parse_scenario(
      "version: 1\ndimension: 3\nuavs:\n  start: {shape: sphere, radius: 10, count: 20}\n  target: {shape: grid, spacing: 4}\n",
      "<string>");
  EXPECT_TRUE(t.start.isApprox(sphere_formation(Eigen::Vector3d::Zero(), 10.0, 20)));
  EXPECT_TRUE(t.target.isApprox(grid_formation(Eigen::Vector3d::Zero(), 4.0, 20)));  // already in the frame
}

/// 40 UAVs on a grid flying to a wider grid, in `dimension` (the reference tests' scenario).
std::string grid_of_forty(const char* dimension) {
  return std::string("dimension: ") + dimension +
         "\nuavs:\n  start: {shape: grid, spacing: 5, count: 40, columns: 8}\n"
         "  target: {shape: grid, spacing: 6, columns: 8}\n";
}

// uavs.reference: K numbers UAV K of the lists 1 — its start and target swap places with
// UAV 1's — and turns the targets about the origin so that its target lies on +x (in 3-D,
// UAV 2's in the xy-plane). The formation keeps its shape.
TEST(Generators, TheReferenceUavIsNumberedOne) {
  for (const char* dimension : {"2", "3"}) {
    SCOPED_TRACE(dimension);
    const std::string grid = grid_of_forty(dimension);
    const Scenario plain = parse_scenario(grid, "<string>");
    const Scenario turned = parse_scenario(grid + "  reference: 27\n", "<string>");
    const int d = std::atoi(dimension);
    EXPECT_TRUE(turned.start.col(0).isApprox(plain.start.col(26)));
    EXPECT_TRUE(turned.start.col(26).isApprox(plain.start.col(0)));
    EXPECT_TRUE(turned.start.middleCols(1, 25).isApprox(plain.start.middleCols(1, 25)));
    EXPECT_GT(turned.target(0, 0), 0.0);
    EXPECT_NEAR(turned.target.col(0).tail(d - 1).norm(), 0.0, 1e-9);
    if (d == 3) {
      EXPECT_NEAR(turned.target(2, 1), 0.0, 1e-9);
    }
    // The same shape: every pair at its distance, UAVs renumbered.
    std::vector<int> listed(40);
    for (int i = 0; i < 40; ++i) listed[static_cast<std::size_t>(i)] = i == 0 ? 26 : i == 26 ? 0 : i;
    double worst = 0.0;
    for (int i = 0; i < 40; ++i) {
      worst = std::max(worst, std::abs(turned.target.col(i).norm() - plain.target.col(listed[i]).norm()));
      for (int j = 0; j < i; ++j)
        worst = std::max(worst, std::abs((turned.target.col(i) - turned.target.col(j)).norm() -
                                         (plain.target.col(listed[i]) - plain.target.col(listed[j])).norm()));
    }
    EXPECT_LT(worst, 1e-9);
  }
}

// uavs.reference: auto is the reader's to accept, not to resolve (sim/reference.h): the UAVs
// stay as listed and the rule unresolved. The word plain or quoted (a JSON document's).
TEST(Generators, AnAutoReferenceIsLeftUnresolved) {
  const std::string grid = "uavs:\n  start: {shape: grid, spacing: 5, count: 40, columns: 8}\n";
  const Scenario plain = parse_scenario(grid, "<string>");
  EXPECT_EQ(plain.reference_rule, ReferenceRule::given);
  for (const char* value : {"auto", "\"auto\"", "'auto'"}) {
    SCOPED_TRACE(value);
    const Scenario a = parse_scenario(grid + "  reference: " + value + "\n", "<string>");
    EXPECT_EQ(a.reference_rule, ReferenceRule::unresolved);
    EXPECT_EQ(a.reference, 1);
    EXPECT_EQ(a.start, plain.start);
    EXPECT_EQ(a.target, plain.target);
    EXPECT_FALSE(renumbering_caveat(a));
  }
  const Scenario json =
      parse_scenario(R"({"uavs": {"start": [[2, 0], [2, -2], [2, 2], [4, 0]], "reference": "auto"}})", "<json>");
  EXPECT_EQ(json.reference_rule, ReferenceRule::unresolved);
}

// renumber_reference numbers a UAV 1 after reading as `uavs.reference: K` does, from any
// numbering; a renumbering that validate_navigation refuses leaves the scenario as it was.
TEST(Generators, RenumberingIsTheKeysNumbering) {
  for (const char* dimension : {"2", "3"}) {
    SCOPED_TRACE(dimension);
    const std::string grid = grid_of_forty(dimension);
    const Scenario plain = parse_scenario(grid, "<string>");
    const Scenario keyed = parse_scenario(grid + "  reference: 27\n", "<string>");
    const Scenario nine = parse_scenario(grid + "  reference: 9\n", "<string>");
    Scenario r = plain;
    renumber_reference(r, 27, "<string>");
    EXPECT_EQ(r.reference, 27);
    EXPECT_EQ(r.start, keyed.start);
    EXPECT_TRUE(r.target.isApprox(keyed.target, 1e-12));
    renumber_reference(r, 9, "<string>");
    EXPECT_EQ(r.start, nine.start);
    EXPECT_TRUE(r.target.isApprox(nine.target, 1e-12));
    renumber_reference(r, 1, "<string>");
    EXPECT_EQ(r.reference, 1);
    EXPECT_EQ(r.start, plain.start);
    EXPECT_TRUE(r.target.isApprox(plain.target, 1e-12));
  }
  // tests/data/bad/reference-target-inside-obstacle.yaml without the key.
  Scenario s = parse_scenario(
      "uavs:\n  start: [[2, 0], [3, 2], [0, 4]]\n  target: [[6, 0], [6, 3], [8, 0]]\n"
      "obstacles:\n  - {min: [-1, 7.5], max: [1, 8.5]}\ncontrol: {obstacle_distance: 1}\n",
      "near-box.yaml");
  const Scenario before = s;
  try {
    renumber_reference(s, 3, "near-box.yaml");
    FAIL() << "UAV 3's target, turned into its frame, lies in the box";
  } catch (const InputError& e) {
    EXPECT_EQ(e.key(), "uavs.target[2]") << e.what();
  }
  EXPECT_EQ(s.reference, 1);
  EXPECT_EQ(s.start, before.start);
  EXPECT_EQ(s.target, before.target);
}

// Time-of-flight ranging: the spread's keys read, the NLOS σ_m defaulting to the LOS one, and
// the sensor model's spread σ(d) = σ_m + σ₁ d on LOS and NLOS links.
TEST(ScenarioRanging, AdditiveLawReadsItsSpread) {
  const std::string start = "uavs:\n  start: [[2, 0], [2, -2], [2, 2]]\nsensing:\n  ranging: ";
  const Scenario s = parse_scenario(start + "{law: additive, sigma_m: 0.12, sigma_per_m: 0.004}\n", "<string>");
  EXPECT_EQ(s.sensing.ranging.law, RangingLaw::additive);
  const SensorModel m = SensorModel::from(s.sensing);
  EXPECT_EQ(m.range_los.sigma_m, 0.12);
  EXPECT_EQ(m.range_los.relative, 0.004);
  EXPECT_EQ(m.range_nlos.sigma_m, 0.12);
  EXPECT_DOUBLE_EQ(m.range_los.at(10.0), 0.16);
  const Scenario t = parse_scenario(start + "{law: additive, sigma_m: 0.1, nlos_sigma_m: 0.4}\n", "<string>");
  const SensorModel n = SensorModel::from(t.sensing);
  EXPECT_EQ(n.range_nlos.sigma_m, 0.4);
  EXPECT_EQ(n.range_los.relative, 0.0);
  // The RSS law's spread is σ0 d: no constant part.
  const SensorModel rss = SensorModel::from(parse_scenario(start + "{sigma_sh_db: 3.4}\n", "<string>").sensing);
  EXPECT_EQ(rss.range_los.sigma_m, 0.0);
  EXPECT_NEAR(rss.range_los.relative, 0.3914, 5e-5);
}

// Range offsets: given per node as listed, they follow their UAV when uavs.reference numbers
// another UAV 1 (a radio's antenna delay belongs to the radio).
TEST(ScenarioRanging, OffsetsFollowTheirUav) {
  const std::string head = "uavs:\n  start: [[2, 0], [2, -2], [2, 2], [4, 0]]\n";
  const std::string sensing = "sensing:\n  ranging: {law: additive, sigma_m: 0.1, offsets_m: {0: 0.05, 2: -0.12, 4: 0.2}}\n";
  const Scenario s = parse_scenario(head + sensing, "<string>");
  EXPECT_EQ(s.sensing.ranging.offsets_m, (std::vector<double>{0.05, 0.0, -0.12, 0.0, 0.2}));
  const Scenario t = parse_scenario(head + "  reference: 2\n" + sensing, "<string>");
  EXPECT_EQ(t.sensing.ranging.offsets_m, (std::vector<double>{0.05, -0.12, 0.0, 0.0, 0.2}));
  const SensorModel m = SensorModel::from(t.sensing);
  EXPECT_DOUBLE_EQ(m.offset(Link{0, 1}), 0.05 - 0.12);
  EXPECT_DOUBLE_EQ(m.offset(Link{2, 4}), 0.2);
  // renumber_reference (uavs.reference: auto) moves them the same way.
  Scenario u = s;
  renumber_reference(u, 2, "<string>");
  EXPECT_EQ(u.sensing.ranging.offsets_m, t.sensing.ranging.offsets_m);
}

// Read for a replay, a scenario needs no launch formation (uavs.count) and no navigation rule
// holds: starts closer than the safety distance pass; read for a flight, they do not.
TEST(ScenarioReplay, NeedsOnlyTheSwarmsSizeAndItsSensing) {
  const Scenario s = parse_scenario("uavs: {count: 4}\nsensing: {model: ranging}\n", "<replay>", ScenarioUse::replay);
  EXPECT_EQ(s.uav_count(), 4);
  EXPECT_FALSE(s.launch_known);
  EXPECT_THROW(parse_scenario("uavs: {count: 4}\n", "<flight>"), InputError);
  const std::string close = "uavs:\n  start: [[0.3, 0], [0.3, 0.32], [0.6, 0]]\ncontrol: {safety_distance: 0.5}\n";
  EXPECT_TRUE(parse_scenario(close, "<replay>", ScenarioUse::replay).launch_known);
  EXPECT_THROW(parse_scenario(close, "<flight>"), InputError);
  try {
    parse_scenario("uavs: {count: 4, start: [[2, 0], [2, 2], [4, 0], [4, 2]]}\n", "<replay>", ScenarioUse::replay);
    ADD_FAILURE() << "count and start together";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("uavs.start: uavs.count stands for a swarm without a launch formation"),
              std::string::npos)
        << e.what();
  }
}

TEST(ScenarioDefaults, OnlyStartGiven) {
  const Scenario s = parse_scenario("uavs:\n  start: [[2, 0], [2, -2], [2, 2], [4, 0]]\n", "some/dir/minimal.yaml");
  EXPECT_EQ(s.name, "minimal");
  EXPECT_EQ(s.dimension, 2);
  EXPECT_EQ(s.user, Vec::Zero(2));
  EXPECT_EQ(s.uav_count(), 4);
  expect_points_near(s.target, circle_formation(Vec::Zero(2), 45.0, 4));
  EXPECT_TRUE(s.obstacles.empty());
  const Sensing sensing_defaults;
  EXPECT_EQ(s.sensing.model, sensing_defaults.model);
  EXPECT_EQ(s.sensing.ranging.sigma_sh_db, 3.4);
  EXPECT_EQ(s.sensing.ranging.path_loss_exponent, 2.0);
  EXPECT_EQ(s.sensing.ranging.nlos_bias_db, 3.0);
  EXPECT_EQ(s.sensing.ranging.noise, RangingNoise::gaussian);
  EXPECT_EQ(s.sensing.ranging.law, RangingLaw::rss);
  EXPECT_EQ(s.sensing.bearing.sigma_deg, 10.0);
  EXPECT_EQ(s.sensing.xi, 1);
  EXPECT_EQ(s.control.speed, 1.0);
  EXPECT_EQ(s.control.dt, 0.1);
  EXPECT_EQ(s.control.safety_distance, 0.5);
  EXPECT_EQ(s.control.obstacle_distance, 5.0);
  EXPECT_EQ(s.control.policy, ControlPolicy::guarded);
  EXPECT_EQ(s.simulation.steps, 1200);
  EXPECT_EQ(s.simulation.trials, 100);
  EXPECT_EQ(s.simulation.seed, 1u);
  EXPECT_EQ(s.simulation.estimator, EstimatorKind::paper);
}

TEST(ScenarioDefaults, MatchTheCanonicalFormationScenario) {
  // docs/scenario-format.md: optional keys take the values of the canonical formation scenarios.
  const Scenario los = load_scenario(canonical("paper-formation-los"));
  const Scenario s = parse_scenario(
      "uavs:\n  start: [[2, 0], [2, -2], [2, 2], [4, 0], [4, -2], [4, 2], [6, 0], [6, -2], [6, 2]]\n", "<string>");
  EXPECT_EQ(s.dimension, los.dimension);
  EXPECT_EQ(s.user, los.user);
  EXPECT_EQ(s.start, los.start);
  expect_points_near(s.target, los.target, 0.0);
  EXPECT_EQ(s.obstacles.size(), los.obstacles.size());
  EXPECT_EQ(s.sensing.model, los.sensing.model);
  EXPECT_EQ(s.sensing.ranging.sigma_sh_db, los.sensing.ranging.sigma_sh_db);
  EXPECT_EQ(s.sensing.ranging.path_loss_exponent, los.sensing.ranging.path_loss_exponent);
  EXPECT_EQ(s.sensing.ranging.nlos_bias_db, los.sensing.ranging.nlos_bias_db);
  EXPECT_EQ(s.sensing.ranging.noise, los.sensing.ranging.noise);
  EXPECT_EQ(s.sensing.bearing.sigma_deg, los.sensing.bearing.sigma_deg);
  EXPECT_EQ(s.sensing.xi, los.sensing.xi);
  EXPECT_EQ(s.control.speed, los.control.speed);
  EXPECT_EQ(s.control.dt, los.control.dt);
  EXPECT_EQ(s.control.safety_distance, los.control.safety_distance);
  EXPECT_EQ(s.control.obstacle_distance, los.control.obstacle_distance);
  EXPECT_EQ(s.control.policy, los.control.policy);
  EXPECT_EQ(s.simulation.steps, los.simulation.steps);
  EXPECT_EQ(s.simulation.trials, los.simulation.trials);
  EXPECT_EQ(s.simulation.seed, los.simulation.seed);
  EXPECT_EQ(s.simulation.estimator, los.simulation.estimator);
}

TEST(ScenarioDefaults, ThreeDimensionalUserDefaultsToTheOrigin) {
  const Scenario s = parse_scenario("dimension: 3\nuavs:\n  start: [[2, 0, 1], [2, -2, 1], [2, 2, 1]]\n", "<string>");
  EXPECT_EQ(s.dimension, 3);
  EXPECT_EQ(s.user, Vec::Zero(3));
  ASSERT_EQ(s.start.rows(), 3);
  expect_points_near(s.target, circle_formation(Vec::Zero(3), 45.0, 3));
}

TEST(ScenarioDefaults, DefaultTargetCircleIsAroundTheUser) {
  // Around the user in the relative frame: centered on the origin.
  const Scenario s = parse_scenario("user: [5, 5]\nuavs:\n  start: [[7, 5], [7, 3], [7, 7]]\n", "<string>");
  expect_points_near(s.target, circle_formation(Vec::Zero(2), 45.0, 3));
}

TEST(ScenarioDefaults, PartialSectionsKeepTheirOtherDefaults) {
  const Scenario s = parse_scenario(
      "uavs:\n  start: [[2, 0], [2, -2], [2, 2]]\n"
      "sensing: {model: hybrid, ranging: {noise: lognormal}}\n"
      "control: {policy: paper}\n"
      "simulation: {trials: 7}\n",
      "<string>");
  EXPECT_EQ(s.sensing.model, SensingModel::hybrid);
  EXPECT_EQ(s.sensing.ranging.noise, RangingNoise::lognormal);
  EXPECT_EQ(s.sensing.ranging.sigma_sh_db, 3.4);
  EXPECT_EQ(s.sensing.bearing.sigma_deg, 10.0);
  EXPECT_EQ(s.control.policy, ControlPolicy::paper);
  EXPECT_EQ(s.control.speed, 1.0);
  EXPECT_EQ(s.simulation.trials, 7);
  EXPECT_EQ(s.simulation.steps, 1200);
}

// ---------------------------------------------------------------------------------------
// Accepted edge cases.

TEST(ScenarioParsing, AcceptsEdgeValues) {
  const Scenario s = parse_scenario(
      "version: 1\n"
      "uavs:\n  start: [[2, 0], [2, -2], [2, 2]]\n  target: {shape: circle, radius: 45, count: 3}\n"
      "sensing: {xi: 0, ranging: {nlos_bias_db: 0}}\n"
      "simulation: {steps: 1e3, trials: 1, seed: 18446744073709551615}\n"
      "obstacles: []\n",
      "<string>");
  EXPECT_EQ(s.sensing.xi, 0);
  EXPECT_EQ(s.sensing.ranging.nlos_bias_db, 0.0);
  EXPECT_EQ(s.simulation.steps, 1000);
  EXPECT_EQ(s.simulation.trials, 1);
  EXPECT_EQ(s.simulation.seed, 18446744073709551615u);
  EXPECT_EQ(s.target.cols(), 3);
}

TEST(ScenarioParsing, SensingRange) {
  const std::string head = "version: 1\nuavs:\n  start: [[2, 0], [2, -2], [2, 2]]\n";
  EXPECT_TRUE(std::isinf(parse_scenario(head, "<string>").sensing.max_range_m));
  const Scenario s = parse_scenario(head + "sensing: {max_range_m: 20}\n", "<string>");
  EXPECT_EQ(s.sensing.max_range_m, 20.0);
  EXPECT_EQ(SensorModel::from(s.sensing).max_range_m, 20.0);
}

TEST(ScenarioParsing, ExplicitTargetsAndDegenerateBoxAreAccepted) {
  const Scenario s = parse_scenario(
      "uavs:\n  start: [[2, 0], [2, -2], [2, 2]]\n  target: [[10, 0], [0, 10], [-10, 0]]\n"
      "obstacles:\n  - {min: [20, 20], max: [20, 30]}\n",
      "<string>");
  Points expected(2, 3);
  expected << 10, 0, -10,  //
      0, 10, 0;
  EXPECT_EQ(s.target, expected);
  ASSERT_EQ(s.obstacles.size(), 1u);
  EXPECT_EQ(s.obstacles[0].min, (Vec(2) << 20, 20).finished());
}

TEST(ScenarioParsing, ErrorsCarryTheYamlLine) {
  try {
    parse_scenario("uavs:\n  start: [[2, 0], [2, -2], [2, 2]]\ncontrol:\n  speed: -1\n", "x.yaml");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), "x.yaml");
    EXPECT_EQ(e.key(), "control.speed");
    EXPECT_NE(std::string(e.what()).find("(line 4)"), std::string::npos) << e.what();
  }
}

TEST(ScenarioParsing, UnknownKeyListsAllowedKeysAndSuggests) {
  try {
    parse_scenario("uavs:\n  start: [[2, 0], [2, -2], [2, 2]]\nsensing:\n  ranging: {sigma_sh: 3}\n", "x.yaml");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_EQ(e.key(), "sensing.ranging.sigma_sh");
    EXPECT_NE(what.find("did you mean `sigma_sh_db`"), std::string::npos) << what;
    EXPECT_NE(what.find("sigma_sh_db, path_loss_exponent, nlos_bias_db, noise"), std::string::npos) << what;
  }
}

TEST(ScenarioParsing, SyntaxErrorNamesTheLine) {
  try {
    parse_scenario("uavs:\n  start: [[2, 0]\n  : : :\n", "broken.yaml");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.key(), "");
    const std::string what = e.what();
    EXPECT_EQ(what.rfind("broken.yaml: YAML syntax error at line ", 0), 0u) << what;
  }
}

// ---------------------------------------------------------------------------------------
// Enumerations, InputError, load_scenario, with_user.

TEST(ScenarioEnums, RoundTripExactSpellings) {
  for (auto m : {SensingModel::ranging, SensingModel::bearing, SensingModel::hybrid}) {
    EXPECT_EQ(parse_sensing_model(to_string(m), "f", "k"), m);
  }
  for (auto n : {RangingNoise::gaussian, RangingNoise::lognormal}) EXPECT_EQ(parse_ranging_noise(to_string(n), "f", "k"), n);
  for (auto p : {ControlPolicy::paper, ControlPolicy::guarded}) EXPECT_EQ(parse_control_policy(to_string(p), "f", "k"), p);
  for (auto e : {EstimatorKind::paper, EstimatorKind::ml, EstimatorKind::ekf}) EXPECT_EQ(parse_estimator(to_string(e), "f", "k"), e);
  EXPECT_STREQ(to_string(SensingModel::hybrid), "hybrid");
  EXPECT_STREQ(to_string(RangingNoise::lognormal), "lognormal");
  EXPECT_STREQ(to_string(ControlPolicy::guarded), "guarded");
  EXPECT_STREQ(to_string(EstimatorKind::paper), "paper");
  EXPECT_EQ(parse_estimator("crlb", "f", "k"), EstimatorKind::paper);  // the version-1 name
}

TEST(ScenarioEnums, RejectOtherSpellings) {
  EXPECT_THROW(parse_sensing_model("Ranging", "f", "k"), InputError);
  EXPECT_THROW(parse_ranging_noise("normal", "f", "k"), InputError);
  EXPECT_THROW(parse_control_policy("", "f", "k"), InputError);
  try {
    parse_estimator("kalman", "cli", "--estimator");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()), "cli: --estimator: expected one of paper|ml|ekf|smoother (or crlb, an alias of paper), got \"kalman\"");
  }
}

TEST(InputErrorTest, WhatReadsFileKeyMessage) {
  const InputError e("a.yaml", "uavs.start[3]", "bad");
  EXPECT_EQ(std::string(e.what()), "a.yaml: uavs.start[3]: bad");
  EXPECT_EQ(e.file(), "a.yaml");
  EXPECT_EQ(e.key(), "uavs.start[3]");
  EXPECT_EQ(e.message(), "bad");
  EXPECT_EQ(std::string(InputError("a.yaml", "", "file not found").what()), "a.yaml: file not found");
}

TEST(LoadScenario, MissingFileIsAnInputError) {
  const fs::path p = fs::path(SKEIN_TEST_DATA) / "no-such-scenario.yaml";
  try {
    load_scenario(p);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.key(), "");
    EXPECT_NE(std::string(e.what()).find("no-such-scenario.yaml"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("not found"), std::string::npos);
  }
}

TEST(LoadScenario, DirectoryIsAnInputError) { EXPECT_THROW(load_scenario(fs::path(SKEIN_TEST_DATA)), InputError); }

TEST(ScenarioWithUser, PrependsTheUserColumn) {
  const Scenario s = load_scenario(canonical("paper-formation-los"));
  const Points all = s.with_user(s.start);
  ASSERT_EQ(all.cols(), 10);
  EXPECT_EQ(all.col(0), s.user);
  EXPECT_EQ(all.rightCols(9), s.start);
  const Scenario blank;  // empty user counts as the origin
  Points p = Points::Ones(2, 3);
  EXPECT_EQ(blank.with_user(p).col(0), Vec::Zero(2));
}

// ---------------------------------------------------------------------------------------
// Malformed scenarios: one defect per file under tests/data/bad/.

std::vector<fs::path> bad_files() {
  std::vector<fs::path> files;
  const fs::path dir = fs::path(SKEIN_TEST_DATA) / "bad";
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    if (entry.is_regular_file() && entry.path().extension() == ".yaml") files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  return files;
}

struct Expectation {
  bool has_key = false;
  std::string key;
  std::string text;
};

std::string trim(std::string s) {
  const auto first = s.find_first_not_of(" \t\r");
  if (first == std::string::npos) return {};
  const auto last = s.find_last_not_of(" \t\r");
  return s.substr(first, last - first + 1);
}

/// Reads the `# expect-key:` and `# expect-text:` lines of the leading comment block.
Expectation read_expectation(const fs::path& p) {
  Expectation e;
  std::ifstream in(p);
  std::string line;
  while (std::getline(in, line) && line.rfind("#", 0) == 0) {
    const std::string body = trim(line.substr(1));
    if (body.rfind("expect-key:", 0) == 0) {
      e.has_key = true;
      e.key = trim(body.substr(std::string("expect-key:").size()));
    } else if (body.rfind("expect-text:", 0) == 0) {
      e.text = trim(body.substr(std::string("expect-text:").size()));
    }
  }
  return e;
}

class BadScenario : public ::testing::TestWithParam<fs::path> {};

TEST_P(BadScenario, ThrowsInputErrorNamingFileAndKey) {
  const fs::path& file = GetParam();
  const Expectation expected = read_expectation(file);
  ASSERT_TRUE(expected.has_key) << file << " lacks its `# expect-key:` comment";
  try {
    load_scenario(file);
    FAIL() << file << " loaded without error";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_EQ(e.key(), expected.key) << what;
    EXPECT_NE(what.find(file.filename().string()), std::string::npos) << what;
    if (!expected.key.empty()) {
      EXPECT_NE(what.find(": " + expected.key + ": "), std::string::npos) << what;
    }
    if (!expected.text.empty()) {
      EXPECT_NE(what.find(expected.text), std::string::npos) << what;
    }
  } catch (const std::exception& e) {
    FAIL() << file << " threw a non-InputError: " << e.what();
  }
}

INSTANTIATE_TEST_SUITE_P(Files, BadScenario, ::testing::ValuesIn(bad_files()),
                         [](const ::testing::TestParamInfo<fs::path>& param_info) {
                           std::string name = param_info.param.stem().string();
                           for (char& c : name) {
                             if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
                           }
                           return name;
                         });

TEST(BadScenarioFiles, AtLeastTwenty) { EXPECT_GE(bad_files().size(), 20u); }

}  // namespace
}  // namespace skein
