// Every estimator converges where the paper's model does, near obstacles: on a generated set
// of held and moving formations with boxes a few metres from the UAVs (near_obstacle_formations.h,
// one test per tracker) and on the shipped scenarios (each of kEstimators), the estimator flies
// the same trials as the paper's model; with it every UAV must end within the convergence
// radius in at least as many trials, and no step may violate d_S or d_O.
#include <gtest/gtest.h>

#include <array>
#include <filesystem>
#include <string>
#include <vector>

#include "sim/near_obstacle_formations.h"
#include "skein/core/error.h"
#include "skein/io/scenario.h"
#include "skein/sim/reference.h"
#include "skein/sim/simulator.h"

namespace skein {
namespace {

/// The estimators held to the paper's model (add a kind here to hold it too).
constexpr std::array kEstimators{EstimatorKind::ekf, EstimatorKind::smoother};

struct Tally {
  int converged = 0;  ///< trials with every UAV within the convergence radius
  long separation_violations = 0;
  long clearance_violations = 0;
};

Tally fly_tally(Scenario s, EstimatorKind kind) {
  s.simulation.estimator = kind;
  s.simulation.bound = false;
  SimulationOptions o;
  o.record_trajectory = false;
  const SimulationResult r = simulate(s, o);
  return {r.trials - r.not_converged_trials, r.separation_violations, r.clearance_violations};
}

/// The generated set (25 held + 25 moving formations) flown by the paper's model and by
/// `kind`: every UAV within the convergence radius in at least as many trials, no violation.
void converges_where_the_paper_model_does(EstimatorKind kind) {
  constexpr int kPerKind = 25;
  Tally paper, other;
  int trials = 0;
  for (bool moving : {false, true}) {
    for (int index = 0; index < kPerKind; ++index) {
      const Scenario s = test::near_obstacle_formation(static_cast<std::uint64_t>(index), moving);
      trials += s.simulation.trials;
      const Tally p = fly_tally(s, EstimatorKind::paper);
      paper.converged += p.converged;
      EXPECT_EQ(p.separation_violations, 0) << s.name << " paper";
      EXPECT_EQ(p.clearance_violations, 0) << s.name << " paper";
      const Tally t = fly_tally(s, kind);
      other.converged += t.converged;
      EXPECT_EQ(t.separation_violations, 0) << s.name << " " << to_string(kind);
      EXPECT_EQ(t.clearance_violations, 0) << s.name << " " << to_string(kind);
      if (t.converged < p.converged)
        std::cout << s.name << ": " << to_string(kind) << " converged in " << t.converged << " trials, paper in "
                  << p.converged << "\n";
    }
  }
  std::cout << "converged trials of " << trials << ": paper " << paper.converged << ", " << to_string(kind) << " "
            << other.converged << "\n";
  testing::Test::RecordProperty("converged_paper", paper.converged);
  testing::Test::RecordProperty(std::string("converged_") + to_string(kind), other.converged);
  EXPECT_GE(other.converged, paper.converged) << to_string(kind);
}

// The acceptance test of the convergence goal near obstacles, for each tracker. The closed
// loop is chaotic (rounding moves single trials between builds), so the margin matters: both
// trackers converge in 200 of 200 trials in the x86-64-v3 build, the paper model in 199; in
// the portable build all three in 200.
TEST(NearObstaclesMonteCarlo, SmootherConvergesWhereThePaperModelDoesOnGeneratedFormations) {
  converges_where_the_paper_model_does(EstimatorKind::smoother);
}
TEST(NearObstaclesMonteCarlo, EkfConvergesWhereThePaperModelDoesOnGeneratedFormations) {
  converges_where_the_paper_model_does(EstimatorKind::ekf);
}

TEST(NearObstacles, GeneratedFormationsAreNearTheBoxesAndFlyable) {
  const test::NearObstacleOptions o;
  for (bool moving : {false, true}) {
    for (int index = 0; index < 25; ++index) {
      const Scenario s = test::near_obstacle_formation(static_cast<std::uint64_t>(index), moving);
      EXPECT_NO_THROW(validate_navigation(s, s.name));
      ASSERT_FALSE(s.obstacles.empty());
      // Some target within max_corner_m of each box; every target and start at least min_corner_m.
      for (const Box& b : s.obstacles) {
        double nearest = 1e300;
        for (int i = 0; i < s.uav_count(); ++i) nearest = std::min(nearest, clearance(s.target.col(i), b));
        EXPECT_LE(nearest, o.max_corner_m + 1e-9) << s.name;
        EXPECT_GE(nearest, o.min_corner_m - 1e-9) << s.name;
      }
      EXPECT_EQ(s.start == s.target, !moving) << s.name;
      // The same index gives the same scenario.
      const Scenario again = test::near_obstacle_formation(static_cast<std::uint64_t>(index), moving);
      EXPECT_EQ(again.target, s.target);
    }
  }
}

/// The shipped scenarios, a few trials each. swarm-1000 is left out: one trial long enough to
/// converge takes minutes on its sparse path.
TEST(NearObstaclesMonteCarlo, EstimatorsConvergeWhereThePaperModelDoesOnTheShippedScenarios) {
  const std::filesystem::path dir = std::filesystem::path(SKEIN_SOURCE_DIR) / "scenarios";
  int flown = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    if (entry.path().extension() != ".yaml" || entry.path().stem() == "swarm-1000") continue;
    Scenario s = load_scenario(entry.path());
    resolve_reference(s, entry.path().string());  // uavs.reference: auto, as the CLI flies it
    s.simulation.trials = 4;
    ++flown;
    const Tally p = fly_tally(s, EstimatorKind::paper);
    EXPECT_EQ(p.separation_violations, 0) << s.name << " paper";
    EXPECT_EQ(p.clearance_violations, 0) << s.name << " paper";
    for (EstimatorKind kind : kEstimators) {
      const Tally t = fly_tally(s, kind);
      std::cout << s.name << ": converged trials paper " << p.converged << ", " << to_string(kind) << " " << t.converged
                << " of " << s.simulation.trials << "\n";
      EXPECT_GE(t.converged, p.converged) << s.name << " " << to_string(kind);
      EXPECT_EQ(t.separation_violations, 0) << s.name << " " << to_string(kind);
      EXPECT_EQ(t.clearance_violations, 0) << s.name << " " << to_string(kind);
    }
  }
  EXPECT_GE(flown, 5);
}

}  // namespace
}  // namespace skein
