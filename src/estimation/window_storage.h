#pragma once
// Internal to the trajectory window (window.h), not installed: the storage of the window's
// quadratic model. For the epochs j = 0 … w−1 linearized at θ̄_j, the model
//   m(θ) = ½‖θ_0 − μ‖²_Y + Σ_{j≥1} ½‖θ_j − A_j θ_{j−1} − c_j‖²_{Q_j⁻¹}
//          + Σ_j (½ (θ_j − θ̄_j)ᵀ H_j (θ_j − θ̄_j) − b̄_jᵀ (θ_j − θ̄_j))
// has the Hessian M (block tridiagonal, one block per epoch) and at θ the descent
// r = −∇m(θ); the Gauss–Newton step is δ = M⁻¹ r. A storage keeps H_j, Y, μ and the motion
// (A_j, c_j, Q_j) in its own form and answers:
//   start / arrive      the prior at the first epoch; the motion into a new epoch, and its
//                       links' LOS uncertainty and gate verdicts against the predicted
//                       covariance (whose blocks only the storage can give);
//   linearize           H_j, b̄_j, the cost and each node's own block at θ_j;
//   prior_cost, motion_cost, descent, step — the model;
//   marginalize_oldest  epoch 0 into the prior of epoch 1;
//   keep_covariance     the newest epoch's marginal covariance from the last factor.
// Its two implementations: dense blocks with an incremental block Cholesky (window_dense.h)
// and the chordal pattern of range-limited swarms with one sparse factor (window_chordal.h).
#include <Eigen/Core>
#include <memory>
#include <vector>

#include "estimation/residuals.h"
#include "estimation/window.h"
#include "skein/core/frame.h"
#include "skein/core/geometry.h"
#include "skein/estimation/smoother.h"
#include "skein/sensing/measurement.h"

namespace skein {

class WindowStorage {
 public:
  virtual ~WindowStorage() = default;
  /// For the unknowns `gauge` (called by the window's reset()).
  virtual void reset(const Gauge& gauge) = 0;
  /// The prior N(θ_0, σ_max² I) of the window's first epoch.
  virtual void start(WindowEpochs& epochs) = 0;
  /// The motion into `e` (its `nodes`, `predicted`, `theta` and `z` set; `rotation` the
  /// frame's turn R of the prediction) from the newest of `epochs`: c_j and Q_j; then its
  /// links' LOS flags (uncertain_los) and the gate's verdicts against the predicted
  /// covariance (gated links NaN in e.z); where e.exact is false, the gate's normal equations
  /// are e's linearization (linearize()). May leave links off its storage (NaN) and
  /// relinearize `epochs` for it.
  virtual void arrive(WindowEpoch& e, WindowEpochs& epochs, const Eigen::MatrixXd& rotation,
                      const RelativeFrame& frame, const std::vector<Box>& boxes) = 0;
  /// Epoch j's measurements at its θ_j: H_j, and e's `descent`, `cost`, `own`; e.at ← θ_j.
  virtual void linearize(std::size_t j, WindowEpoch& e) = 0;
  /// ½‖θ_0 − μ‖²_Y (up to a constant).
  virtual double prior_cost(const WindowEpochs& epochs) const = 0;

  /// ½‖θ_j − A_j θ_{j−1} − c_j‖²_{Q_j⁻¹} (j ≥ 1).
  virtual double motion_cost(const WindowEpochs& epochs, std::size_t j) const = 0;
  /// r = −∇m at the current estimates, stacked oldest first.
  virtual Eigen::VectorXd descent(const WindowEpochs& epochs) const = 0;
  /// The Gauss–Newton step M⁻¹ r at the current linearization (r = descent()); factors M.
  virtual Eigen::VectorXd step(const WindowEpochs& epochs, const Eigen::VectorXd& r) = 0;
  /// Whether relinearizing epoch j refactors the epochs j … newest only (the window then
  /// refines incrementally once the launch is over).
  virtual bool incremental() const = 0;
  /// The model's minimizer θ + M⁻¹ r per epoch, from the factor of the current linearization
  /// (refactored where it changed); an incremental storage solves for it directly.
  virtual std::vector<Eigen::VectorXd> minimizer(const WindowEpochs& epochs);
  /// Epoch 0 into the prior of epoch 1, its blocks dropped (the window then drops the epoch).
  virtual void marginalize_oldest(const WindowEpochs& epochs) = 0;
  /// The newest epoch's marginal covariance from the factor of the current linearization.
  virtual void keep_covariance(const WindowEpochs& epochs) = 0;
  /// Node n's D × D block of it (zero rows for known coordinates; zero before the first step).
  virtual Eigen::MatrixXd node_covariance(int n) const = 0;
  /// √(tr P / n) of the newest epoch's covariance P (read by the incremental refinement).
  virtual double rms_sigma() const = 0;
  /// The dense P of the newest epoch; null where the storage holds blocks only.
  virtual const Eigen::MatrixXd* covariance() const = 0;
  /// M assembled dense (the tests' reference).
  virtual Eigen::MatrixXd hessian(const WindowEpochs& epochs) const = 0;
  /// How often the storage chose its pattern (1 at the start, +1 per re-choice; 0 where it
  /// has none).
  virtual int pattern_choices() const { return 0; }

  /// Whether a factor needed a ridge since clear_degenerate().
  bool degenerate() const { return degenerate_; }
  void clear_degenerate() { degenerate_ = false; }

 protected:
  bool degenerate_ = false;
};

/// Epoch e's measurement form (residuals.h) for a storage's linearization, its cost into
/// e.cost: the exact likelihood with its `uncertain` links in the reference form at the
/// iterate, or, where e.exact is false, every range in the reference form at
/// epoch_reference(e), its prediction.
inline ResidualForm epoch_form(WindowEpoch& e) {
  ResidualForm form;
  form.cost = &e.cost;
  form.likelihood = e.exact;
  if (e.exact) form.reference_links = &e.uncertain;
  return form;
}
inline const Points& epoch_reference(const WindowEpoch& e) { return e.exact ? e.nodes : e.predicted; }

/// The gate's form at e's arrival, the reference form at its prediction: the verdicts struck
/// into e.z, and, where that is e's form (e.exact false), its linearization there (e.at set,
/// the cost collected); otherwise no Hᵀ H is assembled, and linearize() writes the epoch's own.
inline ResidualForm arrival_form(WindowEpoch& e) {
  ResidualForm form;
  form.strike = &e.z;
  form.verdicts_only = e.exact;
  if (!e.exact) {
    form.cost = &e.cost;
    e.at = e.theta;
  }
  return form;
}

/// Dense blocks (window_dense.h) and the chordal pattern (window_chordal.h).
std::unique_ptr<WindowStorage> make_dense_storage(const SensorModel& model, const SmootherOptions& options);
std::unique_ptr<WindowStorage> make_chordal_storage(const SensorModel& model, const SmootherOptions& options);

}  // namespace skein
