#include "skein/core/geometry.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>

namespace skein {

bool segment_intersects_box(const VecRef& a, const VecRef& b, const Box& box) {
  // Slab method: intersect the parameter intervals {t : min_k ≤ a_k + t d_k ≤ max_k}.
  double t0 = 0.0, t1 = 1.0;
  for (Eigen::Index k = 0; k < a.size(); ++k) {
    const double d = b[k] - a[k];
    if (d == 0.0) {
      if (a[k] < box.min[k] || a[k] > box.max[k]) return false;
      continue;
    }
    double lo = (box.min[k] - a[k]) / d;
    double hi = (box.max[k] - a[k]) / d;
    if (lo > hi) std::swap(lo, hi);
    t0 = std::max(t0, lo);
    t1 = std::min(t1, hi);
    if (t0 > t1) return false;
  }
  return true;
}

bool line_of_sight(const VecRef& a, const VecRef& b, const std::vector<Box>& obstacles) {
  return std::none_of(obstacles.begin(), obstacles.end(),
                      [&](const Box& o) { return segment_intersects_box(a, b, o); });
}

bool inside(const VecRef& p, const Box& box) {
  return (p.array() >= box.min.array()).all() && (p.array() <= box.max.array()).all();
}

double clearance(const VecRef& p, const Box& box, Vec* gradient_out) {
  // Per-thread workspaces: the same expressions on the same types for every caller, without
  // an allocation per call.
  thread_local Vec nearest, delta;
  nearest = p.cwiseMax(box.min).cwiseMin(box.max);
  delta = p - nearest;
  const double outside = delta.norm();
  if (outside > 0.0) {
    if (gradient_out) *gradient_out = delta / outside;
    return outside;
  }
  // Inside (or on the surface): depth to the nearest face, outward normal of that face.
  double depth = std::numeric_limits<double>::infinity();
  Eigen::Index axis = 0;
  double sign = 1.0;
  for (Eigen::Index k = 0; k < p.size(); ++k) {
    const double to_min = p[k] - box.min[k];
    const double to_max = box.max[k] - p[k];
    if (to_min < depth) { depth = to_min; axis = k; sign = -1.0; }
    if (to_max < depth) { depth = to_max; axis = k; sign = 1.0; }
  }
  if (gradient_out) {
    gradient_out->setZero(p.size());
    (*gradient_out)[axis] = sign;
  }
  return -depth;
}

}  // namespace skein

namespace skein {

std::vector<std::pair<int, int>> pairs_within(const Points& nodes, double radius) {
  const int m = static_cast<int>(nodes.cols());
  const Eigen::Index dim = nodes.rows();
  std::vector<std::pair<int, int>> pairs;
  if (m < 2) return pairs;
  const double r2 = radius * radius;
  // Few nodes, or a radius that covers the whole swarm: every pair, tested.
  const Vec lo = nodes.rowwise().minCoeff(), hi = nodes.rowwise().maxCoeff();
  if (m <= 32 || !std::isfinite(radius) || (hi - lo).maxCoeff() <= radius) {
    for (int i = 0; i < m; ++i)
      for (int j = i + 1; j < m; ++j)
        if ((nodes.col(i) - nodes.col(j)).squaredNorm() <= r2) pairs.emplace_back(i, j);
    return pairs;
  }
  // Cells of side `radius`, keyed by their integer coordinates, nodes sorted by cell.
  using Key = std::array<std::int64_t, 3>;
  auto key_of = [&](Eigen::Index n) {
    Key k{0, 0, 0};
    for (Eigen::Index c = 0; c < dim; ++c)
      k[static_cast<std::size_t>(c)] = static_cast<std::int64_t>(std::floor((nodes(c, n) - lo[c]) / radius));
    return k;
  };
  std::vector<std::pair<Key, int>> order(static_cast<std::size_t>(m));
  for (int n = 0; n < m; ++n) order[static_cast<std::size_t>(n)] = {key_of(n), n};
  std::sort(order.begin(), order.end());
  std::map<Key, std::pair<std::size_t, std::size_t>> cells;  // key → [begin, end) in order
  for (std::size_t b = 0; b < order.size();) {
    std::size_t e = b;
    while (e < order.size() && order[e].first == order[b].first) ++e;
    cells.emplace(order[b].first, std::pair{b, e});
    b = e;
  }
  const int reach_z = dim == 3 ? 1 : 0;
  for (const auto& [key, range] : cells) {
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -reach_z; dz <= reach_z; ++dz) {
          const Key other{key[0] + dx, key[1] + dy, key[2] + dz};
          if (other < key) continue;  // each pair of cells once
          const auto it = cells.find(other);
          if (it == cells.end()) continue;
          const bool same = other == key;
          for (std::size_t a = range.first; a < range.second; ++a)
            for (std::size_t b = same ? a + 1 : it->second.first; b < it->second.second; ++b) {
              const int i = order[a].second, j = order[b].second;
              if ((nodes.col(i) - nodes.col(j)).squaredNorm() <= r2) pairs.emplace_back(std::min(i, j), std::max(i, j));
            }
        }
  }
  std::sort(pairs.begin(), pairs.end());
  return pairs;
}

}  // namespace skein
