#pragma once
// The anchor-free Cramér–Rao lower bound (paper §III-B, eq. (13)–(16), with the errata of
// DESIGN.md §1).
//
// Fisher information built from the measurement Jacobians, over the unknowns θ only:
//   J = Σ_links Σ_measurements A · g gᵀ,   g = ∂h/∂θ
//   ranging  g from ∂d/∂p_i = Δ/d,  A = (1 + 2 ξ σ0²) / (σ0 d)²     (erratum 1: σ0², not σ0)
//            ξ = 1 adds ½ tr(Q⁻¹∂Q Q⁻¹∂Q): exact for the gaussian law; ξ = 0 exact for lognormal
//   bearing  g from ∂φ/∂p_i = (−Δy, Δx)/d²,  A = 1/σ0_b²; NLOS bearings carry no information
//            (erratum 2: J_xx collects Δy²/d⁴, J_yy Δx²/d⁴, J_xy −ΔxΔy/d⁴)
//   hybrid   the sum.
// Bound: E[(θ̂ − θ)(θ̂ − θ)ᵀ] ⪰ κ = J⁻¹ (eq. (13)); κ_i the D × D block of UAV i (eq. (16));
//   RMSE = √(tr κ / N_u) (eq. (17)); 1-σ ellipse of UAV i: semi-axes √eig(κ_i) (erratum 3),
//   directions the eigenvectors.
//
// Numerics: J = L Lᵀ (Cholesky). κ = L⁻ᵀ L⁻¹ is never formed by inverting J: tr κ = ‖L⁻¹‖_F²
// and κ_i are dot products of columns of L⁻¹, obtained by a recursive blocked triangular
// inverse (n³/3 flops); samples ω ~ N(0, κ) are ω = L⁻ᵀ n (one triangular solve).
// When J is not positive definite (a pivot below max(1/σ_max², ε·max J_kk)) or a UAV's
// bound exceeds σ_max, J is eigen-decomposed, its eigenvalues floored at 1/σ_max² and the
// UAVs touched by the floored directions reported unobservable: a normal outcome, never a
// crash or a NaN.
#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <vector>

#include "skein/frame.h"
#include "skein/measurement.h"

namespace skein {

/// How the bound is computed: `dense` (Cholesky of J as a dense matrix, n³/3), `sparse`
/// (range-limited swarms: the supernodal Cholesky factor of J with a METIS ordering, then its
/// selected inverse, sparse.h — κ only on the pattern of the factor, which holds every κ_i
/// and the diagonal for tr κ; where J is not definite above the floor, the pivot-floor path
/// SparseCovariance), `automatic`: sparse when θ has ≥ `sparse_min_parameters` entries and at
/// most a quarter of the pairs measure. Measured (bench/crlb_bench, one thread, 5 m grid,
/// 20 m range, ranging): N = 400 dense 9.8 ms, sparse 10.0 ms; N = 1000 dense 125 ms, sparse
/// 38 ms; N = 10 000 sparse 1.2 s, dense out of reach (n³).
enum class CrlbSolver { automatic, dense, sparse };

struct CrlbOptions {
  CrlbSolver solver = CrlbSolver::automatic;
  int sparse_min_parameters = 800;     ///< automatic: the sparse path from this length of θ
  double sigma_max_m = 100.0;          ///< σ_max [m]: eigenvalue floor 1/σ_max² of J, > 0
  double confidence_scale = 1.0;       ///< ellipse semi-axes = scale · √eig(κ_i); 1 = 1-σ
  double coincident_tolerance_m = 1e-9;///< links shorter than this carry no information
};

/// The uncertainty ellipse (ellipsoid in 3-D) of one UAV.
struct ErrorEllipse {
  Vec semi_axes_m;        ///< D semi-axes, largest first [m]
  Eigen::MatrixXd axes;   ///< D × D, column k the unit direction of semi_axes_m[k]
  double semi_major_m = 0.0;
  double semi_minor_m = 0.0;  ///< smallest semi-axis
  double angle_deg = 0.0;     ///< major axis from +x in (−90, 90] (of the xy-projection in 3-D)
};

/// κ_i → ellipse. Precondition: cov symmetric positive semi-definite.
ErrorEllipse error_ellipse(const Eigen::MatrixXd& cov, double scale = 1.0);

/// The Fisher information J (gauge.size × gauge.size) of the links at D × M `nodes`
/// (positions in the relative frame). `skipped_out` counts links with coincident nodes.
Eigen::MatrixXd fisher_information(const Points& nodes, const std::vector<Link>& links,
                                   const SensorModel& model, const Gauge& gauge,
                                   double coincident_tolerance_m = 1e-9, int* skipped_out = nullptr);

/// Whether `links` over `node_count` nodes are sparse enough for the sparse paths: at most a
/// quarter of the pairs measure.
bool sparse_links(std::size_t links, int node_count);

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

/// Selected inverse of a sparse J: P J Pᵀ = L D Lᵀ (Eigen's SimplicialLDLT; P a METIS nested
/// dissection, which for a geometric graph fills far less than AMD: 1.7–2× faster measured),
/// then Takahashi's recursion for Z = J⁻¹ on the pattern of L — O(Σ_j |L_{:,j}|²), not n³.
/// Entries of κ = J⁻¹ are available wherever J (or its fill) is non-zero, in particular every
/// D × D block κ_i (so tr κ). Where J is not positive definite (a pivot below
/// max(1/σ_max², 1e-13 max J_kk)), the coordinates whose pivots vanish get that floor added to
/// their diagonal and J is factored again — the sparse counterpart of the dense path's
/// eigenvalue floor; ridged(k) tells which (bad_pivots() how many).
class SparseCovariance {
 public:
  /// `selected_inverse` false: factor only (for sample(); operator() and trace() unavailable).
  SparseCovariance(const Eigen::SparseMatrix<double>& fisher, double sigma_max_m, bool selected_inverse = true);
  bool ok() const { return ok_; }
  /// ω ~ N(0, κ) from a standard normal n (length of θ): ω = Pᵀ L⁻ᵀ D^{-1/2} n.
  Eigen::VectorXd sample(const Eigen::VectorXd& standard_normal) const;
  int bad_pivots() const { return bad_pivots_; }
  /// Whether θ coordinate k had its pivot floored.
  bool ridged(int k) const;
  /// κ_rc, r and c in θ's order; 0 off the factor's pattern (then κ_rc is not computed).
  double operator()(int r, int c) const;

