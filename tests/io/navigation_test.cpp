// validate_navigation on Scenarios built in code (the reader runs it on every file; the bad
// files under tests/data/bad/ cover its refusals there).
#include <gtest/gtest.h>

#include <limits>

#include "skein/io/scenario.h"

namespace skein {
namespace {

Scenario safe_scenario() {
  Scenario s;
  s.user = Vec::Zero(2);
  s.start = circle_formation(s.user, 5.0, 4);
  s.target = circle_formation(s.user, 15.0, 4);
  return s;
}

TEST(ValidateNavigation, AcceptsASafeScenario) { EXPECT_NO_THROW(validate_navigation(safe_scenario(), "code")); }

TEST(ValidateNavigation, RefusesNonFiniteCoordinatesNamingTheKey) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  auto key_of = [](const Scenario& s) {
    try {
      validate_navigation(s, "code");
    } catch (const InputError& e) {
      EXPECT_EQ(e.file(), "code");
      return e.key();
    }
    return std::string("<accepted>");
  };
  Scenario s = safe_scenario();
  s.target(1, 2) = nan;
  EXPECT_EQ(key_of(s), "uavs.target");
  s = safe_scenario();
  s.start(0, 3) = std::numeric_limits<double>::infinity();
  EXPECT_EQ(key_of(s), "uavs.start");
  s = safe_scenario();
  s.obstacles.push_back({Eigen::Vector2d(30, 30), Eigen::Vector2d(nan, 31)});
  EXPECT_EQ(key_of(s), "obstacles");
}

TEST(ValidateNavigation, ReportsTheFirstUnsafeUavUserBeforeUavBeforeObstacle) {
  Scenario s = safe_scenario();
  s.obstacles.push_back({Eigen::Vector2d(20, -1), Eigen::Vector2d(22, 1)});  // 5 m from UAV 1's target (15, 0)
  s.control.obstacle_distance = 6.0;
  try {
    validate_navigation(s, "code");
    FAIL() << "accepted a target within d_O of an obstacle";
  } catch (const InputError& e) {
    EXPECT_EQ(e.key(), "uavs.target[0]") << e.what();
    EXPECT_NE(std::string(e.what()).find("from obstacle 1 (obstacles[0])"), std::string::npos) << e.what();
  }
  s.target.col(0) << 0.2, 0.0;  // UAV 1's target now also 0.2 m from the user: reported first
  try {
    validate_navigation(s, "code");
    FAIL() << "accepted a target on the user";
  } catch (const InputError& e) {
    EXPECT_EQ(e.key(), "uavs.target[0]") << e.what();
    EXPECT_NE(std::string(e.what()).find("from the user"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace skein
