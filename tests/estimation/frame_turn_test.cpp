// The EKF's prior carried along the frame's turn (src/estimation/frame_turn.h): the turn it
// finds, B_ψ against the turned positions, and the prior's cost along the exact turn.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <random>

#include "estimation/frame_turn.h"
#include "estimation/residuals.h"
#include "skein/core/frame.h"

namespace skein {
namespace {

/// A relative-frame swarm of `n` UAVs in `dim` D: the user at 0, UAV 1 on +x (and UAV 2 in
/// the xy-plane in 3-D), the others anywhere within 30 m.
Points swarm(int dim, int n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-30.0, 30.0);
  Points p = Points::Zero(dim, n + 1);
  p(0, 1) = 4.0;
  for (int c = 2; c <= n; ++c)
    for (int d = 0; d < dim; ++d) p(d, c) = (c == 2 && d == 2) ? 0.0 : u(rng);
  return p;
}

TEST(FrameTurn, FindsTheTurnThatCarriesOneSwarmOntoTheOther) {
  for (int dim : {2, 3}) {
    const Points p = swarm(dim, 12, 3);
    for (double psi : {-0.7, -0.01, 0.0, 0.3, 1.2}) EXPECT_NEAR(turn_between(p, turned(p, psi)), psi, 1e-12);
    // UAV 1, the user and the heights stay.
    const Points t = turned(p, 0.4);
    EXPECT_EQ(t.leftCols(2), p.leftCols(2));
    if (dim == 3) {
      EXPECT_EQ(t.row(2), p.row(2));
    }
  }
}

TEST(FrameTurn, TheTurnMatrixTurnsThePackedState) {
  for (int dim : {2, 3}) {
    const Points p = swarm(dim, 9, 4);
    const Gauge g = Gauge::anchor_free(dim, static_cast<int>(p.cols()));
    for (double psi : {-1.1, 0.25}) {
      const Eigen::VectorXd direct = pack(turned(p, psi), g);
      const Eigen::VectorXd by_b = turn_matrix(g, psi) * pack(p, g);
      EXPECT_LT((direct - by_b).cwiseAbs().maxCoeff(), 1e-12) << dim << "-D, ψ = " << psi;
      // B_ψ is orthogonal: the prior's information keeps its spectrum.
      const Eigen::MatrixXd b = Eigen::MatrixXd(turn_matrix(g, psi));
      EXPECT_LT((b * b.transpose() - Eigen::MatrixXd::Identity(g.size, g.size)).cwiseAbs().maxCoeff(), 1e-12);
    }
  }
}

/// A symmetric matrix on θ whose pattern holds whole node blocks: node pairs kept at random.
Eigen::MatrixXd blocky(const Gauge& g, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n01;
  std::bernoulli_distribution keep(0.4);
  Eigen::MatrixXd m = Eigen::MatrixXd::Zero(g.size, g.size);
  for (int i = 0; i < g.node_count(); ++i)
    for (int j = i; j < g.node_count(); ++j) {
      if (g.free[i] == 0 || g.free[j] == 0 || (i != j && !keep(rng))) continue;
      for (int a = 0; a < g.free[i]; ++a)
        for (int b = 0; b < g.free[j]; ++b)
          m(g.offset[i] + a, g.offset[j] + b) = m(g.offset[j] + b, g.offset[i] + a) = n01(rng);
    }
  return m;
}

TEST(FrameTurn, TurnsADenseAndASparseInformationInPlaceAsBDoes) {
  for (int dim : {2, 3}) {
    const Gauge g = Gauge::anchor_free(dim, 11);
    const Eigen::MatrixXd m = blocky(g, 12);
    const double psi = 0.6;
    const Eigen::MatrixXd b = Eigen::MatrixXd(turn_matrix(g, psi));
    const Eigen::MatrixXd expected = b * m * b.transpose();
    Eigen::MatrixXd dense = m;
    turn_information(dense, g, psi);
    EXPECT_LT((dense - expected).cwiseAbs().maxCoeff(), 1e-12) << dim << "-D";
    Eigen::SparseMatrix<double> sparse = m.sparseView();
    sparse.makeCompressed();
    const Eigen::Index stored = sparse.nonZeros();
    ASSERT_TRUE(turn_information(sparse, g, psi));
    EXPECT_EQ(sparse.nonZeros(), stored);
    EXPECT_LT((Eigen::MatrixXd(sparse) - expected).cwiseAbs().maxCoeff(), 1e-12) << dim << "-D";
  }
}

TEST(FrameTurn, RefusesAPatternThatSplitsANodesBlock) {
  const Gauge g = Gauge::anchor_free(2, 6);
  Eigen::MatrixXd m = blocky(g, 3);
  m(g.offset[3], g.offset[4] + 1) = m(g.offset[4] + 1, g.offset[3]) = 0.0;  // half of a cross block
  Eigen::SparseMatrix<double> sparse = m.sparseView();
  sparse.makeCompressed();
  const Eigen::MatrixXd before = Eigen::MatrixXd(sparse);
  EXPECT_FALSE(turn_information(sparse, g, 0.3));
  EXPECT_EQ(Eigen::MatrixXd(sparse), before);
}

// Along the exact turn θ = R_ψ θ⁻ the carried prior costs ½ ψ² vᵀ Y⁻ v (its own heading
// information), where the Cartesian prior charges the chord's bend, which grows as ψ⁴ r².
TEST(FrameTurn, TheCarriedPriorChargesATurnItsHeadingInformation) {
  const Points p = swarm(2, 10, 6);
  const Gauge g = Gauge::anchor_free(2, static_cast<int>(p.cols()));
  std::mt19937_64 rng(8);
  std::normal_distribution<double> n01;
  Eigen::MatrixXd m(g.size, g.size);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = n01(rng);
  const Eigen::MatrixXd y = m * m.transpose() + Eigen::MatrixXd::Identity(g.size, g.size);  // Y⁻
  const Eigen::VectorXd v = rotation_direction(p, g);
  for (double psi : {0.05, 0.4, 1.0}) {
    const Eigen::SparseMatrix<double> b = turn_matrix(g, psi);
    const Eigen::MatrixXd y_psi = b * (b * y).transpose();
    const Eigen::VectorXd r = pack(turned(p, psi), g) - turned_mean(p, g, psi);
    const double carried = 0.5 * r.dot(y_psi * r);
    const double heading = 0.5 * psi * psi * v.dot(y * v);
    EXPECT_NEAR(carried, heading, 1e-9 * heading) << "ψ = " << psi;
    const Eigen::VectorXd chord = pack(turned(p, psi), g) - pack(p, g);
    const double cartesian = 0.5 * chord.dot(y * chord);
    if (psi >= 0.4) {
      EXPECT_GT(std::abs(cartesian - heading), 0.01 * heading) << "ψ = " << psi;
    }
  }
}

}  // namespace
}  // namespace skein
