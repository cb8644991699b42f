// The ranging laws (skein/sensing/range_law.h), each law by the same tests: its derivatives
// against numerical ones, its residual forms against its density, and — Monte Carlo over its
// own draws — a score of zero mean whose variance is its Fisher information.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "jacobian_check.h"
#include "skein/sensing/range_law.h"

namespace skein {
namespace {

template <class Law>
class RangeLaw : public ::testing::Test {};
template <class Law>
class RangeLawMonteCarlo : public ::testing::Test {};
using Laws = ::testing::Types<range_law::Gaussian, range_law::Lognormal>;
TYPED_TEST_SUITE(RangeLaw, Laws);
TYPED_TEST_SUITE(RangeLawMonteCarlo, Laws);

constexpr double kSigma0 = 0.39;  // the paper's LOS σ0
constexpr double kZ = 4.2;        // a reading [m]

/// A residual's cost (range_law::Residual).
double cost_of(const range_law::Residual& r) { return r.half_square ? 0.5 * r.r * r.r : r.cost; }

double minus_log_density(auto law, double z, double d) {
  double unused = 0.0;
  return -law.log_density(z, d, kSigma0, unused);
}

// ∂ln f/∂d against central differences of ln f, over distances short and long of z.
TYPED_TEST(RangeLaw, DensitySlopeIsItsDerivative) {
  for (double d : {1.5, 3.9, 4.2, 6.0, 12.0}) {
    double slope = 0.0;
    TypeParam::log_density(kZ, d, kSigma0, slope);
    auto f = [&](const Eigen::Matrix<double, 1, 1>& x) { return -minus_log_density(TypeParam{}, kZ, x[0]); };
    EXPECT_TRUE(test::jacobian_matches(f, Eigen::Matrix<double, 1, 1>(d), Eigen::Matrix<double, 1, 1>(slope),
                                       {.absolute = 1e-8, .relative = 1e-6}))
        << "d = " << d;
  }
}

// Scoring: r ∂r/∂d is ∂(−ln f)/∂d, (∂r/∂d)² the law's Fisher information (information() at
// its exact ξ), and the cost differs from −ln f by a constant.
TYPED_TEST(RangeLaw, ScoringIsTheGradientOverTheRootOfFisher) {
  const double c0 = cost_of(TypeParam::scoring(kZ, 4.0, kSigma0)) - minus_log_density(TypeParam{}, kZ, 4.0);
  for (double d : {1.5, 3.9, 6.0, 12.0}) {
    const range_law::Residual r = TypeParam::scoring(kZ, d, kSigma0);
    double slope = 0.0;
    TypeParam::log_density(kZ, d, kSigma0, slope);
    EXPECT_NEAR(r.r * r.dr_dd, -slope, 1e-12 * std::max(1.0, std::abs(slope))) << "d = " << d;
    const double fisher = range_law::information(d * d, kSigma0, TypeParam::kExactXi);
    EXPECT_NEAR(r.dr_dd * r.dr_dd, fisher, 1e-12 * fisher) << "d = " << d;
    EXPECT_NEAR(cost_of(r) - minus_log_density(TypeParam{}, kZ, d), c0, 1e-12 * std::abs(c0) + 1e-12) << "d = " << d;
  }
}

// The reference form: its residual's derivative numerically, and its cost ½ r².
TYPED_TEST(RangeLaw, ReferenceFormHasItsDerivative) {
  const double d_ref = 4.0;
  for (double d : {1.5, 3.9, 6.0}) {
    const range_law::Residual r = TypeParam::reference(kZ, d, kSigma0, d_ref);
    auto f = [&](const Eigen::Matrix<double, 1, 1>& x) { return TypeParam::reference(kZ, x[0], kSigma0, d_ref).r; };
    EXPECT_TRUE(test::jacobian_matches(f, Eigen::Matrix<double, 1, 1>(d), Eigen::Matrix<double, 1, 1>(r.dr_dd),
                                       {.absolute = 1e-8, .relative = 1e-6}));
    EXPECT_TRUE(r.half_square);
  }
}

// The least-squares form: ½ Σ r_k² is −ln f up to a constant wherever the log term is real
// (d > z/10 · e^{a0/2}), each ∂r_k/∂d numerically, and the robust loss acts on r_0 alone.
TYPED_TEST(RangeLaw, LeastSquaresIsTheNegativeLogDensity) {
  constexpr int R = TypeParam::kLeastSquares;
  auto plain = [](double r, double& k) {
    k = 1.0;
    return r;
  };
  auto half_squares = [&](double d) {
    double r[R], dr[R];
    TypeParam::least_squares(kZ, std::log(kZ), d, kSigma0, plain, r, dr);
    double s = 0.0;
    for (int k = 0; k < R; ++k) s += 0.5 * r[k] * r[k];
    return s;
  };
  const double c0 = half_squares(4.0) - minus_log_density(TypeParam{}, kZ, 4.0);
  for (double d : {1.5, 3.9, 6.0, 12.0}) {
    EXPECT_NEAR(half_squares(d) - minus_log_density(TypeParam{}, kZ, d), c0, 1e-12 * std::max(1.0, std::abs(c0)));
    double r[R], dr[R];
    TypeParam::least_squares(kZ, std::log(kZ), d, kSigma0, plain, r, dr);
    for (int k = 0; k < R; ++k) {
      auto f = [&](const Eigen::Matrix<double, 1, 1>& x) {
        double rr[R], unused[R];
        TypeParam::least_squares(kZ, std::log(kZ), x[0], kSigma0, plain, rr, unused);
        return rr[k];
      };
      EXPECT_TRUE(test::jacobian_matches(f, Eigen::Matrix<double, 1, 1>(d), Eigen::Matrix<double, 1, 1>(dr[k]),
                                         {.absolute = 1e-8, .relative = 1e-6}))
          << "residual " << k << ", d = " << d;
    }
  }
  // A loss that halves r_0 and reports k = ½: r_0 and its slope halve, the others stay.
  auto halve = [](double r, double& k) {
    k = 0.5;
    return 0.5 * r;
  };
  double r[R], dr[R], h[R], dh[R];
  TypeParam::least_squares(kZ, std::log(kZ), 3.0, kSigma0, plain, r, dr);
  TypeParam::least_squares(kZ, std::log(kZ), 3.0, kSigma0, halve, h, dh);
  EXPECT_DOUBLE_EQ(h[0], 0.5 * r[0]);
  EXPECT_DOUBLE_EQ(dh[0], 0.5 * dr[0]);
  for (int k = 1; k < R; ++k) EXPECT_EQ(h[k], r[k]);
}

// Over the law's own draws at distance d: every draw is a reading, the score ∂ln f/∂d has
// zero mean and the Fisher information as its variance (each within 4 standard errors).
TYPED_TEST(RangeLawMonteCarlo, ScoreHasZeroMeanAndFisherVariance) {
  std::mt19937_64 rng(11);
  std::normal_distribution<double> normal(0.0, 1.0);
  constexpr int kDraws = 200000;
  for (double d : {2.0, 8.0}) {
    double sum = 0.0, sum2 = 0.0, sum4 = 0.0;
    for (int k = 0; k < kDraws; ++k) {
      const double z = TypeParam::draw(d, kSigma0, normal(rng));
      ASSERT_TRUE(TypeParam::is_reading(z)) << z;
      double s = 0.0;
      TypeParam::log_density(z, d, kSigma0, s);
      sum += s;
      sum2 += s * s;
      sum4 += s * s * s * s;
    }
    const double mean = sum / kDraws, second = sum2 / kDraws;
    const double fisher = range_law::information(d * d, kSigma0, TypeParam::kExactXi);
    EXPECT_LT(std::abs(mean), 4.0 * std::sqrt(second / kDraws)) << "d = " << d;
    const double se = std::sqrt((sum4 / kDraws - second * second) / kDraws);
    EXPECT_LT(std::abs(second - fisher), 4.0 * se) << "d = " << d << ": E s² = " << second << ", F = " << fisher;
  }
}

}  // namespace
}  // namespace skein
