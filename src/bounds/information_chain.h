#pragma once
// Internal machinery shared by the EKF (estimation/ekf.h) and the posterior CRLB
// (bounds/posterior_crlb.h), not installed: the random-walk model's process noise and the
// information recursion on a chordal pattern, written once for the filter and its bound.
//
// Process noise of the random-walk model in the relative frame: each UAV's own actuation
// error σ_a² I, plus the frame's rotation: UAV 1's lateral error w turns the frame by
// δψ ≈ w/d1, moving every UAV by δψ·p_i⊥ — one common rank-1 term (2-D; in 3-D the rotation
// about z is kept, the others are small for a near-planar swarm):
//   Q = σ_a² I + (σ_a / d1)² v vᵀ,   v = (p_i⊥)_i.
//
// The chordal pattern (range-limited swarms): the information Y is kept on F, the chordal
// fill of the pairs within the sensing range + a margin under a METIS ordering (sparse.h).
// The exact prediction (Y⁻¹ + Q)⁻¹ is dense; it is replaced by the information of the
// maximum-determinant completion of (Y⁻¹ + Q) given on F — the Gaussian nearest to the exact
// prediction in Kullback–Leibler divergence among those with pattern F, exact in every
// covariance entry on F (each UAV's block, each measured pair's cross block).
#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/SparseCore>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

#include "bounds/fisher.h"
#include "linalg/sparse.h"
#include "skein/core/frame.h"
#include "skein/core/geometry.h"
#include "skein/sensing/measurement.h"

