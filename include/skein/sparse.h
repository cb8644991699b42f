// Sparse symmetric positive definite matrices: the supernodal Cholesky factor and its
// selected inverse, for the Fisher information of range-limited swarms (crlb.h) and the
// crlb estimator's sampling (estimator.h).
//
//   P A Pᵀ = L Lᵀ        CHOLMOD's supernodal factor, P a METIS nested-dissection ordering;
//                        consecutive columns with one row pattern form a supernode s, stored
//                        as a dense (|S| + |R|) × |S| block [L_SS; L_RS] (S its columns, R the
//                        rows below them).
//   Z = (P A Pᵀ)⁻¹ on the pattern of L — the selected inverse, by the block form of
//   Takahashi's recursion, supernodes from the last to the first:
//     U    = L_RS L_SS⁻¹
//     Z_RS = −Z_RR U
//     Z_SS = L_SS⁻ᵀ L_SS⁻¹ − Uᵀ Z_RS
//   Z_RR is a dense block because R is a clique of the filled graph: every entry lies in the
//   pattern of a later supernode, already computed. Cost Σ_s |R|²|S| + |S|³, the order of the
//   factorization itself, in dense kernels (Eigen) — against Σ_j |L_{:,j}|² scalar operations
//   in the simplicial form (SparseCovariance in crlb.h). The κ = J⁻¹ blocks the CRLB reports
//   (paper eq. (16)–(17): κ_i and tr κ) are entries of Z.
#pragma once

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <memory>

namespace skein {

class SupernodalCholesky {
 public:
  SupernodalCholesky();
  ~SupernodalCholesky();
  SupernodalCholesky(SupernodalCholesky&&) noexcept;
  SupernodalCholesky& operator=(SupernodalCholesky&&) noexcept;
  SupernodalCholesky(const SupernodalCholesky&) = delete;
  SupernodalCholesky& operator=(const SupernodalCholesky&) = delete;

  /// Factors the symmetric A (its lower triangle is read; the upper one, if stored, is ignored). The symbolic analysis (ordering,
  /// supernodes) is kept while A's lower-triangle pattern equals the last one analysed.
  /// Returns false — and the factor is unusable — when A is not positive definite or a pivot
  /// L_kk² falls below `pivot_floor` (the callers' 1/σ_max² floor; they then take the exact
  /// pivot-floor path, SparseCovariance). Precondition: A square, both triangles or the lower.
  bool factorize(const Eigen::SparseMatrix<double>& a, double pivot_floor = 0.0);
  bool ok() const;
  Eigen::Index size() const;
  /// Whether the last factorize() reused the previous symbolic analysis.
  bool reused_analysis() const;

  /// x = A⁻¹ b. Precondition: ok(), and no selected_inverse() since the factorization.
  Eigen::VectorXd solve(const Eigen::VectorXd& b) const;
  /// ω = Pᵀ L⁻ᵀ n: for n ~ N(0, I), ω ~ N(0, A⁻¹). Precondition: as solve().
  Eigen::VectorXd sample(const Eigen::VectorXd& standard_normal) const;

  /// Computes Z = A⁻¹ on the pattern of L (see the header), in place of L: solve() and
  /// sample() are unavailable until the next factorize() (which keeps the analysis). In
  /// place because first-touching a second factor-sized buffer costs more than the recursion
  /// on this machine's virtualised page faults (N = 10 000: 63 MB, ≈ 0.24 s measured).
  /// Precondition: ok().
  void selected_inverse();
  /// (A⁻¹)_rc in A's order, after selected_inverse(); 0 where (r, c) is off the factor's
  /// pattern (then it was not computed). Every (r, c) with A_rc ≠ 0 is on the pattern.
  double inverse(Eigen::Index r, Eigen::Index c) const;
  /// The block of A⁻¹ on rows and columns first … first + size − 1.
  Eigen::MatrixXd inverse_block(Eigen::Index first, Eigen::Index size) const;
  /// Non-zeros of L (its lower triangle, diagonal included).
  double factor_nonzeros() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace skein
