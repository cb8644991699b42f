#pragma once
// Internal to the smoother (skein/estimation/smoother.h), not installed: its window on sparse
// matrices, for range-limited swarms (SmootherOptions::solver; automatically from the EKF's
// crossover, CrlbOptions::sparse_min_parameters unknowns).
//   The cost is the dense window's (smoother_window.h) with every matrix kept on the chordal
//   pattern F of the EKF's sparse path (ekf.h):
//   – the prior of the oldest epoch lives on F. Marginalizing epoch 0 is the sparse EKF's
//     prediction from the posterior of its own factors, Λ_0 = Y + H_0: the information of
//     the maximum-determinant completion of (Λ_0⁻¹ + Q_1) on F (bounds/information_chain.h),
//     mean μ_1 = μ_0⁺ + c_1 with μ_0⁺ = θ̄_0 + Λ_0⁻¹ (b̄_0 − Y (θ̄_0 − μ));
//   – the motion's Jacobian is the identity: the frame's per-step turn R_j (near I) stays in
//     the offsets c_j and out of the Jacobian, as in the EKF's P⁻ = P⁺ + Q.
//   Links off F are left out; beyond `repattern_fraction` of a new epoch's links F is chosen
//   again (the prior moved onto it as the EKF moves its information) and the window's epochs
//   leave out the links the new F does not hold.
//   Q_j⁻¹ = I/σ² − u_j u_jᵀ, u_j = v_j / (σ √(d1² + v_jᵀ v_j)) (Sherman–Morrison), is dense, so
//   the window's Hessian is written M = M_s − B Bᵀ: M_s sparse — block tridiagonal, F on each
//   diagonal block, −I/σ² on the couplings — and B's column j the rank-one direction of motion
//   j, W_jᵀ u_j (u_j on epoch j, −u_j on epoch j−1). By Woodbury, with G = M_s⁻¹ B and
//   S = I − Bᵀ G (definite with M),
//     M⁻¹ r = M_s⁻¹ r + G S⁻¹ Gᵀ r,     M⁻¹ = M_s⁻¹ + G S⁻¹ Gᵀ:
//   one sparse factor of M_s per Gauss–Newton step (its analysis kept while F and the window's
//   length are), w − 1 more solves, and the newest epoch's covariance blocks (the gate's and
//   node_covariance()) from M_s's selected inverse plus the rank-(w−1) term.
//   Each step is Gauss–Newton over the whole window, every epoch relinearized, with step
//   control on the exact cost; the window is short (`sparse_lag`), since the joint factor's
//   cost grows faster than its length. During the launch (`launch_epochs`) every epoch is
//   linearized at the reckoning instead and the window's quadratic model solved once: the
//   sparse EKF's launch (ekf.h), smoothed.
#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <deque>
#include <vector>

#include "bounds/information_chain.h"
#include "estimation/residuals.h"
#include "linalg/sparse.h"
#include "skein/core/geometry.h"
#include "skein/estimation/estimator.h"
#include "skein/estimation/smoother.h"
#include "skein/sensing/measurement.h"

namespace skein {

/// One epoch of the sparse window.
struct SparseEpoch {
  Points nodes;                     ///< θ_j as D × (N+1) positions
  Eigen::VectorXd theta;            ///< θ_j
  Points predicted;                 ///< the prediction at its arrival (where Q_j is taken)
  Points reckoned;                  ///< during the launch: θ⁽⁰⁾ moved by the commands alone
  Measurements z;                   ///< its links, LOS predicted; gated and off-F entries NaN
  std::vector<char> uncertain;      ///< links fitted in the reference form (smoother_window.h)
  Eigen::VectorXd offset;           ///< c_j = θ_j⁻ − θ_{j−1} at its arrival (j ≥ 1)
  Eigen::VectorXd u;                ///< Q_j⁻¹'s rank-one direction
  // The measurements linearized at θ̄_j.
  Eigen::VectorXd at;               ///< θ̄_j
  Eigen::SparseMatrix<double> fisher;  ///< H_j (on F)
  Eigen::VectorXd descent;          ///< b̄_j
  double cost = 0.0;                ///< their −ln f at θ̄_j
  std::vector<Eigen::MatrixXd> own;  ///< each node's block of H_j
};

class SparseSmootherWindow {
 public:
  SparseSmootherWindow(const SensorModel& model, std::vector<Box> obstacles, const SmootherOptions& options);
  void reset(const Points& launch);
  /// One epoch: the first starts the window, the others arrive; the oldest is marginalized
  /// beyond `sparse_lag`; then Gauss–Newton over the window.
  void step(const EstimatorInput& in);

