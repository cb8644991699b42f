#pragma once
// Internal to the trajectory window (window.h), not installed: its storage on sparse
// matrices, for range-limited swarms. Every matrix is kept on the chordal pattern F of the
// EKF's sparse path (ekf.h):
//   – the prior of the oldest epoch lives on F. Marginalizing epoch 0 is the sparse EKF's
//     prediction from the posterior of its own factors, Λ_0 = Y + H_0: the information of
//     the maximum-determinant completion of (Λ_0⁻¹ + Q_1) on F (bounds/information_chain.h),
//     mean μ_1 = μ_0⁺ + c_1 with μ_0⁺ = θ̄_0 + Λ_0⁻¹ (b̄_0 − Y (θ̄_0 − μ));
//   – the motion's Jacobian is the identity: the frame's per-step turn R_j (near I) stays in
//     the offsets c_j = θ_j⁻ − θ_{j−1} and out of the Jacobian, as in the EKF's P⁻ = P⁺ + Q.
//   Links off F are left out; beyond `repattern_fraction` of a new epoch's links F is chosen
//   again (the prior moved onto it as the EKF moves its information) and the window's epochs
//   leave out the links the new F does not hold.
//   Q_j⁻¹ = I/σ² − u_j u_jᵀ, u_j = v_j / (σ √(d1² + v_jᵀ v_j)) (Sherman–Morrison), is dense, so
//   the window's Hessian is written M = M_s − B Bᵀ: M_s sparse — block tridiagonal, F on each
//   diagonal block, −I/σ² on the couplings — and B's column j the rank-one direction of motion
//   j, W_jᵀ u_j (u_j on epoch j, −u_j on epoch j−1). By Woodbury, with G = M_s⁻¹ B and
//   S = I − Bᵀ G (definite with M),
//     M⁻¹ r = M_s⁻¹ r + G S⁻¹ Gᵀ r:
//   one sparse factor of M_s per Gauss–Newton step (its analysis kept while F and the window's
//   length are) and w − 1 more solves. The factor is of the whole window, so the storage is
//   not incremental: every step relinearizes every epoch, and the window is kept short
//   (`sparse_lag`).
//   The newest epoch's covariance blocks (the gate's and node_covariance()): of a linear chain
//   the newest epoch's marginal is its filtered posterior, so a forward pass carries each
//   older epoch into the prior of the next as the marginalization does (the completion on F)
//   and factors the newest's own information Y_{w−1} + H_{w−1} on F — one epoch's factor and
//   selected inverse per older epoch and one more, where the joint factor's selected inverse
//   costs about w³ one epoch's. Its first carry is the next step's marginalization, kept for
//   it. A window of one epoch takes M_s's selected inverse.
#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <deque>
#include <vector>

#include "bounds/information_chain.h"
#include "estimation/residuals.h"
#include "estimation/window_storage.h"
#include "linalg/sparse.h"

namespace skein {

/// The chordal storage's blocks of one epoch.
struct ChordalBlocks {
  Eigen::VectorXd u;                   ///< Q_j⁻¹'s rank-one direction (j ≥ 1)
  double sigma = 1.0;                  ///< σ of Q_j (WindowEpoch::process_sigma)
  Eigen::SparseMatrix<double> fisher;  ///< H_j (on F)
};

class ChordalStorage final : public WindowStorage {
 public:
  ChordalStorage(const SensorModel& model, const SmootherOptions& options);

