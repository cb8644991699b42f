// Sparse symmetric positive definite matrices: the supernodal Cholesky factor and its
// selected inverse, for the Fisher information of range-limited swarms (bounds/crlb.h) and
// the paper model's draw around the truth (estimation/paper_model.h).
//
//   P A Pᵀ = L Lᵀ        the supernodal factor in CHOLMOD's layout, P a METIS nested-dissection
//                        ordering; consecutive columns with one row pattern form a supernode s,
//                        stored as a dense (|S| + |R|) × |S| block [L_SS; L_RS] (S its columns,
//                        R the rows below them). CHOLMOD analyses (ordering, supernodes) and
//                        solves; the numeric factor is skein's own, right-looking, supernode by
//                        supernode in dense kernels, A's values scattered into L's storage by a
//                        map kept with the analysis: CHOLMOD's factorize transposes A on every
//                        call and synchronizes OpenMP threads (BM_SparseFactorize, bench/crlb_bench.cpp).
//   Z = (P A Pᵀ)⁻¹ on the pattern of L — the selected inverse, by the block form of
//   Takahashi's recursion, supernodes from the last to the first:
//     U    = L_RS L_SS⁻¹
//     Z_RS = −Z_RR U
//     Z_SS = L_SS⁻ᵀ L_SS⁻¹ − Uᵀ Z_RS
//   Z_RR is a dense block because R is a clique of the filled graph: every entry lies in the
//   pattern of a later supernode, already computed. Cost Σ_s |R|²|S| + |S|³, the order of the
//   factorization itself, in dense kernels (Eigen) — against Σ_j |L_{:,j}|² scalar operations
//   in the simplicial form. The κ = J⁻¹ blocks the CRLB reports (paper eq. (16)–(17): κ_i and
//   tr κ) are entries of Z.
//
// The pivot floor (factorize_floored): where A is singular or nearly so, the factor of A + R,
// R = Σ_{k ∈ K} ρ_k e_k e_kᵀ on the coordinates K whose pivots L_kk² fall below the floor ρ.
// Adding ρ_k to A_kk changes pivot k by ρ_k and the elimination after it only through column k,
// so the ridge is decided pivot by pivot in one pass: the factor equals that of A + R factored
// anew. A coordinate nobody measures (A_kk = 0) gets exactly ρ; the bound recovers A⁻¹'s blocks
// without R by Woodbury (bounds/fisher.h, RidgedCoordinates).
//
// The sparse information filter and the smoother's sparse window (estimation/ekf.h,
// smoother.h; the chain in bounds/information_chain.h) also need the inverse map: from
// a covariance C given only on the chordal pattern F of L, the information matrix Y with
// pattern F whose inverse agrees with C on F — the maximum-determinant (maximum-entropy)
// completion of C, the Gaussian closest to N(0, C) in Kullback–Leibler divergence among those
// whose information has pattern F (Dempster 1972; Andersen, Dahl, Vandenberghe 2013). Its
// Cholesky factor follows supernode by supernode, first to last, by inverting the recursion:
//     (L_SS L_SSᵀ)⁻¹ = C_SS − C_RSᵀ C_RR⁻¹ C_RS,     L_RS = −C_RR⁻¹ C_RS L_SS.
#pragma once

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <memory>
#include <vector>

namespace skein {

class SupernodalCholesky {
 public:
  SupernodalCholesky();
  ~SupernodalCholesky();
  SupernodalCholesky(SupernodalCholesky&&) noexcept;
  SupernodalCholesky& operator=(SupernodalCholesky&&) noexcept;
  SupernodalCholesky(const SupernodalCholesky&) = delete;
  SupernodalCholesky& operator=(const SupernodalCholesky&) = delete;