namespace skein {

/// (M)⁻¹ for a symmetric positive definite M, through its Cholesky factor; eigenvalues
/// floored at `floor` when M is not definite.
inline Eigen::MatrixXd spd_inverse(const Eigen::MatrixXd& m, double floor) {
  Eigen::LLT<Eigen::MatrixXd> llt(m);
  if (llt.info() == Eigen::Success) return llt.solve(Eigen::MatrixXd::Identity(m.rows(), m.cols()));
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(m);
  const Eigen::VectorXd l = eig.eigenvalues().cwiseMax(floor);
  return eig.eigenvectors() * l.cwiseInverse().asDiagonal() * eig.eigenvectors().transpose();
}

/// The direction v = (p_i⊥)_i of the frame's rotation in the process noise Q (above).
inline Eigen::VectorXd rotation_direction(const Points& nodes, const Gauge& g) {
  Eigen::VectorXd v = Eigen::VectorXd::Zero(g.size);
  for (int n = 0; n < g.node_count(); ++n) {
    if (g.free[n] < 2) continue;
    v[g.offset[n]] = -nodes(1, n);
    v[g.offset[n] + 1] = nodes(0, n);
  }
  return v;
}

/// Q = σ_a² I + (σ_a / d1)² v vᵀ at `nodes` (relative frame; d1 = ‖p_1‖).
inline Eigen::MatrixXd process_noise(const Points& nodes, const Gauge& g, double sigma_a) {
  const double d1 = std::max(1e-3, nodes.col(1).norm());
  Eigen::MatrixXd q = Eigen::MatrixXd::Identity(g.size, g.size) * (sigma_a * sigma_a);
  const Eigen::VectorXd v = rotation_direction(nodes, g);
  q.noalias() += (sigma_a * sigma_a / (d1 * d1)) * v * v.transpose();
  return q;
}

/// Whether the compressed `m` stores an entry at (r, c).
inline bool has_entry(const Eigen::SparseMatrix<double>& m, int r, int c) {
  const int* first = m.innerIndexPtr() + m.outerIndexPtr()[c];
  const int* last = m.innerIndexPtr() + m.outerIndexPtr()[c + 1];
  const int* it = std::lower_bound(first, last, r);
  return it != last && *it == r;
}

/// out = base + extra where extra's pattern lies in base's (both compressed, rows ascending):
/// base's structure is kept and extra's columns are merged into it — no new structure is
/// built, and where `out` already has base's structure only the values are copied (no fresh
/// allocation, whose first touch costs more here than the merge).
inline void add_on_pattern(const Eigen::SparseMatrix<double>& base, const Eigen::SparseMatrix<double>& extra,
                    Eigen::SparseMatrix<double>& out) {
  const bool same = out.rows() == base.rows() && out.nonZeros() == base.nonZeros() && out.isCompressed() &&
                    std::equal(base.outerIndexPtr(), base.outerIndexPtr() + base.cols() + 1, out.outerIndexPtr()) &&
                    std::equal(base.innerIndexPtr(), base.innerIndexPtr() + base.nonZeros(), out.innerIndexPtr());
  if (same) {
    std::copy(base.valuePtr(), base.valuePtr() + base.nonZeros(), out.valuePtr());
  } else {
    out = base;
  }
  const int* bo = out.outerIndexPtr();
  const int* bi = out.innerIndexPtr();
  double* bv = out.valuePtr();
  const int* eo = extra.outerIndexPtr();
  const int* ei = extra.innerIndexPtr();
  const double* ev = extra.valuePtr();
  for (Eigen::Index c = 0; c < extra.outerSize(); ++c) {
    int p = bo[c];
    for (int q = eo[c]; q < eo[c + 1]; ++q) {
      while (p < bo[c + 1] && bi[p] < ei[q]) ++p;
      if (p == bo[c + 1] || bi[p] != ei[q]) throw std::logic_error("information on a pattern: an entry off the information's pattern");
      bv[p] += ev[q];
    }
  }
}

inline Eigen::SparseMatrix<double> add_on_pattern(const Eigen::SparseMatrix<double>& base, const Eigen::SparseMatrix<double>& extra) {
  Eigen::SparseMatrix<double> out;
  add_on_pattern(base, extra, out);
  return out;
}

/// One information recursion (the EKF's estimate, or the posterior CRLB) on a
/// chordal pattern: between steps `factor` holds Z = Y⁻¹ on the pattern (its selected
/// inverse) and `information` Y itself, in θ's order.
struct InformationChain {
  SupernodalCholesky factor;
  Eigen::SparseMatrix<double> information;
  Eigen::SparseMatrix<double> fallback;  ///< predicted_information() where the completion fails
  std::vector<Eigen::Matrix3d> node_cov;  ///< each node's block of Z after add_process_noise() (zero-padded)
  int choices = 0;

  /// Indices of the links between free nodes that lie off the pattern. Precondition: a
  /// pattern was chosen.
  std::vector<std::size_t> off_pattern(const std::vector<Link>& links, const Gauge& gauge) const {
    std::vector<std::size_t> off;
    const Eigen::SparseMatrix<double>& f = factor.factor_pattern();
    for (std::size_t l = 0; l < links.size(); ++l) {
      const Link& k = links[l];
      if (gauge.free[k.i] == 0 || gauge.free[k.j] == 0) continue;
      if (!has_entry(f, gauge.offset[k.i], gauge.offset[k.j])) off.push_back(l);
    }
    return off;
  }

  /// (Re)chooses the pattern: the fill of every pair within `radius` at `nodes` and of
  /// `links`. The information so far is moved onto it through the selected inverse of a
  /// factor that holds both the old and the new pattern (same ordering as the new one).
  bool choose(const Points& nodes, double radius, const std::vector<Link>& links, const Gauge& gauge) {
    auto blocks = [&]<int D>(std::integral_constant<int, D>) {
      std::vector<LinkInformation<D>> b;
      const Eigen::Matrix<double, D, D> one = Eigen::Matrix<double, D, D>::Ones();
      if (std::isfinite(radius))
        for (const auto& [i, j] : pairs_within(nodes, radius)) b.push_back({i, j, one});
      for (const Link& l : links) b.push_back({l.i, l.j, one});
      return assemble_link_information<D>(b, gauge);
    };
    const Eigen::SparseMatrix<double> pattern =
        nodes.rows() == 2 ? blocks(std::integral_constant<int, 2>{}) : blocks(std::integral_constant<int, 3>{});
    SupernodalCholesky next;
    if (!next.analyze(pattern)) return false;
    if (choices > 0) {
      const std::vector<int> order = next.ordering();
      const Eigen::SparseMatrix<double> both = information + next.factor_pattern();
      SupernodalCholesky bridge;
      if (!bridge.analyze(both, &order) || !bridge.factorize(both)) return false;
      bridge.selected_inverse();
      if (!next.copy_inverse_from(bridge)) return false;
    }
    factor = std::move(next);
    ++choices;
    return true;
  }

