#include "skein/bounds/crlb.h"
#include "bounds/fisher.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>

#include "linalg/sparse.h"
#include "skein/core/frame.h"
#include "skein/io/scenario.h"
#include "test_util.h"

namespace skein {
namespace {

SensorModel bound_model(SensingModel m, RangingNoise noise = RangingNoise::gaussian, int xi = 1) {
  Sensing s;
  s.model = m;
  s.ranging.noise = noise;
  s.xi = xi;
  return SensorModel::from(s);
}

/// Paper-localization geometry: user at the origin, N UAVs on the 45 m circle.
Points paper_ring(int n) {
  Points p = Points::Zero(2, n + 1);
  for (int i = 1; i <= n; ++i) {
    const double a = 2.0 * std::numbers::pi * (i - 1) / n;
    p.col(i) << 45.0 * std::cos(a), 45.0 * std::sin(a);
  }
  return p;
}

/// θ-vector of ∇Λ (D × M) through the gauge.
Eigen::VectorXd to_theta(const Points& grad, const Gauge& g) {
  Eigen::VectorXd t(g.size);
  for (int n = 0; n < g.node_count(); ++n)
    for (int c = 0; c < g.free[n]; ++c) t[g.offset[n] + c] = grad(c, n);
  return t;
}

// ---------------------------------------------------------------------------------------
// The Fisher information is the covariance of the score: a Monte Carlo of ∇Λ(z|θ) with z
// drawn from the model must reproduce J within 2 % (relative Frobenius norm).
struct ScoreCase {
  const char* name;
  SensingModel model;
  RangingNoise noise;
  int xi;
  int dim;
  bool obstacle;
};

void PrintTo(const ScoreCase& c, std::ostream* os) { *os << c.name; }

class ScoreMonteCarlo : public ::testing::TestWithParam<ScoreCase> {
 protected:
  /// Sample covariance of the score at the case's geometry.
  static Eigen::MatrixXd score_covariance(const Points& nodes, const std::vector<Link>& links, const SensorModel& m,
                                          const Gauge& gauge, int samples, std::uint64_t seed) {
    std::mt19937_64 rng(seed);
    Eigen::MatrixXd acc = Eigen::MatrixXd::Zero(gauge.size, gauge.size);
    Points grad;
    for (int s = 0; s < samples; ++s) {
      const Measurements z = measure(nodes, links, m, rng);
      log_likelihood(z, nodes, m, &grad);
      const Eigen::VectorXd t = to_theta(grad, gauge);
      acc.selfadjointView<Eigen::Lower>().rankUpdate(t);
    }
    acc = acc.selfadjointView<Eigen::Lower>();
    return acc / samples;
  }
};

TEST_P(ScoreMonteCarlo, FisherMatchesScoreCovariance) {
  const ScoreCase c = GetParam();
  std::mt19937_64 g(100 + c.dim);
  Points nodes = test::random_nodes(c.dim, 5, g, 25.0, 6.0);
  nodes.col(0).setZero();
  std::vector<Box> obstacles;
  if (c.obstacle) obstacles.push_back({Vec::Constant(c.dim, -3.0), Vec::Constant(c.dim, 3.0)});
  // Move the user to a corner so that the box blocks some links but holds no node.
  // and UAV 1 on the far side of the box, so that the user–UAV 1 link is blocked.
  if (c.obstacle) {
    nodes.col(0) = Vec::Constant(c.dim, -30.0);
    nodes.col(1) = Vec::Constant(c.dim, 28.0);
  }
  const auto links = all_links(nodes, obstacles);
  if (c.obstacle) {
    const auto nlos = std::count_if(links.begin(), links.end(), [](const Link& l) { return !l.los; });
    ASSERT_GT(nlos, 0) << "the obstacle should block at least one link";
  }
  const SensorModel m = bound_model(c.model, c.noise, c.xi);
  const Gauge gauge = Gauge::anchor_free(c.dim, static_cast<int>(nodes.cols()));
  const Eigen::MatrixXd fisher = fisher_information(nodes, links, m, gauge);
  const Eigen::MatrixXd mc = score_covariance(nodes, links, m, gauge, 200000, 7);
  EXPECT_LT(test::relative_error(mc, fisher), 0.02) << c.name;
}

INSTANTIATE_TEST_SUITE_P(
    Models, ScoreMonteCarlo,
    ::testing::Values(ScoreCase{"ranging_gaussian_xi1", SensingModel::ranging, RangingNoise::gaussian, 1, 2, false},
                      ScoreCase{"ranging_lognormal_xi0", SensingModel::ranging, RangingNoise::lognormal, 0, 2, false},
                      ScoreCase{"ranging_gaussian_nlos", SensingModel::ranging, RangingNoise::gaussian, 1, 2, true},
                      ScoreCase{"bearing_nlos", SensingModel::bearing, RangingNoise::gaussian, 1, 2, true},
                      ScoreCase{"hybrid_lognormal_nlos", SensingModel::hybrid, RangingNoise::lognormal, 0, 2, true},
                      ScoreCase{"ranging_gaussian_3d", SensingModel::ranging, RangingNoise::gaussian, 1, 3, false},
                      ScoreCase{"bearing_3d", SensingModel::bearing, RangingNoise::gaussian, 1, 3, false},
                      ScoreCase{"hybrid_gaussian_3d_nlos", SensingModel::hybrid, RangingNoise::gaussian, 1, 3, true}),
    [](const auto& param_info) { return std::string(param_info.param.name); });

// The wrong bounds must fail the same Monte Carlo: ξ = 0 for the gaussian law, and the
// printed eq. (16) coefficient (1 + 2ξσ0)/σ² (erratum 1).
TEST(CrlbErrataMonteCarlo, PrintedCoefficientAndMismatchedXiFailTheScoreTest) {
  std::mt19937_64 g(3);
  const Points nodes = paper_ring(5);
  const auto links = all_links(nodes, {});
  const Gauge gauge = Gauge::anchor_free(2, 6);
  const SensorModel exact = bound_model(SensingModel::ranging, RangingNoise::gaussian, 1);
  const SensorModel mismatched = bound_model(SensingModel::ranging, RangingNoise::gaussian, 0);
  std::mt19937_64 rng(5);
  Eigen::MatrixXd mc = Eigen::MatrixXd::Zero(gauge.size, gauge.size);
  Points grad;
  const int samples = 100000;
  for (int s = 0; s < samples; ++s) {
    log_likelihood(measure(nodes, links, exact, rng), nodes, exact, &grad);
    const Eigen::VectorXd t = to_theta(grad, gauge);
    mc += t * t.transpose();
  }
  mc /= samples;
  const Eigen::MatrixXd j1 = fisher_information(nodes, links, exact, gauge);
  const Eigen::MatrixXd j0 = fisher_information(nodes, links, mismatched, gauge);
  const double s0 = exact.range_los.relative;
  const Eigen::MatrixXd printed = j0 * (1.0 + 2.0 * s0);  // (1 + 2ξσ0)/σ² with ξ = 1
  EXPECT_LT(test::relative_error(mc, j1), 0.02);
  EXPECT_GT(test::relative_error(mc, j0), 0.15);
  EXPECT_GT(test::relative_error(mc, printed), 0.15);
  // And the exact factor between ξ = 1 and ξ = 0 is 1 + 2σ0².
  EXPECT_LT(test::relative_error(j1, j0 * (1.0 + 2.0 * s0 * s0)), 1e-12);
}

// Erratum 2: the bearing FIM has the across-the-line-of-sight structure.
TEST(CrlbErrata, BearingFisherStructure) {
  Points nodes(2, 3);
  nodes << 0, 45, 30, 0, 0, 20;
  const SensorModel m = bound_model(SensingModel::bearing);
  const Eigen::MatrixXd j = fisher_information(nodes, all_links(nodes, {}), m, Gauge::anchor_free(2, 3));
  Eigen::Matrix2d expect = Eigen::Matrix2d::Zero();
  for (int other : {0, 1}) {
    const double dx = nodes(0, 2) - nodes(0, other), dy = nodes(1, 2) - nodes(1, other);
    const double d4 = std::pow(dx * dx + dy * dy, 2);
    expect(0, 0) += dy * dy / d4;
    expect(1, 1) += dx * dx / d4;
    expect(0, 1) += -dx * dy / d4;
  }
  expect(1, 0) = expect(0, 1);
  expect /= m.sigma_bearing_rad * m.sigma_bearing_rad;
  EXPECT_LT(test::relative_error(j, expect), 1e-12);
}

// A bearing's information lies across its line of sight ((−Δy, Δx)/d²), a range's along it
// (Δ/d), both with weight ∝ 1/d². So for one unknown UAV in LOS the bearing ellipse is the
// ranging ellipse turned by 90°: across where ranging is along. The printed structure
// (ranging's Δx², Δy² for bearings) would give both the same orientation.
TEST(CrlbErrata, BearingEllipsesLieAcrossTheRangingOnes) {
  std::mt19937_64 g(29);
  int tested = 0;
  for (int t = 0; t < 50; ++t) {
    Points nodes = test::random_nodes(2, 3, g, 10.0, 1.0);
    nodes.col(0).setZero();
    const auto links = all_links(nodes, {});
    const CrlbResult bearing = anchor_free_crlb(nodes, links, bound_model(SensingModel::bearing));
    const CrlbResult ranging = anchor_free_crlb(nodes, links, bound_model(SensingModel::ranging));
    ASSERT_EQ(bearing.uavs.size(), 1u);
    // Nearly collinear draws hit the σ_max floor, which changes the shape: skip them.
    if (!bearing.unobservable.empty() || !ranging.unobservable.empty()) continue;
    ++tested;
    const ErrorEllipse& b = bearing.uavs[0].ellipse;
    const ErrorEllipse& r = ranging.uavs[0].ellipse;
    // Major axes perpendicular, same shape (axis ratio).
    EXPECT_NEAR(std::abs(b.axes.col(0).dot(r.axes.col(0))), 0.0, 1e-6);
    EXPECT_NEAR(b.semi_major_m / b.semi_minor_m, r.semi_major_m / r.semi_minor_m, 1e-6 * b.semi_major_m / b.semi_minor_m);
  }
  EXPECT_GE(tested, 40);
  // UAV 2 far out along +x: both links run close to the x-axis; the bearings fix the
  // cross-range (y) well and leave the range (x) loose, the ranges the other way round.
  Points far(2, 3);
  far << 0, 45, 200, 0, 0, 10;
  const auto links = all_links(far, {});
  const ErrorEllipse b = anchor_free_crlb(far, links, bound_model(SensingModel::bearing)).uavs[0].ellipse;
  const ErrorEllipse r = anchor_free_crlb(far, links, bound_model(SensingModel::ranging)).uavs[0].ellipse;
  EXPECT_LT(std::abs(b.angle_deg), 10.0);
  EXPECT_GT(std::abs(r.angle_deg), 80.0);
}

// ---------------------------------------------------------------------------------------
// Invariances: rotating the network about the user leaves the RMSE unchanged (κ_i turns
// with it); scaling all positions by c multiplies the RMSE by c.
TEST(CrlbInvariance, RotationAndScale) {
  std::mt19937_64 g(17);
  for (int trial = 0; trial < 10; ++trial) {
    // 2-D: the gauge (user and UAV 1 known) is rotation-free, so rotate the nodes directly.
    Points nodes = test::random_nodes(2, 8, g, 10.0, 1.0);
    nodes.col(0).setZero();
    const Eigen::Matrix2d rot = Eigen::Rotation2Dd(0.3 + trial).toRotationMatrix();
    const auto links = all_links(nodes, {});
    for (SensingModel sm : {SensingModel::ranging, SensingModel::bearing, SensingModel::hybrid}) {
      const SensorModel m = bound_model(sm);
      const CrlbResult base = anchor_free_crlb(nodes, links, m);
      const CrlbResult rotated = anchor_free_crlb(rot * nodes, links, m);
      const CrlbResult scaled = anchor_free_crlb(0.4 * nodes, links, m);
      ASSERT_TRUE(base.positive_definite && scaled.positive_definite)  // no σ_max floor in play
          << to_string(sm) << " trial " << trial << " rmse " << base.rmse_m << " " << scaled.rmse_m;
      EXPECT_NEAR(rotated.rmse_m / base.rmse_m, 1.0, 1e-9) << to_string(sm);
      EXPECT_NEAR(scaled.rmse_m / base.rmse_m, 0.4, 1e-9) << to_string(sm);
      for (std::size_t u = 0; u < base.uavs.size(); ++u)
        EXPECT_LT(test::relative_error(rotated.uavs[u].covariance, rot * base.uavs[u].covariance * rot.transpose()),
                  1e-8);
    }
    // 3-D: the gauge fixes z of UAV 2 in its own frame, so a rotated world is re-gauged
    // through the relative frame, which must give the same bound.
    Points world = test::random_nodes(3, 8, g, 10.0, 1.0);
    const Eigen::Matrix3d rot3 = Eigen::AngleAxisd(0.7 + trial, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
    const Points moved = (rot3 * world).colwise() + Eigen::Vector3d(3, -4, 5);
    const auto links3 = all_links(world, {});
    const SensorModel m = bound_model(SensingModel::ranging);
    const CrlbResult base = anchor_free_crlb(relative_frame(world)->to_relative(world), links3, m);
    const CrlbResult rotated = anchor_free_crlb(relative_frame(moved)->to_relative(moved), links3, m);
    const CrlbResult scaled = anchor_free_crlb(0.4 * relative_frame(world)->to_relative(world), links3, m);
    ASSERT_TRUE(base.positive_definite && scaled.positive_definite);
    EXPECT_NEAR(rotated.rmse_m / base.rmse_m, 1.0, 1e-8);
    EXPECT_NEAR(scaled.rmse_m / base.rmse_m, 0.4, 1e-9);
  }
}

TEST(CrlbInvariance, RelativeFrameUndoesARigidMotion) {
  std::mt19937_64 g(23);
  for (int dim : {2, 3}) {
    Points world = test::random_nodes(dim, 6, g);
    const auto frame = relative_frame(world);
    ASSERT_TRUE(frame.has_value());
    const Points rel = frame->to_relative(world);
    EXPECT_NEAR(rel.col(0).norm(), 0.0, 1e-12);
    EXPECT_NEAR(rel(1, 1), 0.0, 1e-12);
    EXPECT_GT(rel(0, 1), 0.0);
    if (dim == 3) {
      EXPECT_NEAR(rel(2, 2), 0.0, 1e-12);
    }
    EXPECT_LT((frame->to_world(rel) - world).norm(), 1e-10);
    // Moving the world rigidly gives the same relative coordinates.
    Eigen::MatrixXd rot = dim == 2 ? Eigen::MatrixXd(Eigen::Rotation2Dd(1.1).toRotationMatrix())
                                   : Eigen::MatrixXd(Eigen::AngleAxisd(2.0, Eigen::Vector3d(0, 1, 1).normalized())
                                                         .toRotationMatrix());
    const Points moved = (rot * world).colwise() + Vec::Constant(dim, 7.0);
    EXPECT_LT((relative_frame(moved)->to_relative(moved) - rel).norm(), 1e-9);
    // Orientation preserved (det +1).
    EXPECT_NEAR(frame->rotation.determinant(), 1.0, 1e-12);
  }
  Points bad(2, 3);
  bad << 0, 0, 5, 0, 0, 5;  // UAV 1 on the user
  EXPECT_FALSE(relative_frame(bad).has_value());
}

// ---------------------------------------------------------------------------------------
// Paper geometry (Figs. 4–5).
TEST(CrlbPaper, ModelAwarenessAndSymmetry) {
  const Points nodes = paper_ring(9);
  const auto links = all_links(nodes, {});
  const CrlbResult r0 = anchor_free_crlb(nodes, links, bound_model(SensingModel::ranging, RangingNoise::gaussian, 0));
  const CrlbResult r1 = anchor_free_crlb(nodes, links, bound_model(SensingModel::ranging, RangingNoise::gaussian, 1));
  const CrlbResult rb = anchor_free_crlb(nodes, links, bound_model(SensingModel::bearing));
  EXPECT_LT(r1.rmse_m, r0.rmse_m);
  // κ(ξ=1) = κ(ξ=0)/(1 + 2σ0²) exactly, so the RMSE ratio is √(1 + 2σ0²).
  const double s0 = bound_model(SensingModel::ranging).range_los.relative;
  EXPECT_NEAR(r0.rmse_m / r1.rmse_m, std::sqrt(1.0 + 2.0 * s0 * s0), 1e-10);
  for (const CrlbResult* r : {&r0, &r1, &rb}) {
    ASSERT_EQ(r->uavs.size(), 8u);
    EXPECT_TRUE(r->unobservable.empty());
    for (int k = 0; k < 4; ++k) {  // UAV k+2 mirrors UAV 9−k about the x-axis
      const ErrorEllipse& a = r->uavs[k].ellipse;
      const ErrorEllipse& b = r->uavs[7 - k].ellipse;
      EXPECT_NEAR(a.semi_major_m, b.semi_major_m, 1e-9 * a.semi_major_m);
      EXPECT_NEAR(a.semi_minor_m, b.semi_minor_m, 1e-9 * a.semi_major_m);
      if (std::abs(a.angle_deg) < 89.9) {
        EXPECT_NEAR(a.angle_deg, -b.angle_deg, 1e-6);
      }
    }
    for (const UavBound& u : r->uavs) {
      EXPECT_GT(u.ellipse.angle_deg, -90.0);
      EXPECT_LE(u.ellipse.angle_deg, 90.0);
      EXPECT_GE(u.ellipse.semi_major_m, u.ellipse.semi_minor_m);
      // RMSE identity: Σ tr κ_i = N_u · RMSE².
    }
    double tr = 0;
    for (const UavBound& u : r->uavs) tr += u.covariance.trace();
    EXPECT_NEAR(std::sqrt(tr / 8.0), r->rmse_m, 1e-9 * r->rmse_m);
  }
}

TEST(CrlbPaper, MatchesTheDirectInverse) {
  const Points nodes = paper_ring(12);
  const auto links = all_links(nodes, {});
  for (SensingModel sm : {SensingModel::ranging, SensingModel::bearing, SensingModel::hybrid}) {
    const SensorModel m = bound_model(sm);
    const Gauge gauge = Gauge::anchor_free(2, 13);
    const Eigen::MatrixXd kappa = fisher_information(nodes, links, m, gauge).inverse();
    const CrlbResult r = anchor_free_crlb(nodes, links, m);
    EXPECT_NEAR(r.rmse_m, std::sqrt(kappa.trace() / 11.0), 1e-9 * r.rmse_m);
    for (const UavBound& u : r.uavs)
      EXPECT_LT(test::relative_error(u.covariance, kappa.block(gauge.offset[u.id], gauge.offset[u.id], 2, 2)), 1e-9);
  }
}

// ---------------------------------------------------------------------------------------
// Degenerate geometry is reported, never a crash or a NaN.
void expect_finite(const CrlbResult& r) {
  EXPECT_TRUE(std::isfinite(r.rmse_m));
  for (const UavBound& u : r.uavs) {
    EXPECT_TRUE(u.covariance.allFinite());
    EXPECT_TRUE(std::isfinite(u.ellipse.semi_major_m) && std::isfinite(u.ellipse.angle_deg));
  }
}

// The heading bound is √(vᵀ J⁻¹ v) / vᵀv with v the turn's direction: against the direct
// inverse of J, on the dense and the sparse path alike; +∞ when a UAV has no link.
TEST(HeadingBound, IsTheTurnsVarianceUnderTheInverseFisher) {
  Points nodes = Points::Zero(2, 31);
  nodes.rightCols(30) = grid_formation(Eigen::Vector2d::Zero(), 4.0, 30, 6);
  const auto links = links_within(nodes, {}, 9.0);
  const SensorModel m = bound_model(SensingModel::ranging);
  const Gauge g = Gauge::anchor_free(2, 31);
  const Eigen::MatrixXd kappa = fisher_information(nodes, links, m, g).inverse();
  Eigen::VectorXd v = Eigen::VectorXd::Zero(g.size);
  for (int n = 2; n < 31; ++n) v.segment(g.offset[n], 2) << -nodes(1, n), nodes(0, n);
  const double expected = std::sqrt(v.dot(kappa * v)) / v.squaredNorm();
  for (LinearSolver solver : {LinearSolver::dense, LinearSolver::sparse}) {
    CrlbOptions o;
    o.solver = solver;
    EXPECT_NEAR(heading_bound_rad(nodes, links, m, o), expected, 1e-9 * expected);
  }
  std::vector<Link> cut;
  for (const Link& l : links)
    if (l.i != 30 && l.j != 30) cut.push_back(l);
  EXPECT_TRUE(std::isinf(heading_bound_rad(nodes, cut, m)));
}

TEST(CrlbDegenerate, CollinearBearingsAreUnobservable) {
  Points nodes(2, 4);
  nodes << 0, 10, 20, 35, 0, 0, 0, 0;  // all on the x-axis: bearings say nothing about x
  const CrlbResult r = anchor_free_crlb(nodes, all_links(nodes, {}), bound_model(SensingModel::bearing));
  EXPECT_FALSE(r.positive_definite);
  EXPECT_EQ(r.unobservable, (std::vector<int>{2, 3}));
  EXPECT_GE(r.floored_eigenvalues, 2);
  expect_finite(r);
  // Ranging on the same line fixes x but not y: unobservable too, for the other reason.
  const CrlbResult rr = anchor_free_crlb(nodes, all_links(nodes, {}), bound_model(SensingModel::ranging));
  EXPECT_EQ(rr.unobservable, (std::vector<int>{2, 3}));
  expect_finite(rr);
}

TEST(CrlbDegenerate, UavWhoseOnlyLinkIsNlos) {
  Points nodes(2, 4);
  nodes << 0, 30, 10, 25, 0, 0, 20, 30;
  // UAV 3 measures UAV 2 only, through an obstacle.
  const std::vector<Link> links = {{0, 1, true}, {0, 2, true}, {1, 2, true}, {2, 3, false}};
  for (SensingModel sm : {SensingModel::bearing, SensingModel::ranging, SensingModel::hybrid}) {
    const CrlbResult r = anchor_free_crlb(nodes, links, bound_model(sm));
    EXPECT_EQ(r.unobservable, (std::vector<int>{3})) << to_string(sm);
    ASSERT_EQ(r.uavs.size(), 2u);
    EXPECT_TRUE(r.uavs[0].observable);
    EXPECT_FALSE(r.uavs[1].observable);
    expect_finite(r);
  }
  // The same through real obstacles: a box between UAV 3 and everyone but UAV 2.
  Points world(2, 4);
  world << 0, 30, 10, 10, 0, 0, 10, 30;
  const std::vector<Box> walls = {{Eigen::Vector2d(-50, 20), Eigen::Vector2d(8, 22)},
                                  {Eigen::Vector2d(12, 20), Eigen::Vector2d(50, 22)}};
  const auto links2 = all_links(world, walls);
  int los3 = 0;
  for (const Link& l : links2) los3 += (l.j == 3 && l.los);
  ASSERT_EQ(los3, 1);  // only 2–3 passes the gap
  const CrlbResult rb = anchor_free_crlb(world, links2, bound_model(SensingModel::bearing));
  EXPECT_EQ(rb.unobservable, (std::vector<int>{3}));
  expect_finite(rb);
}

TEST(CrlbDegenerate, CoincidentUavsAreSkippedNotNaN) {
  Points nodes = paper_ring(5);
  nodes.col(3) = nodes.col(2);
  for (SensingModel sm : {SensingModel::ranging, SensingModel::bearing, SensingModel::hybrid}) {
    const CrlbResult r = anchor_free_crlb(nodes, all_links(nodes, {}), bound_model(sm));
    EXPECT_EQ(r.skipped_links, 1);
    expect_finite(r);
  }
  // Nearly coincident (1 µm): huge but finite information, still no NaN.
  nodes.col(3) = nodes.col(2) + Vec(Eigen::Vector2d(1e-6, 0));
  expect_finite(anchor_free_crlb(nodes, all_links(nodes, {}), bound_model(SensingModel::hybrid)));
}

// ---------------------------------------------------------------------------------------
// Numerics.
TEST(CrlbNumerics, RecursiveTriangularInverse) {
  std::mt19937_64 g(1);
  for (int n : {1, 7, 64, 65, 130, 301}) {
    Eigen::MatrixXd a = Eigen::MatrixXd::Random(n, n);
    Eigen::MatrixXd spd = a * a.transpose() + n * Eigen::MatrixXd::Identity(n, n);
    Eigen::MatrixXd l = spd.llt().matrixL();
    Eigen::MatrixXd inv = l;
    invert_lower_triangular(inv);
    EXPECT_LT((inv * l - Eigen::MatrixXd::Identity(n, n)).cwiseAbs().maxCoeff(), 1e-12) << n;
    EXPECT_EQ(inv.triangularView<Eigen::StrictlyUpper>().toDenseMatrix().cwiseAbs().maxCoeff(), 0.0);
  }
}

TEST(CrlbNumericsMonteCarlo, SamplesThroughTheFactorHaveCovarianceKappa) {
  const Points nodes = paper_ring(4);
  const auto links = all_links(nodes, {});
  const Gauge gauge = Gauge::anchor_free(2, 5);
  for (bool force : {false, true}) {
    const Eigen::MatrixXd fisher = fisher_information(nodes, links, bound_model(SensingModel::ranging), gauge);
    const FisherFactor f(fisher, 100.0, force);
    EXPECT_EQ(f.positive_definite(), !force);
    const Eigen::MatrixXd kappa = fisher.inverse();
    std::mt19937_64 rng(2);
    std::normal_distribution<double> n01;
    Eigen::MatrixXd acc = Eigen::MatrixXd::Zero(gauge.size, gauge.size);
    const int samples = 200000;
    Eigen::VectorXd n(gauge.size);
    for (int s = 0; s < samples; ++s) {
      for (Eigen::Index k = 0; k < n.size(); ++k) n[k] = n01(rng);
      const Eigen::VectorXd w = f.sample(n);
      acc += w * w.transpose();
    }
    EXPECT_LT(test::relative_error(acc / samples, kappa), 0.02);
    const Eigen::MatrixXd r = f.covariance_factor();
    EXPECT_LT(test::relative_error(r.transpose() * r, kappa), 1e-9);
  }
}

TEST(CrlbNumerics, IndefiniteFisherIsFlooredFromTheOriginal) {
  // The Cholesky factorization runs in place and fails half-way; the floor must act on the
  // original J, rebuilt from the untouched upper triangle.
  std::mt19937_64 g(4);
  const Eigen::MatrixXd q = Eigen::MatrixXd::Random(6, 6).householderQr().householderQ();
  Eigen::VectorXd lambda(6);
  lambda << 4.0, 2.0, -1.0, 1e-9, 3.0, 0.5;
  const Eigen::MatrixXd fisher = q * lambda.asDiagonal() * q.transpose();
  const FisherFactor f(fisher, 10.0);  // floor 1/σ_max² = 0.01
  EXPECT_FALSE(f.positive_definite());
  EXPECT_EQ(f.floored_eigenvalues(), 2);
  Eigen::VectorXd floored = lambda.cwiseMax(0.01);
  const Eigen::MatrixXd expect = q * floored.cwiseInverse().asDiagonal() * q.transpose();
  const Eigen::MatrixXd r = f.covariance_factor();
  EXPECT_LT(test::relative_error(r.transpose() * r, expect), 1e-9);
  // The weights of the two floored directions sum to 2 over the parameters.
  EXPECT_NEAR(f.unobservable_weight().sum(), 2.0, 1e-9);
}

TEST(CrlbNumerics, EllipseOfAKnownCovariance) {
  const double c = std::cos(0.5), s = std::sin(0.5);
  Eigen::Matrix2d rot;
  rot << c, -s, s, c;
  const Eigen::Matrix2d cov = rot * Eigen::Vector2d(9.0, 1.0).asDiagonal() * rot.transpose();
  const ErrorEllipse e = error_ellipse(cov);
  EXPECT_NEAR(e.semi_major_m, 3.0, 1e-12);  // erratum 3: √eigenvalue
  EXPECT_NEAR(e.semi_minor_m, 1.0, 1e-12);
  EXPECT_NEAR(e.angle_deg, 0.5 * 180.0 / std::numbers::pi, 1e-9);
  EXPECT_NEAR(error_ellipse(cov, 2.0).semi_major_m, 6.0, 1e-12);
  EXPECT_NEAR(error_ellipse(Eigen::Matrix2d(Eigen::Vector2d(1.0, 4.0).asDiagonal())).angle_deg, 90.0, 1e-12);
}

// ---------------------------------------------------------------------------------------
// Range-limited swarms: the sparse path (supernodal Cholesky + selected inverse) gives the dense
// path's bound — every κ_i, the RMSE, the unobservable set — 2-D and 3-D, every model.

/// A range-limited swarm: user at the origin, `uavs` UAVs on a jittered grid of `spacing`
/// m, in the relative frame.
Points grid_swarm(int dim, int uavs, double spacing, std::mt19937_64& g) {
  std::uniform_real_distribution<double> jitter(-0.3 * spacing, 0.3 * spacing);
  const int side = static_cast<int>(std::ceil(std::pow(uavs + 1, 1.0 / dim)));
  Points p(dim, uavs + 1);
  for (int n = 0; n <= uavs; ++n) {
    int rest = n;
    for (int c = 0; c < dim; ++c) {
      p(c, n) = spacing * (rest % side) + (n == 0 ? 0.0 : jitter(g));
      rest /= side;
    }
  }
  p.colwise() -= Vec(p.col(0));
  return relative_frame(p)->to_relative(p);
}

TEST(CrlbSparse, EqualsTheDensePath) {
  std::mt19937_64 g(41);
  int cases = 0;
  for (int dim : {2, 3})
    for (SensingModel m : {SensingModel::ranging, SensingModel::bearing, SensingModel::hybrid}) {
      const Points nodes = grid_swarm(dim, dim == 2 ? 150 : 120, 4.0, g);
      const auto links = links_within(nodes, {}, dim == 2 ? 10.0 : 9.0);
      CrlbOptions dense_options, sparse_options;
      dense_options.solver = LinearSolver::dense;
      sparse_options.solver = LinearSolver::sparse;
      const CrlbResult dense = anchor_free_crlb(nodes, links, bound_model(m), dense_options);
      const CrlbResult sparse = anchor_free_crlb(nodes, links, bound_model(m), sparse_options);
      ASSERT_TRUE(sparse.sparse);
      ASSERT_FALSE(dense.sparse);
      ASSERT_TRUE(dense.positive_definite) << dim << "D model " << static_cast<int>(m);
      EXPECT_TRUE(sparse.positive_definite);
      EXPECT_NEAR(sparse.rmse_m, dense.rmse_m, 1e-9 * dense.rmse_m);
      double worst = 0.0;
      for (std::size_t u = 0; u < dense.uavs.size(); ++u)
        worst = std::max(worst, (sparse.uavs[u].covariance - dense.uavs[u].covariance).norm() /
                                    dense.uavs[u].covariance.norm());
      EXPECT_LT(worst, 1e-8) << dim << "D model " << static_cast<int>(m);
      EXPECT_EQ(sparse.unobservable, dense.unobservable);
      EXPECT_EQ(sparse.components, 1);
      ++cases;
    }
  EXPECT_EQ(cases, 6);
}

// A UAV beyond everybody's range: two components, that UAV unobservable on both paths, no
// NaN, and on the sparse path every other bound exactly what it is without that UAV (its
// pivots alone are floored). The dense path floors J's eigenvalues below 1/σ_max² once any
// is singular — here also the weak heading mode of this short-baseline frame — so it moves
// the others' bounds; checked only for finiteness and the unobservable UAV.
TEST(CrlbSparse, CutOffUavIsUnobservable) {
  std::mt19937_64 g(43);
  const Points swarm = grid_swarm(2, 120, 4.0, g);
  Points nodes = swarm;
  nodes.col(77) << 500.0, 500.0;
  Points without(2, swarm.cols() - 1);
  without << swarm.leftCols(77), swarm.rightCols(swarm.cols() - 78);
  const auto links = links_within(nodes, {}, 10.0);
  CrlbOptions dense_options, sparse_options;
  dense_options.solver = LinearSolver::dense;
  sparse_options.solver = LinearSolver::sparse;
  for (SensingModel m : {SensingModel::ranging, SensingModel::bearing}) {
    const CrlbResult dense = anchor_free_crlb(nodes, links, bound_model(m), dense_options);
    const CrlbResult sparse = anchor_free_crlb(nodes, links, bound_model(m), sparse_options);
    const CrlbResult reference = anchor_free_crlb(without, links_within(without, {}, 10.0), bound_model(m), dense_options);
    ASSERT_TRUE(reference.positive_definite);
    EXPECT_EQ(dense.components, 2);
    EXPECT_EQ(sparse.components, 2);
    EXPECT_NE(std::find(dense.unobservable.begin(), dense.unobservable.end(), 77), dense.unobservable.end());
    EXPECT_EQ(sparse.unobservable, std::vector<int>{77});
    EXPECT_FALSE(sparse.positive_definite);
    EXPECT_TRUE(std::isfinite(dense.rmse_m));
    EXPECT_TRUE(std::isfinite(sparse.rmse_m));
    for (const UavBound& b : sparse.uavs) {
      ASSERT_TRUE(b.covariance.allFinite());
      if (b.id == 77) {
        EXPECT_NEAR(b.ellipse.semi_major_m, sparse_options.sigma_max_m, 1e-6 * sparse_options.sigma_max_m);
        continue;
      }
      const UavBound& want = reference.uavs[static_cast<std::size_t>(b.id < 77 ? b.id - 2 : b.id - 3)];
      EXPECT_LT((b.covariance - want.covariance).norm(), 1e-8 * want.covariance.norm()) << b.id;
    }
  }
}

// The one rule for "unobservable" (fisher.h, unobservable()): κ_n = [J⁻¹]_nn of the unfloored
// J above σ_max². A short-baseline frame's weak heading makes the far UAVs' bounds wide; σ_max
// is set between two of them, so the heading alone makes some UAVs unobservable and leaves
// the others, and one UAV is cut off (a direction J leaves free). The dense path (eigenvalues
// floored, many of them at this σ_max) and the sparse one (pivots ridged) flag exactly the
// UAVs the exact marginals say — the same on both.
TEST(CrlbUnobservable, DenseAndSparseFlagTheSameUavs) {
  std::mt19937_64 g(47);
  Points nodes = grid_swarm(2, 150, 4.0, g);
  nodes.col(77) << 500.0, 500.0;
  const auto links = links_within(nodes, {}, 10.0);
  for (SensingModel m : {SensingModel::ranging, SensingModel::bearing, SensingModel::hybrid}) {
    // The exact marginals: σ_max so large that only UAV 77's null directions are floored,
    // which share no entry with the other UAVs.
    CrlbOptions loose;
    loose.solver = LinearSolver::dense;
    loose.sigma_max_m = 1e6;
    const CrlbResult exact = anchor_free_crlb(nodes, links, bound_model(m), loose);
    ASSERT_EQ(exact.unobservable, std::vector<int>{77}) << to_string(m);
    std::vector<double> widest;
    for (const UavBound& b : exact.uavs)
      if (b.id != 77) widest.push_back(b.ellipse.semi_major_m);
    std::sort(widest.begin(), widest.end());
    // σ_max in the widest gap among the top third of the bounds.
    std::size_t at = widest.size() * 2 / 3;
    for (std::size_t k = at; k + 1 < widest.size(); ++k)
      if (widest[k + 1] / widest[k] > widest[at + 1] / widest[at]) at = k;
    ASSERT_GT(widest[at + 1] / widest[at], 1.0 + 1e-6);
    CrlbOptions dense, sparse;
    dense.solver = LinearSolver::dense;
    sparse.solver = LinearSolver::sparse;
    dense.sigma_max_m = sparse.sigma_max_m = std::sqrt(widest[at] * widest[at + 1]);
    std::vector<int> want;
    for (const UavBound& b : exact.uavs)
      if (b.id == 77 || b.ellipse.semi_major_m > dense.sigma_max_m) want.push_back(b.id);
    ASSERT_GT(want.size(), 1u);
    ASSERT_LT(want.size(), exact.uavs.size() / 2);
    const CrlbResult d = anchor_free_crlb(nodes, links, bound_model(m), dense);
    const CrlbResult s = anchor_free_crlb(nodes, links, bound_model(m), sparse);
    EXPECT_GT(d.floored_eigenvalues, 2) << to_string(m);  // the cut UAV's two and the heading's
    EXPECT_GT(s.floored_eigenvalues, 0) << to_string(m);
    EXPECT_EQ(d.unobservable, want) << to_string(m);
    EXPECT_EQ(s.unobservable, want) << to_string(m);
  }
}

// The unfloored block of a floored FisherFactor is that of J⁻¹ itself.
TEST(CrlbUnobservable, UnflooredBlockIsTheInverseOfJ) {
  std::srand(7);
  const Eigen::MatrixXd q = Eigen::MatrixXd::Random(6, 6).householderQr().householderQ();
  Eigen::VectorXd lambda(6);
  lambda << 4.0, 2.0, 1e-3, 3.0, 2e-4, 0.5;
  const Eigen::MatrixXd fisher = q * lambda.asDiagonal() * q.transpose();
  const FisherFactor f(fisher, 10.0);  // floor 0.01: two eigenvalues floored
  ASSERT_EQ(f.floored_eigenvalues(), 2);
  const Eigen::MatrixXd r = f.covariance_factor();
  const Eigen::MatrixXd inverse = fisher.inverse();
  EXPECT_LT(test::relative_error(f.floored_directions().unfloored_block(r, 0, 6), inverse), 1e-8);
  EXPECT_LT(test::relative_error(f.floored_directions().unfloored_block(r, 2, 2), inverse.block(2, 2, 2, 2)), 1e-8);
  // The rule on a block: a variance above σ_max² in some direction.
  Eigen::Matrix2d k;
  k << 60.0, 45.0, 45.0, 60.0;  // eigenvalues 15 and 105
  EXPECT_TRUE(unobservable(k, 10.0));
  EXPECT_FALSE(unobservable(k, 10.5));
  k(0, 0) = std::numeric_limits<double>::infinity();
  EXPECT_TRUE(unobservable(k, 1e9));
}

// The unfloored blocks of the sparse path (RidgedCoordinates: Woodbury on the ridged pivots)
// are those of J⁻¹ itself, as the dense path's are (FlooredDirections). σ_max is halved until
// a pivot of this short-baseline frame falls below the floor while J stays invertible: the
// floored blocks then differ from J⁻¹'s, the unfloored ones agree. Then a UAV cut off from the
// rest (J singular): its two coordinates alone are ridged, by exactly the floor; its unfloored
// variance is ≈ 1e10 σ_max², and every other UAV's block that of J⁻¹ without it.
TEST(CrlbUnobservable, SparseUnflooredBlocksAreTheInverseOfJ) {
  std::mt19937_64 g(47);
  const Points nodes = grid_swarm(2, 150, 4.0, g);
  const Gauge gauge = Gauge::anchor_free(2, static_cast<int>(nodes.cols()));
  const SensorModel model = bound_model(SensingModel::ranging);
  const auto fisher = sparse_fisher_information(nodes, links_within(nodes, {}, 10.0), model, gauge);
  const Eigen::MatrixXd dense_fisher(fisher);
  const Eigen::MatrixXd inverse = dense_fisher.llt().solve(Eigen::MatrixXd::Identity(gauge.size, gauge.size));
  double sigma_max = std::sqrt(inverse.diagonal().maxCoeff());
  SupernodalCholesky factor;
  for (int k = 0; k < 30 && factor.factorize(fisher, 1.0 / (sigma_max * sigma_max)); ++k) sigma_max /= 2.0;
  const double floor = 1.0 / (sigma_max * sigma_max);
  std::vector<SupernodalCholesky::Ridge> ridges;
  ASSERT_TRUE(factor.factorize_floored(fisher, floor, ridges));
  ASSERT_GT(ridges.size(), 0u);
  ASSERT_LT(ridges.size(), static_cast<std::size_t>(gauge.size / 4));
  for (const SupernodalCholesky::Ridge& r : ridges) EXPECT_EQ(r.amount, floor) << r.index;
  const RidgedCoordinates ridged(factor, ridges);
  factor.selected_inverse();
  const FisherFactor dense(dense_fisher, sigma_max);
  ASSERT_FALSE(dense.positive_definite());
  const Eigen::MatrixXd r = dense.covariance_factor();
  int moved = 0;
  for (int n = 2; n < gauge.node_count(); ++n) {
    const int o = gauge.offset[n], f = gauge.free[n];
    Eigen::MatrixXd floored(f, f);
    for (int a = 0; a < f; ++a)
      for (int b = 0; b < f; ++b) floored(a, b) = factor.inverse(o + a, o + b);
    const Eigen::MatrixXd want = inverse.block(o, o, f, f);
    if (test::relative_error(floored, want) > 1e-3) ++moved;
    EXPECT_LT(test::relative_error(ridged.unfloored_block(floored, o, f), want), 1e-6) << "UAV " << n;
    EXPECT_LT(test::relative_error(dense.floored_directions().unfloored_block(r, o, f), want), 1e-6) << "UAV " << n;
  }
  EXPECT_GT(moved, 0);

  Points cut = nodes;
  cut.col(77) << 500.0, 500.0;
  const auto singular = sparse_fisher_information(cut, links_within(cut, {}, 10.0), model, gauge);
  const double sigma = 100.0;
  SupernodalCholesky cut_factor;
  ASSERT_FALSE(cut_factor.factorize(singular, 1.0 / (sigma * sigma)));
  ASSERT_TRUE(cut_factor.factorize_floored(singular, 1.0 / (sigma * sigma), ridges));
  std::vector<int> ridged_indices;
  for (const SupernodalCholesky::Ridge& k : ridges) {
    ridged_indices.push_back(k.index);
    EXPECT_EQ(k.amount, 1.0 / (sigma * sigma));
  }
  std::sort(ridged_indices.begin(), ridged_indices.end());
  EXPECT_EQ(ridged_indices, (std::vector<int>{gauge.offset[77], gauge.offset[77] + 1}));
  const RidgedCoordinates cut_ridged(cut_factor, ridges);
  cut_factor.selected_inverse();
  std::vector<int> kept;  // θ without UAV 77's coordinates
  for (int k = 0; k < gauge.size; ++k)
    if (k != gauge.offset[77] && k != gauge.offset[77] + 1) kept.push_back(k);
  const Eigen::MatrixXd reduced = Eigen::MatrixXd(singular)(kept, kept);
  const Eigen::MatrixXd reduced_inverse = reduced.llt().solve(Eigen::MatrixXd::Identity(reduced.rows(), reduced.rows()));
  for (int n = 2; n < gauge.node_count(); ++n) {
    const int o = gauge.offset[n];
    Eigen::Matrix2d floored;
    for (int a = 0; a < 2; ++a)
      for (int b = 0; b < 2; ++b) floored(a, b) = cut_factor.inverse(o + a, o + b);
    const Eigen::MatrixXd unfloored = cut_ridged.unfloored_block(floored, o, 2);
    ASSERT_TRUE(unfloored.allFinite()) << "UAV " << n;
    if (n == 77) {
      const double widest = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(unfloored).eigenvalues().maxCoeff();
      EXPECT_GT(widest, 1e9 * sigma * sigma);
      EXPECT_LT(widest, 1e11 * sigma * sigma);
      continue;
    }
    const int k = o - (n > 77 ? 2 : 0);  // its place in the reduced θ
    EXPECT_LT(test::relative_error(unfloored, reduced_inverse.block(k, k, 2, 2)), 1e-8) << "UAV " << n;
  }
}

// Samples through the sparse factor have covariance κ (Monte Carlo against the selected
// inverse: every κ_i block within 4 %, 40 000 draws), also with a floored (cut-off) UAV: the
// paper model's draw on the pivot-floor path (factorize_floored, then sample()).
TEST(CrlbSparseMonteCarlo, SamplesHaveCovarianceKappa) {
  std::mt19937_64 g(53);
  Points nodes = grid_swarm(2, 40, 4.0, g);
  nodes.col(17) << 300.0, 300.0;
  const auto links = links_within(nodes, {}, 9.0);
  const Gauge gauge = Gauge::anchor_free(2, static_cast<int>(nodes.cols()));
  const auto fisher = sparse_fisher_information(nodes, links, bound_model(SensingModel::ranging), gauge);
  SupernodalCholesky kappa, factor_only;
  std::vector<SupernodalCholesky::Ridge> ridges;
  ASSERT_TRUE(factor_only.factorize_floored(fisher, 1.0 / (100.0 * 100.0), ridges));
  ASSERT_TRUE(kappa.factorize_floored(fisher, 1.0 / (100.0 * 100.0), ridges));
  ASSERT_GT(ridges.size(), 0u);
  kappa.selected_inverse();
  std::normal_distribution<double> n01;
  const int draws = 40000;
  Eigen::MatrixXd second = Eigen::MatrixXd::Zero(gauge.size, gauge.size);
  Eigen::VectorXd n(gauge.size);
  for (int k = 0; k < draws; ++k) {
    for (Eigen::Index c = 0; c < n.size(); ++c) n[c] = n01(g);
    const Eigen::VectorXd w = factor_only.sample(n);
    second.noalias() += w * w.transpose();
  }
  second /= draws;
  for (int u = 2; u < gauge.node_count(); ++u) {
    const int o = gauge.offset[u];
    Eigen::Matrix2d want, got = second.block(o, o, 2, 2);
    for (int r = 0; r < 2; ++r)
      for (int c = 0; c < 2; ++c) want(r, c) = kappa.inverse(o + r, o + c);
    EXPECT_LT((got - want).norm(), 0.04 * want.norm()) << "UAV " << u;
  }
}

// The automatic choice takes the sparse path for a large range-limited swarm only (the
// size threshold lowered here to keep the test small).
TEST(CrlbSparse, AutomaticChoice) {
  std::mt19937_64 g(47);
  CrlbOptions o;
  o.sparse_min_parameters = 200;
  const Points big = grid_swarm(2, 150, 4.0, g);
  EXPECT_TRUE(anchor_free_crlb(big, links_within(big, {}, 10.0), bound_model(SensingModel::ranging), o).sparse);
  EXPECT_FALSE(anchor_free_crlb(big, all_links(big, {}), bound_model(SensingModel::ranging), o).sparse);
  EXPECT_FALSE(anchor_free_crlb(big, links_within(big, {}, 10.0), bound_model(SensingModel::ranging)).sparse);
  const Points small = paper_ring(9);
  EXPECT_FALSE(anchor_free_crlb(small, links_within(small, {}, 40.0), bound_model(SensingModel::ranging), o).sparse);
}

// ---------------------------------------------------------------------------------------
// 3-D: a coplanar swarm. Ranges cannot tell z from −z (the reflection through the plane):
// every UAV off the gauge is unobservable in z. Bearings: the azimuth carries the planar
// information and the elevation only z, so the x,y block of the 3-D FIM is the 2-D FIM.

Points coplanar_swarm(std::mt19937_64& g, int uavs) {
  Points flat = test::random_nodes(2, uavs + 1, g, 25.0, 4.0);
  flat.colwise() -= Vec(flat.col(0));
  flat = relative_frame(flat)->to_relative(flat);
  return flat;
}

TEST(Crlb3d, CoplanarRangingIsUnobservableInZ) {
  std::mt19937_64 g(81);
  const Points flat = coplanar_swarm(g, 8);
  Points nodes = Points::Zero(3, flat.cols());
  nodes.topRows(2) = flat;
  const CrlbResult r = anchor_free_crlb(nodes, all_links(nodes, {}), bound_model(SensingModel::ranging));
  EXPECT_FALSE(r.positive_definite);
  std::vector<int> want;
  for (int n = 3; n < nodes.cols(); ++n) want.push_back(n);
  EXPECT_EQ(r.unobservable, want);  // UAV 2's z is fixed by the gauge
  EXPECT_TRUE(std::isfinite(r.rmse_m));
  // Lift three UAVs well off the plane: observable again (every bound below σ_max).
  nodes(2, 4) = 12.0;
  nodes(2, 5) = -10.0;
  nodes(2, 6) = 15.0;
  EXPECT_TRUE(anchor_free_crlb(nodes, all_links(nodes, {}), bound_model(SensingModel::ranging)).unobservable.empty());
}

TEST(Crlb3d, CoplanarBearingFisherXyBlockIsThe2dFisher) {
  std::mt19937_64 g(83);
  for (int trial = 0; trial < 5; ++trial) {
    const Points flat = coplanar_swarm(g, 7);
    Points nodes = Points::Zero(3, flat.cols());
    nodes.topRows(2) = flat;
    const SensorModel m = bound_model(SensingModel::bearing);
    const Gauge g3 = Gauge::anchor_free(3, static_cast<int>(nodes.cols()));
    const Gauge g2 = Gauge::anchor_free(2, static_cast<int>(nodes.cols()));
    const Eigen::MatrixXd j3 = fisher_information(nodes, all_links(nodes, {}), m, g3);
    const Eigen::MatrixXd j2 = fisher_information(flat, all_links(flat, {}), m, g2);
    std::vector<int> xy;  // θ₃ indices of every x and y
    for (int n = 0; n < g3.node_count(); ++n)
      for (int c = 0; c < std::min(2, g3.free[n]); ++c) xy.push_back(g3.offset[n] + c);
    ASSERT_EQ(static_cast<int>(xy.size()), g2.size);
    Eigen::MatrixXd block(g2.size, g2.size);
    for (int r = 0; r < g2.size; ++r)
      for (int c = 0; c < g2.size; ++c) block(r, c) = j3(xy[static_cast<std::size_t>(r)], xy[static_cast<std::size_t>(c)]);
    EXPECT_LT((block - j2).norm(), 1e-12 * j2.norm()) << trial;
    // And the z rows carry no x,y information (elevation only): the cross terms vanish.
    for (int n = 3; n < g3.node_count(); ++n)
      for (int k : xy) EXPECT_NEAR(j3(g3.offset[n] + 2, k), 0.0, 1e-12 * j2.norm());
  }
}

}  // namespace
}  // namespace skein
