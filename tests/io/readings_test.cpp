// Readings and their conversion into an epoch (io/readings.h), and the log writers
// (io/measurement_log.h): the kinds' names, the direction conventions, RSS calibration, the
// baseline and pose rules, every refusal, and the bit-exact round trip through the rows the
// writers store.
#include "skein/io/readings.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "skein/core/error.h"
#include "skein/io/measurement_log.h"
#include "skein/io/scenario.h"
#include "skein/sensing/observation.h"

namespace skein {
namespace {

constexpr double kNan = std::numeric_limits<double>::quiet_NaN();

/// Four UAVs around a user at the origin; `sensing` is the scenario's sensing block (flow YAML).
Scenario readings_scenario(const std::string& sensing, int dimension = 2) {
  const std::string start = dimension == 2 ? "[[2, 0], [2, -2], [2, 2], [4, 0]]"
                                           : "[[2, 0, 0], [2, -2, 0], [2, 2, 1], [4, 0, 2]]";
  return parse_scenario("dimension: " + std::to_string(dimension) + "\nuavs:\n  start: " + start +
                            "\nsensing: " + sensing + "\n",
                        "<test>");
}

ReadingsModel model(const std::string& sensing, int dimension = 2) {
  return ReadingsModel::from(readings_scenario(sensing, dimension));
}

/// Converts one epoch strictly, errors located as "<test>" and "reading N".
Epoch convert(EpochAssembler& a, int k, double t, const std::vector<Reading>& readings) {
  Epoch e;
  convert_epoch(
      a, k, t, readings,
      [](std::size_t index, const std::string& key) {
        return std::pair<std::string, std::string>("<test>", "reading " + std::to_string(index) + (key.empty() ? "" : "." + key));
      },
      e);
  return e;
}

/// The InputError message of converting `readings` as one epoch of a fresh assembler.
std::string assembly_refusal(const ReadingsModel& m, const std::vector<Reading>& readings, int k = 0, double t = 0.0) {
  EpochAssembler a(m);
  try {
    convert(a, k, t, readings);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

Reading rd(int i, int j, ReadingKind kind, double v, std::optional<bool> los = std::nullopt) {
  return {i, j, kind, v, los, std::nullopt};
}

Reading range(int i, int j, double v, std::optional<bool> los = std::nullopt) {
  return rd(i, j, ReadingKind::range_m, v, los);
}

TEST(ReadingKind, NamesRoundTrip) {
  for (int n = 0; n <= static_cast<int>(ReadingKind::axis_y_z); ++n) {
    const auto kind = static_cast<ReadingKind>(n);
    const std::optional<ReadingKind> back = parse_reading_kind(to_string(kind));
    ASSERT_TRUE(back) << to_string(kind);
    EXPECT_EQ(*back, kind);
    EXPECT_NE(reading_kind_names().find(to_string(kind)), std::string::npos);
  }
  EXPECT_EQ(std::string(to_string(ReadingKind::rss_dbm)), "rss_dbm");
  EXPECT_EQ(std::string(to_string(ReadingKind::axis_x_y)), "axis_x_y");
  EXPECT_FALSE(parse_reading_kind("range"));
  EXPECT_FALSE(parse_reading_kind("Range_m"));
  EXPECT_FALSE(parse_reading_kind(""));
}

TEST(ScenarioReader, ReferencePowerIsOptional) {
  EXPECT_FALSE(readings_scenario("{model: ranging}").sensing.ranging.reference_power_dbm);
  const Scenario s = readings_scenario("{ranging: {reference_power_dbm: -41.5}}");
  ASSERT_TRUE(s.sensing.ranging.reference_power_dbm);
  EXPECT_EQ(*s.sensing.ranging.reference_power_dbm, -41.5);
}

TEST(Readings, RangesEnterAsLinksInOrderOfTheirFirstReading) {
  EpochAssembler a(model("{model: ranging}"));
  const Epoch e = convert(a, 3, 0.3, {range(3, 2, 4.5), range(0, 2, 2.5, true), range(1, 4, 2.0, false)});
  EXPECT_EQ(e.k, 3);
  EXPECT_EQ(e.t_s, 0.3);
  ASSERT_EQ(e.z.links.size(), 3u);
  EXPECT_EQ(e.z.links[0].i, 2);
  EXPECT_EQ(e.z.links[0].j, 3);
  EXPECT_FALSE(e.z.links[0].reported_los);
  EXPECT_EQ(e.z.links[1].i, 0);
  EXPECT_EQ(e.z.links[1].j, 2);
  EXPECT_EQ(e.z.links[1].reported_los, std::optional<bool>(true));
  EXPECT_EQ(e.z.links[2].reported_los, std::optional<bool>(false));
  ASSERT_EQ(e.z.range.size(), 3);
  EXPECT_EQ(e.z.range[0], 4.5);
  EXPECT_EQ(e.z.range[2], 2.0);
  EXPECT_EQ(e.z.bearing.size(), 0);
}

// Internally a link (a, b), a < b, carries the angles of Δ = p_a − p_b; a reading gives the
// direction from i toward j. Checked against the observation functions on a real geometry.
TEST(Readings, BearingConventionsMatchTheObservationFunctions) {
  const Eigen::Vector3d p1(2.0, 0.0, 0.0), p3(-1.0, 3.0, 2.0);
  const Eigen::Vector3d delta = p1 - p3;  // link (1, 3): from 3 toward 1
  const double az = azimuth(delta), el = elevation(delta);
  const double az13 = std::atan2(p3[1] - p1[1], p3[0] - p1[0]);  // from 1 toward 3
  const double el13 = std::atan2(p3[2] - p1[2], std::hypot(p3[0] - p1[0], p3[1] - p1[1]));
  const ReadingsModel m = model("{model: bearing}", 3);
  for (const bool reversed : {false, true}) {
    EpochAssembler a(m);
    const std::vector<Reading> r =
        reversed ? std::vector<Reading>{rd(1, 3, ReadingKind::azimuth_rad, az13), rd(1, 3, ReadingKind::elevation_rad, el13)}
                 : std::vector<Reading>{rd(3, 1, ReadingKind::azimuth_rad, az), rd(3, 1, ReadingKind::elevation_rad, el)};
    const Epoch e = convert(a, 0, 0.0, r);
    ASSERT_EQ(e.z.links.size(), 1u);
    EXPECT_EQ(e.z.links[0].i, 1);
    EXPECT_EQ(e.z.links[0].j, 3);
    ASSERT_EQ(e.z.bearing.rows(), 2);
    if (reversed) {
      EXPECT_NEAR(wrap_angle(e.z.bearing(0, 0) - az), 0.0, 1e-12);
      EXPECT_NEAR(e.z.bearing(1, 0), el, 1e-12);
    } else {  // as it stands, bit for bit
      EXPECT_EQ(e.z.bearing(0, 0), az);
      EXPECT_EQ(e.z.bearing(1, 0), el);
    }
  }
}

TEST(Readings, DegreesBecomeRadians) {
  EpochAssembler a(model("{model: bearing}", 3));
  const Epoch e = convert(a, 0, 0.0, {rd(2, 1, ReadingKind::azimuth_deg, 90.0), rd(2, 1, ReadingKind::elevation_deg, -30.0)});
  EXPECT_NEAR(e.z.bearing(0, 0), std::numbers::pi / 2, 1e-15);
  EXPECT_NEAR(e.z.bearing(1, 0), -std::numbers::pi / 6, 1e-15);
  EpochAssembler b(model("{model: bearing}", 3));
  const Epoch f = convert(b, 0, 0.0, {rd(1, 2, ReadingKind::azimuth_deg, 90.0), rd(1, 2, ReadingKind::elevation_deg, -30.0)});
  EXPECT_NEAR(f.z.bearing(0, 0), -std::numbers::pi / 2, 1e-15);
  EXPECT_NEAR(f.z.bearing(1, 0), std::numbers::pi / 6, 1e-15);
}

TEST(Readings, RssBecomesARangeUnderTheScenarioCalibration) {
  // P₀ = −40 dBm at 1 m, α = 2: −60 dBm is 10 m, −40 dBm is 1 m.
  EpochAssembler a(model("{ranging: {reference_power_dbm: -40, path_loss_exponent: 2}}"));
  const Epoch e = convert(a, 0, 0.0, {rd(2, 1, ReadingKind::rss_dbm, -60.0), rd(3, 1, ReadingKind::rss_dbm, -40.0)});
  EXPECT_NEAR(e.z.range[0], 10.0, 1e-12);
  EXPECT_NEAR(e.z.range[1], 1.0, 1e-15);
  EpochAssembler b(model("{ranging: {reference_power_dbm: -40, path_loss_exponent: 3}}"));
  EXPECT_NEAR(convert(b, 0, 0.0, {rd(2, 1, ReadingKind::rss_dbm, -70.0)}).z.range[0], 10.0, 1e-12);
  // No calibration, or a reading that maps to no finite range: refused.
  EXPECT_NE(assembly_refusal(model("{model: ranging}"), {rd(2, 1, ReadingKind::rss_dbm, -60.0)}).find("reference_power_dbm"),
            std::string::npos);
  const std::string inf = assembly_refusal(model("{ranging: {reference_power_dbm: -40}}"), {rd(2, 1, ReadingKind::rss_dbm, -1e300)});
  EXPECT_NE(inf.find("no finite positive range"), std::string::npos) << inf;
  const std::string zero = assembly_refusal(model("{ranging: {reference_power_dbm: -40}}"), {rd(2, 1, ReadingKind::rss_dbm, 1e300)});
  EXPECT_NE(zero.find("no finite positive range"), std::string::npos) << zero;
}

TEST(Readings, BaselineFromTheEpochItsRangeThePreviousOrTheLaunch) {
  const ReadingsModel m = model("{model: ranging}");
  EXPECT_EQ(m.launch_baseline_m, 2.0);
  EpochAssembler a(m);
  Epoch e = convert(a, 0, 0.0, {range(3, 2, 4.0)});
  EXPECT_EQ(e.baseline_m, 2.0);  // the launch distance
  e = convert(a, 1, 0.1, {range(1, 0, 2.25), range(3, 2, 4.0)});
  EXPECT_EQ(e.baseline_m, 2.25);  // the (0, 1) range
  e = convert(a, 2, 0.2, {range(3, 2, 4.0)});
  EXPECT_EQ(e.baseline_m, 2.25);  // carried over
  e = convert(a, 3, 0.3, {range(0, 1, 2.5), rd(0, 1, ReadingKind::baseline_m, 2.4)});
  EXPECT_EQ(e.baseline_m, 2.4);  // baseline_m over the range
  EXPECT_EQ(e.known, known_nodes(2, 2.4));
  EXPECT_EQ(e.known(0, 1), 2.4);
  EXPECT_EQ(e.known.col(0), Vec::Zero(2));
  EXPECT_EQ(e.known(1, 1), 0.0);
  // Under bearing only, a (0, 1) range is the baseline and no link.
  EpochAssembler b(model("{model: bearing}"));
  e = convert(b, 0, 0.0, {range(1, 0, 2.75), rd(2, 1, ReadingKind::azimuth_rad, 0.5)});
  EXPECT_EQ(e.baseline_m, 2.75);
  EXPECT_EQ(e.z.links.size(), 1u);
}

TEST(Readings, PoseFromTheEpochThePreviousOrTheLaunch) {
  const ReadingsModel m = model("{model: ranging}");
  EpochAssembler a(m);
  Epoch e = convert(a, 0, 0.0, {range(2, 1, 2.0)});
  EXPECT_EQ(e.frame.origin, m.launch_frame.origin);
  EXPECT_EQ(e.frame.rotation, m.launch_frame.rotation);
  const double c = std::cos(0.3), s = std::sin(0.3);
  e = convert(a, 1, 0.1,
              {rd(0, 0, ReadingKind::origin_x_m, 5.0), rd(0, 0, ReadingKind::origin_y_m, -1.0),
               rd(0, 0, ReadingKind::axis_x_x, c), rd(0, 0, ReadingKind::axis_x_y, s), range(2, 1, 2.0)});
  EXPECT_EQ(e.frame.origin, (Vec(2) << 5.0, -1.0).finished());
  Eigen::Matrix2d r;
  r << c, s, -s, c;
  EXPECT_EQ(Eigen::MatrixXd(e.frame.rotation), Eigen::MatrixXd(r));
  e = convert(a, 2, 0.2, {range(2, 1, 2.0)});
  EXPECT_EQ(e.frame.origin[0], 5.0);
  EXPECT_EQ(e.frame.rotation(0, 1), s);
  // In part: refused, naming what is missing.
  const std::string part = assembly_refusal(m, {rd(0, 0, ReadingKind::origin_x_m, 5.0), rd(0, 0, ReadingKind::axis_x_x, 1.0)});
  EXPECT_NE(part.find("missing origin_y_m, axis_x_y"), std::string::npos) << part;
  const std::string skew = assembly_refusal(m, {rd(0, 0, ReadingKind::origin_x_m, 5.0), rd(0, 0, ReadingKind::origin_y_m, 5.0),
                                       rd(0, 0, ReadingKind::axis_x_x, 0.5), rd(0, 0, ReadingKind::axis_x_y, 0.5)});
  EXPECT_NE(skew.find("not a unit vector"), std::string::npos) << skew;
}

TEST(Readings, ThreeDimensionalPoseBuildsTheThirdAxisAsRelativeFrameDoes) {
  const Scenario sc = readings_scenario("{model: ranging}", 3);
  Points world = sc.with_user(sc.start);
  world.col(0) << 0.5, -0.25, 1.0;
  const RelativeFrame f = *relative_frame(world);
  std::vector<Reading> rows;
  epoch_readings(Received{}, 2.0, f, rows);
  EpochAssembler a(ReadingsModel::from(sc));
  const Epoch e = convert(a, 0, 0.0, rows);
  EXPECT_EQ(e.frame.origin, f.origin);
  EXPECT_EQ(e.frame.rotation, f.rotation);
}

// A node's own velocity (velocity_*_mps on (n, n)), with its σ: the epoch's, per node, NaN
// for the nodes without one; an epoch without velocity rows has none.
TEST(Readings, VelocitiesAreEachNodesOwnInTheMap) {
  const ReadingsModel m = model("{model: ranging}");
  EpochAssembler a(m);
  Reading vy = rd(3, 3, ReadingKind::velocity_y_mps, -0.5);
  vy.sigma = 0.05;
  Epoch e = convert(a, 0, 0.0, {rd(3, 3, ReadingKind::velocity_x_mps, 0.25), range(2, 1, 2.0), vy,
                               rd(0, 0, ReadingKind::velocity_x_mps, 1.0), rd(0, 0, ReadingKind::velocity_y_mps, 0.0)});
  ASSERT_TRUE(e.velocities);
  EXPECT_EQ(e.velocities->col(3), Eigen::Vector2d(0.25, -0.5));
  EXPECT_EQ(e.velocities->col(0), Eigen::Vector2d(1.0, 0.0));
  EXPECT_TRUE(std::isnan((*e.velocities)(0, 1)));
  EXPECT_EQ(e.velocity_sigma[3], 0.05);
  EXPECT_TRUE(std::isnan(e.velocity_sigma[0]));
  EXPECT_EQ(e.z.links.size(), 1u);
  e = convert(a, 1, 0.1, {range(2, 1, 2.0)});
  EXPECT_FALSE(e.velocities);
}

TEST(Readings, EveryBadReadingIsRefusedWithWhatWasExpected) {
  const ReadingsModel r = model("{model: ranging}");
  const ReadingsModel b = model("{model: bearing}");
  const ReadingsModel h = model("{model: hybrid}");
  const ReadingsModel ln = model("{ranging: {noise: lognormal}}");
  struct Case {
    const ReadingsModel* model;
    std::vector<Reading> readings;
    std::string where, text;
  };
  const std::vector<Case> cases = {
      {&r, {range(5, 1, 2.0)}, "reading 0.i", "unknown node id 5: expected 0 (the user) or a UAV 1..4"},
      {&r, {range(1, -1, 2.0)}, "reading 0.j", "unknown node id -1"},
      {&r, {range(2, 2, 2.0)}, "reading 0.j", "two different nodes"},
      {&r, {range(2, 1, 2.0), range(3, 1, kNan)}, "reading 1.value", "finite"},
      {&r, {range(2, 1, std::numeric_limits<double>::infinity())}, "reading 0.value", "finite"},
      {&ln, {range(2, 1, -1.0)}, "reading 0.value", "greater than 0 (sensing.ranging.noise: lognormal)"},
      {&ln, {range(2, 1, 0.0)}, "reading 0.value", "greater than 0"},
      {&r, {rd(0, 1, ReadingKind::baseline_m, -2.0)}, "reading 0.value", "baseline_m greater than 0"},
      {&r, {range(2, 1, 2.0), range(1, 2, 2.1)}, "reading 1.kind", "duplicate pair: (1, 2) already carries a range"},
      {&r, {rd(2, 1, ReadingKind::azimuth_rad, 0.1)}, "reading 0.kind", "ranges only"},
      {&r, {rd(2, 1, ReadingKind::elevation_rad, 0.1)}, "reading 0.kind", "3-D reading"},
      {&r, {rd(0, 0, ReadingKind::origin_z_m, 0.1)}, "reading 0.kind", "3-D reading"},
      {&r, {rd(0, 2, ReadingKind::baseline_m, 2.0)}, "reading 0.i", "on (i, j) = (0, 1)"},
      {&r, {rd(0, 1, ReadingKind::baseline_m, 2.0), rd(1, 0, ReadingKind::baseline_m, 2.0)}, "reading 1.kind", "duplicate baseline_m"},
      {&r, {rd(0, 1, ReadingKind::baseline_m, 2.0, true)}, "reading 0.los", "carries no LOS flag"},
      {&r, {rd(1, 0, ReadingKind::origin_x_m, 2.0)}, "reading 0.i", "(0, 0)"},
      {&r, {rd(0, 0, ReadingKind::axis_x_x, 1.5)}, "reading 0.value", "unit vector"},
      {&r, {rd(0, 0, ReadingKind::origin_x_m, 1.0), rd(0, 0, ReadingKind::origin_x_m, 1.0)}, "reading 1.kind", "duplicate pose row"},
      {&r, {range(2, 1, 2.0, true), range(3, 1, 2.0), rd(1, 2, ReadingKind::range_m, 2.0, false)}, "reading 2.kind", "duplicate pair"},
      {&b, {range(2, 1, 2.0)}, "reading 0.kind", "bearings only"},
      {&b, {rd(2, 1, ReadingKind::azimuth_rad, 0.1), rd(1, 2, ReadingKind::azimuth_deg, 5.0)}, "reading 1.kind",
       "duplicate pair: (1, 2) already carries an azimuth"},
      {&h, {range(2, 1, 2.0, true), rd(1, 2, ReadingKind::azimuth_rad, 0.1, false)}, "reading 1.los", "conflicting LOS flags"},
      {&h, {range(3, 1, 2.0), range(2, 1, 2.0), rd(1, 2, ReadingKind::azimuth_rad, 0.1)}, "reading 0", "incomplete pair: (1, 3)"},
      {&h, {rd(2, 1, ReadingKind::azimuth_rad, 0.1)}, "reading 0", "lacks a range"},
      {&r, {rd(2, 1, ReadingKind::velocity_x_mps, 0.1)}, "reading 0.j", "a node's own, on (i, j) = (n, n)"},
      {&r, {rd(2, 2, ReadingKind::velocity_z_mps, 0.1)}, "reading 0.kind", "3-D reading"},
      {&r, {rd(2, 2, ReadingKind::velocity_x_mps, 0.1, true)}, "reading 0.los", "carries no LOS flag"},
      {&r, {rd(2, 2, ReadingKind::velocity_x_mps, 0.1), rd(2, 2, ReadingKind::velocity_x_mps, 0.2)}, "reading 1.kind",
       "duplicate velocity: node 2 already gives velocity_x_mps"},
      {&r, {rd(2, 2, ReadingKind::velocity_x_mps, 0.1), range(2, 1, 2.0)}, "reading 0", "gives only some axes"},
  };
  for (const Case& c : cases) {
    const std::string what = assembly_refusal(*c.model, c.readings);
    EXPECT_NE(what.find("<test>: " + c.where + ": "), std::string::npos) << what << "\n  expected at " << c.where;
    EXPECT_NE(what.find(c.text), std::string::npos) << what << "\n  expected: " << c.text;
  }
  // 3-D: elevations in their domain, and a bearing pair needs both angles.
  const ReadingsModel b3 = model("{model: bearing}", 3);
  EXPECT_NE(assembly_refusal(b3, {rd(2, 1, ReadingKind::elevation_deg, 181.0)}).find("[−180, 180] deg"), std::string::npos);
  EXPECT_NE(assembly_refusal(b3, {rd(2, 1, ReadingKind::elevation_rad, 3.2)}).find("[−π, π] rad"), std::string::npos);
  EXPECT_NE(assembly_refusal(b3, {rd(2, 1, ReadingKind::azimuth_rad, 0.1)}).find("lacks an elevation"), std::string::npos);
}

// The paper's gaussian law z = d + v draws z ≤ 0 at times: such a range is a reading of it.
TEST(Readings, GaussianRangesMayBeNonPositive) {
  EpochAssembler a(model("{ranging: {noise: gaussian}}"));
  const Epoch e = convert(a, 0, 0.0, {range(2, 1, -0.25), range(3, 1, 0.0)});
  EXPECT_EQ(e.z.range[0], -0.25);
  EXPECT_EQ(e.z.range[1], 0.0);
}

TEST(Readings, EpochsGoForwardInKAndTime) {
  EpochAssembler a(model("{model: ranging}"));
  convert(a, 2, 1.0, {range(2, 1, 2.0)});
  for (const auto& [k, t, text] : {std::tuple{2, 1.0, "epoch going backwards: k = 2 after epoch k = 2"},
                                   std::tuple{1, 1.0, "epoch going backwards: k = 1 after epoch k = 2"},
                                   std::tuple{3, 0.5, "time going backwards"}, std::tuple{3, kNan, "finite time"},
                                   std::tuple{-1, 2.0, "k ≥ 0"}}) {
    try {
      convert(a, k, t, {range(2, 1, 2.0)});
      ADD_FAILURE() << "accepted k = " << k << ", t = " << t;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(text), std::string::npos) << e.what();
    }
  }
  EXPECT_NO_THROW(convert(a, 3, 1.0, {range(2, 1, 2.0)}));  // the same time is fine
}

// A lenient caller: the bad readings are reported one by one and the rest of the epoch kept;
// an incomplete pair is left out with all its readings.
TEST(Readings, BadReadingsLeaveTheEpochAsItWas) {
  EpochAssembler a(model("{model: hybrid}"));
  ASSERT_FALSE(a.begin(0, 0.0));
  EXPECT_FALSE(a.add(range(2, 1, 2.0)));
  EXPECT_TRUE(a.add(range(2, 1, 3.0)));                              // duplicate
  EXPECT_FALSE(a.add(rd(2, 1, ReadingKind::azimuth_rad, 0.25)));
  EXPECT_TRUE(a.add(rd(9, 1, ReadingKind::azimuth_rad, 0.25)));        // unknown id
  EXPECT_FALSE(a.add(range(4, 3, 1.0)));                             // never gets its azimuth
  EXPECT_FALSE(a.add(range(4, 0, 1.0)));
  EXPECT_FALSE(a.add(rd(4, 0, ReadingKind::azimuth_rad, -0.5)));
  Epoch e;
  std::vector<ReadingProblem> incomplete;
  std::vector<std::size_t> dropped;
  a.finish(e, &incomplete, &dropped);
  ASSERT_EQ(e.z.links.size(), 2u);
  EXPECT_EQ(e.z.range[0], 2.0);
  EXPECT_EQ(e.z.bearing(0, 0), 0.25);
  EXPECT_EQ(e.z.links[1].i, 0);
  EXPECT_EQ(e.z.links[1].j, 4);
  ASSERT_EQ(incomplete.size(), 1u);
  EXPECT_EQ(incomplete[0].index, 4u);
  EXPECT_EQ(dropped, std::vector<std::size_t>{4});
}

/// A random epoch of `links` links as an estimator receives it.
Received random_received(int dimension, SensingModel model, int nodes, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-std::numbers::pi, std::numbers::pi);
  Received z;
  for (int a = 0; a < nodes; ++a)
    for (int b = a + 1; b < nodes; ++b) {
      const int roll = static_cast<int>(rng() % 3);
      z.links.push_back({a, b, roll == 0 ? std::nullopt : std::optional<bool>(roll == 1), std::nullopt});
    }
  const auto l = static_cast<Eigen::Index>(z.links.size());
  if (model != SensingModel::bearing) {
    z.range.resize(l);
    for (Eigen::Index c = 0; c < l; ++c) z.range[c] = std::exp(u(rng));
  }
  if (model != SensingModel::ranging) {
    z.bearing.resize(dimension - 1, l);
    for (Eigen::Index c = 0; c < l; ++c) {
      z.bearing(0, c) = u(rng);
      if (dimension == 3) z.bearing(1, c) = u(rng) / 2.0;
    }
  }
  return z;
}

// What the writers store converts back to the same Received, baseline and frame, bit for bit.
TEST(Readings, WriterRowsConvertBackBitForBit) {
  std::mt19937_64 rng(7);
  for (const int dim : {2, 3})
    for (const std::string model : {"ranging", "bearing", "hybrid"}) {
      const Scenario s = readings_scenario("{model: " + model + "}", dim);
      const ReadingsModel m = ReadingsModel::from(s);
      Points world = s.with_user(s.start);
      world.col(0).setConstant(0.1234567);
      const RelativeFrame frame = *relative_frame(world);
      const Received z = random_received(dim, m.model, 5, rng);
      std::vector<Reading> rows;
      epoch_readings(z, 2.0 + 1e-13, frame, rows);
      // Through the CSV text as well: the writer's numbers read back exactly.
      std::ostringstream csv;
      MeasurementLogWriter(csv).write(0, 0.0, rows);
      std::istringstream in(csv.str());
      std::string line;
      std::getline(in, line);
      std::getline(in, line);
      for (Reading& r : rows) {
        std::getline(in, line);
        const std::size_t comma = line.find(',', line.find(to_string(r.kind)));
        EXPECT_EQ(std::stod(line.substr(comma + 1)), r.value) << line;
      }
      EpochAssembler a(m);
      const Epoch e = convert(a, 0, 0.0, rows);
      ASSERT_EQ(e.z.links.size(), z.links.size());
      for (std::size_t l = 0; l < z.links.size(); ++l) {
        EXPECT_EQ(e.z.links[l].i, z.links[l].i);
        EXPECT_EQ(e.z.links[l].j, z.links[l].j);
        EXPECT_EQ(e.z.links[l].reported_los, z.links[l].reported_los);
      }
      EXPECT_EQ(e.z.range, z.range) << model << " " << dim;
      EXPECT_EQ(e.z.bearing, z.bearing) << model << " " << dim;
      EXPECT_EQ(e.baseline_m, 2.0 + 1e-13);
      EXPECT_EQ(e.frame.origin, frame.origin);
      EXPECT_EQ(e.frame.rotation, frame.rotation);
    }
}

TEST(MeasurementLogWriter, WritesTheVersionHeaderAndOneRowPerReading) {
  Received z;
  z.links = {{1, 2, std::nullopt, std::nullopt}, {0, 3, true, 0.25}};
  z.range = (Eigen::VectorXd(2) << 4.021283716, 0.1).finished();
  RelativeFrame f;
  f.origin = (Vec(2) << 1.5, -2.0).finished();
  f.rotation = Eigen::MatrixXd::Identity(2, 2);
  std::ostringstream out;
  MeasurementLogWriter w(out);
  w.write(7, 0.7, z, 2.0, f);
  EXPECT_EQ(out.str(),
            "# skein measurements 2\n"
            "k,t_s,i,j,kind,value,los,sigma\n"
            "7,0.7,2,1,range_m,4.021283716,,\n"
            "7,0.7,3,0,range_m,0.1,1,0.25\n"
            "7,0.7,0,1,baseline_m,2,,\n"
            "7,0.7,0,0,origin_x_m,1.5,,\n"
            "7,0.7,0,0,origin_y_m,-2,,\n"
            "7,0.7,0,0,axis_x_x,1,,\n"
            "7,0.7,0,0,axis_x_y,0,,\n");
}

TEST(CommandLogWriter, WritesTheUserStepFirstAndEmptyDzIn2D) {
  std::ostringstream out;
  CommandLogWriter w(out);
  Points u(2, 2);
  u << 0.1, -0.05, 0.0, 1e-17;
  const Vec user = (Vec(2) << 0.02, 0.0).finished();
  w.write(0, 0.0, u);
  w.write(1, 0.1, u, &user);
  EXPECT_EQ(out.str(),
            "# skein commands 1\n"
            "k,t_s,uav,dx_m,dy_m,dz_m\n"
            "0,0,1,0.1,0,\n"
            "0,0,2,-0.05,1e-17,\n"
            "1,0.1,0,0.02,0,\n"
            "1,0.1,1,0.1,0,\n"
            "1,0.1,2,-0.05,1e-17,\n");
  std::ostringstream out3;
  CommandLogWriter w3(out3);
  Points u3(3, 1);
  u3 << 0.1, 0.2, -0.3;
  w3.write(4, 0.4, u3);
  EXPECT_NE(out3.str().find("4,0.4,1,0.1,0.2,-0.3\n"), std::string::npos) << out3.str();
}

/// A stream buffer that counts its syncs (flushes).
struct CountingBuffer : std::stringbuf {
  int syncs = 0;
  int sync() override {
    ++syncs;
    return std::stringbuf::sync();
  }
};

TEST(LogWriters, FlushEachEpochOnRequest) {
  for (const bool each : {false, true}) {
    CountingBuffer buffer;
    std::ostream out(&buffer);
    MeasurementLogWriter w(out, LogWriterOptions{each});
    CountingBuffer cbuffer;
    std::ostream cout_(&cbuffer);
    CommandLogWriter c(cout_, LogWriterOptions{each});
    Received z;
    RelativeFrame f{Vec::Zero(2), Eigen::MatrixXd::Identity(2, 2)};
    for (int k = 0; k < 3; ++k) {
      w.write(k, 0.1 * k, z, 2.0, f);
      c.write(k, 0.1 * k, Points::Zero(2, 3));
    }
    EXPECT_EQ(buffer.syncs, each ? 3 : 0);
    EXPECT_EQ(cbuffer.syncs, each ? 3 : 0);
  }
}

TEST(LogWriters, AFailingStreamThrows) {
  std::ostringstream out;
  out.setstate(std::ios::badbit);
  EXPECT_THROW(MeasurementLogWriter{out}, std::runtime_error);
  EXPECT_THROW(CommandLogWriter{out}, std::runtime_error);
}

}  // namespace
}  // namespace skein
