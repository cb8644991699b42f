#include "skein/estimation/paper_model.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "skein/bounds/crlb.h"
#include "skein/core/frame.h"
#include "skein/estimation/estimator.h"
#include "skein/sensing/measurement.h"
#include "test_util.h"

namespace skein {
namespace {

// The paper's estimation model draws ω ~ N(0, κ(θ̂⁽ᵏ⁻¹⁾)) through the Cholesky factor: the
// sample covariance of θ̂ − θ must be κ (the CRLB at the previous estimate), 2 % Frobenius.
TEST(PaperModelMonteCarlo, ErrorCovarianceIsTheBound) {
  Points nodes = Points::Zero(2, 6);
  for (int i = 1; i <= 5; ++i) {
    const double a = 2.0 * std::numbers::pi * (i - 1) / 5;
    nodes.col(i) << 20.0 * std::cos(a), 20.0 * std::sin(a);
  }
  const auto frame = relative_frame(nodes);
  ASSERT_TRUE(frame.has_value());
  const std::vector<Box> obstacles = {{Eigen::Vector2d(-4, 3), Eigen::Vector2d(-1, 8)}};  // some NLOS links
  for (SensingModel sm : {SensingModel::ranging, SensingModel::bearing, SensingModel::hybrid}) {
    Sensing sensing;
    sensing.model = sm;
    const SensorModel model = SensorModel::from(sensing);
    PaperModel est(model, obstacles);
    const CrlbResult bound = anchor_free_crlb(nodes, all_links(nodes, obstacles), model);
    ASSERT_TRUE(bound.unobservable.empty());
    std::mt19937_64 rng(8);
    const int samples = 100000;
    Eigen::MatrixXd acc = Eigen::MatrixXd::Zero(8, 8);
    for (int s = 0; s < samples; ++s) {
      est.reset(nodes);  // previous estimate = truth: κ(θ)
      const Points e = est.draw(nodes, *frame, rng) - nodes;
      EXPECT_EQ(e.leftCols(2).norm(), 0.0);  // user and UAV 1 are known exactly
      const Eigen::Map<const Eigen::VectorXd> w(e.rightCols(4).data(), 8);
      acc += w * w.transpose();
    }
    acc /= samples;
    Eigen::MatrixXd kappa = Eigen::MatrixXd::Zero(8, 8);
    for (int u = 0; u < 4; ++u) kappa.block(2 * u, 2 * u, 2, 2) = bound.uavs[u].covariance;
    // Compare the diagonal blocks with the bound's κ_i and the full trace with RMSE².
    Eigen::MatrixXd acc_blocks = Eigen::MatrixXd::Zero(8, 8);
    for (int u = 0; u < 4; ++u) acc_blocks.block(2 * u, 2 * u, 2, 2) = acc.block(2 * u, 2 * u, 2, 2);
    EXPECT_LT(test::relative_error(acc_blocks, kappa), 0.02) << to_string(sm);
    EXPECT_NEAR(std::sqrt(acc.trace() / 4.0) / bound.rmse_m, 1.0, 0.01) << to_string(sm);
  }
}

// A range-limited swarm of 220 UAVs (440 unknowns, 10 m range) is sampled through the sparse
// supernodal factor: the error's RMSE is the sparse bound's (1500 draws, 5 %) and every UAV's
// mean squared error its tr κ_i (within 15 %, ≈ 4 standard errors; a permutation mix-up would
// move most of them by far more); a UAV cut off from the rest takes the floored path.
TEST(PaperModelMonteCarlo, SparseSamplingOfARangeLimitedSwarm) {
  std::mt19937_64 g(71);
  std::uniform_real_distribution<double> jitter(-1.2, 1.2);
  const int uavs = 220, side = 15;
  Points world(2, uavs + 1);
  for (int k = 0; k <= uavs; ++k) world.col(k) << 4.0 * (k % side) + (k ? jitter(g) : 0.0), 4.0 * (k / side) + (k ? jitter(g) : 0.0);
  const Points nodes = relative_frame(world)->to_relative(world);
  const auto frame = relative_frame(nodes);
  for (SensingModel sm : {SensingModel::ranging, SensingModel::bearing}) {
    Sensing sensing;
    sensing.model = sm;
    sensing.max_range_m = 10.0;
    const SensorModel model = SensorModel::from(sensing);
    CrlbOptions o;
    o.solver = LinearSolver::sparse;
    const CrlbResult bound = anchor_free_crlb(nodes, links_within(nodes, {}, 10.0), model, o);
    ASSERT_TRUE(bound.unobservable.empty());
    PaperModel est(model, {});
    std::mt19937_64 rng(9);
    const int samples = 1500;
    Eigen::VectorXd second = Eigen::VectorXd::Zero(uavs + 1);
    for (int s = 0; s < samples; ++s) {
      est.reset(nodes);
      EstimateInfo info;
      const Points e = est.draw(nodes, *frame, rng, &info) - nodes;
      ASSERT_FALSE(info.unobservable);
      second += e.colwise().squaredNorm().transpose();
    }
    second /= samples;
    EXPECT_NEAR(std::sqrt(second.sum() / (uavs - 1)) / bound.rmse_m, 1.0, 0.05) << to_string(sm);
    int off = 0;
    for (const UavBound& b : bound.uavs) off += std::abs(second[b.id] / b.covariance.trace() - 1.0) > 0.15 ? 1 : 0;
    EXPECT_LE(off, 2) << to_string(sm) << ": UAVs whose error variance is off their κ_i by > 15 %";
  }
  // A UAV beyond everybody's range: not positive definite, reported, finite.
  Points cut = nodes;
  cut.col(100) << 400.0, 400.0;
  Sensing sensing;
  sensing.max_range_m = 10.0;
  PaperModel est(SensorModel::from(sensing), {});
  est.reset(cut);
  std::mt19937_64 rng(10);
  EstimateInfo info;
  const Points e = est.draw(cut, *relative_frame(cut), rng, &info);
  EXPECT_TRUE(info.unobservable);
  EXPECT_TRUE(e.allFinite());
}

TEST(PaperModel, UnobservableStepIsFlooredAndCounted) {
  Points nodes(2, 4);
  nodes << 0, 10, 20, 35, 0, 0, 0, 0;  // collinear: bearings cannot fix x
  Sensing sensing;
  sensing.model = SensingModel::bearing;
  PaperModel est(SensorModel::from(sensing), {});
  est.reset(nodes);
  std::mt19937_64 rng(1);
  EstimateInfo info;
  const Points e = est.draw(nodes, *relative_frame(nodes), rng, &info);
  EXPECT_TRUE(info.unobservable);
  EXPECT_TRUE(e.allFinite());
}

// What an estimator receives carries no LOS flag of the truth: a simulated radio reports none,
// and the flags an estimator processes are those of its own predicted geometry against the
// obstacle map — or the radio's own report where it gives one.
TEST(Received, CarriesNoTrueLosFlagAndThePredictionDecides) {
  Points nodes(2, 4);
  nodes << 0, 20, 10, 10, 0, 0, 10, -10;
  const std::vector<Box> wall = {{Eigen::Vector2d(4, 3), Eigen::Vector2d(6, 7)}};  // blocks 0–2 only
  const std::vector<Link> truth = all_links(nodes, wall);
  ASSERT_EQ(std::count_if(truth.begin(), truth.end(), [](const Link& l) { return !l.los; }), 1);
  Sensing sensing;
  const SensorModel model = SensorModel::from(sensing);
  std::mt19937_64 rng(4);
  const Measurements z = measure(nodes, truth, model, rng);
  Received r;
  receive(z, r);
  ASSERT_EQ(r.links.size(), truth.size());
  for (const ReceivedLink& l : r.links) EXPECT_FALSE(l.reported_los.has_value());
  EXPECT_EQ(r.range, z.range);
  const RelativeFrame frame = *relative_frame(nodes);  // world = relative here
  // Predicted at the truth: the truth's flags. Predicted with node 2 moved below the wall:
  // every link LOS, whatever the truth was.
  const Measurements at_truth = with_predicted_los(r, nodes, frame, wall);
  for (std::size_t l = 0; l < truth.size(); ++l) EXPECT_EQ(at_truth.links[l].los, truth[l].los);
  Points moved = nodes;
  moved.col(2) << 10, 1;
  const Measurements elsewhere = with_predicted_los(r, moved, frame, wall);
  for (const Link& l : elsewhere.links) EXPECT_TRUE(l.los);
  // A radio's own report wins over the prediction.
  r.links[0].reported_los = false;
  EXPECT_FALSE(with_predicted_los(r, moved, frame, wall).links[0].los);
  EXPECT_FALSE(with_predicted_los(r, moved, frame, {}).links[0].los);
  EXPECT_TRUE(with_predicted_los(r, moved, frame, {}).links[1].los);
}

}  // namespace
}  // namespace skein
