#include "skein/sensing/measurement.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <random>

#include "jacobian_check.h"
#include "test_util.h"

namespace skein {
namespace {

SensorModel law_model(SensingModel m, RangingNoise noise = RangingNoise::gaussian, int xi = 1) {
  Sensing s;
  s.model = m;
  s.ranging.noise = noise;
  s.xi = xi;
  return SensorModel::from(s);
}

TEST(Measurement, Sigma0FromShadowingAndPathLoss) {
  RangingParams p;  // σ_sh = 3.4 dB, α = 2, σ_b = 3 dB
  EXPECT_NEAR(ranging_sigma0(p, true), 0.3914, 5e-5);  // docs/model.md: σ0 = 0.3914
  EXPECT_NEAR(ranging_sigma0(p, false), std::log(10.0) / 20.0 * 6.4, 1e-15);
  p.path_loss_exponent = 4.0;
  EXPECT_NEAR(ranging_sigma0(p, true), 0.3914 / 2.0, 5e-5);
}

TEST(Measurement, WrapAngle) {
  const double pi = std::numbers::pi;
  EXPECT_DOUBLE_EQ(wrap_angle(pi), pi);
  EXPECT_DOUBLE_EQ(wrap_angle(-pi), pi);
  EXPECT_NEAR(wrap_angle(3 * pi / 2), -pi / 2, 1e-15);
  EXPECT_NEAR(wrap_angle(-5 * pi / 2), -pi / 2, 1e-14);
  EXPECT_NEAR(wrap_angle(0.3 + 8 * pi), 0.3, 1e-13);
  // Every angle lands in (−π, π] and differs from the input by a multiple of 2π.
  std::mt19937_64 g(3);
  std::uniform_real_distribution<double> u(-12.0 * pi, 12.0 * pi);
  for (int k = 0; k < 100000; ++k) {
    const double a = k % 4 == 0 ? u(g) : 0.25 * u(g);  // most within the fast path's ±3π
    const double w = wrap_angle(a);
    ASSERT_GT(w, -pi) << a;
    ASSERT_LE(w, pi) << a;
    const double turns = (a - w) / (2.0 * pi);
    ASSERT_NEAR(turns, std::round(turns), 1e-13) << a;
  }
  EXPECT_DOUBLE_EQ(wrap_angle(3 * pi), pi);
  EXPECT_DOUBLE_EQ(wrap_angle(-3 * pi), pi);
}

TEST(Measurement, BearingGradientIsAcrossTheLineOfSight) {
  // Erratum 2: ∂φ/∂p_i = (−Δy, Δx)/d², perpendicular to Δ.
  const Vec pi = Eigen::Vector2d(3.0, 4.0), pj = Eigen::Vector2d(0.0, 0.0);
  Eigen::MatrixXd jac;
  bearing_angles(pi, pj, &jac);
  EXPECT_NEAR(jac(0, 0), -4.0 / 25.0, 1e-15);
  EXPECT_NEAR(jac(0, 1), 3.0 / 25.0, 1e-15);
  EXPECT_NEAR(jac.row(0).dot((pi - pj).transpose()), 0.0, 1e-15);
}

struct LikelihoodCase {
  SensingModel model;
  RangingNoise noise;
  int dim;
};

class LikelihoodTest : public ::testing::TestWithParam<LikelihoodCase> {};

TEST_P(LikelihoodTest, GradientMatchesCentralDifferences) {
  const auto c = GetParam();
  const SensorModel m = law_model(c.model, c.noise);
  std::mt19937_64 rng(5);
  for (int t = 0; t < 20; ++t) {
    const Points nodes = test::random_nodes(c.dim, 6, rng, 30.0, 3.0);
    std::vector<Box> obstacles = {{Vec::Constant(c.dim, -5.0), Vec::Constant(c.dim, 5.0)}};
    const auto links = all_links(nodes, obstacles);
    const Measurements z = measure(nodes, links, m, rng);
    Points grad;
    log_likelihood(z, nodes, m, &grad);
    for (Eigen::Index n = 0; n < nodes.cols(); ++n) {
      auto f = [&](const Eigen::VectorXd& x) {
        Points moved = nodes;
        moved.col(n) = x;
        return log_likelihood(z, moved, m);
      };
      EXPECT_TRUE(test::jacobian_matches(f, nodes.col(n), grad.col(n).transpose(),
                                         {.absolute = 1e-5, .relative = 1e-5, .step = 1e-6}))
          << "node " << n;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(
    Models, LikelihoodTest,
    ::testing::Values(LikelihoodCase{SensingModel::ranging, RangingNoise::gaussian, 2},
                      LikelihoodCase{SensingModel::ranging, RangingNoise::lognormal, 2},
                      LikelihoodCase{SensingModel::bearing, RangingNoise::gaussian, 2},
                      LikelihoodCase{SensingModel::hybrid, RangingNoise::lognormal, 2},
                      LikelihoodCase{SensingModel::ranging, RangingNoise::gaussian, 3},
                      LikelihoodCase{SensingModel::bearing, RangingNoise::gaussian, 3},
                      LikelihoodCase{SensingModel::hybrid, RangingNoise::gaussian, 3}));

TEST(MeasurementMonteCarlo, NoiseLawsHaveTheirMoments) {
  Points nodes(2, 2);
  nodes << 0, 20, 0, 0;
  const std::vector<Link> links = {{0, 1, true}};
  std::mt19937_64 rng(9);
  const int samples = 200000;
  for (RangingNoise noise : {RangingNoise::gaussian, RangingNoise::lognormal}) {
    const SensorModel m = law_model(SensingModel::ranging, noise);
    double s1 = 0, s2 = 0;
    for (int k = 0; k < samples; ++k) {
      const double zr = measure(nodes, links, m, rng).range[0];
      const double v = noise == RangingNoise::gaussian ? zr : std::log(zr);
      s1 += v;
      s2 += v * v;
    }
    const double mean = s1 / samples, var = s2 / samples - mean * mean;
    const double expect_mean = noise == RangingNoise::gaussian ? 20.0 : std::log(20.0);
    const double expect_sd = noise == RangingNoise::gaussian ? m.range_los.relative * 20.0 : m.range_los.relative;
    EXPECT_NEAR(mean, expect_mean, 5.0 * expect_sd / std::sqrt(samples));
    EXPECT_NEAR(std::sqrt(var) / expect_sd, 1.0, 0.01);
  }
}

TEST(MeasurementMonteCarlo, BearingsLosGaussianNlosUniform) {
  Points nodes(2, 2);
  nodes << 0, 20, 0, 0;  // φ_01 = atan2(0, −20) = π: LOS samples straddle the ±π cut
  const SensorModel m = law_model(SensingModel::bearing);
  std::mt19937_64 rng(21);
  const std::vector<Link> los = {{0, 1, true}}, nlos = {{0, 1, false}};
  const int samples = 100000;
  double s1 = 0, s2 = 0;
  int far = 0;
  for (int k = 0; k < samples; ++k) {
    const double r = wrap_angle(measure(nodes, los, m, rng).bearing(0, 0) - std::numbers::pi);
    s1 += r;
    s2 += r * r;
    const double zn = measure(nodes, nlos, m, rng).bearing(0, 0);
    ASSERT_GT(zn, -std::numbers::pi);
    ASSERT_LE(zn, std::numbers::pi);
    far += std::abs(zn) > std::numbers::pi / 2;
  }
  EXPECT_NEAR(s1 / samples, 0.0, 5.0 * m.sigma_bearing_rad / std::sqrt(samples));
  EXPECT_NEAR(std::sqrt(s2 / samples) / m.sigma_bearing_rad, 1.0, 0.01);
  EXPECT_NEAR(static_cast<double>(far) / samples, 0.5, 0.01);  // uniform: half beyond ±π/2
}

TEST(Measurement, SameSeedSameMeasurements) {
  std::mt19937_64 a(42), b(42), g(1);
  const Points nodes = test::random_nodes(2, 5, g);
  const auto links = all_links(nodes, {});
  const SensorModel m = law_model(SensingModel::hybrid);
  const Measurements za = measure(nodes, links, m, a), zb = measure(nodes, links, m, b);
  EXPECT_EQ(za.range, zb.range);
  EXPECT_EQ(za.bearing, zb.bearing);
  EXPECT_EQ(links.size(), 10u);
}

// Each radio's range offset o_n: a range is drawn d + v + o_i + o_j, the likelihood reads it
// back as d + v (without_offsets, log_likelihood), and a model without offsets sees the bias.
TEST(Measurement, RangeOffsetsAreAddedAndReadBack) {
  std::mt19937_64 a(42), b(42), g(1);
  const Points nodes = test::random_nodes(2, 5, g);
  const auto links = all_links(nodes, {});
  Sensing s;
  s.ranging.law = RangingLaw::additive;
  s.ranging.sigma_m = 0.1;
  const SensorModel plain = SensorModel::from(s);
  s.ranging.offsets_m = {0.05, -0.1, 0.2, 0.0, 0.15};  // the user and four UAVs
  const SensorModel offset = SensorModel::from(s);
  const Measurements za = measure(nodes, links, plain, a), zb = measure(nodes, links, offset, b);
  for (std::size_t l = 0; l < links.size(); ++l) {
    const double o = s.ranging.offsets_m[static_cast<std::size_t>(links[l].i)] +
                     s.ranging.offsets_m[static_cast<std::size_t>(links[l].j)];
    EXPECT_DOUBLE_EQ(zb.range[static_cast<Eigen::Index>(l)], za.range[static_cast<Eigen::Index>(l)] + o);
  }
  const Measurements back = without_offsets(zb, offset);
  EXPECT_LT((back.range - za.range).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_NEAR(log_likelihood(zb, nodes, offset), log_likelihood(za, nodes, plain), 1e-9);
  EXPECT_LT(log_likelihood(zb, nodes, plain), log_likelihood(za, nodes, plain) - 1.0);
  std::mt19937_64 c(1);
  EXPECT_THROW(measure(nodes.leftCols(3), {{0, 1}}, offset, c), std::invalid_argument);  // one offset per node
}

}  // namespace
}  // namespace skein

namespace skein {
namespace {

TEST(SensingRange, LinksWithinRangeAreTheFilteredPairsWithTheirLos) {
  std::mt19937_64 g(23);
  const Points p = test::random_nodes(2, 120, g, 40.0, 1.0);
  const std::vector<Box> boxes{{Eigen::Vector2d(-5, -30), Eigen::Vector2d(5, 30)}};
  const auto all = all_links(p, boxes);
  for (double range : {8.0, 20.0}) {
    std::vector<Link> want;
    for (const Link& l : all)
      if ((p.col(l.i) - p.col(l.j)).norm() <= range) want.push_back(l);
    const auto got = links_within(p, boxes, range);
    ASSERT_EQ(got.size(), want.size()) << range;
    for (std::size_t k = 0; k < got.size(); ++k) {
      EXPECT_EQ(got[k].i, want[k].i);
      EXPECT_EQ(got[k].j, want[k].j);
      EXPECT_EQ(got[k].los, want[k].los);
    }
  }
  EXPECT_EQ(links_within(p, boxes, std::numeric_limits<double>::infinity()).size(), all.size());
}

TEST(SensingRange, ComponentsOfTheMeasurementGraph) {
  // 0–1–2 and 3–4, node 5 alone.
  const std::vector<Link> links{{1, 2, true}, {0, 1, true}, {3, 4, false}};
  EXPECT_EQ(link_components(6, links), (std::vector<int>{0, 0, 0, 1, 1, 2}));
  EXPECT_EQ(link_components(3, {}), (std::vector<int>{0, 1, 2}));
  EXPECT_EQ(link_components(4, {{2, 3, true}, {0, 3, true}, {1, 2, true}}), (std::vector<int>{0, 0, 0, 0}));
}

}  // namespace
}  // namespace skein
