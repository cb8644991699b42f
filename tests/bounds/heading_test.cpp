#include "skein/bounds/heading.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "skein/bounds/crlb.h"
#include "skein/core/frame.h"

namespace skein {
namespace {

SensorModel ranged_model(SensingModel m, double max_range_m = std::numeric_limits<double>::infinity()) {
  Sensing s;
  s.model = m;
  s.max_range_m = max_range_m;
  return SensorModel::from(s);
}

/// A jittered grid of `n` UAVs next to a user at `user` (world axes, not a relative frame).
Points jittered_grid(int dim, int n, double spacing, unsigned seed, const Vec& user) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> jitter(-0.3 * spacing, 0.3 * spacing);
  const int columns = static_cast<int>(std::ceil(std::sqrt(n)));
  Points p(dim, n + 1);
  p.col(0) = user;
  for (int i = 0; i < n; ++i) {
    p(0, i + 1) = user[0] + spacing * (1 + i / columns) + jitter(rng);
    p(1, i + 1) = user[1] + spacing * (i % columns) + jitter(rng);
    if (dim == 3) p(2, i + 1) = user[2] + 0.5 * spacing * (i % 3) + jitter(rng);
  }
  return p;
}

void expect_every_choice_matches(const Points& nodes, const SensorModel& m, LinearSolver solver, double tolerance) {
  CrlbOptions o;
  o.solver = solver;
  const std::vector<Link> links = links_within(nodes, {}, m.max_range_m);
  const ReferenceHeadings all = heading_bounds_by_reference(nodes, links, m, o);
  ASSERT_EQ(all.heading_rad.size(), static_cast<std::size_t>(nodes.cols() - 1));
  EXPECT_TRUE(all.exhaustive);
  // The direct evaluation with UAV 1 kept is heading_bound_rad of the frame as numbered.
  const double as_numbered = heading_bound_rad(relative_frame(nodes)->to_relative(nodes), links, m, o);
  EXPECT_NEAR(heading_bound_with_reference(nodes, links, m, 1, o), as_numbered, 1e-12 * as_numbered);
  int finite = 0;
  for (int k = 1; k < nodes.cols(); ++k) {
    const double exact = heading_bound_with_reference(nodes, links, m, k, o);
    const double fast = all.heading_rad[static_cast<std::size_t>(k - 1)];
    ASSERT_TRUE(std::isfinite(exact)) << "UAV " << k;
    EXPECT_NEAR(fast, exact, tolerance * exact) << "UAV " << k;
    finite += std::isfinite(fast);
  }
  EXPECT_EQ(finite, nodes.cols() - 1);
}

// The formula of heading.h against heading_bound_rad after renumbering, UAV by UAV: every
// law that the formula covers, in 2-D and 3-D, dense and sparse, the user off the origin.
TEST(HeadingByReference, EveryChoiceIsTheRenumberedBound) {
  for (SensingModel law : {SensingModel::ranging, SensingModel::bearing, SensingModel::hybrid}) {
    SCOPED_TRACE(to_string(law));
    expect_every_choice_matches(jittered_grid(2, 14, 4.0, 3, Eigen::Vector2d(3.0, -2.0)), ranged_model(law),
                                LinearSolver::dense, 1e-7);
  }
  SCOPED_TRACE("3-D ranging");
  expect_every_choice_matches(jittered_grid(3, 14, 4.0, 5, Eigen::Vector3d(1.0, 2.0, -1.0)),
                              ranged_model(SensingModel::ranging), LinearSolver::dense, 1e-7);
}

TEST(HeadingByReference, EveryChoiceOnTheSparsePath) {
  for (int dim : {2, 3}) {
    SCOPED_TRACE(dim);
    const Points nodes = jittered_grid(dim, 80, 5.0, 7, Vec::Zero(dim));
    expect_every_choice_matches(nodes, ranged_model(SensingModel::ranging, 12.0), LinearSolver::sparse, 1e-6);
    expect_every_choice_matches(nodes, ranged_model(SensingModel::ranging, 12.0), LinearSolver::dense, 1e-6);
  }
}

// 3-D bearings: each choice of UAV 1 tilts the plane the elevations are measured from, so
// only UAV 1 and the farthest UAVs are evaluated, each exactly.
TEST(HeadingByReference, ThreeDimensionalBearingsEvaluateTheCandidates) {
  const Points nodes = jittered_grid(3, 30, 4.0, 11, Vec::Zero(3));
  const SensorModel m = ranged_model(SensingModel::hybrid);
  const std::vector<Link> links = all_links(nodes, {});
  const ReferenceHeadings all = heading_bounds_by_reference(nodes, links, m);
  EXPECT_FALSE(all.exhaustive);
  int evaluated = 0;
  for (int k = 1; k < nodes.cols(); ++k) {
    const double h = all.heading_rad[static_cast<std::size_t>(k - 1)];
    if (!std::isfinite(h)) continue;
    ++evaluated;
  }
  EXPECT_EQ(evaluated, kHeadingCandidates + 1);
  EXPECT_TRUE(std::isfinite(all.heading_rad[0]));
  // UAV 1's is the bound of the frame as numbered.
  EXPECT_NEAR(all.heading_rad[0], heading_bound_rad(relative_frame(nodes)->to_relative(nodes), links, m),
              1e-12 * all.heading_rad[0]);
  // The farthest UAV is among them.
  Eigen::Index far = 0;
  nodes.rightCols(30).colwise().norm().maxCoeff(&far);
  EXPECT_TRUE(std::isfinite(all.heading_rad[static_cast<std::size_t>(far)]));
}

// A UAV near the user fixes the heading worst; the best is where the formula says, and it is
// the argmin of the renumbered bounds.
TEST(HeadingByReference, BestIsTheArgminOfTheRenumberedBounds) {
  const Points nodes = jittered_grid(2, 25, 5.0, 13, Vec::Zero(2));
  const SensorModel m = ranged_model(SensingModel::ranging, 9.0);
  const std::vector<Link> links = links_within(nodes, {}, m.max_range_m);
  const ReferenceHeadings all = heading_bounds_by_reference(nodes, links, m);
  int argmin = 1;
  for (int k = 2; k < nodes.cols(); ++k)
    if (heading_bound_with_reference(nodes, links, m, k, {}) < heading_bound_with_reference(nodes, links, m, argmin, {})) argmin = k;
  EXPECT_EQ(all.best(), argmin);
  EXPECT_NE(argmin, 1);
  EXPECT_GT(all.heading_rad[0], 2.0 * all.heading_rad[static_cast<std::size_t>(argmin - 1)]);
}

// Degenerate geometry is +∞, never a NaN: a UAV cut off from the rest leaves every choice
// unbounded; a frame undefined for a choice (3-D: UAV 2 on the user–UAV k line) only that one.
TEST(HeadingByReference, DegenerateGeometryIsUnbounded) {
  Points nodes = jittered_grid(2, 9, 4.0, 17, Vec::Zero(2));
  const SensorModel m = ranged_model(SensingModel::ranging);
  std::vector<Link> links;
  for (const Link& l : all_links(nodes, {}))
    if (l.i != 5 && l.j != 5) links.push_back(l);
  for (double h : heading_bounds_by_reference(nodes, links, m).heading_rad) EXPECT_TRUE(std::isinf(h));
  EXPECT_EQ(heading_bounds_by_reference(nodes, links, m).best(), 0);

  Points three = jittered_grid(3, 9, 4.0, 19, Vec::Zero(3));
  three.col(4) = 2.0 * three.col(2);  // UAV 4 on the user–UAV 2 line
  const ReferenceHeadings h = heading_bounds_by_reference(three, all_links(three, {}), m);
  EXPECT_TRUE(std::isinf(h.heading_rad[3]));
  for (int k = 1; k <= 9; ++k) {
    if (k != 4) {
      EXPECT_TRUE(std::isfinite(h.heading_rad[static_cast<std::size_t>(k - 1)])) << k;
    }
  }
}

}  // namespace
}  // namespace skein