  /// Y = base + extra on the pattern (base with the pattern's structure, or the pattern
  /// itself), factored — the floor added to the diagonal if it is not definite above it —
  /// and Z = Y⁻¹ on the pattern. `solve` (optional): b ← Y⁻¹ b with that factor. False if
  /// even the floored Y fails.
  bool set_information(const Eigen::SparseMatrix<double>& base, const Eigen::SparseMatrix<double>& extra, double floor,
                       Eigen::VectorXd* solve = nullptr) {
    add_on_pattern(base, extra, information);
    if (!factor.factorize(information, floor)) {
      for (Eigen::Index k = 0; k < information.rows(); ++k) information.coeffRef(k, k) += floor;
      if (!factor.factorize(information)) return false;
    }
    if (solve) *solve = factor.solve(*solve);
    factor.selected_inverse();
    return true;
  }
  bool set_information(const Eigen::SparseMatrix<double>& a, double floor, Eigen::VectorXd* solve = nullptr) {
    return set_information(factor.factor_pattern(), a, floor, solve);
  }

  /// Z += Q (process_noise) on the pattern: the predicted covariance; its node blocks are
  /// kept in node_cov (the gate's, and the fallback of predicted_information()).
  void add_process_noise(double sigma_a, const Points& nodes, const Gauge& gauge) {
    const double d1 = std::max(1e-3, nodes.col(1).norm());
    factor.add_to_inverse(sigma_a * sigma_a, rotation_direction(nodes, gauge), sigma_a * sigma_a / (d1 * d1));
    node_cov.assign(static_cast<std::size_t>(gauge.node_count()), Eigen::Matrix3d::Zero());
    for (int n = 0; n < gauge.node_count(); ++n) {
      const int f = gauge.free[n];
      if (f > 0) node_cov[n].topLeftCorner(f, f) = factor.inverse_block(gauge.offset[n], f);
    }
  }

  /// The predicted information on the pattern, after add_process_noise(): the maximum-
  /// determinant completion of Z (sparse.h). Where the completion fails (Z not definite on a
  /// clique: round-off), each node's own block of Z is inverted alone (the correlations
  /// dropped — a weaker prior, never a stronger one).
  const Eigen::SparseMatrix<double>& predicted_information(const Gauge& gauge) {
    if (factor.complete()) return factor.product();
    std::vector<Eigen::Triplet<double>> diag;
    for (int n = 0; n < gauge.node_count(); ++n) {
      const int o = gauge.offset[n], f = gauge.free[n];
      if (f == 0) continue;
      const Eigen::MatrixXd inv = node_cov[n].topLeftCorner(f, f).inverse();
      for (int r = 0; r < f; ++r)
        for (int c = 0; c < f; ++c) diag.emplace_back(o + r, o + c, inv(r, c));
    }
    Eigen::SparseMatrix<double> y(gauge.size, gauge.size);
    y.setFromTriplets(diag.begin(), diag.end());
    fallback = add_on_pattern(factor.factor_pattern(), y);
    return fallback;
  }

  double trace() const {
    double t = 0.0;
    for (Eigen::Index k = 0; k < information.rows(); ++k) t += factor.inverse(k, k);
    return t;
  }
};

}  // namespace skein
