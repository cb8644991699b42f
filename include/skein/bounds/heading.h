#pragma once
// The bound on the frame's heading for every choice of UAV 1 at once (`uavs.reference: auto`,
// docs/scenario-format.md): heading_bound_rad (crlb.h) of the frame that UAV k defines, for
// k = 1…N, from one factorization.
//
// Set-up: the user at the origin, known; p_i the UAVs' positions relative to it (any axes); J
// the Fisher information of all D·N coordinates. Numbering UAV k 1 makes its D coordinates
// known and, in 3-D, the coordinate of UAV s (the one then numbered 2) along the frame's
// z-axis ẑ ∝ p_k × p_s. With Z = [E_k, E_s ẑ] the dropped columns (E_i: UAV i's D unit
// columns; 2-D Z = E_k) and Q an orthonormal basis of their complement, θ = Qᵀ x and
// J_θ = Qᵀ J Q. The frame's turn about ẑ moves UAV i by u_i = ẑ × p_i (2-D: (−y_i, x_i)),
// u = R ẑ with R = [e_a × p_i]_a the D·N × r turns (r = 1 in 2-D, 3 in 3-D); within θ it is
// w = u − E_k u_k (u has no component along E_s ẑ), and
//   σ_ψ²(k) = wᵀ Q J_θ⁻¹ Qᵀ w / ‖w‖⁴                                 (crlb.h, heading_bound_rad).
// J is singular along the turns about the user, so M = J + α F Fᵀ is factored once instead: F
// the unit columns of a UAV far from the user (3-D: and of a second, off its line), which fix
// the turns; α = max diag J. With W = M⁻¹,
//   K = Q (Qᵀ M Q)⁻¹ Qᵀ = W − W Z (Zᵀ W Z)⁻¹ Zᵀ W                     (block elimination)
//   Q J_θ⁻¹ Qᵀ = K + K F (I/α − Fᵀ K F)⁻¹ Fᵀ K                          (Woodbury: Qᵀ J Q = Qᵀ M Q − α Qᵀ F Fᵀ Q)
// so σ_ψ²(k) needs W's D × D diagonal blocks (the selected inverse on the sparse path), W's
// columns at F (and, in 3-D, at UAVs 1 and 2) and W R: one factorization, a few solves and
// O(1) work per UAV. Exact wherever the links' information at the turned positions is J
// turned — ranging in 2-D and 3-D, bearings in 2-D (an azimuth turns with the frame). A 3-D
// bearing's elevation is measured from the frame's xy-plane, which each choice of UAV 1 tilts:
// there heading_bound_rad is evaluated exactly for UAV 1 and the kHeadingCandidates UAVs
// farthest from the user only (the others +∞, `exhaustive` false).
//
// +∞ where the bound is: where UAV k leaves the frame undefined (on the user; in 3-D with UAV
// s on its line), where J_θ is not positive definite, and for every UAV where the links leave
// free a direction other than the turns (M not positive definite) — never a NaN.
#include <vector>

#include "skein/bounds/crlb.h"
#include "skein/sensing/measurement.h"

namespace skein {

/// 3-D with bearings: the UAVs farthest from the user evaluated besides UAV 1.
inline constexpr int kHeadingCandidates = 16;

struct ReferenceHeadings {
  /// heading_rad[k − 1]: heading_bound_rad [rad] with UAV k numbered 1 as `uavs.reference: k`
  /// numbers it (UAVs 1 and k trade places); +∞ where unbounded or not evaluated.
  std::vector<double> heading_rad;
  bool exhaustive = true;  ///< every UAV evaluated (false: 3-D bearings, the candidates only)
  /// The UAV of least bound (1…N; the first of those equal to it within a relative 1e-9, so
  /// UAV 1 where it is as good), 0 when every bound is +∞.
  int best() const;
};

/// heading_bound_rad with UAV k (1…N) numbered 1 as `uavs.reference: k` numbers it — UAVs 1
/// and k trade places, the frame the renumbered swarm defines — evaluated directly (one
/// factorization per k); +∞ where UAV k leaves the frame undefined.
double heading_bound_with_reference(const Points& nodes, const std::vector<Link>& links, const SensorModel& model,
                                    int k, const CrlbOptions& options = {});

/// The bound on the frame's heading for each choice of UAV 1, from the links at D × (N+1)
/// `nodes` (column 0 the user, column k UAV k; any axes, the bounds do not depend on them).
ReferenceHeadings heading_bounds_by_reference(const Points& nodes, const std::vector<Link>& links,
                                              const SensorModel& model, const CrlbOptions& options = {});

}  // namespace skein
