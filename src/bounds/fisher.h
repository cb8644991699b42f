#pragma once
// Internal machinery of the bound (not installed): the sparse Fisher information of
// range-limited swarms, and the factorizations of J that serve the bound and the sampling of
// ω ~ N(0, κ) — the dense FisherFactor with its eigenvalue floor, the recovery of J⁻¹'s blocks
// from the sparse path's pivot floor (the factor itself: linalg/sparse.h), the recursive
// triangular inverse. The mathematics is that of skein/bounds/crlb.h.
#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <memory>
#include <vector>

#include "linalg/sparse.h"
#include "skein/bounds/crlb.h"

namespace skein {

/// The one rule for "unobservable" (docs/model.md, "Unobservable UAVs"): a UAV is
/// unobservable when the links do not fix it to within σ_max — its bound κ_n = [J⁻¹]_nn,
/// the UAV's own block of the inverse of the unfloored J (every other unknown estimated too),
/// has a variance above σ_max² in some direction; +∞ (any non-finite entry) along a direction
/// J leaves free. `kappa_n`: that block over the UAV's free coordinates.
bool unobservable(const Eigen::Ref<const Eigen::MatrixXd>& kappa_n, double sigma_max_m);

/// Whether an information over `parameters` unknowns takes the sparse path (LinearSolver):
/// `solver` sparse, or automatic with at least `sparse_min_parameters` unknowns and at most a
/// quarter of the pairs of `node_count` nodes measured by `links`.
bool takes_sparse_path(LinearSolver solver, int parameters, int sparse_min_parameters, std::size_t links,
                       int node_count);

/// One link's D × D information M with respect to p_i (p_j enters with −M: the link adds
/// [M −M; −M M] on the rows and columns of nodes i and j).
template <int D>
struct LinkInformation {
  int i = 0, j = 0;
  Eigen::Matrix<double, D, D> m;
};

/// Σ over `blocks` of their [M −M; −M M] on θ's free coordinates (gauge), as a compressed
/// sparse matrix (both triangles, rows ascending); repeated pairs are summed. Instantiated for
/// D = 2, 3. Precondition: the gauge's unknowns are numbered in node order.
template <int D>
Eigen::SparseMatrix<double> assemble_link_information(const std::vector<LinkInformation<D>>& blocks, const Gauge& gauge);

/// The Fisher information of range-limited links as a sparse matrix (both triangles).
Eigen::SparseMatrix<double> sparse_fisher_information(const Points& nodes, const std::vector<Link>& links,
                                                      const SensorModel& model, const Gauge& gauge,
                                                      double coincident_tolerance_m = 1e-9,
                                                      int* skipped_out = nullptr);

/// fisher_information (skein/bounds/crlb.h) into `fisher` (its storage reused).
void fisher_information(const Points& nodes, const std::vector<Link>& links, const SensorModel& model,
                        const Gauge& gauge, double coincident_tolerance_m, Eigen::MatrixXd& fisher,
                        int* skipped_out = nullptr);

/// The sparse path's ridged coordinates (SupernodalCholesky::factorize_floored: J + R factored,
/// R = E_K diag(ρ) E_Kᵀ on the coordinates K whose pivots fell below the floor), kept to recover
/// J⁻¹'s blocks without the floor from κ = (J + R)⁻¹. J = (J + R) − E_K diag(ρ) E_Kᵀ, so by
/// Woodbury J⁻¹ = κ + X M⁻¹ Xᵀ with X = κ E_K (one solve each) and M = diag(1/ρ) − X_K;
/// M = U diag(μ) Uᵀ, μ held above 1e-10 max(1/ρ): a direction J leaves free (μ = 0 in exact
/// arithmetic) gets a variance of order 1e10 σ_max², far above σ_max² (the sparse counterpart
/// of FlooredDirections).
class RidgedCoordinates {
 public:
  /// From the floored factor — before its selected inverse, which overwrites it — and the
  /// ridges it reports.
  RidgedCoordinates(const SupernodalCholesky& floored, const std::vector<SupernodalCholesky::Ridge>& ridges);
  /// [J⁻¹] on θ's entries [first, first + size), from `floored_block`, the same block of κ.
  Eigen::MatrixXd unfloored_block(const Eigen::MatrixXd& floored_block, int first, int size) const;

