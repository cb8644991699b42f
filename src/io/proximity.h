#pragma once
// First violations of the scenario's distance rules, found without visiting all pairs.
//
//   close pair     the first column i (in column order) with ‖p_i − p_j‖ < r for some j < i,
//                  and the smallest such j: the pair (i, j) of least i, then least j. The
//                  columns are sorted into a grid of cell c = max(r, floor) (only occupied
//                  cells stored) and each is compared with the earlier columns of its own and
//                  the 3^D − 1 adjacent cells. Columns pairwise ≥ r apart fill a cell of side
//                  r with at most K = 4 (2-D) or 8 (3-D), so a cell of more holds a pair among
//                  its first K + 1 columns, and the columns after that one cannot be the first
//                  violation: they are left out, every cell keeps at most K + 1 columns, and
//                  the search costs O(N log N) (the sort) whatever the density, where
//                  pairs_within (core/geometry.h) lists every pair (all N²/2 of a swarm packed
//                  inside r). For r below `floor` the bound needs the columns pairwise ≥ floor
//                  apart (the reader's coincidence check runs first).
//   near box       the first column i with a predicate true for some box (inside it, or
//                  clearance below d), and the smallest such box: a bounding-volume hierarchy
//                  over the boxes grown by d (identical boxes merged, the lowest index kept)
//                  is descended per column, O(log M) per column for boxes that do not pile
//                  up on each other, instead of the N × M of testing every pair.
// Internal to the reader (src/io): not installed.
#include <functional>
#include <optional>
#include <utility>
#include <vector>

#include "skein/core/geometry.h"

namespace skein::io {

/// Positions closer than this are coincident [m] (docs/scenario-format.md).
constexpr double kCoincidenceTolerance = 1e-9;

/// (i, j), j < i: the first column i of `points` (D × N) within distance < `radius` of an
/// earlier column j, the smallest such j; nullopt if none. `floor` [m]: the cell size's lower
/// bound (see above). Preconditions: radius > 0, finite points.
std::optional<std::pair<Eigen::Index, Eigen::Index>> first_close_pair(const Points& points, double radius,
                                                                       double floor);

/// A box hit by a position: true when `p` breaks the rule for `box`. Only called for boxes
/// whose bounds grown by the query's margin contain p.
using BoxRule = std::function<bool(const Vec& p, const Box& box)>;

/// (i, o): the first column i of `points` for which rule(p_i, boxes[o]) holds, the smallest
/// such o; nullopt if none. `margin` ≥ 0 [m]: the rule can only hold within `margin` of a box
/// (in every axis), i.e. inside the box grown by it.
std::optional<std::pair<Eigen::Index, std::size_t>> first_box_hit(const Points& points, const std::vector<Box>& boxes,
                                                                  double margin, const BoxRule& rule);

}  // namespace skein::io