  const std::deque<SparseEpoch>& epochs() const { return epochs_; }
  const Gauge& gauge() const { return gauge_; }
  /// Whether a factor needed the 1/σ_max² ridge, or S was not definite, in the last step.
  bool degenerate() const { return degenerate_; }
  bool unobservable() const;
  /// Node n's D × D block of the newest epoch's marginal covariance (zero rows for its known
  /// coordinates; zero before the first step).
  Eigen::MatrixXd node_covariance(int n) const;
  int pattern_choices() const { return chain_.choices; }

  // The parts of a step, for the tests.
  void start(const EstimatorInput& in);
  void arrive(const EstimatorInput& in);
  void marginalize_oldest();
  void relinearize_all();
  /// The window's cost at the current estimates (each epoch linearized at them).
  double cost() const;
  /// −∇ of the cost at the current estimates, the epochs stacked oldest first.
  Eigen::VectorXd descent() const;
  /// The Gauss–Newton step M⁻¹ r at the current linearization, r = descent() (factors M_s).
  Eigen::VectorXd newton_step(const Eigen::VectorXd& r);
  /// M = M_s − B Bᵀ assembled dense (the tests' reference).
  Eigen::MatrixXd hessian() const;
  /// θ_j ← `theta` (and its positions).
  void set(std::size_t j, const Eigen::VectorXd& theta);
  /// The prior of the oldest epoch: information Y (on F) and mean μ.
  const Eigen::SparseMatrix<double>& prior_information() const { return prior_; }
  const Eigen::VectorXd& prior_mean() const { return prior_mean_; }

 private:
  void relinearize(std::size_t j);
  void repattern(const Points& nodes, const std::vector<Link>& links);
  const Eigen::SparseMatrix<double>& sparse_hessian();  ///< M_s on the joint pattern (joint_matrix_)
  Eigen::VectorXd motion_direction(std::size_t j) const;  ///< B's column of motion j (j ≥ 1)
  PredictedBlocks predicted_blocks(const Measurements& z, const Points& predicted) const;
  double newest_covariance(Eigen::Index r, Eigen::Index c) const;
  void analyze_window();
  void keep_covariance();
  double optimize(int iterations);
  void solve_at_reckoning(const EstimatorInput& in);
  void start_from_snapshot(const EstimatorInput& in);

  SensorModel model_;
  std::vector<Box> obstacles_;
  SmootherOptions options_;
  double sigma_;                        ///< σ of Q: σ_a, or its floor
  double radius_;                       ///< F: the pairs within this distance and the links
  Gauge gauge_;
  Points launch_;
  std::deque<SparseEpoch> epochs_;
  InformationChain chain_;              ///< F, and the marginalization's factor
  Eigen::SparseMatrix<double> prior_;   ///< Y, with F's structure
  Eigen::VectorXd prior_mean_;          ///< μ
  SupernodalCholesky joint_;            ///< M_s's factor; its selected inverse after a step
  Eigen::SparseMatrix<double> joint_pattern_;
  Eigen::SparseMatrix<double> joint_matrix_;  ///< M_s, with joint_pattern_'s structure
  std::size_t joint_epochs_ = 0;        ///< the window length joint_pattern_ was built for
  int joint_choice_ = 0;                ///< and F's choice
  Eigen::MatrixXd g_;                   ///< G = M_s⁻¹ B of the last factor
  Eigen::MatrixXd gs_;                  ///< G S⁻¹
  std::vector<Eigen::Matrix3d> node_cov_;  ///< the newest epoch's node blocks of M⁻¹
  int launch_left_ = 0;                 ///< launch epochs still to come (linearized at the reckoning)
  bool degenerate_ = false;
};

}  // namespace skein
