// The reader's first-violation searches (io/proximity.h) against brute force over all pairs,
// on random sets dense enough to violate and sparse enough not to, in 2-D and 3-D.
#include "io/proximity.h"

#include <gtest/gtest.h>

#include <optional>
#include <random>
#include <utility>

namespace skein::io {
namespace {

std::optional<std::pair<Eigen::Index, Eigen::Index>> brute_close_pair(const Points& p, double r) {
  for (Eigen::Index i = 0; i < p.cols(); ++i)
    for (Eigen::Index j = 0; j < i; ++j)
      if ((p.col(i) - p.col(j)).norm() < r) return std::pair{i, j};
  return std::nullopt;
}

std::optional<std::pair<Eigen::Index, std::size_t>> brute_box_hit(const Points& p, const std::vector<Box>& boxes,
                                                                  const BoxRule& rule) {
  for (Eigen::Index i = 0; i < p.cols(); ++i)
    for (std::size_t o = 0; o < boxes.size(); ++o)
      if (rule(p.col(i), boxes[o])) return std::pair{i, o};
  return std::nullopt;
}

Points random_points(std::mt19937_64& rng, int dim, int n, double extent) {
  std::uniform_real_distribution<double> u(-extent, extent);
  Points p(dim, n);
  for (Eigen::Index c = 0; c < p.cols(); ++c)
    for (Eigen::Index k = 0; k < dim; ++k) p(k, c) = u(rng);
  return p;
}

TEST(FirstClosePair, MatchesBruteForce) {
  std::mt19937_64 rng(7);
  int found = 0, clear = 0;
  for (int dim : {2, 3})
    for (int trial = 0; trial < 200; ++trial) {
      const int n = 2 + trial % 60;
      const Points p = random_points(rng, dim, n, 10.0);
      const double r = 0.05 * (1 + trial % 40);
      const auto expected = brute_close_pair(p, r);
      EXPECT_EQ(first_close_pair(p, r, 1e-9), expected) << "dim " << dim << " trial " << trial;
      (expected ? found : clear) += 1;
    }
  EXPECT_GT(found, 50);  // both outcomes exercised
  EXPECT_GT(clear, 50);
}

TEST(FirstClosePair, DenseClusterLateInOrder) {
  // 2000 well-separated points, then 3000 packed inside one cell: the first violation is
  // within the cluster, between its second point and its first.
  Points p(2, 5000);
  for (Eigen::Index i = 0; i < 2000; ++i) p.col(i) << 10.0 * static_cast<double>(i), 0.0;
  for (Eigen::Index i = 2000; i < 5000; ++i) p.col(i) << 5.0 + 1e-4 * static_cast<double>(i - 2000), 5.0;
  const auto hit = first_close_pair(p, 1.0, 1e-9);
  ASSERT_TRUE(hit);
  EXPECT_EQ(*hit, (std::pair<Eigen::Index, Eigen::Index>{2001, 2000}));
}

TEST(FirstBoxHit, MatchesBruteForceInsideAndClearance) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> size(0.1, 3.0);
  for (int dim : {2, 3})
    for (int trial = 0; trial < 100; ++trial) {
      const Points p = random_points(rng, dim, 1 + trial % 50, 10.0);
      const Points corners = random_points(rng, dim, 1 + trial % 30, 10.0);
      std::vector<Box> boxes;
      for (Eigen::Index c = 0; c < corners.cols(); ++c) {
        Vec extent(dim);
        for (int k = 0; k < dim; ++k) extent[k] = size(rng);
        boxes.push_back({corners.col(c), corners.col(c) + extent});
        if (c % 3 == 0) boxes.push_back(boxes.back());  // repeated boxes: the lower index is reported
      }
      const double d = 0.5;
      const BoxRule in = [](const Vec& q, const Box& b) { return inside(q, b); };
      const BoxRule near = [&](const Vec& q, const Box& b) { return clearance(q, b) < d; };
      EXPECT_EQ(first_box_hit(p, boxes, 0.0, in), brute_box_hit(p, boxes, in)) << trial;
      EXPECT_EQ(first_box_hit(p, boxes, d, near), brute_box_hit(p, boxes, near)) << trial;
    }
}

}  // namespace
}  // namespace skein::io
