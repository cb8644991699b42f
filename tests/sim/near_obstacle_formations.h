#pragma once
// A generator of formations flown close to obstacles, for the statistical tests of the
// closed loop: small axis-aligned boxes with a corner a few metres from a UAV's target (and
// every target and start clear of every box), a small d_O, ranging at a noise a new user
// would try. Held formations (each UAV's target its start) and moving ones (the swarm flies
// from a grid beside the user out to its formation). Every scenario passes
// validate_navigation; the same seed gives the same scenario.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <string>

#include "skein/core/geometry.h"
#include "skein/io/scenario.h"

namespace skein::test {

struct NearObstacleOptions {
  int min_uavs = 6;               ///< UAVs per formation, uniform in [min_uavs, max_uavs]
  int max_uavs = 10;
  double min_radius_m = 10.0;     ///< targets in the annulus [min, max] around the user
  double max_radius_m = 25.0;
  double min_spacing_m = 4.0;     ///< between targets, and from the user
  int max_boxes = 3;              ///< 1..max_boxes boxes, each beside one UAV's target
  double min_corner_m = 1.6;      ///< the box corner's distance from that target [m]: above
                                  ///< d_O + 5σ_a + γ, the guarded law's look-ahead
  double max_corner_m = 3.0;
  double min_side_m = 1.0;        ///< box sides [m]
  double max_side_m = 3.0;
  double obstacle_distance_m = 1.0;  ///< d_O
  double actuation_noise_m = 0.05;   ///< σ_a
  int steps = 2000;
  int trials = 4;
};

namespace near_obstacle_detail {

inline double clearance_from_boxes(const VecRef& p, const std::vector<Box>& boxes) {
  double c = std::numeric_limits<double>::infinity();
  for (const Box& b : boxes) c = std::min(c, clearance(p, b));
  return c;
}

/// N targets in the annulus, UAV 1 on +x (the relative frame's axis), pairwise ≥ spacing.
inline Points formation(int n, const NearObstacleOptions& o, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> radius(o.min_radius_m, o.max_radius_m), angle(-M_PI, M_PI);
  Points t(2, n);
  t.col(0) << radius(rng), 0.0;
  for (int i = 1; i < n; ++i) {
    for (;;) {
      const double r = radius(rng), a = angle(rng);
      t.col(i) << r * std::cos(a), r * std::sin(a);
      bool ok = true;
      for (int j = 0; j < i && ok; ++j) ok = (t.col(i) - t.col(j)).norm() >= o.min_spacing_m;
      if (ok) break;
    }
  }
  return t;
}

/// A box with a corner `corner_m` from `p`, extending away from it.
inline Box box_beside(const VecRef& p, double corner_m, const NearObstacleOptions& o, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> angle(-M_PI, M_PI), side(o.min_side_m, o.max_side_m);
  const double a = angle(rng);
  const Vec dir = (Vec(2) << std::cos(a), std::sin(a)).finished();
  const Vec corner = p + corner_m * dir;
  const Vec far = corner + (Vec(2) << std::copysign(side(rng), dir[0]), std::copysign(side(rng), dir[1])).finished();
  return Box{corner.cwiseMin(far), corner.cwiseMax(far)};
}

}  // namespace near_obstacle_detail

/// Formation `index` of the set (held when `moving` is false). Draws until every target and
/// start is at least min_corner_m from every box, the user is clear of every box, and
/// validate_navigation accepts the scenario.
inline Scenario near_obstacle_formation(std::uint64_t index, bool moving, const NearObstacleOptions& o = {}) {
  using namespace near_obstacle_detail;
  std::mt19937_64 rng(0x0b57ac1e5ULL + 2 * index + (moving ? 1 : 0));
  std::uniform_int_distribution<int> uavs(o.min_uavs, o.max_uavs), boxes(1, o.max_boxes);
  std::uniform_real_distribution<double> corner(o.min_corner_m, o.max_corner_m), sigma_sh(3.4, 4.0);
  for (;;) {
    Scenario s;
    s.name = std::string(moving ? "moving" : "held") + "-near-obstacles-" + std::to_string(index);
    s.dimension = 2;
    s.user = Vec::Zero(2);
    const int n = uavs(rng);
    s.target = formation(n, o, rng);
    if (moving) {
      // A grid of 3 m beside the user, UAV 1 at (3, 0): the frame's axis, as the paper launches.
      const int columns = static_cast<int>(std::ceil(std::sqrt(n)));
      s.start.resize(2, n);
      for (int k = 0; k < n; ++k) s.start.col(k) << 3.0 * (1 + k / columns), 3.0 * (k % columns);
    } else {
      s.start = s.target;
    }
    const int b = boxes(rng);
    std::uniform_int_distribution<int> which(1, n - 1);  // not UAV 1: it defines the frame
    for (int k = 0; k < b; ++k) {
      const int i = which(rng);
      s.obstacles.push_back(box_beside(s.target.col(i), corner(rng), o, rng));
    }
    bool clear = clearance_from_boxes(s.user, s.obstacles) >= o.min_corner_m;
    for (int i = 0; i < n && clear; ++i)
      clear = clearance_from_boxes(s.target.col(i), s.obstacles) >= o.min_corner_m - 1e-9 &&
              clearance_from_boxes(s.start.col(i), s.obstacles) >= o.min_corner_m - 1e-9;
    if (!clear) continue;
    s.sensing.model = SensingModel::ranging;
    s.sensing.ranging.sigma_sh_db = sigma_sh(rng);
    s.sensing.ranging.path_loss_exponent = 2.5;
    s.control.obstacle_distance = o.obstacle_distance_m;
    s.control.actuation_noise_m = o.actuation_noise_m;
    s.simulation.steps = o.steps;
    s.simulation.trials = o.trials;
    s.simulation.seed = index + 1;
    s.simulation.bound = false;
    try {
      validate_navigation(s, s.name);
    } catch (const InputError&) {
      continue;
    }
    return s;
  }
}

}  // namespace skein::test
