#include "skein/core/geometry.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "jacobian_check.h"
#include "test_util.h"

namespace skein {
namespace {

Box box2(double x0, double y0, double x1, double y1) { return {Eigen::Vector2d(x0, y0), Eigen::Vector2d(x1, y1)}; }

TEST(Geometry, SegmentThroughBoxIsBlocked) {
  const Box b = box2(-1, -1, 1, 1);
  EXPECT_TRUE(segment_intersects_box(Eigen::Vector2d(-5, 0), Eigen::Vector2d(5, 0), b));
  EXPECT_TRUE(segment_intersects_box(Eigen::Vector2d(-5, -5), Eigen::Vector2d(5, 5), b));
  EXPECT_FALSE(segment_intersects_box(Eigen::Vector2d(-5, 2), Eigen::Vector2d(5, 2), b));
  // Stops short of the box.
  EXPECT_FALSE(segment_intersects_box(Eigen::Vector2d(-5, 0), Eigen::Vector2d(-1.5, 0), b));
  // Axis-parallel segment outside the slab in y (d_y = 0 branch).
  EXPECT_FALSE(segment_intersects_box(Eigen::Vector2d(-5, 1.5), Eigen::Vector2d(5, 1.5), b));
  // Touching a corner counts as blocked (closed box).
  EXPECT_TRUE(segment_intersects_box(Eigen::Vector2d(0, 2), Eigen::Vector2d(2, 0), b));
  // Degenerate segment: a point.
  EXPECT_TRUE(segment_intersects_box(Eigen::Vector2d(0.5, 0.5), Eigen::Vector2d(0.5, 0.5), b));
  EXPECT_FALSE(segment_intersects_box(Eigen::Vector2d(3, 3), Eigen::Vector2d(3, 3), b));
}

TEST(Geometry, PaperObstaclesBlockTheExpectedLinks) {
  const std::vector<Box> obstacles = {box2(-26, 4, -20, 12), box2(12, 6, 18, 12)};
  // From the user to a point behind the second box.
  EXPECT_FALSE(line_of_sight(Eigen::Vector2d(0, 0), Eigen::Vector2d(30, 18), obstacles));
  EXPECT_TRUE(line_of_sight(Eigen::Vector2d(0, 0), Eigen::Vector2d(45, 0), obstacles));
  EXPECT_FALSE(line_of_sight(Eigen::Vector2d(0, 0), Eigen::Vector2d(-30, 10), obstacles));
  EXPECT_TRUE(line_of_sight(Eigen::Vector2d(0, 0), Eigen::Vector2d(-34.47, 28.93), obstacles));  // passes above
}

TEST(Geometry, SegmentTestMatchesDenseSampling) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-4, 4);
  for (int dim : {2, 3}) {
    Box b{Vec::Constant(dim, -1.0), Vec::Constant(dim, 1.0)};
    b.max[0] = 2.0;
    for (int trial = 0; trial < 2000; ++trial) {
      Vec a(dim), c(dim);
      for (int k = 0; k < dim; ++k) { a[k] = u(rng); c[k] = u(rng); }
      bool sampled = false;
      for (int s = 0; s <= 4000 && !sampled; ++s) sampled = inside(a + (c - a) * (s / 4000.0), b);
      // Dense sampling can miss a grazing hit but never invent one.
      if (sampled) {
        EXPECT_TRUE(segment_intersects_box(a, c, b)) << a.transpose() << " → " << c.transpose();
      }
    }
  }
}

TEST(Geometry, ClearanceAndItsGradient) {
  const Box b = box2(0, 0, 2, 1);
  Vec g;
  EXPECT_DOUBLE_EQ(clearance(Eigen::Vector2d(5, 0.5), b, &g), 3.0);
  EXPECT_NEAR(g[0], 1.0, 1e-15);
  EXPECT_DOUBLE_EQ(clearance(Eigen::Vector2d(5, 5), b), 5.0);  // corner: (3, 4)
  EXPECT_DOUBLE_EQ(clearance(Eigen::Vector2d(1, 0.2), b, &g), -0.2);  // inside: nearest face y = 0
  EXPECT_EQ(g, Vec(Eigen::Vector2d(0, -1)));
  // Gradient against central differences, outside and inside, 2-D and 3-D.
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-6, 6);
  for (int dim : {2, 3}) {
    const Box bb{Vec::Constant(dim, -1.0), Vec::Constant(dim, 2.0)};
    for (int t = 0; t < 300; ++t) {
      Vec p(dim);
      for (int k = 0; k < dim; ++k) p[k] = u(rng);
      Vec grad;
      clearance(p, bb, &grad);
      EXPECT_TRUE(test::jacobian_matches([&](const Eigen::VectorXd& x) { return clearance(x, bb); }, p,
                                         grad.transpose(), {.absolute = 1e-5, .step = 1e-7}));
      EXPECT_NEAR(grad.norm(), 1.0, 1e-12);
    }
  }
}

}  // namespace
}  // namespace skein

namespace skein {
namespace {

// The grid neighbour search returns exactly the pairs a brute-force scan finds, 2-D and 3-D,
// for radii from a fraction of the spacing to beyond the swarm, with points on cell borders.
TEST(Neighbours, GridSearchEqualsBruteForce) {
  std::mt19937_64 g(17);
  for (int dim : {2, 3})
    for (int count : {5, 40, 300})
      for (double radius : {0.5, 3.0, 10.0, 25.0, 1e3}) {
        Points p = test::random_nodes(dim, count, g, 30.0, 0.0);
        // A few points exactly on grid lines and a pair exactly `radius` apart.
        p.col(0).setZero();
        p.col(1) = p.col(0);
        p(0, 1) = radius;
        if (count > 3) p(0, 2) = std::floor(p(0, 2) / radius) * radius;
        std::vector<std::pair<int, int>> brute;
        for (int i = 0; i < count; ++i)
          for (int j = i + 1; j < count; ++j)
            if ((p.col(i) - p.col(j)).squaredNorm() <= radius * radius) brute.emplace_back(i, j);
        EXPECT_EQ(pairs_within(p, radius), brute) << dim << "D, " << count << " nodes, r = " << radius;
      }
  const Points p = test::random_nodes(2, 50, g);
  EXPECT_EQ(pairs_within(p, std::numeric_limits<double>::infinity()).size(), 50u * 49u / 2u);
  EXPECT_TRUE(pairs_within(Points(2, 1), 1.0).empty());
}

}  // namespace
}  // namespace skein
