#include "skein/sensing/observation.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <random>

#include "jacobian_check.h"
#include "test_util.h"

namespace skein {
namespace {

using test::JacobianCheck;
using test::jacobian_matches;

// Every geometry on which the Jacobians are checked: random, and near-degenerate ones inside
// the domain (very short links, links almost along an axis, the ±π cut, 3-D links almost
// vertical: ρ → 0 at the pole).
std::vector<std::pair<Vec, Vec>> jacobian_cases(int dim) {
  std::mt19937_64 rng(11 + dim);
  std::vector<std::pair<Vec, Vec>> cases;
  for (int t = 0; t < 200; ++t) {
    const Points p = test::random_nodes(dim, 2, rng, 50.0, 0.5);
    cases.emplace_back(p.col(0), p.col(1));
  }
  Vec a = Vec::Zero(dim), b = Vec::Zero(dim);
  b[0] = 1e-3;
  cases.emplace_back(a, b);  // 1 mm link
  b[1] = 1e-9;
  cases.emplace_back(b, a);  // along x, tiny y
  Vec c = Vec::Zero(dim);
  c[0] = -30.0;
  c[1] = 1e-4;
  cases.emplace_back(a, c);  // near the ±π branch cut of atan2
  if (dim == 3) {
    // Near the pole: ρ = 2.2 mm and 0.1 mm under a 10 m link, above and below (ρ of a
    // position ≫ 1 m would drown in its rounding: central differences need |x| ≈ ρ).
    Vec v = Vec::Zero(3);
    v << 1e-3, -2e-3, 10.0;
    cases.emplace_back(v, Vec::Zero(3));
    std::uniform_real_distribution<double> angle(-std::numbers::pi, std::numbers::pi);
    for (int t = 0; t < 8; ++t) {
      const double heading = angle(rng);
      v << 1e-4 * std::cos(heading), 1e-4 * std::sin(heading), t % 2 ? 10.0 : -10.0;
      cases.emplace_back(v, Vec::Zero(3));
    }
  }
  return cases;
}

/// The rows of observation.h at (pi, pj) against central differences, in both positions
/// (∂/∂p_j = −∂/∂p_i), and the dynamic-size bearing_angles against the fixed-size forms.
template <int D>
void check_link(const Vec& pi, const Vec& pj) {
  using V = Eigen::Matrix<double, D, 1>;
  using G = Eigen::Matrix<double, 1, D>;
  const V delta = pi - pj;
  auto at = [](const Eigen::VectorXd& x) { return V(x); };
  SCOPED_TRACE(::testing::Message() << "p_i = " << pi.transpose() << ", p_j = " << pj.transpose());

  // Range: ‖error‖ below 1e-6 with steps of 1e-6 · min(1, d).
  G jr;
  range(delta, &jr);
  const JacobianCheck range_check{.absolute = 1e-6, .step = 1e-6 * std::min(1.0, delta.norm())};
  EXPECT_TRUE(jacobian_matches([&](const Eigen::VectorXd& x) { return range(V(at(x) - pj)); }, pi, jr, range_check));
  EXPECT_TRUE(jacobian_matches([&](const Eigen::VectorXd& x) { return range(V(pi - at(x))); }, pj, -jr, range_check));

  // Angles: differences of wrapped angles (immune to the ±π cut); ‖error‖ below
  // 1e-6 · max(1, ‖J‖) with steps of 1e-4 · min(1, ρ) / max(1, ‖p_i‖∞): the curvature of φ
  // and ε grows as 1/ρ (truncation error (h/ρ)²), and ε near ±π/2 carries the rounding of π/2.
  const double rho = std::sqrt(horizontal_squared(delta));
  const double h = 1e-4 * std::min(1.0, rho) / std::max(1.0, pi.cwiseAbs().maxCoeff());
  const JacobianCheck angle_check{.absolute = 1e-6, .relative = 1e-6, .step = h};
  auto check_angle = [&](const char* name, auto angle) {
    SCOPED_TRACE(name);
    G jac;
    const double a0 = angle(delta, &jac);
    EXPECT_TRUE(jacobian_matches([&](const Eigen::VectorXd& x) { return wrap_angle(angle(V(at(x) - pj), nullptr) - a0); },
                                 pi, jac, angle_check));
    EXPECT_TRUE(jacobian_matches([&](const Eigen::VectorXd& x) { return wrap_angle(angle(V(pi - at(x)), nullptr) - a0); },
                                 pj, -jac, angle_check));
  };
  check_angle("azimuth", [](const V& d, G* j) { return azimuth(d, j); });
  if constexpr (D == 3) check_angle("elevation", [](const V& d, G* j) { return elevation(d, j); });

  // The stacked and dynamic forms are the same numbers (the Jacobian to a few ulp: the dynamic
  // form is compiled in the library, where the compiler may contract a·b + c into an FMA
  // differently from this inlined copy).
  Eigen::Matrix<double, D - 1, D> stacked;
  const Eigen::Matrix<double, D - 1, 1> angles = bearing(delta, &stacked);
  Eigen::MatrixXd dynamic;
  EXPECT_EQ(bearing_angles(pi, pj, &dynamic), Vec(angles));
  EXPECT_EQ(bearing_angles(pi, pj), Vec(angles));
  EXPECT_TRUE(dynamic.isApprox(Eigen::MatrixXd(stacked), 8 * std::numeric_limits<double>::epsilon()))
      << dynamic << "\nvs\n" << stacked;
  G row;
  EXPECT_EQ(angles[0], azimuth(delta, &row));
  EXPECT_EQ(G(stacked.row(0)), row);
  if constexpr (D == 3) {
    EXPECT_EQ(angles[1], elevation(delta, &row));
    EXPECT_EQ(G(stacked.row(1)), row);
  }
}

class JacobianTest : public ::testing::TestWithParam<int> {};

TEST_P(JacobianTest, ObservationJacobiansMatchCentralDifferences) {
  const int dim = GetParam();
  for (const auto& [pi, pj] : jacobian_cases(dim)) {
    if (dim == 2) {
      check_link<2>(pi, pj);
    } else {
      check_link<3>(pi, pj);
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Dimensions, JacobianTest, ::testing::Values(2, 3));

// Outside the domain (d = 0, ρ = 0) the values are those documented and the Jacobians zero;
// at the extremes of double range nothing is a NaN.
TEST(Observation, OutsideTheDomainZeroJacobiansNeverNaN) {
  const double kPi = std::numbers::pi;
  Eigen::RowVector2d j2 = Eigen::RowVector2d::Constant(7.0);
  Eigen::RowVector3d j3 = Eigen::RowVector3d::Constant(7.0);
  EXPECT_EQ(range(Eigen::Vector2d(0, 0), &j2), 0.0);
  EXPECT_EQ(j2, Eigen::RowVector2d::Zero());
  j2.setConstant(7.0);
  EXPECT_EQ(azimuth(Eigen::Vector2d(0, 0), &j2), 0.0);
  EXPECT_EQ(j2, Eigen::RowVector2d::Zero());
  EXPECT_FALSE(bearing_defined(Eigen::Vector2d(0, 0)));
  EXPECT_EQ(range(Eigen::Vector3d(0, 0, 0), &j3), 0.0);
  EXPECT_EQ(j3, Eigen::RowVector3d::Zero());
  // The pole: ε = ±π/2, no azimuth, zero Jacobians.
  for (double z : {5.0, -5.0}) {
    j3.setConstant(7.0);
    EXPECT_EQ(elevation(Eigen::Vector3d(0, 0, z), &j3), std::copysign(kPi / 2, z));
    EXPECT_EQ(j3, Eigen::RowVector3d::Zero());
    j3.setConstant(7.0);
    EXPECT_EQ(azimuth(Eigen::Vector3d(0, 0, z), &j3), 0.0);
    EXPECT_EQ(j3, Eigen::RowVector3d::Zero());
    EXPECT_FALSE(bearing_defined(Eigen::Vector3d(0, 0, z)));
    EXPECT_EQ(range(Eigen::Vector3d(0, 0, z), &j3), 5.0);
    EXPECT_EQ(j3, Eigen::RowVector3d(0, 0, std::copysign(1.0, z)));
  }
  EXPECT_EQ(elevation(Eigen::Vector3d(0, 0, 0), &j3), 0.0);
  EXPECT_EQ(j3, Eigen::RowVector3d::Zero());
  // A margin: ρ = 1e-10 m is inside the domain, outside a 1 nm tolerance.
  EXPECT_TRUE(bearing_defined(Eigen::Vector3d(1e-10, 0, 1)));
  EXPECT_FALSE(bearing_defined(Eigen::Vector3d(1e-10, 0, 1), 1e-9));
  // Tiny, subnormal and huge displacements: finite angles and Jacobians, no NaN (d itself
  // overflows to +∞ beyond ≈ 1e154 m).
  const double tiny = std::numeric_limits<double>::denorm_min();
  for (const Eigen::Vector3d& d :
       {Eigen::Vector3d(1e-160, -2e-160, 3e-160), Eigen::Vector3d(1e-150, 1e-150, 1e-150),
        Eigen::Vector3d(tiny, 0, 1), Eigen::Vector3d(tiny, tiny, tiny), Eigen::Vector3d(1e200, -1e200, 1e200),
        Eigen::Vector3d(1e300, 1e-300, -1e300), Eigen::Vector3d(1e-300, 0, 1e300)}) {
    SCOPED_TRACE(::testing::Message() << "Δ = " << d.transpose());
    Eigen::Matrix<double, 2, 3> jb;
    const Eigen::Vector2d angles = bearing(d, &jb);
    const double r = range(d, &j3);
    EXPECT_TRUE(angles.allFinite() && jb.allFinite() && !std::isnan(r) && j3.allFinite());
    const Eigen::Vector2d d2 = d.head<2>();
    EXPECT_TRUE(std::isfinite(azimuth(d2, &j2)) && j2.allFinite());
  }
}

TEST(Observation, DynamicFormRefusesAMismatchedDimension) {
  EXPECT_THROW(bearing_angles(Vec::Zero(2), Vec::Zero(3)), std::invalid_argument);
  EXPECT_THROW(bearing_angles(Vec::Zero(4), Vec::Zero(4)), std::invalid_argument);
}

// The checker itself: it accepts an exact Jacobian, and its failure names the worst entry.
TEST(JacobianCheck, AcceptsTheTruthAndNamesTheWorstEntry) {
  auto f = [](const Eigen::VectorXd& x) { return Eigen::Vector2d(x[0] * x[1], std::sin(x[1])); };
  const Eigen::VectorXd x = Eigen::Vector2d(1.5, -0.7);
  Eigen::Matrix2d exact;
  exact << x[1], x[0], 0.0, std::cos(x[1]);
  EXPECT_TRUE(jacobian_matches(f, x, exact, {.absolute = 1e-9}));
  Eigen::Matrix2d wrong = exact;
  wrong(1, 0) = 1e-3;
  const ::testing::AssertionResult r = jacobian_matches(f, x, wrong, {.absolute = 1e-9});
  EXPECT_FALSE(r);
  EXPECT_NE(std::string(r.message()).find("worst entry (1, 0)"), std::string::npos) << r.message();
  EXPECT_FALSE(jacobian_matches(f, x, Eigen::Matrix<double, 2, 3>::Zero()));  // wrong shape
  EXPECT_TRUE(jacobian_matches([](const Eigen::VectorXd& v) { return v.squaredNorm(); }, x,
                               Eigen::RowVector2d(2 * x[0], 2 * x[1]), {.absolute = 1e-9}));
}

}  // namespace
}  // namespace skein