 private:
  Eigen::MatrixXd x_;            ///< X U
  Eigen::VectorXd inverse_mu_;   ///< 1/μ
};

/// J's floored eigenpairs, kept to recover J⁻¹'s blocks without the floor from the floored
/// factor R (κ = Rᵀ R; row k of R is σ_max v_kᵀ for a floored eigenvector v_k):
/// [J⁻¹] = κ + Σ_k (1/λ_k − σ_max²) v_k v_kᵀ, λ_k held above min(1e-13 max J_kk, 1e-10/σ_max²)
/// (a direction J leaves free gets a variance of at least 1e10 σ_max²).
struct FlooredDirections {
  std::vector<int> rows;       ///< the rows of R that hold floored eigenvectors
  std::vector<double> excess;  ///< 1/λ_k − σ_max² for each
  double sigma_max_m = 0.0;
  /// [J⁻¹] on θ's entries [first, first + size), from R (FisherFactor::covariance_factor()).
  Eigen::MatrixXd unfloored_block(const Eigen::MatrixXd& r, int first, int size) const;
};

/// A factorization of J that serves both the bound (κ blocks, trace) and sampling
/// ω ~ N(0, κ). Floors J's eigenvalues at 1/σ_max² where J is not positive definite.
class FisherFactor {
 public:
  /// Factors J (taken by value: pass an rvalue and it is factored in place, no copy).
  /// `force_floor` takes the eigen path even when the Cholesky pivots pass (used when a
  /// UAV's bound exceeds σ_max although J is numerically definite).
  FisherFactor(Eigen::MatrixXd fisher, double sigma_max_m, bool force_floor = false);
  /// An empty factor whose storage a caller fills (fisher()) and factors (factorize()) step
  /// after step: no allocation while the size stays.
  FisherFactor();
  ~FisherFactor();
  FisherFactor(const FisherFactor& other);  ///< the factor, without the reused workspace
  FisherFactor(FisherFactor&&) noexcept;
  FisherFactor& operator=(FisherFactor&&) noexcept;
  /// J to be factored: fill it (the full matrix), then call factorize().
  Eigen::MatrixXd& fisher() { return storage_; }
  /// Factors the J held in fisher() in place, as the constructor does; keeps the floor
  /// path's workspace for the next call (no allocation while the size stays).
  void factorize(double sigma_max_m, bool force_floor = false);

  /// False when J had to be floored (some direction unobservable).
  bool positive_definite() const { return !floored_; }
  /// Number of eigenvalues raised to the floor.
  int floored_eigenvalues() const { return floored_count_; }
  /// Per parameter: weight in the floored directions (0 when J is positive definite).
  Eigen::VectorXd unobservable_weight() const;
  /// The floored directions (none when J is positive definite above the floor).
  const FlooredDirections& floored_directions() const { return directions_; }
  /// ω = Rᵀ n with κ = Rᵀ R (a triangular solve Lᵀ ω = n on the Cholesky path).
  /// n: standard normal, length size().
  Eigen::VectorXd sample(const Eigen::VectorXd& standard_normal) const;
  /// The same into `out` (its storage reused; not aliasing `standard_normal`).
  void sample(const Eigen::VectorXd& standard_normal, Eigen::VectorXd& out) const;
  /// R with κ = Rᵀ R (size × size): R = L⁻¹, or Λ^{-1/2} Vᵀ when floored. Column k of R
  /// belongs to parameter k, so κ's block of parameters [o, o+f) is R.middleCols(o, f)ᵀ ·
  /// R.middleCols(o, f) and tr κ = ‖R‖_F². Costs n³/3 flops on the Cholesky path.
  Eigen::MatrixXd covariance_factor() const&;
  /// The same, consuming the factor (inverts in place: no n × n copy).
  Eigen::MatrixXd covariance_factor() &&;
  int size() const { return static_cast<int>(diagonal_.size()); }

 private:
  struct EigenWorkspace;
  void factor(double sigma_max_m, bool force_floor);
  void restore_fisher();

  double floor_ = 0.0;
  bool floored_ = false;
  int floored_count_ = 0;
  /// Cholesky path: lower triangle L, strict upper triangle J's (untouched by the in-place
  /// factorization), so J can be rebuilt with diagonal_. Floored path: Λ^{-1/2} Vᵀ.
  Eigen::MatrixXd storage_;
  Eigen::VectorXd diagonal_;  ///< diag(J)
  FlooredDirections directions_;
  std::unique_ptr<EigenWorkspace> eigen_;  ///< set by factorize()
};

/// In-place inverse of a lower-triangular matrix (recursive, GEMM-based, n³/3 flops).
void invert_lower_triangular(Eigen::Ref<Eigen::MatrixXd> lower);

}  // namespace skein