  /// Factors the symmetric A (its lower triangle is read; the upper one, if stored, is
  /// ignored). The symbolic analysis (ordering, supernodes) is kept while A's stored pattern
  /// equals the last one analysed, or equals factor_pattern() (then every entry of L's
  /// storage is one of A's: nothing to zero). Returns false — and the factor is unusable — when A is not
  /// positive definite or a pivot L_kk² falls below max(`pivot_floor`, 1e-13 max A_kk) (the
  /// callers' 1/σ_max² floor; they then take the pivot-floor path, factorize_floored()).
  /// Precondition: A square, both triangles or the lower.
  bool factorize(const Eigen::SparseMatrix<double>& a, double pivot_floor = 0.0);
  /// A diagonal entry the pivot floor raised: A's index and the amount added.
  struct Ridge {
    int index = 0;
    double amount = 0.0;
  };
  /// Factors A + R (see the header): where pivot k's L_kk² would fall below
  /// ρ = max(`pivot_floor`, 1e-13 max A_kk), ρ is added to that coordinate's diagonal (again
  /// while it stays below) and the elimination goes on. `ridges`: the raised coordinates in
  /// pivot order (empty when A passes as it is). Keeps the analysis as factorize() does; the
  /// numeric factor is always skein's own. False — the factor unusable — on a non-finite
  /// pivot, or one that n additions of ρ do not lift. Precondition: as factorize().
  bool factorize_floored(const Eigen::SparseMatrix<double>& a, double pivot_floor, std::vector<Ridge>& ridges);
  /// Symbolic analysis only, of `pattern`'s structure: with METIS, or with `ordering` as given
  /// (pivot k is A's index ordering[k]; no postordering). factorize() then reuses it for a
  /// matrix of `pattern`'s structure or of factor_pattern()'s. False on a CHOLMOD failure.
  bool analyze(const Eigen::SparseMatrix<double>& pattern, const std::vector<int>* ordering = nullptr);
  /// The pivot order of the analysis: pivot k is A's index ordering()[k].
  std::vector<int> ordering() const;
  /// The factor's pattern F in A's order, both triangles, values 0 (F ⊇ A's pattern; chordal).
  const Eigen::SparseMatrix<double>& factor_pattern() const;
  bool ok() const;
  /// The order n of the analysed matrix (0 before any analysis).
  Eigen::Index size() const;
  /// Whether the last factorize() reused the previous symbolic analysis.
  bool reused_analysis() const;

  /// x = A⁻¹ b. Precondition: ok(), and no selected_inverse() since the factorization.
  Eigen::VectorXd solve(const Eigen::VectorXd& b) const;
  /// ω = Pᵀ L⁻ᵀ n: for n ~ N(0, I), ω ~ N(0, A⁻¹). Precondition: as solve().
  Eigen::VectorXd sample(const Eigen::VectorXd& standard_normal) const;

  /// Computes Z = A⁻¹ on the pattern of L (see the header), in place of L: solve() and
  /// sample() are unavailable until the next factorize() (which keeps the analysis). In
  /// place because first-touching a second factor-sized buffer (page faults) can cost more
  /// than the recursion itself.
  /// Precondition: ok().
  void selected_inverse();
  /// (A⁻¹)_rc in A's order, after selected_inverse(); 0 where (r, c) is off the factor's
  /// pattern (then it was not computed). Every (r, c) with A_rc ≠ 0 is on the pattern.
  double inverse(Eigen::Index r, Eigen::Index c) const;
  /// The block of A⁻¹ on rows and columns first … first + size − 1.
  Eigen::MatrixXd inverse_block(Eigen::Index first, Eigen::Index size) const;

  // The covariance steps of the sparse information filter, on the factor's own storage.
  /// After selected_inverse(): Z += q I + c v vᵀ on the pattern (the process noise of a
  /// random walk, bounds/information_chain.h). `v` empty: no rank-one term.
  void add_to_inverse(double q, const Eigen::VectorXd& v, double c);
  /// The selected inverse of `other` (any ordering, its pattern a superset of this factor's
  /// pattern) as this factor's Z, e.g. to move a filter onto a new pattern. False if an entry
  /// of this pattern is missing from other's.
  bool copy_inverse_from(const SupernodalCholesky& other);
  /// Replaces Z (a covariance C on the pattern, after selected_inverse()/add_to_inverse()/
  /// copy_inverse_from()) by the Cholesky factor of the information of C's maximum-determinant
  /// completion (see the header); solve() and sample() are available again. False — and the
  /// object unusable until the next factorize() — when C is not positive definite on a clique.
  bool complete();
  /// L Lᵀ on the factor's pattern, in A's order (both triangles): the information after
  /// complete(), with the structure of factor_pattern(). The reference stays valid, and its
  /// values unchanged, until the next product() or analysis.
  const Eigen::SparseMatrix<double>& product() const;

 private:
  struct Impl;
  /// The analysis for A (kept, or made anew); whether A lies on the factor's own pattern.
  bool prepare(const Eigen::SparseMatrix<double>& a, bool& on_factor_pattern);
  std::unique_ptr<Impl> impl_;
};

}  // namespace skein
