#pragma once
// Internal pieces of the snapshot localizer (not installed), reachable by the tests: the
// residuals exactly as Levenberg–Marquardt sees them and the classical MDS start
// (skein/estimation/localizer.h has the mathematics).
#include <Eigen/Core>

#include "skein/estimation/localizer.h"

namespace skein {

/// The residuals r of link `link` of `z` exactly as Levenberg–Marquardt sees them (the cost is
/// ½ Σ_links ‖r‖², robust losses folded in as r̃ = sign(r) √ρ(r²)), with their Jacobians
/// ∂r/∂p_i and ∂r/∂p_j ((size of r) × D), at the D-vectors pi, pj. r is empty when the link
/// carries nothing (an invalid value, an NLOS bearing without ranging). Exposed for tests
/// (analytic Jacobians against numerical differences).
struct LinkResiduals {
  Eigen::VectorXd r;
  Eigen::MatrixXd jacobian_i;
  Eigen::MatrixXd jacobian_j;
};
LinkResiduals link_residuals(const Measurements& z, std::size_t link, const SensorModel& model, const Vec& pi,
                             const Vec& pj, const LocalizerOptions& options = {});

/// Classical MDS of a complete (node_count²) distance matrix, in the gauge: user at the
/// origin, UAV 1 on +x, UAV 2 at y ≥ 0. Exposed for tests.
Points classical_mds(const Eigen::MatrixXd& distances, int dimension);

}  // namespace skein
