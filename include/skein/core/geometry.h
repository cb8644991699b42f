#pragma once
// Geometry of the world: points, axis-aligned box obstacles, line of sight and clearance.
//
//   Box            B = { x ∈ R^D : min ≤ x ≤ max }                (component-wise)
//   line of sight  p_ij = 1  ⇔  segment [p_i, p_j] ∩ B = ∅ for every obstacle B
//                  (slab test: the segment a + t (b − a), t ∈ [0, 1], meets B iff the
//                  intersection of the per-axis parameter intervals is non-empty)
//   clearance      l(p, B) = ‖p − Π_B(p)‖ outside B (Π_B the nearest point of B), and
//                  −(depth to the nearest face) inside B: a signed distance.
//                  ∇_p l = (p − Π_B(p)) / l outside (unit normal away from the obstacle),
//                  the outward normal of the nearest face inside.
// These are the l_{i,o_j} and the constraint set T ∩ O = ∅ of the paper's eq. (5).
//   neighbours     the pairs i < j with ‖p_i − p_j‖ ≤ r, found through a uniform grid of
//                  cell r (only the occupied cells are stored, so the grid's extent costs nothing): each node's pairs
//                  lie in its own and the 3^D − 1 adjacent cells, O(M + pairs) for a
//                  bounded density instead of the M²/2 of all pairs.
//
// Dimension: positions are dynamic Eigen vectors (Eigen::VectorXd) and sets of positions
// are D × M matrices, one column per node. D ∈ {2, 3} is a run-time property of a
// scenario, so one binary, one scenario format and one set of tests serve both; the hot
// loops (Fisher information, measurement generation) dispatch once on D to fixed-size
// kernels, so the dynamic type costs nothing where it matters. 3-D is a dimension change,
// not a rewrite.
#include <Eigen/Core>
#include <utility>
#include <vector>

namespace skein {

/// A position in D dimensions [m].
using Vec = Eigen::VectorXd;
/// D × M matrix of positions [m], one column per node.
using Points = Eigen::MatrixXd;
/// A read-only position argument: a Vec or a column of Points, without a copy.
using VecRef = Eigen::Ref<const Vec>;

/// Axis-aligned box obstacle [m]. Precondition: min.size() == max.size(), min ≤ max.
struct Box {
  Vec min;
  Vec max;
};

/// True when the closed segment [a, b] meets the closed box (touching counts as blocked).
/// Works for a == b (then: point inside box).
bool segment_intersects_box(const VecRef& a, const VecRef& b, const Box& box);

/// LOS flag p_ij (docs/model.md): true unless [a, b] meets one of the obstacles.
bool line_of_sight(const VecRef& a, const VecRef& b, const std::vector<Box>& obstacles);

/// True when p lies in the closed box.
bool inside(const VecRef& p, const Box& box);

/// Signed clearance of p from the box [m] (negative inside). When gradient_out is given it
/// receives ∇_p l, a unit vector pointing away from the obstacle (its storage reused).
double clearance(const VecRef& p, const Box& box, Vec* gradient_out = nullptr);

/// The pairs (i, j), i < j, of columns of `nodes` (D × M) within `radius` [m] of each other
/// (‖p_i − p_j‖ ≤ radius), sorted by (i, j). radius = +∞ gives every pair. Precondition:
/// radius > 0, finite positions.
std::vector<std::pair<int, int>> pairs_within(const Points& nodes, double radius);

}  // namespace skein