  void reset(const Gauge& gauge) override;
  void start(WindowEpochs& epochs) override;
  void arrive(WindowEpoch& e, WindowEpochs& epochs, const Eigen::MatrixXd& rotation, const RelativeFrame& frame,
              const std::vector<Box>& boxes) override;
  void linearize(std::size_t j, WindowEpoch& e) override;
  double prior_cost(const WindowEpochs& epochs) const override;
  double motion_cost(const WindowEpochs& epochs, std::size_t j) const override;
  Eigen::VectorXd descent(const WindowEpochs& epochs) const override;
  Eigen::VectorXd step(const WindowEpochs& epochs, const Eigen::VectorXd& r) override;
  bool incremental() const override { return false; }
  void marginalize_oldest(const WindowEpochs& epochs) override;
  void keep_covariance(const WindowEpochs& epochs) override;
  Eigen::MatrixXd node_covariance(int n) const override;
  double rms_sigma() const override;
  const Eigen::MatrixXd* covariance() const override { return nullptr; }
  Eigen::MatrixXd hessian(const WindowEpochs& epochs) const override;

  int pattern_choices() const override { return chain_.choices; }
  // For the tests.
  const ChordalBlocks& blocks(std::size_t j) const { return blocks_[j]; }
  /// The prior of the oldest epoch: information Y (on F) and mean μ.
  const Eigen::SparseMatrix<double>& prior_information() const { return prior_; }
  const Eigen::VectorXd& prior_mean() const { return prior_mean_; }

 private:
  void repattern(const Points& nodes, const std::vector<Link>& links, WindowEpochs& epochs);
  const Eigen::SparseMatrix<double>& sparse_hessian(std::size_t w);  ///< M_s on the joint pattern
  Eigen::VectorXd motion_direction(std::size_t j, std::size_t w) const;  ///< B's column of motion j (j ≥ 1)
  PredictedBlocks predicted_blocks(const Measurements& z, const Points& predicted, double sigma) const;
  double newest_covariance(Eigen::Index r, Eigen::Index c) const;
  void analyze_window(std::size_t w);
  void carry(const WindowEpoch& e, const WindowEpoch& next, const Eigen::SparseMatrix<double>& fisher,
             const Eigen::SparseMatrix<double>& y, const Eigen::VectorXd& mu, Eigen::SparseMatrix<double>& y_next,
             Eigen::VectorXd& mu_next);
  void carry_noise(const WindowEpoch& next, Eigen::SparseMatrix<double>& y);
  void forward_pass(const WindowEpochs& epochs);
  /// A window of one epoch (`sparse_lag` 1: the filter) factors on F with the chain's analysis.
  bool single() const { return options_.sparse_lag == 1; }
  SupernodalCholesky& window_factor() { return single() ? chain_.factor : joint_; }
  const SupernodalCholesky& window_factor() const { return single() ? chain_.factor : joint_; }

  SensorModel model_;
  SmootherOptions options_;
  double radius_;                       ///< F: the pairs within this distance and the links
  Gauge gauge_;
  std::deque<ChordalBlocks> blocks_;    ///< beside the window's epochs
  InformationChain chain_;              ///< F, and the marginalization's factor
  Eigen::SparseMatrix<double> prior_;   ///< Y, with F's structure
  Eigen::VectorXd prior_mean_;          ///< μ
  SupernodalCholesky joint_;            ///< M_s's factor (window_factor()); its selected inverse after a step
  Eigen::SparseMatrix<double> joint_pattern_;
  Eigen::SparseMatrix<double> joint_matrix_;  ///< M_s, with joint_pattern_'s structure
  std::size_t joint_epochs_ = 0;        ///< the window length joint_pattern_ was built for
  int joint_choice_ = 0;                ///< and F's choice
  bool newest_in_chain_ = false;        ///< the newest epoch's covariance is chain_'s (forward_pass)
  Eigen::SparseMatrix<double> next_prior_;  ///< epoch 1's prior from forward_pass, for marginalize_oldest
  Eigen::VectorXd next_mean_;
  bool next_prior_set_ = false;
  int next_choice_ = 0;                 ///< the pattern it is on
  bool joint_inverse_ = false;          ///< window_factor() holds the selected inverse of the last step's factor
  std::vector<Eigen::Matrix3d> node_cov_;  ///< the newest epoch's node blocks of M⁻¹
};

}  // namespace skein
