#pragma once
// The anchor-free (relative) frame and the gauge of the unknowns (paper §II; docs/model.md).
//
// Without anchors the user defines the frame: origin at the user p_0, x-axis along the
// baseline b = [p_0, p̂_1] toward UAV 1, y-axis the x-axis turned by +π/2 (paper §II); in
// 3-D the frame also puts UAV 2 in the xy-plane (Gram–Schmidt on p_1 − p_0, p_2 − p_0).
//   p_rel = R (p_world − p_0),   R orthonormal with rows the frame's axes.
// In that frame the user and UAV 1 are known (N_r = 1) and the unknowns are
//   2-D: θ = (x_2, y_2, …, x_N, y_N),            2(N − 1) parameters,
//   3-D: θ = (x_2, y_2, x_3, y_3, z_3, …),        3(N − 1) − 1 parameters (z_2 = 0).
// Ordering note: the paper stacks all x then all y (eq. (1)); skein interleaves the
// coordinates of each UAV so that κ_i is a contiguous D × D block. The two orderings are a
// permutation of each other; traces and blocks are the same.
#include <Eigen/Core>
#include <optional>
#include <vector>

#include "skein/core/geometry.h"

namespace skein {

/// A rigid frame: p_rel = rotation · (p_world − origin).
struct RelativeFrame {
  Vec origin;
  Eigen::MatrixXd rotation;  ///< D × D, orthonormal, det = +1

  Points to_relative(const Points& world) const;
  Points to_world(const Points& relative) const;
  /// The same into `out` (its storage reused; `out` must not alias the argument).
  void to_relative(const Points& world, Points& out) const;
  void to_world(const Points& relative, Points& out) const;
  /// A D × D covariance of a relative position in the world: Σ_w = Rᵀ Σ R.
  Eigen::MatrixXd covariance_to_world(const Eigen::MatrixXd& relative) const;
};

/// The anchor-free frame of D × M `nodes` (column 0 the user, 1 UAV 1, 2 UAV 2).
/// Empty when it is undefined: UAV 1 on the user, or (3-D) UAV 2 on the user–UAV 1 line.
std::optional<RelativeFrame> relative_frame(const Points& nodes, double tolerance_m = 1e-9);
/// The same into `out` (its storage reused); false, `out` unspecified, when undefined.
bool relative_frame(const Points& nodes, RelativeFrame& out, double tolerance_m = 1e-9);

/// Completes a rotation whose first row (2-D) or first two rows (3-D, orthonormal) are set:
/// 2-D row 1 = row 0 turned by +π/2, 3-D row 2 = row 0 × row 1 — what relative_frame does, so
/// a frame rebuilt from its axes (a log's pose) equals it to the bit.
void complete_rotation(Eigen::MatrixXd& rotation);

/// Where each node's unknown coordinates sit in θ.
struct Gauge {
  int dimension = 2;
  std::vector<int> offset;  ///< first index in θ of node n's unknowns (−1: fully known)
  std::vector<int> free;    ///< how many leading coordinates of node n are unknown (0..D)
  int size = 0;             ///< length of θ

  /// The anchor-free gauge above for `nodes` nodes (user + N UAVs) in `dimension` D.
  static Gauge anchor_free(int dimension, int nodes);
  int node_count() const { return static_cast<int>(offset.size()); }
};

}  // namespace skein
