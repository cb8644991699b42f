#pragma once
// Internal to the EKF (estimation/ekf.h), not installed: the update's prior turned with the
// estimate.
//
// The frame's heading — UAVs 2…N turned together about the user, UAV 1 held on +x — is the
// weakest direction of a swarm whose UAV 1 is near the user (bounds/information_chain.h: the
// rotation v = (p_i⊥)_i of the process noise). The prior N(θ⁻, P⁻) of an update is a
// Gaussian in Cartesian coordinates, and its weak direction is the tangent v(θ⁻). When the
// Gauss–Newton iterate has turned by ψ, the new epoch's information is taken at the iterate,
// where the weak direction is v(R_ψ θ⁻): the two no longer share it, and their sum claims a
// heading that neither holds (the inconsistency of the EKF in SLAM's unobservable
// directions; Huang, Mourikis and Roumeliotis 2010). So each step takes the prior carried
// along the turn:
//   ψ    = argmin_ψ Σ_{i≥2} ‖p_i − R_ψ p⁻_i‖²        (horizontal positions, about the user's z axis)
//   m_ψ  = R_ψ θ⁻ − ψ v(R_ψ θ⁻)                      (the mean: the turn's arc off its tangent)
//   Y_ψ  = B_ψ Y⁻ B_ψᵀ,   P_ψ = B_ψ P⁻ B_ψᵀ          (B_ψ: R_ψ on the blocks of UAVs 2…N, orthogonal)
// Along the exact turn θ = R_ψ θ⁻ the prior's cost is then ½ ψ² vᵀ Y⁻ v — its own heading
// information — instead of the chord's, and its weak direction is the turn at the iterate.
// At ψ = 0 it is the Cartesian prior.
#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <algorithm>
#include <cmath>
#include <vector>

#include "bounds/information_chain.h"
#include "estimation/residuals.h"
#include "skein/core/frame.h"
#include "skein/core/geometry.h"

namespace skein {

/// ψ: the turn about the user's z axis that best carries UAVs 2…N of `from` onto `to` (least
/// squares over their horizontal positions); 0 when they are not on the same side.
inline double turn_between(const Points& from, const Points& to) {
  double cross = 0.0, dot = 0.0;
  for (Eigen::Index n = 2; n < from.cols(); ++n) {
    cross += from(0, n) * to(1, n) - from(1, n) * to(0, n);
    dot += from(0, n) * to(0, n) + from(1, n) * to(1, n);
  }
  return dot > 0.0 ? std::atan2(cross, dot) : 0.0;
}

/// `nodes` with UAVs 2…N turned by ψ about the user's z axis (the user and UAV 1 kept).
inline Points turned(const Points& nodes, double psi) {
  Points out = nodes;
  const double c = std::cos(psi), s = std::sin(psi);
  for (Eigen::Index n = 2; n < nodes.cols(); ++n) {
    out(0, n) = c * nodes(0, n) - s * nodes(1, n);
    out(1, n) = s * nodes(0, n) + c * nodes(1, n);
  }
  return out;
}

/// Whether node n's block turns: UAVs 2…N with both horizontal coordinates free.
inline bool turns(const Gauge& g, int n) { return n >= 2 && g.free[n] >= 2; }

/// R_ψ about z as a 3 × 3 block (zero-padded node blocks keep their padding).
inline Eigen::Matrix3d turn_block(double psi) {
  Eigen::Matrix3d r = Eigen::Matrix3d::Identity();
  r.topLeftCorner<2, 2>() << std::cos(psi), -std::sin(psi), std::sin(psi), std::cos(psi);
  return r;
}

/// B_ψ on θ as a matrix: pack(turned(p, ψ)) = B_ψ pack(p). The filter applies it in place
/// (turn_information below); this is its definition, which the tests check those against.
inline Eigen::SparseMatrix<double> turn_matrix(const Gauge& g, double psi) {
  const Eigen::Matrix3d r = turn_block(psi);
  std::vector<Eigen::Triplet<double>> t;
  t.reserve(static_cast<std::size_t>(2 * g.size));
  for (int n = 0; n < g.node_count(); ++n)
    for (int a = 0; a < g.free[n]; ++a)
      for (int b = 0; b < g.free[n]; ++b)
        if (a == b || (turns(g, n) && a < 2 && b < 2))
          t.emplace_back(g.offset[n] + a, g.offset[n] + b, turns(g, n) ? r(a, b) : 1.0);
  Eigen::SparseMatrix<double> b(g.size, g.size);
  b.setFromTriplets(t.begin(), t.end());
  return b;
}

/// M ← B_ψ M B_ψᵀ for a dense symmetric M on θ, in place: B_ψ (B_ψ M)ᵀ, the rows turned
/// twice with a transpose between.
inline void turn_information(Eigen::MatrixXd& m, const Gauge& g, double psi) {
  const double c = std::cos(psi), s = std::sin(psi);
  for (int pass = 0; pass < 2; ++pass) {
    for (int n = 0; n < g.node_count(); ++n) {
      if (!turns(g, n)) continue;
      const int o = g.offset[n];
      const Eigen::RowVectorXd x = m.row(o), y = m.row(o + 1);
      m.row(o) = c * x - s * y;
      m.row(o + 1) = s * x + c * y;
    }
    m.transposeInPlace();
  }
}

/// The same for a compressed sparse M whose pattern holds whole node blocks (a turned node's
/// two horizontal coordinates share their rows and their columns), in place on its values.
/// False — M unchanged — when the pattern does not.
inline bool turn_information(Eigen::SparseMatrix<double>& m, const Gauge& g, double psi) {
  const double c = std::cos(psi), s = std::sin(psi);
  std::vector<char> x_of_turned(static_cast<std::size_t>(g.size), 0);
  for (int n = 0; n < g.node_count(); ++n)
    if (turns(g, n)) x_of_turned[static_cast<std::size_t>(g.offset[n])] = 1;
  const int* outer = m.outerIndexPtr();
  const int* inner = m.innerIndexPtr();
  double* v = m.valuePtr();
  for (int col = 0; col < m.cols(); ++col) {  // check first: both coordinates in every column and row pair
    for (int p = outer[col]; p < outer[col + 1]; ++p)
      if (x_of_turned[static_cast<std::size_t>(inner[p])] && (p + 1 >= outer[col + 1] || inner[p + 1] != inner[p] + 1))
        return false;
    if (x_of_turned[static_cast<std::size_t>(col)] &&
        (outer[col + 1] - outer[col] != outer[col + 2] - outer[col + 1] ||
         !std::equal(inner + outer[col], inner + outer[col + 1], inner + outer[col + 1])))
      return false;
  }
  auto rotate = [&](double& x, double& y) {
    const double a = x, b = y;
    x = c * a - s * b;
    y = s * a + c * b;
  };
  for (int col = 0; col < m.cols(); ++col)
    for (int p = outer[col]; p < outer[col + 1]; ++p)
      if (x_of_turned[static_cast<std::size_t>(inner[p])]) {
        rotate(v[p], v[p + 1]);
        ++p;
      }
  for (int col = 0; col < m.cols(); ++col)
    if (x_of_turned[static_cast<std::size_t>(col)])
      for (int k = 0; k < outer[col + 1] - outer[col]; ++k) rotate(v[outer[col] + k], v[outer[col + 1] + k]);
  return true;
}

/// m_ψ: the prior's mean carried along the turn by ψ from `predicted` (the header).
inline Eigen::VectorXd turned_mean(const Points& predicted, const Gauge& g, double psi) {
  const Points m = turned(predicted, psi);
  return pack(m, g) - psi * rotation_direction(m, g);
}

}  // namespace skein
