#pragma once
// Internal to the EKF (estimation/ekf.h), not installed: how the filter stores its
// information. The filter — predict, gate, Gauss–Newton update, posterior — is written once
// (ekf.cpp) over this interface; its two implementations are
//   dense:   P as a dense matrix — the exact filter, P⁻ = P⁺ + Q, Y⁻ = (P⁻)⁻¹, A = Y⁻ + HᵀWH
//            factored by a dense Cholesky (n³ per step);
//   chordal: the information Y on the chordal pattern F of the range-limited pairs
//            (bounds/information_chain.h): Y⁻ is the maximum-determinant completion of
//            (Y⁻¹ + Q) on F, A = Y⁻ + HᵀWH on F factored by the supernodal Cholesky
//            (linalg/sparse.h), the posterior's covariance its selected inverse on F.
// Both gate a residual r_l against its predicted spread 1 + g_lᵀ P⁻ g_l (the covariance
// entries on F suffice: each UAV's block and each measured pair's cross block).
#include <Eigen/Core>
#include <memory>
#include <vector>

#include "skein/core/geometry.h"
#include "skein/estimation/ekf.h"
#include "skein/sensing/measurement.h"

namespace skein {

class EkfInformation {
 public:
  virtual ~EkfInformation() = default;
  /// Whether start() reads the snapshot ML's dense covariance (the localizer computes it).
  virtual bool wants_ml_covariance() const = 0;
  /// P⁺ of the first step, at the snapshot ML `nodes` of the measurements `z`
  /// (`ml_covariance`: the localizer's κ, when wants_ml_covariance()).
  virtual void start(const Points& nodes, const Measurements& z, const Eigen::MatrixXd& ml_covariance) = 0;
  /// P⁺ of the first step from the measurements `z` alone linearized at `at` (no prior, no
  /// gate): P⁺ = (HᵀWH)⁻¹ there, floored as posterior(false). `step`: the Gauss–Newton step
  /// δ = P⁺ b from `at` (b = −HᵀW r); `own`: each node's D × D block of HᵀWH; returns δᵀ b.
  virtual double start_at(const Points& at, const Measurements& z, Eigen::VectorXd& step,
                          std::vector<Eigen::MatrixXd>& own) = 0;
  /// P⁻ = P⁺ + Q at `predicted`. May leave links of `z` out of the update (set them NaN):
  /// the chordal storage's links off its pattern.
  virtual void predict(const Points& predicted, Measurements& z) = 0;
  /// Turns the update's prior — Y⁻, and the P⁻ the gate reads for the links of `z` (those
  /// predict() was given) — by ψ more: Y⁻ ← B_ψ Y⁻ B_ψᵀ (estimation/frame_turn.h), so that
  /// its weak direction follows the estimate's turn.
  virtual void turn_prior(double psi, const Measurements& z) = 0;
  /// The update's normal equations at `nodes`: A = Y⁻ + HᵀWH, b = −HᵀW r − Y⁻ (θ − m) with
  /// `from_prediction` = θ − m (m the prior's mean, θ⁻ carried along the turn), the gated
  /// residuals left out; A factored. `own`: each node's
  /// D × D block of HᵀWH. False when A is not definite above the 1/σ_max² floor.
  virtual bool linearize(const Points& nodes, const Points& predicted, const Measurements& z,
                         const Eigen::VectorXd& from_prediction, Eigen::VectorXd& b,
                         std::vector<Eigen::MatrixXd>& own) = 0;
  /// A⁻¹ b with the last linearize()'s factor. Precondition: it returned true.
  virtual Eigen::VectorXd solve(const Eigen::VectorXd& b) const = 0;
  /// P⁺ = A⁻¹ of the last linearize(): from its factor when `factored`, else of A with its
  /// eigenvalues (dense) or its diagonal (chordal) floored at 1/σ_max².
  virtual void posterior(bool factored) = 0;
  /// The block of P⁺ on θ's entries first … first + size − 1.
  virtual Eigen::MatrixXd covariance_block(int first, int size) const = 0;
  /// The dense P⁺; null for the chordal storage.
  virtual const Eigen::MatrixXd* covariance() const = 0;
  /// Chordal storage: how often the pattern was chosen; 0 for the dense one.
  virtual int pattern_choices() const = 0;
};

/// The dense storage (the exact filter) and the chordal one, for the unknowns `gauge`.
std::unique_ptr<EkfInformation> make_dense_information(const SensorModel& model, const Gauge& gauge,
                                                       const EkfOptions& options);
std::unique_ptr<EkfInformation> make_chordal_information(const SensorModel& model, const Gauge& gauge,
                                                         const EkfOptions& options);

}  // namespace skein
