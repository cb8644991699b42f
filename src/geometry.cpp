#include "skein/geometry.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace skein {

bool segment_intersects_box(const Vec& a, const Vec& b, const Box& box) {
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

bool line_of_sight(const Vec& a, const Vec& b, const std::vector<Box>& obstacles) {
  return std::none_of(obstacles.begin(), obstacles.end(),
                      [&](const Box& o) { return segment_intersects_box(a, b, o); });
}

bool inside(const Vec& p, const Box& box) {
  return (p.array() >= box.min.array()).all() && (p.array() <= box.max.array()).all();
}

double clearance(const Vec& p, const Box& box, Vec* gradient_out) {
  const Vec nearest = p.cwiseMax(box.min).cwiseMin(box.max);
  const Vec delta = p - nearest;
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
    *gradient_out = Vec::Zero(p.size());
    (*gradient_out)[axis] = sign;
  }
  return -depth;
}

}  // namespace skein
