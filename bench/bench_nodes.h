// Node sets the benchmarks share: the user at the origin and N UAVs on a circle of radius 45 m,
// in the relative frame (column 0 the user).
#pragma once

#include "skein/io/scenario.h"

namespace skein_bench {

inline skein::Points circle_nodes(int n) {
  skein::Points p = skein::Points::Zero(2, n + 1);
  p.rightCols(n) = skein::circle_formation(Eigen::Vector2d::Zero(), 45.0, n);
  return p;
}

}  // namespace skein_bench
