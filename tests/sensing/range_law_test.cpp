// The ranging laws (skein/sensing/range_law.h), each law and spread by the same tests: its
// derivatives against numerical ones, its residual forms against its density, and — Monte
// Carlo over its own draws — a score of zero mean whose variance is its Fisher information.
// The cases: RSS (σ(d) = σ0 d) under both laws, time of flight (σ(d) = σ_m + σ_1 d, and
// flat) under the gaussian law, the Student-t law on both spreads, and the positive excess.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "jacobian_check.h"
#include "skein/sensing/range_law.h"

namespace skein {
namespace {

/// A law with one spread (a struct per case: clang takes no double template argument).
#define SKEIN_RANGE_CASE(NAME, LAW, ...)                      \
  struct NAME {                                               \
    using Law = range_law::LAW;                               \
    static constexpr range_law::Spread kSpread{__VA_ARGS__};  \
  }
SKEIN_RANGE_CASE(RssGaussian, Gaussian, 0.0, 0.39);  // the paper's LOS σ0
SKEIN_RANGE_CASE(RssLognormal, Lognormal, 0.0, 0.39);
SKEIN_RANGE_CASE(TimeOfFlight, Gaussian, 0.1, 0.02);  // UWB: 0.1 m and 2 % of d
SKEIN_RANGE_CASE(TimeOfFlightFlat, Gaussian, 0.25, 0.0);
SKEIN_RANGE_CASE(HeavyTailed, StudentT, 0.1, 0.02, 4.0);  // NLOS and multipath: ν = 4
SKEIN_RANGE_CASE(HeavyTailedRss, StudentT, 0.0, 0.39, 3.0);
constexpr double kInf = std::numeric_limits<double>::infinity();
SKEIN_RANGE_CASE(PositiveExcess, Excess, 0.1, 0.0, kInf, 0.1, 0.5);  // UWB NLOS: 10 % of 0.5 m on average
SKEIN_RANGE_CASE(FrequentExcess, Excess, 0.25, 0.0, kInf, 0.3, 0.15);  // a short excess, often
#undef SKEIN_RANGE_CASE

template <class C>
class RangeLaw : public ::testing::Test {};
template <class C>
class RangeLawMonteCarlo : public ::testing::Test {};
using Cases = ::testing::Types<RssGaussian, RssLognormal, TimeOfFlight, TimeOfFlightFlat, HeavyTailed, HeavyTailedRss,
                               PositiveExcess, FrequentExcess>;
TYPED_TEST_SUITE(RangeLaw, Cases);
TYPED_TEST_SUITE(RangeLawMonteCarlo, Cases);

constexpr double kZ = 4.2;  // a reading [m]

/// A residual's cost (range_law::Residual).
double cost_of(const range_law::Residual& r) { return r.half_square ? 0.5 * r.r * r.r : r.cost; }

template <class C>
double minus_log_density(double z, double d) {
  double unused = 0.0;
  return -C::Law::log_density(z, d, C::kSpread, unused);
}

// ∂ln f/∂d against central differences of ln f, over distances short and long of z.
TYPED_TEST(RangeLaw, DensitySlopeIsItsDerivative) {
  using Law = typename TypeParam::Law;
  constexpr range_law::Spread kS = TypeParam::kSpread;
  for (double d : {1.5, 3.9, 4.2, 6.0, 12.0}) {
    double slope = 0.0;
    Law::log_density(kZ, d, kS, slope);
    auto f = [&](const Eigen::Matrix<double, 1, 1>& x) { return -minus_log_density<TypeParam>(kZ, x[0]); };
    EXPECT_TRUE(test::jacobian_matches(f, Eigen::Matrix<double, 1, 1>(d), Eigen::Matrix<double, 1, 1>(slope),
                                       {.absolute = 1e-8, .relative = 1e-6}))
        << "d = " << d;
  }
}

// Scoring: r ∂r/∂d is ∂(−ln f)/∂d, (∂r/∂d)² the law's Fisher information (information() at
// its exact ξ), and the cost differs from −ln f by a constant.
TYPED_TEST(RangeLaw, ScoringIsTheGradientOverTheRootOfFisher) {
  using Law = typename TypeParam::Law;
  constexpr range_law::Spread kS = TypeParam::kSpread;
  const double c0 = cost_of(Law::scoring(kZ, 4.0, kS)) - minus_log_density<TypeParam>(kZ, 4.0);
  for (double d : {1.5, 3.9, 6.0, 12.0}) {
    const range_law::Residual r = Law::scoring(kZ, d, kS);
    double slope = 0.0;
    Law::log_density(kZ, d, kS, slope);
    EXPECT_NEAR(r.r * r.dr_dd, -slope, 1e-12 * std::max(1.0, std::abs(slope))) << "d = " << d;
    const double fisher = range_law::information(d * d, kS, Law::kExactXi);
    EXPECT_NEAR(r.dr_dd * r.dr_dd, fisher, 1e-12 * fisher) << "d = " << d;
    EXPECT_NEAR(cost_of(r) - minus_log_density<TypeParam>(kZ, d), c0, 1e-12 * std::abs(c0) + 1e-12) << "d = " << d;
  }
}

// The reference form: a residual with its derivative (numerically) and cost ½ r² — or, where
// the law's likelihood is no least squares (Student-t), a scoring form with σ frozen at d_ref:
// r ∂r/∂d the slope of its cost, (∂r/∂d)² the Fisher information of the frozen spread.
TYPED_TEST(RangeLaw, ReferenceFormHasItsDerivative) {
  using Law = typename TypeParam::Law;
  constexpr range_law::Spread kS = TypeParam::kSpread;
  const double d_ref = 4.0;
  const range_law::Spread frozen = kS.flat(kS.at(d_ref));
  for (double d : {1.5, 3.9, 6.0}) {
    const range_law::Residual r = Law::reference(kZ, d, kS, d_ref);
    const bool residual = r.half_square;
    auto f = [&](const Eigen::Matrix<double, 1, 1>& x) {
      const range_law::Residual q = Law::reference(kZ, x[0], kS, d_ref);
      return residual ? q.r : q.cost;
    };
    EXPECT_TRUE(test::jacobian_matches(f, Eigen::Matrix<double, 1, 1>(d),
                                       Eigen::Matrix<double, 1, 1>(residual ? r.dr_dd : r.r * r.dr_dd),
                                       {.absolute = 1e-8, .relative = 1e-6}))
        << "d = " << d;
    if (!residual) {
      const double fisher = range_law::information(d * d, frozen, Law::kExactXi);
      EXPECT_NEAR(r.dr_dd * r.dr_dd, fisher, 1e-12 * fisher);
    }
  }
}

// The least-squares form: ½ Σ r_k² is −ln f up to a constant wherever the log term is real
// (d > z/10 · e^{a0/2}), each ∂r_k/∂d numerically, and the robust loss acts on r_0 alone.
TYPED_TEST(RangeLaw, LeastSquaresIsTheNegativeLogDensity) {
  using Law = typename TypeParam::Law;
  constexpr range_law::Spread kS = TypeParam::kSpread;
  constexpr int R = Law::kLeastSquares;
  auto plain = [](double r, double& k) {
    k = 1.0;
    return r;
  };
  auto half_squares = [&](double d) {
    double r[R], dr[R];
    Law::least_squares(kZ, Law::log_scale(kZ, kS), d, kS, plain, r, dr);
    double s = 0.0;
    for (int k = 0; k < R; ++k) s += 0.5 * r[k] * r[k];
    return s;
  };
  const double c0 = half_squares(4.0) - minus_log_density<TypeParam>(kZ, 4.0);
  for (double d : {1.5, 3.9, 6.0, 12.0}) {
    EXPECT_NEAR(half_squares(d) - minus_log_density<TypeParam>(kZ, d), c0, 1e-12 * std::max(1.0, std::abs(c0)));
    double r[R], dr[R];
    Law::least_squares(kZ, Law::log_scale(kZ, kS), d, kS, plain, r, dr);
    for (int k = 0; k < R; ++k) {
      auto f = [&](const Eigen::Matrix<double, 1, 1>& x) {
        double rr[R], unused[R];
        Law::least_squares(kZ, Law::log_scale(kZ, kS), x[0], kS, plain, rr, unused);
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
  Law::least_squares(kZ, Law::log_scale(kZ, kS), 3.0, kS, plain, r, dr);
  Law::least_squares(kZ, Law::log_scale(kZ, kS), 3.0, kS, halve, h, dh);
  EXPECT_DOUBLE_EQ(h[0], 0.5 * r[0]);
  EXPECT_DOUBLE_EQ(dh[0], 0.5 * dr[0]);
  for (int k = 1; k < R; ++k) EXPECT_EQ(h[k], r[k]);
}

// Over the law's own draws at distance d: every draw is a reading, the score ∂ln f/∂d has
// zero mean and the Fisher information as its variance (each within 4 standard errors).
TYPED_TEST(RangeLawMonteCarlo, ScoreHasZeroMeanAndFisherVariance) {
  using Law = typename TypeParam::Law;
  constexpr range_law::Spread kS = TypeParam::kSpread;
  std::mt19937_64 rng(11);
  std::normal_distribution<double> normal(0.0, 1.0);
  constexpr int kDraws = 200000;
  for (double d : {2.0, 8.0}) {
    double sum = 0.0, sum2 = 0.0, sum4 = 0.0;
    for (int k = 0; k < kDraws; ++k) {
      const double z = Law::draw(d, kS, normal(rng), rng);
      ASSERT_TRUE(Law::is_reading(z)) << z;
      double s = 0.0;
      Law::log_density(z, d, kS, s);
      sum += s;
      sum2 += s * s;
      sum4 += s * s * s * s;
    }
    const double mean = sum / kDraws, second = sum2 / kDraws;
    const double fisher = range_law::information(d * d, kS, Law::kExactXi);
    EXPECT_LT(std::abs(mean), 4.0 * std::sqrt(second / kDraws)) << "d = " << d;
    const double se = std::sqrt((sum4 / kDraws - second * second) / kDraws);
    EXPECT_LT(std::abs(second - fisher), 4.0 * se) << "d = " << d << ": E s² = " << second << ", F = " << fisher;
  }
}

// The excess law's numbers off its grid of κ (interpolated) against an independent fine
// trapezoid rule over the density: I = ∫ ψ² q du to 1e-4, the mode where ψ = 0 to 1e-4, and
// q integrating to 1.
TEST(ExcessShape, InterpolatedNumbersMatchAFineQuadrature) {
  for (double p : {0.05, 0.3})
    for (double kappa : {0.013, 0.2071, 1.0, 3.3}) {
      double mass = 0.0, information = 0.0;
      const double h = 1e-3, end = kappa + 12.0 + 60.0 / kappa;
      for (double u = -14.0; u <= end; u += h) {
        double psi = 0.0;
        const double q = std::exp(range_law::excess_log_shape(u, p, kappa, &psi));
        mass += q * h;
        information += psi * psi * q * h;
      }
      const range_law::ExcessShape shape = range_law::excess_shape(p, kappa);
      EXPECT_NEAR(mass, 1.0, 1e-6) << "p " << p << " κ " << kappa;
      EXPECT_NEAR(shape.information, information, 1e-4 * information) << "p " << p << " κ " << kappa;
      double psi = 0.0;
      range_law::excess_log_shape(shape.mode, p, kappa, &psi);
      EXPECT_LT(std::abs(psi), 1e-4 * shape.curvature) << "p " << p << " κ " << kappa;
    }
}

}  // namespace
}  // namespace skein
