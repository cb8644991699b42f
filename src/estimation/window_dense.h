#pragma once
// Internal to the trajectory window (window.h), not installed: its dense storage, each
// epoch's linearization and its block of the factor kept from one epoch to the next so that
// a step refactors only the blocks that changed (iSAM2's incremental idea on a chain).
//   The motion: A_j = R_j on each UAV (the frame's turn of the prediction), Q_j =
//   σ² (I + v vᵀ / d1²) (bounds/posterior_crlb.h), Q_j⁻¹ by Sherman–Morrison. The model's
//   minimizer solves M θ = b, M block tridiagonal:
//     M_jj = H_j + (j = 0 ? Y : Q_j⁻¹) + A_{j+1}ᵀ Q_{j+1}⁻¹ A_{j+1},   M_{j,j−1} = −Q_j⁻¹ A_j,
//     b_j  = H_j θ̄_j + b̄_j + (j = 0 ? η : Q_j⁻¹ c_j) − (Q_{j+1}⁻¹ A_{j+1})ᵀ c_{j+1}
//   (the prior ½ θ_0ᵀ Y θ_0 − ηᵀ θ_0, η = Y μ).
//   Factor, oldest first: S_0 = M_00;  X_j = L_{j−1}⁻¹ M_{j,j−1}ᵀ,  S_j = M_jj − X_jᵀ X_j = L_j L_jᵀ,
//     y_j = L_j⁻¹ (b_j − X_jᵀ y_{j−1}). Block j depends on the epochs ≤ j only: a new
//     linearization of epoch j refactors j … newest, a new epoch the two newest.
//   Solve, newest first: θ_j = L_j⁻ᵀ (y_j − X_{j+1} θ_{j+1}); S_newest⁻¹ is the newest epoch's
//     marginal covariance.
//   Marginalizing the oldest epoch with its factor leaves every other block as it is:
//     Y ← Q_1⁻¹ − X_1ᵀ X_1 (= (A_1 (M_00 − A_1ᵀ Q_1⁻¹ A_1)⁻¹ A_1ᵀ + Q_1)⁻¹ by Woodbury),
//     η ← Q_1⁻¹ c_1 − X_1ᵀ y_0.
//   The gate's predicted covariance is P⁻ = A P Aᵀ + Q from the newest epoch's P.
#include <Eigen/Core>
#include <deque>
#include <optional>
#include <vector>

#include "estimation/window_storage.h"

namespace skein {

/// The dense storage's blocks of one epoch.
struct DenseBlocks {
  // The motion from the epoch before: θ_j = A θ_{j−1} + c + w, A = R on each UAV.
  Eigen::MatrixXd rotation;  ///< R (D × D)
  Eigen::VectorXd v;         ///< the frame's rotation direction (bounds/information_chain.h)
  double d1 = 1.0;
  double sigma = 1.0;        ///< σ of Q (WindowEpoch::process_sigma)
  /// Q⁻¹, Q⁻¹ A, Aᵀ Q⁻¹ A, made on first use (DenseStorage::motion): a filter's window
  /// marginalizes the epoch before from its covariance and never reads them.
  struct Information {
    Eigen::MatrixXd qi, qi_a, a_qi_a;
  };
  mutable std::optional<Information> information;
  Eigen::MatrixXd fisher;    ///< H_j
  // Its block of the factor.
  Eigen::MatrixXd lower;     ///< L_j: S_j = L_j L_jᵀ
  Eigen::MatrixXd x;         ///< X_j (j ≥ 1)
  Eigen::VectorXd y;         ///< y_j
};

class DenseStorage final : public WindowStorage {
 public:
  DenseStorage(const SensorModel& model, const SmootherOptions& options);

  void reset(const Gauge& gauge) override;
  void start(WindowEpochs& epochs) override;
  void arrive(WindowEpoch& e, WindowEpochs& epochs, const Eigen::MatrixXd& rotation, const RelativeFrame& frame,
              const std::vector<Box>& boxes) override;
  void linearize(std::size_t j, WindowEpoch& e) override;
  double prior_cost(const WindowEpochs& epochs) const override;
  double motion_cost(const WindowEpochs& epochs, std::size_t j) const override;
  Eigen::VectorXd descent(const WindowEpochs& epochs) const override;
  Eigen::VectorXd step(const WindowEpochs& epochs, const Eigen::VectorXd& r) override;
  bool incremental() const override { return true; }
  std::vector<Eigen::VectorXd> minimizer(const WindowEpochs& epochs) override;
  void marginalize_oldest(const WindowEpochs& epochs) override;
  void keep_covariance(const WindowEpochs& epochs) override;
  Eigen::MatrixXd node_covariance(int n) const override;
  double rms_sigma() const override;
  const Eigen::MatrixXd* covariance() const override { return &covariance_; }
  Eigen::MatrixXd hessian(const WindowEpochs& epochs) const override;

  // For the tests.
  const DenseBlocks& blocks(std::size_t j) const { return blocks_[j]; }
  /// The blocks from the first changed one to the newest. A block that is not definite in
  /// floating point takes a ridge (reported: degenerate()).
  void factor(const WindowEpochs& epochs);
  /// The model's minimizer M⁻¹ b from the factor (factor() first), per epoch.
  std::vector<Eigen::VectorXd> solve(const WindowEpochs& epochs) const;
  /// S_j⁻¹ from the factor: for the newest epoch, its marginal covariance.
  Eigen::MatrixXd block_inverse(std::size_t j) const;

 private:
  const DenseBlocks::Information& motion(std::size_t j) const;         ///< block j's, made once
  Eigen::MatrixXd diagonal(std::size_t j) const;                       ///< M_jj
  Eigen::VectorXd rhs(const WindowEpochs& epochs, std::size_t j) const;  ///< b_j

  SensorModel model_;
  SmootherOptions options_;
  Gauge gauge_;
  std::deque<DenseBlocks> blocks_;     ///< beside the window's epochs
  Eigen::MatrixXd prior_information_;  ///< Y
  Eigen::VectorXd prior_linear_;       ///< η
  Eigen::MatrixXd covariance_;         ///< the newest epoch's marginal covariance
  Eigen::MatrixXd predicted_covariance_;  ///< P⁻ of the newest epoch at its arrival
  bool posterior_kept_ = false;        ///< covariance_ is the one epoch's last factor (the filter's)
  std::size_t dirty_ = 0;              ///< the first block of the factor to recompute
};

}  // namespace skein
