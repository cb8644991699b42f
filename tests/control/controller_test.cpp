#include "skein/control/controller.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "test_util.h"

namespace skein {
namespace {

ControllerOptions options(ControlPolicy policy, double gamma = 0.1, double ds = 0.5, double dO = 5.0) {
  ControllerOptions o;
  o.step_m = gamma;
  o.safety_distance_m = ds;
  o.obstacle_distance_m = dO;
  o.policy = policy;
  return o;
}

/// Flies UAVs (true = estimated positions) for `steps` steps; returns the trajectory's
/// minimum separation (UAV pairs and UAV–user) and minimum clearance.
struct Flight {
  Points final_positions;
  double min_separation = 1e300;
  double min_clearance = 1e300;
  int reached_at = -1;  // first step after which every UAV is on its target
};

Flight fly_controller(Points world, const Points& targets, const std::vector<Box>& obstacles, const ControllerOptions& o,
           int steps) {
  Flight f;
  const Eigen::Index n = targets.cols();
  Points nominal(world.rows(), n);
  Controller controller(o, static_cast<int>(n));
  for (int k = 0; k < steps; ++k) {
    for (Eigen::Index i = 0; i < n; ++i) nominal.col(i) = nominal_step(world.col(i + 1), targets.col(i), o.step_m);
    const Points u = controller.steps(nominal, world, obstacles);
    EXPECT_TRUE(u.allFinite());
    world.rightCols(n) += u;
    for (Eigen::Index i = 1; i <= n; ++i) {
      for (Eigen::Index j = 0; j < i; ++j) f.min_separation = std::min(f.min_separation, (world.col(i) - world.col(j)).norm());
      for (const Box& b : obstacles) f.min_clearance = std::min(f.min_clearance, clearance(world.col(i), b));
    }
    if (f.reached_at < 0 && (world.rightCols(n) - targets).colwise().norm().maxCoeff() < 1e-12) f.reached_at = k + 1;
  }
  f.final_positions = world;
  return f;
}

Vec v2(double x, double y) {
  Vec v(2);
  v << x, y;
  return v;
}

TEST(Controller, NominalStepDoesNotOvershoot) {
  const Vec a = v2(0, 0), t = v2(3, 4);
  EXPECT_NEAR((nominal_step(a, t, 0.1) - v2(0.06, 0.08)).norm(), 0.0, 1e-15);
  const Vec near = v2(2.95, 3.96);
  EXPECT_NEAR((nominal_step(near, t, 0.1) - (t - near)).norm(), 0.0, 1e-15);
  EXPECT_EQ(nominal_step(t, t, 0.1).norm(), 0.0);
}

TEST(Controller, LoneUavReachesItsTargetInCeilDistanceOverGammaStepsAndStays) {
  for (ControlPolicy policy : {ControlPolicy::paper, ControlPolicy::guarded}) {
    Points world(2, 2);
    world << 0, 10, 0, 0;  // user, UAV 1
    Points target(2, 1);
    target << 10 + 12.34 * std::cos(0.3), 12.34 * std::sin(0.3);
    const int expect = static_cast<int>(std::ceil(12.34 / 0.1 - 1e-9));  // 124
    const Flight f = fly_controller(world, target, {}, options(policy), expect + 50);
    EXPECT_EQ(f.reached_at, expect) << to_string(policy);
    EXPECT_LT((f.final_positions.col(1) - target.col(0)).norm(), 1e-12);  // and stays
  }
}

TEST(Controller, HeadOnSwapKeepsSeparationUnderGuarded) {
  Points world(2, 3);
  world << 0, 10, 20, 30, 30, 30;  // user far away; UAVs 10 m apart on y = 30
  Points targets(2, 2);
  targets << 20, 10, 30, 30;      // exact swap: the straight lines collide
  const ControllerOptions o = options(ControlPolicy::guarded);
  const Flight f = fly_controller(world, targets, {}, o, 400);
  EXPECT_GE(f.min_separation, o.safety_distance_m - 1e-9);
  EXPECT_GT(f.reached_at, 0) << "the keep-right slide resolves the head-on deadlock";
  // The printed law is reactive: it lets them dip below d_S.
  const Flight p = fly_controller(world, targets, {}, options(ControlPolicy::paper), 400);
  EXPECT_LT(p.min_separation, 0.5);
}

TEST(Controller, UavAimedAtAnObstacleFaceGoesAroundWithClearance) {
  Points world(2, 2);
  world << 0, 0, -20, 0;  // user at (0, −20); UAV 1 at the origin
  Points target(2, 1);
  target << 40, 0;
  const std::vector<Box> wall = {{Eigen::Vector2d(15, -4), Eigen::Vector2d(20, 4)}};  // straight in the way
  const ControllerOptions o = options(ControlPolicy::guarded);
  const Flight f = fly_controller(world, target, wall, o, 1500);
  EXPECT_GE(f.min_clearance, o.obstacle_distance_m - 1e-9);
  EXPECT_GT(f.reached_at, 0) << "final " << f.final_positions.col(1).transpose();
}

/// A UAV whose estimate is off its true position by `bias` flies for `steps` steps toward
/// `target` beside `box` (user far away), the controller told the targets or not; the final
/// true position and the slides.
struct BiasedFlight {
  Vec final_position;
  int slides = 0;
  double min_clearance = 1e300;
};
BiasedFlight fly_biased(const Vec& start, const Vec& target, const Vec& bias, const Box& box, bool tell_targets,
                        int steps) {
  ControllerOptions o = options(ControlPolicy::guarded, 0.1, 0.5, 1.0);
  Points world(2, 2), nominal(2, 1), targets(2, 1);
  world.col(0) << -100, -100;
  world.col(1) = start;
  targets.col(0) = target;
  Controller controller(o, 1);
  if (tell_targets) controller.set_targets(&targets);
  BiasedFlight f;
  ControlStats stats;
  for (int k = 0; k < steps; ++k) {
    nominal.col(0) = nominal_step(world.col(1) + bias, target, o.step_m);
    world.col(1) += controller.steps(nominal, world, {box}, &stats).col(0);
    f.min_clearance = std::min(f.min_clearance, clearance(world.col(1), box));
  }
  f.final_position = world.col(1);
  f.slides = stats.slides;
  return f;
}

TEST(Controller, BiasedNominalStepIntoAWallIsProjectedWhenTheTargetIsOnTheUavsSide) {
  // Target 1.5 m above the top face of a 2 m box (d_O = 1); the estimate is 1 m above the
  // truth, so the nominal step holds the UAV pressing down on the wall at clearance d_O.
  const Box box{v2(0, 0), v2(2, 2)};
  const Vec target = v2(1, 3.5), bias = v2(0, 1.0), start = v2(1.2, 4.0);
  const BiasedFlight told = fly_biased(start, target, bias, box, true, 2000);
  EXPECT_EQ(told.slides, 0);
  EXPECT_LT((told.final_position - target).norm(), bias.norm()) << told.final_position.transpose();
  EXPECT_GE(told.min_clearance, 1.0 - 1e-9);
  // Untold, the head-on block starts the wall following, which carries the UAV off the wall
  // above the target.
  const BiasedFlight untold = fly_biased(start, target, bias, box, false, 2000);
  EXPECT_GT(untold.slides, 0);
  EXPECT_GE(untold.min_clearance, 1.0 - 1e-9);
}

// A UAV at a wall (the left face of the box, clearance d_O) with its target behind the box
// slides along the face toward the target's side: up for a target up and to the right, down
// for one down and to the right; a target straight behind keeps the right (down). Then it
// goes around and reaches the target.
TEST(Controller, ASlideAlongAWallTurnsTowardTheTargetsSide) {
  const Box box{v2(0, 0), v2(2, 2)};
  const Vec start = v2(-1.0, 1.0);
  struct Case {
    Vec target;
    double sign;  ///< of the first steps' move along the face (+1 up)
  };
  for (const Case& c : {Case{v2(3, 4.5), +1.0}, Case{v2(3, -2.5), -1.0}, Case{v2(4, 1.0), -1.0}}) {
    SCOPED_TRACE(c.target.transpose());
    const BiasedFlight first = fly_biased(start, c.target, v2(0, 0), box, true, 10);
    EXPECT_GT(first.slides, 0);
    EXPECT_GT(c.sign * (first.final_position.y() - start.y()), 0.5);
    const BiasedFlight f = fly_biased(start, c.target, v2(0, 0), box, true, 2000);
    EXPECT_LT((f.final_position - c.target).norm(), 1e-9) << f.final_position.transpose();
    EXPECT_GE(f.min_clearance, 1.0 - 1e-9);
  }
}

TEST(Controller, TargetsOfAnotherSwarmAreRefused) {
  Controller controller(options(ControlPolicy::guarded), 2);
  const Points three = Points::Zero(2, 3);
  EXPECT_THROW(controller.set_targets(&three), std::invalid_argument);
  const Points two = Points::Zero(2, 2);
  EXPECT_NO_THROW(controller.set_targets(&two));
  EXPECT_NO_THROW(controller.set_targets(nullptr));
}

TEST(Controller, TargetBehindAWallStillStartsTheEscapeWhenTold) {
  // The same box, the target 1.5 m beyond its bottom face: the UAV must go around.
  const Box box{v2(0, 0), v2(2, 2)};
  const Vec target = v2(1, -1.5);
  const BiasedFlight f = fly_biased(v2(1.05, 4.0), target, v2(0, 0), box, true, 2000);
  EXPECT_GT(f.slides, 0);
  EXPECT_LT((f.final_position - target).norm(), 1e-9) << f.final_position.transpose();
  EXPECT_GE(f.min_clearance, 1.0 - 1e-9);
}

TEST(Controller, SqueezedUavGetsAFiniteStep) {
  // UAV 1 between UAV 2 and UAV 3 and under an obstacle: every direction is blocked or
  // conflicting, and NᵀN is singular for the paper law (opposite normals).
  const std::vector<Box> box = {{Eigen::Vector2d(-2, 5), Eigen::Vector2d(2, 8)}};
  Points nominal(2, 3);
  nominal << 0, 0, 0, 0.1, 0, 0;  // UAV 1 pushes toward the obstacle
  for (ControlPolicy policy : {ControlPolicy::paper, ControlPolicy::guarded}) {
    // guarded: exactly on the boundaries (activated by the look-ahead); paper: just inside
    // them (it activates on violation only).
    const double e = policy == ControlPolicy::paper ? 0.05 : 0.0;
    Points world(2, 4);
    world << -30, 0, -0.5 + e, 0.5 - e, 0, e, 0, 0;
    ControlStats stats;
    const Points u = Controller(options(policy), 3).steps(nominal, world, box, &stats);
    EXPECT_TRUE(u.allFinite()) << to_string(policy);
    EXPECT_GE(stats.activated, 3) << to_string(policy);
    if (policy == ControlPolicy::guarded) {
      EXPECT_GE(clearance(Vec(world.col(1) + u.col(0)), box[0]), 5.0 - 1e-9);
      EXPECT_GE((world.col(1) + u.col(0) - world.col(2) - u.col(1)).norm(), 0.5 - 1e-9);
    }
    // Coincident UAVs (2 on 3): still finite.
    world.col(3) = world.col(2);
    EXPECT_TRUE(Controller(options(policy), 3).steps(nominal, world, box).allFinite());
  }
}

TEST(Controller, PaperLawIsTheProjectionOfThePrint) {
  // One activated constraint: u = (I − nnᵀ) s − n g.
  Points world(2, 3);
  world << -30, 0, 0.3, 0, 0, 0;  // UAVs 1, 2 at 0.3 m < d_S
  Points nominal(2, 2);
  nominal << 0.06, 0, 0.08, 0;
  const Points u = Controller(options(ControlPolicy::paper), 2).steps(nominal, world, {});
  const Eigen::Vector2d n(-1, 0);  // from UAV 2 to UAV 1
  const double g = 0.3 - 0.5;
  const Eigen::Vector2d s(0.06, 0.08);
  const Eigen::Vector2d expect = (Eigen::Matrix2d::Identity() - n * n.transpose()) * s - n * g;
  EXPECT_LT((u.col(0) - expect).norm(), 1e-12);
}

// Property test (manif-style): from many random safe configurations, with random nominal
// steps, one guarded step never violates d_S (pairs, user) nor d_O (boxes). Includes
// near-degenerate states: UAVs exactly at d_S, at d_O, in corners.
TEST(Controller, GuardedStepIsSafeFromAnySafeState) {
  std::mt19937_64 rng(99);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  const ControllerOptions o = options(ControlPolicy::guarded, 0.3, 0.5, 1.0);
  const std::vector<Box> boxes = {{Eigen::Vector2d(-1, -1), Eigen::Vector2d(1, 1)},
                                  {Eigen::Vector2d(2.5, -3), Eigen::Vector2d(3, 3)}};
  int tested = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    const int n = 2 + static_cast<int>(u01(rng) * 6);
    Points world(2, n + 1);
    world.col(0) << -6, 0;
    // Rejection-sample a safe state, snapping some UAVs onto the constraint boundaries.
    bool ok = false;
    for (int attempt = 0; attempt < 200 && !ok; ++attempt) {
      for (int i = 1; i <= n; ++i) {
        world.col(i) << -4 + 9 * u01(rng), -4 + 8 * u01(rng);
        if (u01(rng) < 0.3) {  // onto the d_O shell of box 0
          const double a = 2 * 3.14159265 * u01(rng);
          Vec p(2);
          p << 2.0 * std::cos(a), 2.0 * std::sin(a);
          Vec g;
          const double l = clearance(p, boxes[0], &g);
          world.col(i) = p + (o.obstacle_distance_m - l) * g;
        }
        if (i > 1 && u01(rng) < 0.3) {  // at d_S from the previous UAV
          const double a = 2 * 3.14159265 * u01(rng);
          Vec dir(2);
          dir << std::cos(a), std::sin(a);
          world.col(i) = world.col(i - 1) + o.safety_distance_m * dir;
        }
      }
      ok = true;
      for (int i = 1; i <= n && ok; ++i) {
        for (int j = 0; j < i && ok; ++j) ok = (world.col(i) - world.col(j)).norm() >= o.safety_distance_m;
        for (const Box& b : boxes) ok = ok && clearance(world.col(i), b) >= o.obstacle_distance_m;
      }
    }
    if (!ok) continue;
    ++tested;
    Points nominal(2, n);
    for (int i = 0; i < n; ++i) {
      const double a = 2 * 3.14159265 * u01(rng);
      nominal.col(i) << o.step_m * std::cos(a), o.step_m * std::sin(a);
    }
    const Points u = Controller(o, n).steps(nominal, world, boxes);
    ASSERT_TRUE(u.allFinite());
    Points next = world;
    next.rightCols(n) += u;
    for (int i = 1; i <= n; ++i) {
      EXPECT_LE(u.col(i - 1).norm(), o.step_m + 1e-12);
      for (int j = 0; j < i; ++j) EXPECT_GE((next.col(i) - next.col(j)).norm(), o.safety_distance_m - 1e-9);
      for (const Box& b : boxes) EXPECT_GE(clearance(next.col(i), b), o.obstacle_distance_m - 1e-9);
    }
  }
  EXPECT_GT(tested, 1000);
}

}  // namespace
}  // namespace skein

