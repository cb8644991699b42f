#pragma once
// Shared helpers of the test suite: random geometries (central differences: jacobian_check.h).
#include <Eigen/Core>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>

#include "skein/core/frame.h"
#include "skein/core/geometry.h"
#include "skein/io/scenario.h"

namespace skein::test {

/// D × M random positions in [−scale, scale]^D whose pairwise distances are ≥ min_sep.
inline Points random_nodes(int dim, int count, std::mt19937_64& rng, double scale = 40.0, double min_sep = 2.0) {
  std::uniform_real_distribution<double> u(-scale, scale);
  Points p(dim, count);
  for (int c = 0; c < count; ++c) {
    for (;;) {
      for (int k = 0; k < dim; ++k) p(k, c) = u(rng);
      bool ok = true;
      for (int o = 0; o < c && ok; ++o) ok = (p.col(c) - p.col(o)).norm() >= min_sep;
      if (ok) break;
    }
  }
  return p;
}

/// The user and `n` UAVs on a 5 m grid of `columns` columns (default ⌈√(n+1)⌉) in the plane,
/// each UAV's coordinates jittered by U(−jitter, jitter) drawn from `rng` (x, then y), in the
/// relative frame they define (the user at a corner, UAV 1 next to it).
inline Points jittered_grid(int n, std::mt19937_64& rng, double jitter, int columns = 0) {
  std::uniform_real_distribution<double> u(-jitter, jitter);
  const int side = columns > 0 ? columns : static_cast<int>(std::ceil(std::sqrt(n + 1.0)));
  Points p = Points::Zero(2, n + 1);
  for (int k = 1; k <= n; ++k) {
    p(0, k) = 5.0 * (k % side) + u(rng);
    p(1, k) = 5.0 * (k / side) + u(rng);
  }
  return relative_frame(p)->to_relative(p);
}

/// The path of the shipped scenario `name` (scenarios/NAME.yaml).
inline std::string shipped_path(const std::string& name) {
  return std::string(SKEIN_SOURCE_DIR) + "/scenarios/" + name + ".yaml";
}

/// The shipped scenario `name`, read.
inline Scenario load_shipped(const std::string& name) { return load_scenario(shipped_path(name)); }

/// A file's whole text.
inline std::string read_text(const std::filesystem::path& p) {
  std::ifstream is(p);
  std::stringstream ss;
  ss << is.rdbuf();
  return ss.str();
}

/// Relative Frobenius distance ‖a − b‖ / ‖b‖.
inline double relative_error(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return (a - b).norm() / b.norm();
}

}  // namespace skein::test
