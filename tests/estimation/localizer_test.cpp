#include "skein/estimation/localizer.h"
#include "estimation/localizer_internal.h"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <iostream>
#include <numbers>
#include <sstream>
#include <utility>

#include "skein/bounds/crlb.h"
#include "skein/core/frame.h"
#include "skein/io/scenario.h"
#include "jacobian_check.h"
#include "test_util.h"

namespace skein {
namespace {

constexpr double kPi = std::numbers::pi;

/// The paper's sensing (σ_sh = 3.4 dB, α = 2, σ0_b = 10°), every σ divided by `divisor`.
/// The time-of-flight spread of these tests, at the paper's noise level: σ(d) = 1 m + 1 % of
/// d on LOS links (1.45 m at the circle's 45 m), 2 m on NLOS ones.
constexpr double kTofSigmaM = 1.0, kTofSigmaPerM = 0.01, kTofNlosSigmaM = 2.0;

SensorModel scaled_model(SensingModel m, RangingNoise noise = RangingNoise::gaussian, int xi = 1, double divisor = 1.0,
                     RangingLaw law = RangingLaw::rss) {
  Sensing s;
  s.model = m;
  s.ranging.law = law;
  s.ranging.noise = noise;
  s.ranging.sigma_sh_db /= divisor;
  s.ranging.nlos_bias_db /= divisor;
  s.ranging.sigma_m = kTofSigmaM / divisor;
  s.ranging.sigma_per_m = noise == RangingNoise::excess ? 0.0 : kTofSigmaPerM / divisor;  // the excess law's σ is flat
  s.ranging.nlos_sigma_m = kTofNlosSigmaM / divisor;
  s.bearing.sigma_deg /= divisor;
  s.xi = xi;
  return SensorModel::from(s);
}

/// Paper-localization geometry: user at the origin, N UAVs on the 45 m circle, UAV 1 at (45, 0).
Points circle_nodes(int n) {
  Points p = Points::Zero(2, n + 1);
  p.rightCols(n) = circle_formation(Eigen::Vector2d::Zero(), 45.0, n);
  return p;
}

/// A random non-degenerate geometry in the relative frame: the user and `uavs` UAVs uniform
/// in a `side` m square, at least `min_sep` m apart, with
///  - a frame baseline of at least `side`/3 (UAV 1 close to the user leaves the heading, and
///    with it every UAV, loosely fixed) and UAV 2 at least 5 m off the x-axis;
///  - the asymptotic regime at a third of the paper's noise: every UAV's 1-σ ranging bound
///    (semi-major axis) at most 0.4 of its distance to its nearest neighbour, as on the
///    paper's circle (0.28). Beyond, position errors are comparable with link lengths, the
///    likelihood is far from quadratic and its local minima (folded neighbours) cost the ML
///    its efficiency — a property of the geometry, not of the estimator's implementation.
Points random_geometry(std::uint64_t seed, int dim = 2, int uavs = 8, double side = 60.0, double min_sep = 5.0) {
  std::mt19937_64 g(seed);
  for (;;) {
    const Points world = test::random_nodes(dim, uavs + 1, g, 0.5 * side, min_sep);
    const auto frame = relative_frame(world);
    if (!frame) continue;
    const Points rel = frame->to_relative(world);
    if (std::abs(rel(1, 2)) < 5.0 || rel(0, 1) < side / 3.0) continue;
    const auto links = all_links(rel, {});
    bool ok = true;
    for (SensingModel m : {SensingModel::ranging, SensingModel::bearing})
      ok = ok && anchor_free_crlb(rel, links, scaled_model(m)).positive_definite;
    const CrlbResult third = anchor_free_crlb(rel, links, scaled_model(SensingModel::ranging, RangingNoise::gaussian, 1, 3.0));
    for (const UavBound& u : third.uavs) {
      double nearest = std::numeric_limits<double>::infinity();
      for (Eigen::Index o = 0; o < rel.cols(); ++o)
        if (o != u.id) nearest = std::min(nearest, (rel.col(o) - rel.col(u.id)).norm());
      ok = ok && u.ellipse.semi_major_m <= 0.4 * nearest;
    }
    if (ok) return rel;
  }
}

/// Exact (noise-free) measurements of `links` at `nodes`.
Measurements exact(const Points& nodes, const std::vector<Link>& links, const SensorModel& m) {
  Measurements z;
  z.links = links;
  const auto n = static_cast<Eigen::Index>(links.size());
  if (m.ranging()) z.range.resize(n);
  if (m.bearing()) z.bearing.resize(nodes.rows() - 1, n);
  for (Eigen::Index l = 0; l < n; ++l) {
    const Link& k = links[static_cast<std::size_t>(l)];
    if (m.ranging()) z.range[l] = (nodes.col(k.i) - nodes.col(k.j)).norm();
    if (m.bearing()) z.bearing.col(l) = bearing_angles(nodes.col(k.i), nodes.col(k.j));
  }
  return z;
}

/// Σ over the unknown UAVs (2..N) of ‖θ̂_i − θ_i‖².
double squared_error(const Points& est, const Points& truth) {
  return (est.rightCols(est.cols() - 2) - truth.rightCols(truth.cols() - 2)).squaredNorm();
}

LocalizerOptions no_covariance() {
  LocalizerOptions o;
  o.compute_covariance = false;
  return o;
}

/// `o` for the problem of `nodes` (D × node_count, UAV 1 where `nodes` has it), with `prior`
/// resolving the reflection and `initial` the start when given.
LocalizerOptions problem_of(const Points& nodes, LocalizerOptions o = {}, const Points* prior = nullptr,
                            const Points* initial = nullptr) {
  o.dimension = static_cast<int>(nodes.rows());
  o.node_count = static_cast<int>(nodes.cols());
  o.uav1 = nodes.col(1);
  if (prior) o.prior = *prior;
  if (initial) o.initial = *initial;
  return o;
}

// ---------------------------------------------------------------------------------------
// 1. Analytic residual Jacobians against central differences, every residual type (gaussian
// pair, lognormal, bearing; 2-D azimuth, 3-D azimuth + elevation; robust and not), on random
// and near-degenerate geometry (short links, the Huber and Cauchy tails, the log-term's
// linear continuation, a nearly vertical 3-D link).

struct JacobianCase {
  const char* name;
  SensingModel model;
  RangingNoise noise;
  int dim;
  RangingLaw law = RangingLaw::rss;
};
void PrintTo(const JacobianCase& c, std::ostream* os) { *os << c.name; }

class LocalizerJacobian : public ::testing::TestWithParam<JacobianCase> {};

/// link_residuals' Jacobians at (pi, pj) against central differences of r over (p_i, p_j):
/// ‖error‖_F below 2e-6 ‖numeric‖_F.
::testing::AssertionResult jacobians_correct(const Measurements& z, const SensorModel& m, const Vec& pi, const Vec& pj,
                                             const LocalizerOptions& o) {
  const LinkResiduals at = link_residuals(z, 0, m, pi, pj, o);
  const Eigen::Index dim = pi.size();
  Eigen::VectorXd x(2 * dim);
  x << pi, pj;
  Eigen::MatrixXd analytic(at.r.size(), 2 * dim);
  analytic << at.jacobian_i, at.jacobian_j;
  auto r = [&](const Eigen::VectorXd& p) { return link_residuals(z, 0, m, p.head(dim), p.tail(dim), o).r; };
  const double h = 1e-7 * std::max(1.0, (pi - pj).norm()) / std::max(1.0, pi.cwiseAbs().maxCoeff());
  return test::jacobian_matches(r, x, analytic, {.absolute = 2e-18, .relative = 2e-6, .step = h});
}

TEST_P(LocalizerJacobian, AnalyticMatchesCentralDifferences) {
  const JacobianCase c = GetParam();
  std::mt19937_64 g(11 + c.dim);
  std::normal_distribution<double> n01(0.0, 1.0);
  int checked = 0;
  for (int trial = 0; trial < 60; ++trial) {
    const SensorModel m = scaled_model(c.model, c.noise, 1, 1.0, c.law);
    Points p = test::random_nodes(c.dim, 2, g, 30.0, 1.0);
    // Near-degenerate draws: a 1 cm link, and (3-D) a nearly vertical one.
    if (trial % 6 == 1) p.col(1) = p.col(0) + 0.01 * Vec::Unit(c.dim, 0);
    if (trial % 6 == 2 && c.dim == 3) p.col(1) = p.col(0) + Eigen::Vector3d(1e-3, -2e-3, 5.0);
    const std::vector<Link> links{{0, 1, true}};
    Measurements z = exact(p, links, m);
    // Measurements off the geometry, into every branch: small residuals, the robust tails
    // (several σ) and, for the gaussian pair, the log-term's continuation (z > 10 d).
    const double spread = trial % 3 == 0 ? 0.3 : (trial % 3 == 1 ? 3.0 : 8.0);
    if (m.ranging()) {
      // σ(d)/d, at most ½ (the 1 cm link's σ_m / d would put z at 0 or ∞).
      const double relative = std::min(0.5, m.range_los.relative + m.range_los.sigma_m / z.range[0]);
      z.range[0] *= std::exp(spread * relative * n01(g)) * (trial % 10 == 9 ? 30.0 : 1.0);
    }
    if (m.bearing())
      for (Eigen::Index a = 0; a < z.bearing.rows(); ++a) {
        const double v = z.bearing(a, 0) + spread * m.sigma_bearing_rad * n01(g);
        z.bearing(a, 0) = a == 0 ? wrap_angle(v) : std::clamp(v, -0.5 * kPi, 0.5 * kPi);
      }
    for (bool robust : {false, true}) {
      LocalizerOptions o;
      o.robust = robust;
      const Vec pi = p.col(0) + 0.05 * (p.col(0) - p.col(1)).norm() * Vec::Random(c.dim);
      const LinkResiduals r = link_residuals(z, 0, m, pi, p.col(1), o);
      ASSERT_GT(r.r.size(), 0);
      ASSERT_TRUE(r.r.allFinite() && r.jacobian_i.allFinite() && r.jacobian_j.allFinite());
      EXPECT_LT((r.jacobian_i + r.jacobian_j).norm(), 1e-12 * std::max(1.0, r.jacobian_i.norm()));  // ∂/∂p_j = −∂/∂p_i
      EXPECT_TRUE(jacobians_correct(z, m, pi, p.col(1), o)) << c.name << " trial " << trial << " robust " << robust;
      ++checked;
    }
  }
  EXPECT_EQ(checked, 120);
}

INSTANTIATE_TEST_SUITE_P(
    Localizer, LocalizerJacobian,
    ::testing::Values(JacobianCase{"gaussian_2d", SensingModel::ranging, RangingNoise::gaussian, 2},
                      JacobianCase{"lognormal_2d", SensingModel::ranging, RangingNoise::lognormal, 2},
                      JacobianCase{"bearing_2d", SensingModel::bearing, RangingNoise::gaussian, 2},
                      JacobianCase{"hybrid_gaussian_2d", SensingModel::hybrid, RangingNoise::gaussian, 2},
                      JacobianCase{"gaussian_3d", SensingModel::ranging, RangingNoise::gaussian, 3},
                      JacobianCase{"bearing_3d", SensingModel::bearing, RangingNoise::gaussian, 3},
                      JacobianCase{"hybrid_lognormal_3d", SensingModel::hybrid, RangingNoise::lognormal, 3},
                      JacobianCase{"time_of_flight_2d", SensingModel::ranging, RangingNoise::gaussian, 2, RangingLaw::additive},
                      JacobianCase{"time_of_flight_3d", SensingModel::hybrid, RangingNoise::gaussian, 3, RangingLaw::additive},
                      JacobianCase{"student_t_2d", SensingModel::ranging, RangingNoise::student_t, 2, RangingLaw::additive},
                      JacobianCase{"student_t_rss_3d", SensingModel::hybrid, RangingNoise::student_t, 3},
                      JacobianCase{"excess_2d", SensingModel::ranging, RangingNoise::excess, 2, RangingLaw::additive},
                      JacobianCase{"excess_hybrid_3d", SensingModel::hybrid, RangingNoise::excess, 3, RangingLaw::additive}),
    [](const auto& param_info) { return std::string(param_info.param.name); });

// ½‖r‖² is −ln f up to a constant (robust losses off): differences between two positions
// match measurement.h's log-likelihood, for every law and model, LOS and NLOS.
TEST(LocalizerResiduals, HalfSquaredNormIsTheNegativeLogLikelihood) {
  LocalizerOptions o;
  o.robust = false;
  for (int dim : {2, 3})
    for (SensingModel sm : {SensingModel::ranging, SensingModel::bearing, SensingModel::hybrid})
      for (auto [noise, law] : {std::pair{RangingNoise::gaussian, RangingLaw::rss},
                                std::pair{RangingNoise::lognormal, RangingLaw::rss},
                                std::pair{RangingNoise::gaussian, RangingLaw::additive},
                                std::pair{RangingNoise::student_t, RangingLaw::additive},
                                std::pair{RangingNoise::student_t, RangingLaw::rss},
                                std::pair{RangingNoise::excess, RangingLaw::additive}})
        for (bool los : {true, false}) {
          std::mt19937_64 g(5 + 97 * static_cast<int>(noise) + 13 * static_cast<int>(sm) + 7 * dim + los);
          const SensorModel m = scaled_model(sm, noise, 1, 1.0, law);
          const Points p = test::random_nodes(dim, 2, g, 30.0, 3.0);
          const std::vector<Link> links{{0, 1, los}};
          const Measurements z = measure(p, links, m, g);
          auto cost = [&](const Points& q) {
            const LinkResiduals r = link_residuals(z, 0, m, q.col(0), q.col(1), o);
            return 0.5 * r.r.squaredNorm();
          };
          Points q = p;
          q.col(0) += 2.0 * Vec::Random(dim);
          const double want = -(log_likelihood(z, q, m) - log_likelihood(z, p, m));
          EXPECT_NEAR(cost(q) - cost(p), want, 1e-9 * std::max(1.0, std::abs(want)))
              << dim << "D " << to_string(sm) << " " << to_string(noise) << " " << to_string(law) << " los " << los;
        }
}

// A range's own σ (Link::sigma_m, a radio's per-reading σ) overrides the law's spread: under
// a flat time-of-flight spread σ_m, readings that each say 2 σ_m leave the weighted least
// squares' minimizer where it was and quadruple its covariance; one reading given a huge σ
// drops out of the fit.
TEST(LocalizerPerReadingSigma, OverridesTheLawsSpread) {
  Sensing s;
  s.ranging.law = RangingLaw::additive;
  s.ranging.sigma_m = 0.2;
  s.ranging.sigma_per_m = 0.0;
  const SensorModel m = SensorModel::from(s);
  const Points nodes = random_geometry(4);
  const std::vector<Link> links = all_links(nodes, {});
  std::mt19937_64 rng(3);
  const Measurements z = measure(nodes, links, m, rng);
  Measurements doubled = z;
  for (Link& l : doubled.links) l.sigma_m = 0.4;
  const LocalizerResult plain = localize_ml(z, m, problem_of(nodes, {}, &nodes));
  const LocalizerResult own = localize_ml(doubled, m, problem_of(nodes, {}, &nodes));
  EXPECT_LT((own.positions - plain.positions).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_LT(test::relative_error(own.covariance, 4.0 * plain.covariance), 1e-4);
  // One range made 10 m long with σ = 10⁴ m: the estimate barely moves; with the law's σ it moves.
  Measurements outlier = z, flagged = z;
  outlier.range[3] += 10.0;
  flagged.range[3] += 10.0;
  flagged.links[3].sigma_m = 1e4;
  const double moved = (localize_ml(outlier, m, problem_of(nodes, {}, &nodes)).positions - plain.positions).norm();
  const double kept = (localize_ml(flagged, m, problem_of(nodes, {}, &nodes)).positions - plain.positions).norm();
  EXPECT_GT(moved, 0.1);
  EXPECT_LT(kept, 0.2 * moved);
}

// ---------------------------------------------------------------------------------------
// 2. Classical MDS.

Eigen::MatrixXd distance_matrix(const Points& p) {
  const Eigen::Index m = p.cols();
  Eigen::MatrixXd d(m, m);
  for (Eigen::Index i = 0; i < m; ++i)
    for (Eigen::Index j = 0; j < m; ++j) d(i, j) = (p.col(i) - p.col(j)).norm();
  return d;
}

/// The gauge of classical_mds: frame of the nodes, then y → −y so that UAV 2 has y ≥ 0 and
/// (3-D) z → −z so that UAV 3 has z ≥ 0.
Points in_gauge(const Points& world) {
  Points rel = relative_frame(world)->to_relative(world);
  if (rel(1, 2) < 0.0) rel.row(1) *= -1.0;
  if (rel.rows() == 3 && rel.cols() > 3 && rel(2, 3) < 0.0) rel.row(2) *= -1.0;
  return rel;
}

TEST(LocalizerMds, RecoversExactPositionsUpToTheGauge) {
  std::mt19937_64 g(21);
  for (int dim : {2, 3})
    for (int trial = 0; trial < 20; ++trial) {
      const Points world = test::random_nodes(dim, 4 + trial, g, 40.0, 2.0);
      const Points x = classical_mds(distance_matrix(world), dim);
      const Points want = in_gauge(world);
      EXPECT_LT((x - want).cwiseAbs().maxCoeff(), 1e-8) << dim << "D trial " << trial;
      EXPECT_EQ(x.col(0).norm(), 0.0);
      EXPECT_NEAR(x(1, 1), 0.0, 1e-12);
      EXPECT_GE(x(1, 2), 0.0);
      if (dim == 3) {
        EXPECT_NEAR(x(2, 1), 0.0, 1e-12);
        EXPECT_NEAR(x(2, 2), 0.0, 1e-12);
        EXPECT_GE(x(2, 3), 0.0);
      }
    }
}

// The MDS start of large swarms takes only the top D eigenpairs (subspace iteration); with
// noisy distances (an indefinite B) it must give what the full eigensolver gives.
TEST(LocalizerMds, LargeNoisyMatrixMatchesTheFullEigensolver) {
  std::mt19937_64 g(5);
  std::normal_distribution<double> noise(0.0, 1.0);
  for (int dim : {2, 3})
    for (int count : {30, 101}) {
      const Points world = test::random_nodes(dim, count, g, 40.0, 2.0);
      Eigen::MatrixXd d = distance_matrix(world);
      for (int i = 0; i < count; ++i)
        for (int j = i + 1; j < count; ++j) d(i, j) = d(j, i) = std::abs(d(i, j) * (1.0 + 0.3 * noise(g)));
      Eigen::MatrixXd b = d.array().square().matrix();
      const Eigen::MatrixXd centering =
          Eigen::MatrixXd::Identity(count, count) - Eigen::MatrixXd::Constant(count, count, 1.0 / count);
      b = -0.5 * centering * b * centering;
      const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(b);
      ASSERT_LT(eig.eigenvalues()[0], 0.0) << "the noisy B should be indefinite";
      Points reference(dim, count);
      for (int k = 0; k < dim; ++k)
        reference.row(k) = std::sqrt(eig.eigenvalues()[count - 1 - k]) * eig.eigenvectors().col(count - 1 - k).transpose();
      const Points x = classical_mds(d, dim);
      EXPECT_LT((x - in_gauge(reference)).cwiseAbs().maxCoeff(), 1e-6 * d.maxCoeff()) << dim << "D, " << count;
    }
}

TEST(LocalizerMds, RejectsBadInput) {
  EXPECT_THROW(classical_mds(Eigen::MatrixXd::Zero(3, 4), 2), std::invalid_argument);
  EXPECT_THROW(classical_mds(Eigen::MatrixXd::Zero(4, 4), 4), std::invalid_argument);
  Eigen::MatrixXd d = distance_matrix(circle_nodes(4));
  d(1, 2) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(classical_mds(d, 2), std::invalid_argument);
}

// Missing pairs: the localizer completes them by shortest paths for MDS; the exact positions
// come back after Levenberg–Marquardt (noise-free ranges, lognormal law: unbiased at z = d).
TEST(LocalizerMds, MissingPairsStillGiveTheExactPositions) {
  for (int dim : {2, 3}) {
    const Points nodes = dim == 2 ? circle_nodes(9) : random_geometry(3, 3);
    const SensorModel m = scaled_model(SensingModel::ranging, RangingNoise::lognormal, 0);
    // Drop up to a third of the pairs, keeping D + 2 links per node (rigid, no flips).
    std::vector<Link> all = all_links(nodes, {});
    std::vector<int> degree(static_cast<std::size_t>(nodes.cols()), static_cast<int>(nodes.cols()) - 1);
    std::mt19937_64 g(4);
    std::shuffle(all.begin(), all.end(), g);
    std::vector<Link> links;
    std::size_t dropped = 0;
    for (const Link& l : all) {
      int& di = degree[static_cast<std::size_t>(l.i)];
      int& dj = degree[static_cast<std::size_t>(l.j)];
      if (dropped < all.size() / 3 && di > dim + 2 && dj > dim + 2) {
        --di;
        --dj;
        ++dropped;
      } else {
        links.push_back(l);
      }
    }
    ASSERT_GE(dropped, all.size() / 5);
    ASSERT_TRUE(anchor_free_crlb(nodes, links, m).positive_definite);
    const LocalizerResult r = localize_ml(exact(nodes, links, m), m, problem_of(nodes, no_covariance(), &nodes));
    EXPECT_TRUE(r.unobservable.empty());
    EXPECT_LT((r.positions - nodes).cwiseAbs().maxCoeff(), 1e-5) << dim << "D";
  }
}

// ---------------------------------------------------------------------------------------
// 3. Noise-free measurements give the exact positions. The lognormal law and bearings are
// unbiased at z = h(θ), so at the paper's σ; the gaussian law's ML shrinks a lone range to
// z (−1 + √(1 + 4σ0²))/(2σ0²) ≈ z (1 − σ0²) (its ln d term), so it is checked at a small σ0.

TEST(LocalizerNoiseFree, ExactPositionsForEveryModel) {
  struct Case {
    SensingModel model;
    RangingNoise noise;
    double divisor;
  };
  const std::vector<Case> cases = {{SensingModel::ranging, RangingNoise::lognormal, 1.0},
                                   {SensingModel::ranging, RangingNoise::gaussian, 1000.0},
                                   {SensingModel::bearing, RangingNoise::gaussian, 1.0},
                                   {SensingModel::hybrid, RangingNoise::lognormal, 1.0},
                                   {SensingModel::hybrid, RangingNoise::gaussian, 1000.0}};
  for (int dim : {2, 3})
    for (std::uint64_t seed : {1u, 2u, 3u})
      for (const Case& c : cases) {
        const Points nodes = dim == 2 && seed == 1 ? circle_nodes(9) : random_geometry(seed, dim);
        const auto links = all_links(nodes, {});
        const SensorModel m = scaled_model(c.model, c.noise, 1, c.divisor);
        const LocalizerResult r = localize_ml(exact(nodes, links, m), m, problem_of(nodes, {}, &nodes));
        const double tol = c.divisor > 1.0 ? 1e-3 : 1e-5;
        EXPECT_LT((r.positions - nodes).cwiseAbs().maxCoeff(), tol)
            << dim << "D seed " << seed << " " << to_string(c.model) << " " << to_string(c.noise);
        EXPECT_TRUE(r.converged);
        EXPECT_TRUE(r.unobservable.empty());
        EXPECT_EQ(r.skipped_measurements, 0);
        // The covariance is the anchor-free CRLB at the estimate (here the truth).
        const CrlbResult bound = anchor_free_crlb(nodes, links, m);
        double trace = 0.0;
        for (const UavBound& u : bound.uavs) trace += u.covariance.trace();
        EXPECT_NEAR(r.covariance.trace(), trace, 1e-6 * trace);
      }
}

// ---------------------------------------------------------------------------------------
// 4. Efficiency: the Monte Carlo RMSE of the ML estimate against the CRLB RMSE at the truth,
// √(mean_trials Σ_i ‖θ̂_i − θ_i‖² / N_u) / √(tr κ / N_u). LOS, the paper's geometry and three
// random ones. At a third of the paper's noise the ML must be within 10 % of the bound;
// at the paper's noise the ratio is reported (range-only ML is far from asymptotic there:
// σ0 ≈ 0.39, a 39 % range error) and only bounded loosely.

struct EfficiencyCase {
  const char* name;
  int geometry;  ///< 0: paper circle (N = 9); k > 0: random_geometry(k)
  SensingModel model;
  RangingNoise noise;
  int xi;  ///< the exact bound: ξ = 1 for the gaussian law, ξ = 0 for the lognormal one
  RangingLaw law = RangingLaw::rss;
  bool offsets = false;  ///< each radio's known range offset, ±0.15 m
};
void PrintTo(const EfficiencyCase& c, std::ostream* os) { *os << c.name; }

class LocalizerMonteCarlo : public ::testing::TestWithParam<EfficiencyCase> {
 protected:
  /// RMSE ratio over `trials` draws at the paper's noise divided by `divisor`.
  static double ratio(const EfficiencyCase& c, double divisor, int trials, int* unconverged) {
    const Points nodes = c.geometry == 0 ? circle_nodes(9) : random_geometry(static_cast<std::uint64_t>(c.geometry));
    const auto links = all_links(nodes, {});
    SensorModel m = scaled_model(c.model, c.noise, c.xi, divisor, c.law);
    if (c.offsets)
      for (Eigen::Index n = 0; n < nodes.cols(); ++n) m.range_offset_m.push_back(n % 2 ? 0.15 : -0.15);
    const int count = static_cast<int>(nodes.cols());
    const double nu = count - 2.0;
    std::mt19937_64 rng(1000 + static_cast<std::uint64_t>(c.geometry));
    double sum = 0.0;
    *unconverged = 0;
    for (int t = 0; t < trials; ++t) {
      const Measurements z = measure(nodes, links, m, rng);
      // The truth as prior only picks the mirror image of range-only estimates.
      const LocalizerResult r = localize_ml(z, m, problem_of(nodes, no_covariance(), &nodes));
      EXPECT_TRUE(r.positions.allFinite());
      if (!r.converged) ++*unconverged;
      sum += squared_error(r.positions, nodes) / nu;
    }
    const double rmse = std::sqrt(sum / trials);
    return rmse / anchor_free_crlb(nodes, links, m).rmse_m;
  }
};

#if defined(__SANITIZE_ADDRESS__)
constexpr int kFullNoiseTrials = 200;
#else
constexpr int kFullNoiseTrials = 500;
#endif

TEST_P(LocalizerMonteCarlo, MlAttainsTheCrlb) {
  const EfficiencyCase c = GetParam();
  int unconverged = 0;
  const double third = ratio(c, 3.0, 2000, &unconverged);
  EXPECT_LE(third, 1.10) << c.name;
  EXPECT_LE(unconverged, 20) << c.name;  // ≤ 1 % hit the iteration limit
  int unconverged_full = 0;
  const double full = ratio(c, 1.0, kFullNoiseTrials, &unconverged_full);
  EXPECT_LE(full, 2.5) << c.name;
  std::ostringstream s;
  s.precision(3);
  s << third << " (1/3 noise), " << full << " (paper noise)";
  RecordProperty("rmse_over_crlb", s.str());
  std::cout << "[ efficiency ] " << c.name << ": RMSE/CRLB " << s.str() << "; not converged " << unconverged
            << "/2000, " << unconverged_full << "/" << kFullNoiseTrials << "\n";
}

INSTANTIATE_TEST_SUITE_P(
    Localizer, LocalizerMonteCarlo,
    ::testing::Values(
        EfficiencyCase{"circle_gaussian", 0, SensingModel::ranging, RangingNoise::gaussian, 1},
        EfficiencyCase{"circle_lognormal", 0, SensingModel::ranging, RangingNoise::lognormal, 0},
        EfficiencyCase{"circle_bearing", 0, SensingModel::bearing, RangingNoise::gaussian, 1},
        EfficiencyCase{"circle_hybrid", 0, SensingModel::hybrid, RangingNoise::gaussian, 1},
        EfficiencyCase{"random1_gaussian", 1, SensingModel::ranging, RangingNoise::gaussian, 1},
        EfficiencyCase{"random1_lognormal", 1, SensingModel::ranging, RangingNoise::lognormal, 0},
        EfficiencyCase{"random1_bearing", 1, SensingModel::bearing, RangingNoise::gaussian, 1},
        EfficiencyCase{"random1_hybrid", 1, SensingModel::hybrid, RangingNoise::gaussian, 1},
        EfficiencyCase{"random2_gaussian", 2, SensingModel::ranging, RangingNoise::gaussian, 1},
        EfficiencyCase{"random2_lognormal", 2, SensingModel::ranging, RangingNoise::lognormal, 0},
        EfficiencyCase{"random2_bearing", 2, SensingModel::bearing, RangingNoise::gaussian, 1},
        EfficiencyCase{"random2_hybrid", 2, SensingModel::hybrid, RangingNoise::gaussian, 1},
        EfficiencyCase{"random3_gaussian", 3, SensingModel::ranging, RangingNoise::gaussian, 1},
        EfficiencyCase{"random3_lognormal", 3, SensingModel::ranging, RangingNoise::lognormal, 0},
        EfficiencyCase{"random3_bearing", 3, SensingModel::bearing, RangingNoise::gaussian, 1},
        EfficiencyCase{"random3_hybrid", 3, SensingModel::hybrid, RangingNoise::gaussian, 1},
        EfficiencyCase{"circle_time_of_flight", 0, SensingModel::ranging, RangingNoise::gaussian, 1, RangingLaw::additive},
        EfficiencyCase{"random1_time_of_flight", 1, SensingModel::ranging, RangingNoise::gaussian, 1, RangingLaw::additive},
        EfficiencyCase{"random2_time_of_flight", 2, SensingModel::ranging, RangingNoise::gaussian, 1, RangingLaw::additive},
        EfficiencyCase{"random3_time_of_flight_offsets", 3, SensingModel::ranging, RangingNoise::gaussian, 1,
                       RangingLaw::additive, true}),
    [](const auto& param_info) { return std::string(param_info.param.name); });

/// The snapshot ML's RMSE over UAVs 2…N from its own start, over `trials` draws of `m` at
/// `nodes` (every pair measured, rng seeded `seed`), against the CRLB there.
double ml_rmse_over_crlb(const Points& nodes, const SensorModel& m, std::uint64_t seed, int trials) {
  const auto links = all_links(nodes, {});
  std::mt19937_64 rng(seed);
  double sum = 0.0;
  for (int t = 0; t < trials; ++t) {
    const LocalizerResult r = localize_ml(measure(nodes, links, m, rng), m, problem_of(nodes, no_covariance(), &nodes));
    sum += squared_error(r.positions, nodes) / (static_cast<double>(nodes.cols()) - 2.0);
  }
  return std::sqrt(sum / trials) / anchor_free_crlb(nodes, links, m).rmse_m;
}

// Heavy tails (Student-t, ν = 4, time of flight): the ML's small-sample excess over the CRLB
// — the t location's own (a scalar t₄ location from 5 draws: RMSE 1.07× its bound, from 100:
// 1.02×) — shrinks as each UAV's links grow: 8 UAVs (8 links each) against 24.
TEST(LocalizerMonteCarlo, StudentTMlApproachesItsCrlbAsTheLinksGrow) {
  Sensing s;
  s.ranging.law = RangingLaw::additive;
  s.ranging.noise = RangingNoise::student_t;
  s.ranging.sigma_m = 1.0;
  s.ranging.sigma_per_m = 0.01;
  const SensorModel m = SensorModel::from(s);
  double ratio[2] = {0.0, 0.0};
  for (int c = 0; c < 2; ++c) ratio[c] = ml_rmse_over_crlb(random_geometry(5, 2, c == 0 ? 8 : 24), m, 77, 1000);
  std::cout << "[ efficiency ] student_t: RMSE/CRLB " << ratio[0] << " (8 UAVs), " << ratio[1] << " (24 UAVs)\n";
  EXPECT_LT(ratio[0], 1.2);   // a scalar t₄ location from ~4 draws per coordinate: 1.08×
  EXPECT_LT(ratio[1], 1.05);
  EXPECT_LT(ratio[1], ratio[0]);
  EXPECT_GT(ratio[1], 0.95);
}

/// The law of the outlier tests: time of flight at σ = 0.2 m, `noise` (Student-t: ν = 4;
/// excess: p = 0.2, μ = 3 m).
SensorModel outlier_law(RangingNoise noise) {
  Sensing s;
  s.ranging.law = RangingLaw::additive;
  s.ranging.sigma_m = 0.2;
  s.ranging.noise = noise;
  s.ranging.dof = 4;
  s.ranging.excess_probability = 0.2;
  s.ranging.excess_mean_m = 3.0;
  return SensorModel::from(s);
}

/// Draw t of the outlier tests: a random geometry, its gaussian ranges (`clean`) and the same
/// with 20 % of them 1–5 m long (`z`).
struct OutlierDraw {
  Points nodes;
  Measurements clean, z;
};
OutlierDraw outlier_draw(int t, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> excess(1.0, 5.0), unit(0.0, 1.0);
  OutlierDraw d;
  d.nodes = random_geometry(100 + static_cast<std::uint64_t>(t));
  d.clean = measure(d.nodes, all_links(d.nodes, {}), outlier_law(RangingNoise::gaussian), rng);
  d.z = d.clean;
  for (Eigen::Index l = 0; l < d.z.range.size(); ++l)
    if (unit(rng) < 0.2) d.z.range[l] += excess(rng);
  return d;
}

/// The RMSE of UAVs 2…N of the ML of `z` under `law`, from its own start (or `initial`).
double outlier_rmse(const OutlierDraw& d, const Measurements& z, RangingNoise law, const Points* initial = nullptr) {
  const Points& p = localize_ml(z, outlier_law(law), problem_of(d.nodes, no_covariance(), &d.nodes, initial)).positions;
  return std::sqrt(squared_error(p, d.nodes) / (static_cast<double>(d.nodes.cols()) - 2.0));
}

// Outliers: 20 % of the ranges carry a positive NLOS excess of 1–5 m (σ = 0.2 m otherwise).
// The Student-t law (ν = 4), with its graduated start (localizer_repair.cpp), follows them
// less than the gaussian law does — but not to the truth's error: a symmetric t₄ at σ = 0.2 m
// still weighs a 5–25 σ excess, and in some draws its ML itself lies metres off (the start
// from the truth ends there too). The positive-excess law is what these outliers need.
TEST(LocalizerRobust, StudentTFollowsTwentyPercentOutliersLessThanTheGaussianLaw) {
  std::mt19937_64 rng(8);
  double sum_heavy = 0.0, sum_gaussian = 0.0;
  constexpr int kTrials = 50;
  for (int t = 0; t < kTrials; ++t) {
    const OutlierDraw d = outlier_draw(t, rng);
    sum_heavy += outlier_rmse(d, d.z, RangingNoise::student_t);
    sum_gaussian += outlier_rmse(d, d.z, RangingNoise::gaussian);
  }
  std::cout << "[ robust ] 20 % outliers: mean RMSE student_t " << sum_heavy / kTrials << " m, gaussian "
            << sum_gaussian / kTrials << " m\n";
  EXPECT_LT(sum_heavy, 0.85 * sum_gaussian);
}

// The same outliers under the positive-excess law (p = 0.2, μ = 3 m; the excess drawn
// uniform on 1–5 m, not the law's exponential): the bounded pull of an excess (ψ → −κ) keeps
// the fit near the clean ranges', and the localizer's own start (MDS of every range, then the
// graduated run) finds about what the same law finds started at the truth (in a few draws a
// local minimum of higher cost).
TEST(LocalizerRobust, ThePositiveExcessLawSurvivesTwentyPercentOutliers) {
  std::mt19937_64 rng(8);
  double clean = 0.0, robust = 0.0, plain = 0.0, worst = 0.0, truth_start = 0.0;
  constexpr int kTrials = 50;
  for (int t = 0; t < kTrials; ++t) {
    const OutlierDraw d = outlier_draw(t, rng);
    clean += outlier_rmse(d, d.clean, RangingNoise::gaussian);
    const double e = outlier_rmse(d, d.z, RangingNoise::excess);
    robust += e;
    worst = std::max(worst, e);
    truth_start += outlier_rmse(d, d.z, RangingNoise::excess, &d.nodes);
    plain += outlier_rmse(d, d.z, RangingNoise::gaussian);
  }
  std::cout << "[ robust ] 20 % outliers: mean RMSE excess " << robust / kTrials << " m (worst " << worst
            << " m), from the truth " << truth_start / kTrials << " m, gaussian " << plain / kTrials
            << " m; without the outliers, gaussian " << clean / kTrials << " m\n";
  EXPECT_LT(robust, 1.25 * truth_start);
  EXPECT_LT(robust, 0.5 * plain);
  EXPECT_LT(truth_start, 1.6 * clean);
}

// The positive-excess law at moderate noise (σ = 0.5 m, 10 % of readings 1.5 m long on
// average, over a 60 m square): the ML from its own start within a few per cent of the
// law's CRLB (range_law.h's I(p, κ)/σ²), on 24 UAVs.
TEST(LocalizerMonteCarlo, ExcessMlIsNearItsCrlb) {
  Sensing s;
  s.ranging.law = RangingLaw::additive;
  s.ranging.noise = RangingNoise::excess;
  s.ranging.sigma_m = 0.5;
  s.ranging.excess_probability = 0.1;
  s.ranging.excess_mean_m = 1.5;
  const double ratio = ml_rmse_over_crlb(random_geometry(5, 2, 24), SensorModel::from(s), 78, 400);
  std::cout << "[ efficiency ] excess: RMSE/CRLB " << ratio << " (24 UAVs)\n";
  EXPECT_LT(ratio, 1.08);
  EXPECT_GT(ratio, 0.95);
}

// The frame's heading: the turn ψ̂ of UAVs 2…N about the user that best carries the ML
// estimate onto the truth spreads as heading_bound_rad says (the CRLB of a linear function of
// θ), on a compact grid whose UAV 1 is next to the user, at a third of the paper's noise
// (where the ML attains the CRLB above). 1000 draws: the spread's standard error is 2.2 %.
TEST(HeadingBoundMonteCarlo, TheMlTurnSpreadsAsTheBound) {
  Points nodes = Points::Zero(2, 17);
  nodes.rightCols(16) = grid_formation(Eigen::Vector2d::Zero(), 3.0, 16, 4);
  const auto links = all_links(nodes, {});
  const SensorModel m = scaled_model(SensingModel::ranging, RangingNoise::gaussian, 1, 3.0);
  const double bound = heading_bound_rad(nodes, links, m);
  ASSERT_TRUE(std::isfinite(bound));
  std::mt19937_64 rng(77);
  const int trials = 1000;
  double sum2 = 0.0;
  for (int t = 0; t < trials; ++t) {
    const LocalizerResult r = localize_ml(measure(nodes, links, m, rng), m, problem_of(nodes, no_covariance(), &nodes));
    const Eigen::MatrixXd a = r.positions.rightCols(15), b = nodes.rightCols(15);
    const double cross = (a.row(0).cwiseProduct(b.row(1)) - a.row(1).cwiseProduct(b.row(0))).sum();
    const double psi = std::atan2(cross, a.cwiseProduct(b).sum());
    sum2 += psi * psi;
  }
  const double spread = std::sqrt(sum2 / trials);
  EXPECT_GT(spread / bound, 0.9);
  EXPECT_LT(spread / bound, 1.1);
  RecordProperty("spread_over_bound", std::to_string(spread / bound));
}

// ---------------------------------------------------------------------------------------
// 5. The reflection of range-only data: a geometry and its mirror image (y → −y) give the
// same ranges. Without a prior the estimate follows the convention (UAV 2 at y ≥ 0); with the
// truth as prior each lands on its own side — every trial — within a few σ of its truth.

TEST(LocalizerReflection, ConventionWithoutPriorOwnSideWithPrior) {
  const Points geometry = random_geometry(4);
  Points mirror = geometry;
  mirror.row(1) *= -1.0;
  const SensorModel m = scaled_model(SensingModel::ranging, RangingNoise::gaussian, 1, 3.0);
  const int trials = 300;
  for (const Points* truth : {static_cast<const Points*>(&geometry), static_cast<const Points*>(&mirror)}) {
    const auto links = all_links(*truth, {});
    const CrlbResult bound = anchor_free_crlb(*truth, links, m);
    Points other = *truth;
    other.row(1) *= -1.0;
    std::mt19937_64 rng(77);
    int convention = 0, own_side = 0, within = 0, mirrored = 0;
    for (int t = 0; t < trials; ++t) {
      const Measurements z = measure(*truth, links, m, rng);
      const LocalizerResult free = localize_ml(z, m, problem_of(*truth, no_covariance()));
      if (free.positions(1, 2) >= 0.0) ++convention;
      const LocalizerResult r = localize_ml(z, m, problem_of(*truth, no_covariance(), truth));
      if (squared_error(r.positions, *truth) < squared_error(r.positions, other)) ++own_side;
      if (r.mirrored) ++mirrored;
      bool close = true;
      for (const UavBound& u : bound.uavs)
        close = close && (r.positions.col(u.id) - truth->col(u.id)).squaredNorm() <= 25.0 * u.covariance.trace();
      if (close) ++within;
    }
    const bool is_mirror = truth == &mirror;
    EXPECT_EQ(convention, trials) << (is_mirror ? "mirror" : "geometry");
    EXPECT_EQ(own_side, trials) << (is_mirror ? "mirror" : "geometry");
    EXPECT_GE(within, trials * 99 / 100) << (is_mirror ? "mirror" : "geometry");
    // The start follows the convention, so only the side with UAV 2 at y < 0 needs the mirror.
    if ((*truth)(1, 2) < 0.0) {
      EXPECT_GE(mirrored, trials * 99 / 100);
    } else {
      EXPECT_LE(mirrored, trials / 100);
    }
  }
}

// 3-D: the convention is the frame's UAV 2 at y ≥ 0 (z = 0) plus UAV 3 at z ≥ 0.
TEST(LocalizerReflection, ThreeDimensionalConvention) {
  for (std::uint64_t seed : {5u, 6u}) {
    Points nodes = random_geometry(seed, 3);
    if (nodes(2, 3) > 0.0) nodes.row(2) *= -1.0;  // truth with UAV 3 below: the convention mirrors it
    const auto links = all_links(nodes, {});
    const SensorModel m = scaled_model(SensingModel::ranging, RangingNoise::lognormal, 0);
    const Measurements z = exact(nodes, links, m);
    const LocalizerResult free = localize_ml(z, m, problem_of(nodes));
    EXPECT_LT((free.positions - in_gauge(nodes)).cwiseAbs().maxCoeff(), 1e-5);
    const LocalizerResult with_prior = localize_ml(z, m, problem_of(nodes, {}, &nodes));
    EXPECT_LT((with_prior.positions - nodes).cwiseAbs().maxCoeff(), 1e-5);
    EXPECT_TRUE(with_prior.mirrored);
  }
}

// ---------------------------------------------------------------------------------------
// 6. Robustness: NLOS bearings (links through an obstacle, uniform outliers) given to the
// localizer as LOS. With robust losses the estimate stays near the truth — within 2× the
// bound of the LOS bearings alone — while plain least squares is visibly pulled away.

TEST(LocalizerRobust, NlosBearingOutliers) {
  const Points nodes = circle_nodes(9);
  const std::vector<Box> obstacles = {{Eigen::Vector2d(-26, 4), Eigen::Vector2d(-20, 12)},
                                      {Eigen::Vector2d(12, 6), Eigen::Vector2d(18, 12)}};
  const auto truth_links = all_links(nodes, obstacles);
  const auto nlos = std::count_if(truth_links.begin(), truth_links.end(), [](const Link& l) { return !l.los; });
  ASSERT_GE(nlos, 5);
  // A third of the paper's noise (σ0_b = 3.3°): at 10° a uniform outlier falls within the
  // Cauchy scale (3 σ0_b = 30°) one time in six and no loss can tell it from an inlier.
  const SensorModel m = scaled_model(SensingModel::bearing, RangingNoise::gaussian, 1, 3.0);
  const double bound = anchor_free_crlb(nodes, truth_links, m).rmse_m;  // NLOS bearings carry nothing
  const int count = static_cast<int>(nodes.cols());
  const int trials = 300;
  std::mt19937_64 rng(9);
  double robust = 0.0, plain = 0.0;
  for (int t = 0; t < trials; ++t) {
    Measurements z = measure(nodes, truth_links, m, rng);
    for (Link& l : z.links) l.los = true;  // the localizer does not know which links are blocked
    LocalizerOptions o = problem_of(nodes, no_covariance());
    const LocalizerResult r = localize_ml(z, m, o);
    o.robust = false;
    const LocalizerResult p = localize_ml(z, m, o);
    ASSERT_TRUE(r.positions.allFinite() && p.positions.allFinite());
    robust += squared_error(r.positions, nodes) / (count - 2);
    plain += squared_error(p.positions, nodes) / (count - 2);
  }
  robust = std::sqrt(robust / trials);
  plain = std::sqrt(plain / trials);
  std::cout << "[ robust ] " << nlos << " NLOS of " << truth_links.size() << " links: RMSE robust " << robust
            << " m, plain " << plain << " m, LOS-only bound " << bound << " m\n";
  RecordProperty("robust_over_bound", std::to_string(robust / bound));
  RecordProperty("plain_over_bound", std::to_string(plain / bound));
  EXPECT_LE(robust, 2.0 * bound);
  EXPECT_GE(plain, 1.5 * robust);
}

// ---------------------------------------------------------------------------------------
// 7. Bad measurements.

struct Fixture {
  Points nodes = circle_nodes(5);
  SensorModel model = scaled_model(SensingModel::hybrid, RangingNoise::lognormal, 0);
  std::vector<Link> links = all_links(nodes, {});
  Measurements z = exact(nodes, links, model);
  int count = static_cast<int>(nodes.cols());
};

/// The MeasurementError's message, or "" when none was thrown.
std::string localizer_error(const Measurements& z, const SensorModel& m, int dim, int count, const Vec& uav1) {
  try {
    LocalizerOptions o;
    o.dimension = dim;
    o.node_count = count;
    o.uav1 = uav1;
    localize_ml(z, m, o);
  } catch (const MeasurementError& e) {
    return e.what();
  }
  return "";
}

TEST(LocalizerBadInput, StructuralErrorsThrowNamingTheLink) {
  const Fixture f;
  auto expect_error = [&](const Measurements& z, const std::string& needle, int dim = 2, int count = -1,
                          const Vec* uav1 = nullptr) {
    const std::string what = localizer_error(z, f.model, dim, count < 0 ? f.count : count, uav1 ? *uav1 : Vec(f.nodes.col(1)));
    EXPECT_NE(what.find(needle), std::string::npos) << "message: '" << what << "', expected to contain '" << needle << "'";
  };
  Measurements z = f.z;
  z.links[3].j = f.count;  // a node that does not exist
  expect_error(z, "link 3 (" + std::to_string(z.links[3].i) + ", " + std::to_string(f.count) + ")");
  z = f.z;
  z.links[4].i = -1;
  expect_error(z, "link 4 (-1,");
  z = f.z;
  std::swap(z.links[5].i, z.links[5].j);  // i > j
  expect_error(z, "link 5 (");
  z = f.z;
  z.links[6].j = z.links[6].i;  // i == j
  expect_error(z, "link 6 (");
  z = f.z;
  z.links[8] = z.links[7];  // a repeated pair
  expect_error(z, "link 8 (");
  z = f.z;
  z.range.conservativeResize(z.range.size() - 1);
  expect_error(z, "z.range");
  z = f.z;
  z.bearing.conservativeResize(1, z.bearing.cols() - 1);
  expect_error(z, "z.bearing");
  z = f.z;
  const Vec uav1_3d = Eigen::Vector3d(45.0, 0.0, 0.0);
  expect_error(z, "z.bearing", 3, -1, &uav1_3d);  // 1 angle row, 3-D needs 2
  expect_error(z, "uav1", 3);                     // 2 coordinates for 3-D
  expect_error(z, "dimension", 4);
  expect_error(z, "node_count", 2, 2);
  const Vec short_uav1 = Vec::Constant(1, 45.0);
  expect_error(z, "uav1", 2, -1, &short_uav1);
  const Vec off_axis = Eigen::Vector2d(45.0, 1.0);
  expect_error(z, "+x", 2, -1, &off_axis);
  const Vec negative = Eigen::Vector2d(-45.0, 0.0);
  expect_error(z, "+x", 2, -1, &negative);
  // Not measurement errors, but still refused: a prior of the wrong shape.
  const Points wrong(2, 3);
  EXPECT_THROW(localize_ml(f.z, f.model, problem_of(f.nodes, {}, &wrong)), std::invalid_argument);
  EXPECT_THROW(localize_ml(f.z, f.model, problem_of(f.nodes, {}, nullptr, &wrong)), std::invalid_argument);
}

TEST(LocalizerBadInput, InvalidValuesAreSkippedAndCounted) {
  const Fixture f;
  Measurements z = f.z;
  z.range[0] = std::numeric_limits<double>::quiet_NaN();
  z.range[1] = -3.0;
  z.range[2] = 0.0;
  z.range[3] = std::numeric_limits<double>::infinity();
  z.bearing(0, 4) = 4.0;  // outside [−π, π]
  z.bearing(0, 5) = std::numeric_limits<double>::quiet_NaN();
  const LocalizerResult r = localize_ml(z, f.model, problem_of(f.nodes, {}, &f.nodes));
  EXPECT_EQ(r.skipped_measurements, 6);
  ASSERT_TRUE(r.positions.allFinite());
  EXPECT_TRUE(r.unobservable.empty());
  EXPECT_LT((r.positions - f.nodes).cwiseAbs().maxCoeff(), 1e-5);  // the rest are exact
  // −π is the direction of π: accepted.
  z = f.z;
  z.bearing(0, 4) = -kPi;
  EXPECT_EQ(localize_ml(z, f.model, problem_of(f.nodes)).skipped_measurements, 0);
}

TEST(LocalizerBadInput, MissingPairAndLoneLink) {
  const Points nodes = circle_nodes(9);
  const SensorModel m = scaled_model(SensingModel::ranging, RangingNoise::lognormal, 0);
  const int count = static_cast<int>(nodes.cols());
  std::vector<Link> links = all_links(nodes, {});
  // One missing pair.
  std::vector<Link> one_missing = links;
  one_missing.erase(one_missing.begin() + 10);
  const LocalizerResult r = localize_ml(exact(nodes, one_missing, m), m, problem_of(nodes, {}, &nodes));
  EXPECT_TRUE(r.unobservable.empty());
  EXPECT_LT((r.positions - nodes).cwiseAbs().maxCoeff(), 1e-5);
  // UAV 6 keeps a single range link: it can turn about its neighbour, unobservable, finite.
  std::vector<Link> lone;
  for (const Link& l : links)
    if ((l.i != 6 && l.j != 6) || (l.i == 3 && l.j == 6)) lone.push_back(l);
  std::mt19937_64 rng(3);
  const Measurements noisy = measure(nodes, lone, scaled_model(SensingModel::ranging, RangingNoise::lognormal, 0, 3.0), rng);
  for (bool covariance : {true, false}) {
    LocalizerOptions o = problem_of(nodes, {}, &nodes);
    o.compute_covariance = covariance;
    const LocalizerResult u = localize_ml(noisy, m, o);
    ASSERT_TRUE(u.positions.allFinite());
    EXPECT_EQ(u.unobservable, std::vector<int>{6});
    if (covariance) {
      EXPECT_TRUE(u.covariance.allFinite());
    }
    // The others are still located (a few σ at a third of the paper's noise).
    for (int n = 2; n < count; ++n)
      if (n != 6) {
        EXPECT_LT((u.positions.col(n) - nodes.col(n)).norm(), 10.0) << "UAV " << n;
      }
  }
  // No usable measurement at all: every UAV unobservable, nothing NaN.
  Measurements none = exact(nodes, links, m);
  none.range.setConstant(std::numeric_limits<double>::quiet_NaN());
  const LocalizerResult empty = localize_ml(none, m, problem_of(nodes));
  EXPECT_TRUE(empty.positions.allFinite());
  EXPECT_EQ(empty.unobservable.size(), static_cast<std::size_t>(count - 2));
  EXPECT_EQ(empty.skipped_measurements, static_cast<int>(links.size()));
}

TEST(LocalizerBadInput, NeverNan) {
  const Fixture f;
  // Extreme but valid values, and a start with every node on the user.
  Measurements z = f.z;
  z.range[2] = 1e200;
  z.range[3] = 1e-200;
  const Points zeros = Points::Zero(2, f.count);
  for (const Points* initial : {static_cast<const Points*>(nullptr), &zeros}) {
    const LocalizerResult r = localize_ml(z, f.model, problem_of(f.nodes, {}, nullptr, initial));
    EXPECT_TRUE(r.positions.allFinite());
    EXPECT_TRUE(std::isfinite(r.cost));
    EXPECT_TRUE(r.covariance.allFinite());
  }
  // A NaN initial point is ignored (the localizer initializes itself).
  Points nan_start = f.nodes;
  nan_start(0, 3) = std::numeric_limits<double>::quiet_NaN();
  const LocalizerResult r = localize_ml(f.z, f.model, problem_of(f.nodes, {}, nullptr, &nan_start));
  EXPECT_LT((r.positions - f.nodes).cwiseAbs().maxCoeff(), 1e-5);
}

/// The localizer run to a tight tolerance on the dense and on the sparse storage.
std::pair<LocalizerResult, LocalizerResult> both_storages(const Measurements& z, const SensorModel& m,
                                                          LocalizerOptions o) {
  o.function_tolerance = 1e-14;
  o.max_iterations = 500;
  o.solver = LinearSolver::dense;
  LocalizerResult dense = localize_ml(z, m, o);
  o.solver = LinearSolver::sparse;
  return {std::move(dense), localize_ml(z, m, o)};
}

// The two storages of Levenberg–Marquardt's normal equations (dense, sparse) minimize the
// same cost: run to a tight tolerance from the same initialization they reach the same optimum,
// for every sensing model, at a third of the paper's noise and at the paper's (2-D), at a
// third (3-D: nine nodes at the paper's noise are barely observable in 3-D — a CRLB RMSE of
// the swarm's own size — and the cost valley is so flat that both solvers take up to 500
// iterations and stop millimetres apart at equal cost; measured, not asserted).
TEST(LocalizerSolvers, DenseAndSparseReachTheSameOptimum) {
  int cases = 0;
  for (int dim : {2, 3})
    for (double divisor : {3.0, 1.0})
      for (SensingModel sm : {SensingModel::ranging, SensingModel::bearing, SensingModel::hybrid})
        for (RangingNoise noise : {RangingNoise::gaussian, RangingNoise::lognormal}) {
          if (sm == SensingModel::bearing && noise == RangingNoise::lognormal) continue;
          if (dim == 3 && divisor == 1.0) continue;
          const SensorModel m = scaled_model(sm, noise, 1, divisor);
          for (std::uint64_t seed = 0; seed < 4; ++seed) {
            const Points nodes = dim == 2 ? (seed == 0 ? circle_nodes(9) : random_geometry(seed)) : [&] {
              std::mt19937_64 g(100 + seed);
              Points w = test::random_nodes(3, 9, g, 30.0, 5.0);
              return relative_frame(w)->to_relative(w);
            }();
            const auto links = all_links(nodes, {});
            std::mt19937_64 rng(31 + seed);
            const Measurements z = measure(nodes, links, m, rng);
            const auto [dense, sparse] = both_storages(z, m, problem_of(nodes, no_covariance(), &nodes));
            const double scale = nodes.cwiseAbs().maxCoeff();
            EXPECT_NEAR(dense.cost, sparse.cost, 1e-9 * std::max(1.0, sparse.cost))
                << dim << "D div " << divisor << " model " << static_cast<int>(sm) << " seed " << seed;
            EXPECT_LT((dense.positions - sparse.positions).cwiseAbs().maxCoeff(), 1e-6 * scale)
                << dim << "D div " << divisor << " model " << static_cast<int>(sm) << " seed " << seed;
            EXPECT_TRUE(dense.converged);
            ++cases;
          }
        }
  EXPECT_EQ(cases, 3 * 5 * 4);
}

// The same on a range-limited swarm, where the sparse storage's pattern is sparse: a jittered
// 5 m grid of 80 UAVs measured within 12 m, at a third of the paper's noise, from the truth.
TEST(LocalizerSolvers, DenseAndSparseReachTheSameOptimumOnARangeLimitedSwarm) {
  for (SensingModel sm : {SensingModel::ranging, SensingModel::hybrid}) {
    SCOPED_TRACE(to_string(sm));
    std::mt19937_64 g(5);
    const Points nodes = test::jittered_grid(80, g, 1.0, 9);
    constexpr double kRange = 12.0;
    SensorModel m = scaled_model(sm, RangingNoise::gaussian, 1, 3.0);
    m.max_range_m = kRange;
    const std::vector<Link> links = links_within(nodes, {}, kRange);
    std::mt19937_64 rng(3);
    const Measurements z = measure(nodes, links, m, rng);
    const auto [dense, sparse] = both_storages(z, m, problem_of(nodes, no_covariance(), &nodes, &nodes));
    EXPECT_NEAR(dense.cost, sparse.cost, 1e-9 * std::max(1.0, sparse.cost));
    EXPECT_LT((dense.positions - sparse.positions).cwiseAbs().maxCoeff(), 1e-6 * 40.0);
    EXPECT_TRUE(sparse.converged);
    EXPECT_LT(static_cast<double>(links.size()), 0.25 * 81 * 80 / 2);  // the pattern is sparse
  }
}

// A caller's start (a tracker's prediction) skips the initialization and gives the same
// optimum; the known nodes are pinned whatever the start says.
TEST(LocalizerInitial, StartFromAPrediction) {
  const Points nodes = random_geometry(7);
  const SensorModel m = scaled_model(SensingModel::hybrid, RangingNoise::gaussian, 1, 3.0);
  const auto links = all_links(nodes, {});
  std::mt19937_64 rng(12);
  const Measurements z = measure(nodes, links, m, rng);
  const int count = static_cast<int>(nodes.cols());
  const LocalizerResult own = localize_ml(z, m, problem_of(nodes));
  Points start = nodes;
  start.rightCols(count - 2) += Points::Constant(2, count - 2, 1.5);
  start.col(0) << 3.0, -2.0;
  const LocalizerResult predicted = localize_ml(z, m, problem_of(nodes, {}, nullptr, &start));
  EXPECT_EQ(predicted.positions.col(0).norm(), 0.0);
  EXPECT_LT((predicted.positions.col(1) - nodes.col(1)).norm(), 1e-12);
  // The same optimum, to the LM tolerance (σ here is ≈ 1 m).
  EXPECT_LT((predicted.positions - own.positions).cwiseAbs().maxCoeff(), 0.05);
  EXPECT_TRUE(predicted.converged);
}

}  // namespace
}  // namespace skein