namespace skein {
namespace {

// The grid neighbour search gives the controller exactly the constraints of the all-pairs
// scan: bit-identical steps over a crowded 300-UAV swarm flown for 40 steps, both policies,
// with actuation margin and obstacles.
TEST(ControllerNeighbours, SameStepsAsAllPairs) {
  std::mt19937_64 g(61);
  const int n = 300;
  std::uniform_real_distribution<double> u(-12.0, 12.0);
  Points world(2, n + 1);
  world.col(0).setZero();
  for (int k = 1; k <= n; ++k) world.col(k) << u(g) + 20.0, u(g);  // ≈ 1.4 m apart on average
  Points targets(2, n);
  for (int k = 0; k < n; ++k) targets.col(k) << -world(0, k + 1), world(1, k + 1);
  const std::vector<Box> boxes{{Eigen::Vector2d(-3, -3), Eigen::Vector2d(3, 3)}};
  for (ControlPolicy policy : {ControlPolicy::paper, ControlPolicy::guarded}) {
    ControllerOptions full;
    full.policy = policy;
    full.noise_margin_m = 0.05;
    full.neighbour_search_min_nodes = std::numeric_limits<int>::max();
    ControllerOptions grid = full;
    grid.neighbour_search_min_nodes = 0;
    Controller a(full, n), b(grid, n);
    Points p = world;
    int active = 0;
    for (int step = 0; step < 40; ++step) {
      Points nominal(2, n);
      for (int k = 0; k < n; ++k) nominal.col(k) = nominal_step(p.col(k + 1), targets.col(k), full.step_m);
      ControlStats stats;
      const Points ua = a.steps(nominal, p, boxes, &stats);
      const Points ub = b.steps(nominal, p, boxes);
      ASSERT_EQ(ua, ub) << "policy " << static_cast<int>(policy) << " step " << step;
      active += stats.activated;
      p.rightCols(n) += ua;
    }
    EXPECT_GT(active, 300) << "the swarm should be crowded enough to activate constraints";
  }
}

}  // namespace
}  // namespace skein
