#include "skein/bounds/posterior_crlb.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "skein/bounds/crlb.h"
#include "skein/core/frame.h"
#include "skein/sensing/measurement.h"

namespace skein {
namespace {

Points ring(int n, double radius) {
  Points p = Points::Zero(2, n + 1);
  for (int i = 1; i <= n; ++i) {
    const double a = 2.0 * std::numbers::pi * (i - 1) / n;
    p.col(i) << radius * std::cos(a), radius * std::sin(a);
  }
  return relative_frame(p)->to_relative(p);
}

// J_0 = J_z: the first step is the snapshot CRLB. Without process noise a static swarm
// accumulates its information, J_k = (k + 1) J_z, so tr J_k⁻¹ = tr κ / (k + 1); with process
// noise the bound settles between the snapshot's and zero. Both storages agree.
TEST(PosteriorCrlb, AccumulatesTheInformationOfAStaticSwarm) {
  const Points nodes = ring(12, 20.0);
  Sensing sensing;
  sensing.model = SensingModel::hybrid;
  sensing.max_range_m = 25.0;
  const SensorModel model = SensorModel::from(sensing);
  const std::vector<Link> links = links_within(nodes, {}, sensing.max_range_m);
  const CrlbResult snapshot = anchor_free_crlb(nodes, links, model);
  ASSERT_TRUE(snapshot.unobservable.empty());
  const double tr_kappa = snapshot.rmse_m * snapshot.rmse_m * 11.0;
  for (LinearSolver solver : {LinearSolver::dense, LinearSolver::sparse}) {
    SCOPED_TRACE(solver == LinearSolver::dense ? "dense" : "sparse");
    PosteriorCrlbOptions o;
    o.solver = solver;
    o.actuation_noise_m = 0.0;
    PosteriorCrlb still(model, o);
    EXPECT_LT(still.trace(), 0.0);
    for (int k = 0; k < 5; ++k) EXPECT_NEAR(still.update(nodes, links) / (tr_kappa / (k + 1)), 1.0, 1e-9) << k;
    EXPECT_EQ(still.sparse(), solver == LinearSolver::sparse);
    o.actuation_noise_m = 0.05;
    PosteriorCrlb walk(model, o);
    double last = 0.0;
    for (int k = 0; k < 200; ++k) last = walk.update(nodes, links);
    EXPECT_LT(last, tr_kappa);
    EXPECT_GT(last, tr_kappa / 200.0);
    walk.reset();
    EXPECT_NEAR(walk.update(nodes, links) / tr_kappa, 1.0, 1e-9);
  }
}

}  // namespace
}  // namespace skein
