#pragma once
// Shared helpers of the test suite: random geometries (central differences: jacobian_check.h).
#include <Eigen/Core>
#include <random>

#include "skein/core/geometry.h"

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

/// Relative Frobenius distance ‖a − b‖ / ‖b‖.
inline double relative_error(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return (a - b).norm() / b.norm();
}

}  // namespace skein::test
