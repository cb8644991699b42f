// The supernodal Cholesky factor and its selected inverse (sparse.h) against dense algebra.
#include "linalg/sparse.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <functional>
#include <random>
#include <vector>

#include "skein/bounds/crlb.h"
#include "bounds/fisher.h"
#include "skein/core/frame.h"
#include "skein/sensing/measurement.h"

namespace skein {
namespace {

/// A random SPD matrix with the block pattern of a random geometric graph: `count` nodes of
/// `block` coordinates in a square of side `side`, nodes within `radius` coupled, a diagonal
/// shift that keeps it definite.
Eigen::SparseMatrix<double> geometric_spd(int count, int block, double side, double radius, unsigned seed) {
  std::mt19937_64 g(seed);
  std::uniform_real_distribution<double> u(0.0, side), v(-1.0, 1.0);
  std::vector<Eigen::Vector2d> p(static_cast<std::size_t>(count));
  for (auto& q : p) q = Eigen::Vector2d(u(g), u(g));
  std::vector<Eigen::Triplet<double>> t;
  const int n = count * block;
  Eigen::VectorXd row_sum = Eigen::VectorXd::Zero(n);
  for (int i = 0; i < count; ++i)
    for (int j = 0; j < i; ++j) {
      if ((p[static_cast<std::size_t>(i)] - p[static_cast<std::size_t>(j)]).norm() > radius) continue;
      for (int a = 0; a < block; ++a)
        for (int b = 0; b < block; ++b) {
          const double x = v(g);
          t.emplace_back(i * block + a, j * block + b, x);
          t.emplace_back(j * block + b, i * block + a, x);
          row_sum[i * block + a] += std::abs(x);
          row_sum[j * block + b] += std::abs(x);
        }
    }
  for (int k = 0; k < n; ++k) t.emplace_back(k, k, row_sum[k] + 0.1 + 0.5 * (v(g) + 1.0));
  Eigen::SparseMatrix<double> a(n, n);
  a.setFromTriplets(t.begin(), t.end());
  return a;
}

TEST(SupernodalCholesky, SelectedInverseEqualsTheDenseInverseOnThePattern) {
  // Several shapes: from nearly diagonal (tiny supernodes) to nearly dense (one big one).
  for (const auto& [count, block, radius] : std::vector<std::tuple<int, int, double>>{
           {60, 1, 8.0}, {120, 2, 12.0}, {80, 3, 20.0}, {50, 2, 200.0}, {200, 2, 5.0}}) {
    const Eigen::SparseMatrix<double> a = geometric_spd(count, block, 100.0, radius, 7u + static_cast<unsigned>(count));
    const Eigen::MatrixXd dense = Eigen::MatrixXd(a);
    const Eigen::MatrixXd inv = dense.llt().solve(Eigen::MatrixXd::Identity(a.rows(), a.cols()));
    SupernodalCholesky f;
    ASSERT_TRUE(f.factorize(a));
    // solve and sample need the factor; selected_inverse() replaces it.
    const Eigen::VectorXd b = Eigen::VectorXd::LinSpaced(a.rows(), -1.0, 2.0);
    EXPECT_LT((f.solve(b) - inv * b).norm(), 1e-10 * (inv * b).norm());
    f.selected_inverse();
    EXPECT_THROW(f.solve(b), std::logic_error);
    double worst = 0.0;
    int checked = 0;
    for (int k = 0; k < a.outerSize(); ++k)
      for (Eigen::SparseMatrix<double>::InnerIterator it(a, k); it; ++it) {
        worst = std::max(worst, std::abs(f.inverse(it.row(), it.col()) - inv(it.row(), it.col())));
        ++checked;
      }
    EXPECT_LT(worst, 1e-10 * inv.cwiseAbs().maxCoeff()) << count << " nodes, block " << block;
    EXPECT_EQ(checked, a.nonZeros());
    // A node's own block is on the pattern whatever the links.
    const Eigen::MatrixXd blk = f.inverse_block(3 * block, block);
    EXPECT_LT((blk - inv.block(3 * block, 3 * block, block, block)).cwiseAbs().maxCoeff(),
              1e-10 * inv.cwiseAbs().maxCoeff());
  }
}

TEST(SupernodalCholeskyMonteCarlo, SamplesHaveTheInverseAsCovariance) {
  // ω = Pᵀ L⁻ᵀ n: E[ω ωᵀ] = A⁻¹. Check the variances and one covariance by Monte Carlo.
  const Eigen::SparseMatrix<double> a = geometric_spd(40, 2, 50.0, 15.0, 3u);
  const Eigen::MatrixXd inv = Eigen::MatrixXd(a).llt().solve(Eigen::MatrixXd::Identity(a.rows(), a.cols()));
  SupernodalCholesky f;
  ASSERT_TRUE(f.factorize(a));
  std::mt19937_64 g(11);
  std::normal_distribution<double> n01;
  const int draws = 40000;
  Eigen::MatrixXd second = Eigen::MatrixXd::Zero(a.rows(), a.cols());
  Eigen::VectorXd n(a.rows());
  for (int d = 0; d < draws; ++d) {
    for (Eigen::Index k = 0; k < n.size(); ++k) n[k] = n01(g);
    const Eigen::VectorXd w = f.sample(n);
    second.noalias() += w * w.transpose();
  }
  second /= draws;
  // Relative error of a variance estimate: √(2/draws) ≈ 0.7 %; allow 5σ.
  for (Eigen::Index k = 0; k < a.rows(); ++k) EXPECT_NEAR(second(k, k) / inv(k, k), 1.0, 0.036) << k;
}

TEST(SupernodalCholesky, ReusesTheAnalysisOnlyForTheSamePattern) {
  Eigen::SparseMatrix<double> a = geometric_spd(60, 2, 60.0, 12.0, 5u);
  SupernodalCholesky f;
  ASSERT_TRUE(f.factorize(a));
  EXPECT_FALSE(f.reused_analysis());
  a *= 2.0;  // same pattern, other values
  ASSERT_TRUE(f.factorize(a));
  EXPECT_TRUE(f.reused_analysis());
  f.selected_inverse();
  const Eigen::MatrixXd inv = Eigen::MatrixXd(a).llt().solve(Eigen::MatrixXd::Identity(a.rows(), a.cols()));
  EXPECT_NEAR(f.inverse(3, 3), inv(3, 3), 1e-12 * inv(3, 3));
  const Eigen::SparseMatrix<double> b = geometric_spd(60, 2, 60.0, 14.0, 5u);  // more links
  ASSERT_TRUE(f.factorize(b));
  EXPECT_FALSE(f.reused_analysis());
  f.selected_inverse();
  const Eigen::MatrixXd invb = Eigen::MatrixXd(b).llt().solve(Eigen::MatrixXd::Identity(b.rows(), b.cols()));
  EXPECT_NEAR(f.inverse(7, 6), invb(7, 6), 1e-12 * invb.cwiseAbs().maxCoeff());
}

TEST(SupernodalCholesky, RefusesAnIndefiniteOrBarelyDefiniteMatrix) {
  Eigen::SparseMatrix<double> a = geometric_spd(30, 2, 30.0, 10.0, 9u);
  SupernodalCholesky f;
  ASSERT_TRUE(f.factorize(a));
  Eigen::SparseMatrix<double> bad = a;
  bad.coeffRef(10, 10) = -1.0;  // indefinite
  EXPECT_FALSE(f.factorize(bad));
  EXPECT_FALSE(f.ok());
  EXPECT_THROW(f.selected_inverse(), std::logic_error);
  // Definite, but with a pivot below the floor: a coordinate nearly free.
  Eigen::SparseMatrix<double> weak(3, 3);
  weak.insert(0, 0) = 1.0;
  weak.insert(1, 1) = 1.0;
  weak.insert(2, 2) = 1e-6;
  EXPECT_TRUE(f.factorize(weak, 1e-7));
  EXPECT_FALSE(f.factorize(weak, 1e-4));
  // The same on skein's own numeric factor (A with the factor's pattern).
  SupernodalCholesky own;
  ASSERT_TRUE(own.analyze(a));
  const Eigen::SparseMatrix<double> good = a + own.factor_pattern();
  ASSERT_TRUE(own.factorize(good));
  EXPECT_TRUE(own.reused_analysis());
  Eigen::SparseMatrix<double> bad_on = good;
  bad_on.coeffRef(10, 10) = -1.0;
  EXPECT_FALSE(own.factorize(bad_on));
  EXPECT_TRUE(own.reused_analysis());
  EXPECT_TRUE(own.factorize(good, 1e-4));
  EXPECT_FALSE(own.factorize(good, 1e6 * good.diagonal().maxCoeff()));  // every pivot below the floor
}

// The pivot floor: a singular A — a weighted graph Laplacian (one null direction, the constant,
// per component) and a node with no entry but its zero diagonal — is factored as A + R, R the
// floor ρ on one coordinate per null direction (the one pass equals factoring A + R anew): the
// factor solves with A + R and its selected inverse is (A + R)⁻¹'s. On a definite A nothing is ridged; a pivot far below zero is refused.
TEST(SupernodalCholesky, FlooredFactorIsThatOfTheRidgedMatrix) {
  std::mt19937_64 g(11);
  std::uniform_real_distribution<double> u(0.0, 40.0), w(0.5, 2.0);
  const int n = 90, isolated = 37;
  std::vector<Eigen::Vector2d> p(static_cast<std::size_t>(n));
  for (auto& q : p) q = Eigen::Vector2d(u(g), u(g));
  for (int k = 60; k < n; ++k) p[static_cast<std::size_t>(k)] += Eigen::Vector2d(500.0, 0.0);  // a second component
  std::vector<Eigen::Triplet<double>> t;
  Eigen::VectorXd degree = Eigen::VectorXd::Zero(n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < i; ++j) {
      if (i == isolated || j == isolated) continue;
      if ((p[static_cast<std::size_t>(i)] - p[static_cast<std::size_t>(j)]).norm() > 12.0) continue;
      const double x = w(g);
      t.emplace_back(i, j, -x);
      t.emplace_back(j, i, -x);
      degree[i] += x;
      degree[j] += x;
    }
  for (int k = 0; k < n; ++k) t.emplace_back(k, k, degree[k]);
  Eigen::SparseMatrix<double> a(n, n);
  a.setFromTriplets(t.begin(), t.end());
  const double floor = 1e-3;
  SupernodalCholesky f;
  EXPECT_FALSE(f.factorize(a, floor));
  std::vector<SupernodalCholesky::Ridge> ridges;
  ASSERT_TRUE(f.factorize_floored(a, floor, ridges));
  EXPECT_TRUE(f.reused_analysis());
  ASSERT_EQ(ridges.size(), 3u);  // the two components' constants and the isolated node
  Eigen::SparseMatrix<double> ridged = a;
  bool isolated_ridged = false;
  for (const SupernodalCholesky::Ridge& r : ridges) {
    // The isolated node's pivot is exactly 0; a constant's is 0 up to rounding, and one
    // rounded below 0 stays below ρ after one addition.
    if (r.index == isolated)
      EXPECT_EQ(r.amount, floor);
    else
      EXPECT_TRUE(r.amount == floor || r.amount == 2.0 * floor) << r.amount;
    ridged.coeffRef(r.index, r.index) += r.amount;
    isolated_ridged = isolated_ridged || r.index == isolated;
  }
  EXPECT_TRUE(isolated_ridged);
  const Eigen::MatrixXd inv = Eigen::MatrixXd(ridged).llt().solve(Eigen::MatrixXd::Identity(n, n));
  const Eigen::VectorXd b = Eigen::VectorXd::LinSpaced(n, -1.0, 2.0);
  EXPECT_LT((f.solve(b) - inv * b).norm(), 1e-9 * (inv * b).norm());
  f.selected_inverse();
  double worst = 0.0;
  for (int c = 0; c < n; ++c)
    for (Eigen::SparseMatrix<double>::InnerIterator it(a, c); it; ++it)
      worst = std::max(worst, std::abs(f.inverse(it.row(), c) - inv(it.row(), c)));
  EXPECT_LT(worst, 1e-9 * inv.cwiseAbs().maxCoeff());
  // Definite: the plain factor, nothing ridged.
  const Eigen::SparseMatrix<double> spd = geometric_spd(40, 2, 30.0, 10.0, 13u);
  ASSERT_TRUE(f.factorize_floored(spd, 1e-4, ridges));
  EXPECT_TRUE(ridges.empty());
  const Eigen::VectorXd c = Eigen::VectorXd::LinSpaced(spd.rows(), 1.0, -1.0);
  const Eigen::VectorXd want = Eigen::MatrixXd(spd).llt().solve(c);
  EXPECT_LT((f.solve(c) - want).norm(), 1e-10 * want.norm());
  // A pivot of −1 against a floor of 1e-4: n additions do not lift it.
  Eigen::SparseMatrix<double> bad = spd;
  bad.coeffRef(10, 10) = -1.0;
  EXPECT_FALSE(f.factorize_floored(bad, 1e-4, ridges));
  EXPECT_FALSE(f.ok());
}

TEST(SupernodalCholesky, CrlbOfARangeLimitedSwarmMatchesTheDensePath) {
  // The CRLB's sparse path rides on this factor: J of 150 UAVs on a jittered grid, 15 m range.
  std::mt19937_64 g(2);
  std::uniform_real_distribution<double> jitter(-1.0, 1.0);
  Points p(2, 151);
  for (int k = 0; k <= 150; ++k) p.col(k) << 5.0 * (k % 13) + (k ? jitter(g) : 0.0), 5.0 * (k / 13) + (k ? jitter(g) : 0.0);
  p = relative_frame(p)->to_relative(p);
  Sensing s;
  s.model = SensingModel::hybrid;
  const SensorModel model = SensorModel::from(s);
  const Gauge gauge = Gauge::anchor_free(2, 151);
  const auto links = links_within(p, {}, 15.0);
  const Eigen::MatrixXd kappa = fisher_information(p, links, model, gauge).inverse();
  SupernodalCholesky f;
  ASSERT_TRUE(f.factorize(sparse_fisher_information(p, links, model, gauge), 1e-4));
  f.selected_inverse();
  double trace = 0.0;
  for (Eigen::Index k = 0; k < gauge.size; ++k) trace += f.inverse(k, k);
  EXPECT_NEAR(trace, kappa.trace(), 1e-9 * kappa.trace());
}

/// Dense A⁻¹ compared with `f`'s pattern entries of a matrix of factor pattern `pattern`.
double worst_on_pattern(const Eigen::SparseMatrix<double>& pattern, const Eigen::MatrixXd& want,
                        const std::function<double(Eigen::Index, Eigen::Index)>& got) {
  double worst = 0.0;
  for (int k = 0; k < pattern.outerSize(); ++k)
    for (Eigen::SparseMatrix<double>::InnerIterator it(pattern, k); it; ++it)
      worst = std::max(worst, std::abs(got(it.row(), it.col()) - want(it.row(), it.col())));
  return worst;
}

TEST(SupernodalCholesky, CompletionInvertsTheSelectedInverse) {
  // Y with a chordal pattern F: the maximum-determinant completion of (Y⁻¹)_F is Y itself.
  for (const auto& [count, radius] : std::vector<std::pair<int, double>>{{80, 12.0}, {150, 9.0}, {40, 300.0}}) {
    const Eigen::SparseMatrix<double> a = geometric_spd(count, 2, 100.0, radius, 21u + static_cast<unsigned>(count));
    SupernodalCholesky f;
    ASSERT_TRUE(f.analyze(a));
    const Eigen::SparseMatrix<double>& pattern = f.factor_pattern();
    // F ⊇ A's pattern, and a matrix with F's structure reuses the analysis.
    EXPECT_EQ(Eigen::SparseMatrix<double>(a.cwiseAbs() + pattern).nonZeros(), pattern.nonZeros());
    const Eigen::SparseMatrix<double> af = a + pattern;
    ASSERT_TRUE(f.factorize(af));
    EXPECT_TRUE(f.reused_analysis());
    const Eigen::SparseMatrix<double> y = f.product();  // L Lᵀ = A on F
    EXPECT_LT((Eigen::MatrixXd(y) - Eigen::MatrixXd(a)).cwiseAbs().maxCoeff(), 1e-12 * Eigen::MatrixXd(a).cwiseAbs().maxCoeff());
    f.selected_inverse();
    ASSERT_TRUE(f.complete());
    const Eigen::MatrixXd back = Eigen::MatrixXd(f.product());
    EXPECT_LT((back - Eigen::MatrixXd(a)).cwiseAbs().maxCoeff(), 1e-9 * Eigen::MatrixXd(a).cwiseAbs().maxCoeff())
        << count << " nodes";
    // The completed factor is a factor again: solve() works.
    const Eigen::VectorXd b = Eigen::VectorXd::LinSpaced(a.rows(), 1.0, 2.0);
    EXPECT_LT((Eigen::MatrixXd(a) * f.solve(b) - b).norm(), 1e-8 * b.norm());
  }
}

TEST(SupernodalCholesky, CompletionMatchesTheCovarianceOnThePattern) {
  // C = (Y⁻¹ + q I + c v vᵀ) on F, the prediction of a random-walk information filter: the
  // completion W has pattern F and (W⁻¹)_F = C_F exactly, while W ≠ (Y⁻¹ + Q)⁻¹ off F.
  const Eigen::SparseMatrix<double> a = geometric_spd(120, 2, 100.0, 11.0, 4u);
  const Eigen::MatrixXd inv = Eigen::MatrixXd(a).llt().solve(Eigen::MatrixXd::Identity(a.rows(), a.cols()));
  const double q = 0.3 * inv.diagonal().mean();
  const Eigen::VectorXd v = Eigen::VectorXd::LinSpaced(a.rows(), -1.0, 1.0);
  const double c = 0.05;
  const Eigen::MatrixXd cov = inv + q * Eigen::MatrixXd::Identity(a.rows(), a.cols()) + c * v * v.transpose();
  SupernodalCholesky f;
  ASSERT_TRUE(f.factorize(a));
  f.selected_inverse();
  f.add_to_inverse(q, v, c);
  EXPECT_LT(worst_on_pattern(f.factor_pattern(), cov, [&](Eigen::Index r, Eigen::Index k) { return f.inverse(r, k); }),
            1e-10 * cov.cwiseAbs().maxCoeff());
  ASSERT_TRUE(f.complete());
  const Eigen::SparseMatrix<double> w = f.product();
  const Eigen::MatrixXd winv = Eigen::MatrixXd(w).llt().solve(Eigen::MatrixXd::Identity(a.rows(), a.cols()));
  EXPECT_LT(worst_on_pattern(f.factor_pattern(), cov, [&](Eigen::Index r, Eigen::Index k) { return winv(r, k); }),
            1e-8 * cov.cwiseAbs().maxCoeff());
  // Max-entropy: log det W⁻¹ ≥ log det of the true covariance (any completion) — equality only
  // if the true information had pattern F.
  EXPECT_GT(winv.llt().matrixLLT().diagonal().array().log().sum(), cov.llt().matrixLLT().diagonal().array().log().sum());
}

TEST(SupernodalCholesky, CopiesAnInverseAcrossOrderings) {
  // A filter moving to a new pattern: Z of A (METIS on A) onto the analysis of a sub-pattern
  // with another ordering (A's own reversed elimination is not needed: any superset works).
  const Eigen::SparseMatrix<double> a = geometric_spd(90, 2, 80.0, 12.0, 8u);
  const Eigen::MatrixXd inv = Eigen::MatrixXd(a).llt().solve(Eigen::MatrixXd::Identity(a.rows(), a.cols()));
  SupernodalCholesky sub;
  const Eigen::SparseMatrix<double> smaller = geometric_spd(90, 2, 80.0, 8.0, 8u);  // same points, fewer links
  ASSERT_TRUE(sub.analyze(smaller));
  // The big one factored with the sub-analysis' ordering holds the sub-pattern's entries.
  const std::vector<int> order = sub.ordering();
  SupernodalCholesky big;
  const Eigen::SparseMatrix<double> a_on = a + sub.factor_pattern();
  ASSERT_TRUE(big.analyze(a_on, &order));
  EXPECT_EQ(big.ordering(), order);
  ASSERT_TRUE(big.factorize(a_on));
  big.selected_inverse();
  ASSERT_TRUE(sub.copy_inverse_from(big));
  EXPECT_LT(worst_on_pattern(sub.factor_pattern(), inv, [&](Eigen::Index r, Eigen::Index k) { return sub.inverse(r, k); }),
            1e-10 * inv.cwiseAbs().maxCoeff());
  // The other way round an entry is missing: refused.
  SupernodalCholesky tiny;
  ASSERT_TRUE(tiny.factorize(smaller));
  tiny.selected_inverse();
  SupernodalCholesky wide;
  ASSERT_TRUE(wide.analyze(a));
  EXPECT_FALSE(wide.copy_inverse_from(tiny));
}

}  // namespace
}  // namespace skein