 private:
  double permuted(int r, int c) const;

  bool ok_ = true;
  int bad_pivots_ = 0;
  std::vector<int> ridged_;
  Eigen::SparseMatrix<double> l_;  ///< strictly lower L (unit diagonal implied)
  Eigen::VectorXd d_;
  std::vector<int> lp_, li_;
  std::vector<double> z_;
  Eigen::VectorXd zdiag_;
  Eigen::VectorXi perm_;
};

/// A factorization of J that serves both the bound (κ blocks, trace) and sampling
/// ω ~ N(0, κ). Floors J's eigenvalues at 1/σ_max² where J is not positive definite.
class FisherFactor {
 public:
  /// Factors J (taken by value: pass an rvalue and it is factored in place, no copy).
  /// `force_floor` takes the eigen path even when the Cholesky pivots pass (used when a
  /// UAV's bound exceeds σ_max although J is numerically definite).
  FisherFactor(Eigen::MatrixXd fisher, double sigma_max_m, bool force_floor = false);

  /// False when J had to be floored (some direction unobservable).
  bool positive_definite() const { return !floored_; }
  /// Number of eigenvalues raised to the floor.
  int floored_eigenvalues() const { return floored_count_; }
  /// Per parameter: weight in the floored directions (0 when J is positive definite).
  const Eigen::VectorXd& unobservable_weight() const { return weak_; }
  /// ω = Rᵀ n with κ = Rᵀ R (a triangular solve Lᵀ ω = n on the Cholesky path).
  /// n: standard normal, length size().
  Eigen::VectorXd sample(const Eigen::VectorXd& standard_normal) const;
  /// R with κ = Rᵀ R (size × size): R = L⁻¹, or Λ^{-1/2} Vᵀ when floored. Column k of R
  /// belongs to parameter k, so κ's block of parameters [o, o+f) is R.middleCols(o, f)ᵀ ·
  /// R.middleCols(o, f) and tr κ = ‖R‖_F². Costs n³/3 flops on the Cholesky path.
  Eigen::MatrixXd covariance_factor() const&;
  /// The same, consuming the factor (inverts in place: no n × n copy).
  Eigen::MatrixXd covariance_factor() &&;
  int size() const { return static_cast<int>(weak_.size()); }

 private:
  void floor_eigenvalues();
  Eigen::MatrixXd fisher_from_upper() const;

  double floor_;
  bool floored_ = false;
  int floored_count_ = 0;
  /// Cholesky path: lower triangle L, strict upper triangle J's (untouched by the in-place
  /// factorization), so J can be rebuilt with diagonal_. Floored path: Λ^{-1/2} Vᵀ.
  Eigen::MatrixXd storage_;
  Eigen::VectorXd diagonal_;  ///< diag(J)
  Eigen::VectorXd weak_;
};

struct UavBound {
  int id = 0;                  ///< UAV number 2..N
  Vec position;                ///< in the relative frame [m]
  Eigen::MatrixXd covariance;  ///< κ_i, D × D [m²] (zero rows for gauge-fixed coordinates)
  ErrorEllipse ellipse;
  bool observable = true;
};

/// Result of anchor_free_crlb.
struct CrlbResult {
  double rmse_m = 0.0;               ///< √(tr κ / N_u)
  std::vector<UavBound> uavs;        ///< the unknown UAVs, id order
  std::vector<int> unobservable;     ///< ids of UAVs that the links cannot fix
  bool positive_definite = true;     ///< J positive definite (no flooring)
  int floored_eigenvalues = 0;
  int skipped_links = 0;             ///< links with coincident nodes
  int parameters = 0;                ///< length of θ
  int components = 1;                ///< connected components of the measurement graph (user's included)
  bool sparse = false;               ///< computed by the sparse path
};

/// The anchor-free CRLB at D × M `nodes` (relative frame; column 0 user, 1 UAV 1).
CrlbResult anchor_free_crlb(const Points& nodes, const std::vector<Link>& links, const SensorModel& model,
                            const CrlbOptions& options = {});

/// In-place inverse of a lower-triangular matrix (recursive, GEMM-based, n³/3 flops).
void invert_lower_triangular(Eigen::Ref<Eigen::MatrixXd> lower);

}  // namespace skein
