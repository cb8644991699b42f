// The ml and ekf estimators of the closed loop (ekf.h, ml.h) and the posterior CRLB beside the
// EKF (bounds/posterior_crlb.h).
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "estimation/bound_ratio.h"
#include "estimation/paper_launch.h"
#include "skein/bounds/posterior_crlb.h"
#include "skein/estimation/ekf.h"
#include "skein/estimation/estimator.h"
#include "skein/estimation/ml.h"
#include "skein/io/scenario.h"
#include "skein/core/frame.h"
#include "skein/sensing/measurement.h"
#include "skein/sim/simulator.h"
#include "test_util.h"

namespace skein {
namespace {

std::string fmt_ratio(double lo, double hi) { return std::to_string(lo) + ".." + std::to_string(hi); }

/// Mean of v over [from, to).
double mean(const std::vector<double>& v, std::size_t from, std::size_t to) {
  double acc = 0.0;
  for (std::size_t k = from; k < to; ++k) acc += v[k];
  return acc / static_cast<double>(to - from);
}

// The tracker's Monte Carlo RMSE stays above its posterior CRLB (within 3 Monte Carlo
// standard errors, measured from the spread over trials) and within 1.5× of it in LOS, once
// the initial transient (the snapshot ML start, flip ambiguities of the 2 m launch grid) is
// over: every 10th step from k = 300 on, the swarm spreading out to the 45 m circle.
TEST(EkfMonteCarlo, RmseBetweenThePosteriorCrlbAndOneAndAHalfTimesIt) {
  for (SensingModel m : {SensingModel::ranging, SensingModel::bearing}) {
    Scenario s = test::load_shipped("paper-formation-los");  // guarded, σ_a = 0.05 m by default
    s.sensing.model = m;
    s.simulation.estimator = EstimatorKind::ekf;
    s.simulation.trials = 60;
    s.simulation.steps = 700;
    SCOPED_TRACE(to_string(m));
    const SimulationResult r = simulate(s);
    const test::BoundRatio ratio = test::expect_near_the_bound(r, 300, 1.5);
    RecordProperty(std::string("ratio_range_") + to_string(m), fmt_ratio(ratio.low, ratio.high));
    EXPECT_EQ(r.separation_violations, 0);
  }
}

// Time-of-flight ranging (docs/model.md, test::paper_time_of_flight), gaussian, heavy-tailed
// (Student-t) and with a positive excess: the same bounds, and a NEES per coordinate within 10 % of 1.
TEST(EkfMonteCarlo, TimeOfFlightRmseBetweenThePosteriorCrlbAndOneAndAHalfTimesIt) {
  for (RangingNoise noise : {RangingNoise::gaussian, RangingNoise::student_t, RangingNoise::excess}) {
    SCOPED_TRACE(to_string(noise));
    const SimulationResult r = simulate(test::paper_time_of_flight(EstimatorKind::ekf, 500, noise));
    const test::BoundRatio ratio = test::expect_near_the_bound(r, 100, 1.5);
    EXPECT_NEAR(test::mean_nees(r, 100), 1.0, 0.1);  // the covariance it claims is its error's
    RecordProperty(std::string("ratio_range_") + to_string(noise), fmt_ratio(ratio.low, ratio.high));
    EXPECT_EQ(r.separation_violations, 0);
  }
}

// A weak heading: 100 UAVs from a 5 m grid whose UAV 1 is 5 m from the user (swarm-1000's
// layout, a tenth of it), so that one snapshot fixes the frame's heading to tens of degrees
// and UAV 1's actuation error turns the frame by 0.6° a step. Past the launch window the
// filter must follow the heading as its bound does. The ratio is that of the trials' RMSE, heavy-tailed over trials (a few turn the
// frame most), so the test holds every step under 2× and the RMS over the steps under 1.75×.
TEST(EkfMonteCarlo, RmseNearTheBoundWhenTheFramesHeadingIsWeak) {
  Scenario s = test::load_shipped("swarm-1000");
  s.start = grid_formation(Vec::Zero(2), 5.0, 100, 10);
  s.target = grid_formation(Vec::Zero(2), 6.0, 100, 10);
  s.reference_rule = ReferenceRule::given;  // UAV 1 as listed, not the file's `auto`
  s.simulation.estimator = EstimatorKind::ekf;
  s.simulation.trials = 20;
  s.simulation.steps = 80;
  const SimulationResult r = simulate(s);
  ASSERT_EQ(r.bound_rmse_m.size(), r.estimation_rmse_m.size());
  double worst = 0.0, error2 = 0.0, bound2 = 0.0;
  for (std::size_t k = static_cast<std::size_t>(EkfOptions{}.launch_epochs); k < r.bound_rmse_m.size(); ++k) {
    EXPECT_LT(r.estimation_rmse_m[k], 2.0 * r.bound_rmse_m[k]) << "k = " << k;
    worst = std::max(worst, r.estimation_rmse_m[k] / r.bound_rmse_m[k]);
    error2 += r.estimation_rmse_m[k] * r.estimation_rmse_m[k];
    bound2 += r.bound_rmse_m[k] * r.bound_rmse_m[k];
  }
  EXPECT_LT(std::sqrt(error2 / bound2), 1.75);
  RecordProperty("worst_ratio", std::to_string(worst));
  RecordProperty("rms_ratio", std::to_string(std::sqrt(error2 / bound2)));
}

// The sparse path's launch: each update of the first `launch_epochs` linearized at the
// launch formation moved by the commands. On the paper's ranging LOS formation (σ_a = 0,
// where the plain filter keeps the launch's error for the whole run) the sparse filter is
// within 1.5× of its bound at every step; without it (launch_epochs = 0) it is several
// times the bound from k ≈ 10 on and this test fails.
TEST(EkfSparseMonteCarlo, ItsLaunchAtTheReckoningKeepsItNearTheBound) {
  test::fly_paper_launch(EstimatorKind::ekf, [](const Scenario& sc) -> std::unique_ptr<Estimator> {
    EkfOptions o;
    o.solver = LinearSolver::sparse;
    o.actuation_noise_m = sc.control.actuation_noise_m;
    return std::make_unique<EkfEstimator>(SensorModel::from(sc.sensing), sc.obstacles, o);
  });
}

// Told a launch formation 3 m off in every UAV, the sparse filter's first step refutes it
// and the filter starts from the snapshot ML instead, ending the launch as near the truth as
// when it was told the truth (linearized at the wrong reckoning it ends twice as far).
TEST(EkfSparseMonteCarlo, ItsLaunchDoesNotLinearizeAtALaunchFormationTheMeasurementsRefute) {
  Points truth(2, 10);
  truth << 0, 8, 4, 12, -4, 16, 0, 8, 20, -6,
           0, 0, 6, 5, 3, -7, -9, 14, 4, 12;
  const RelativeFrame frame = *relative_frame(truth);
  Sensing sensing;
  sensing.model = SensingModel::hybrid;
  const SensorModel model = SensorModel::from(sensing);
  std::mt19937_64 off(5);
  std::normal_distribution<double> unit(0.0, 1.0);
  Points wrong = truth;
  for (int c = 2; c < wrong.cols(); ++c) {
    const Eigen::Vector2d d(unit(off), unit(off));
    wrong.col(c) += 3.0 * d.normalized();
  }
  auto launch_error = [&](const Points& told) {
    EkfOptions opt;
    opt.solver = LinearSolver::sparse;
    EkfEstimator ekf(model, {}, opt);
    ekf.reset(told);
    std::mt19937_64 rng(11);
    Received r;
    Points est;
    for (int k = 0; k < opt.launch_epochs; ++k) {
      receive(measure(truth, all_links(truth, {}), model, rng), r);
      est = ekf.estimate({r, truth.leftCols(2), frame});
    }
    return std::sqrt((est - truth).rightCols(truth.cols() - 2).squaredNorm() / static_cast<double>(truth.cols() - 2));
  };
  const double told_truth = launch_error(truth), told_wrong = launch_error(wrong);
  RecordProperty("rmse", std::to_string(told_wrong) + " vs " + std::to_string(told_truth));
  EXPECT_LT(told_wrong, 1.2 * told_truth + 0.01);
}

// The launch at the reckoning reports what the first epoch's links leave unfixed, as the
// Gauss–Newton update does: a UAV no link of the first epoch mentions.
TEST(EkfSparse, ItsLaunchReportsAUavTheFirstLinksCannotFix) {
  Points nodes(2, 5);
  nodes << 0, 20, 10, -10, 5, 0, 0, 15, 12, -14;
  const RelativeFrame frame = *relative_frame(nodes);
  const SensorModel model = SensorModel::from(Sensing{});
  EkfOptions opt;
  opt.solver = LinearSolver::sparse;
  EkfEstimator ekf(model, {}, opt);
  ekf.reset(nodes);
  std::vector<Link> links;
  for (const Link& l : all_links(nodes, {}))
    if (l.i != 4 && l.j != 4) links.push_back(l);
  std::mt19937_64 rng(3);
  Received r;
  receive(measure(nodes, links, model, rng), r);
  EstimateInfo info;
  const Points est = ekf.estimate({r, nodes.leftCols(2), frame}, &info);
  EXPECT_TRUE(info.unobservable);
  EXPECT_TRUE(est.allFinite());
  receive(measure(nodes, all_links(nodes, {}), model, rng), r);
  ekf.estimate({r, nodes.leftCols(2), frame}, &info);
  EXPECT_FALSE(info.unobservable);
}

TEST(Ekf, AUavWithoutLinksIsCarriedByThePredictionAndItsCovarianceGrows) {
  for (LinearSolver solver : {LinearSolver::dense, LinearSolver::sparse}) {
    SCOPED_TRACE(solver == LinearSolver::dense ? "dense" : "sparse");
  Points nodes(2, 5);
  nodes << 0, 20, 10, -10, 5, 0, 0, 15, 12, -14;
  const RelativeFrame frame = *relative_frame(nodes);
  Sensing sensing;
  const SensorModel model = SensorModel::from(sensing);
  EkfOptions opt;
  opt.actuation_noise_m = 0.5;  // Q large enough to see the growth within a few steps
  opt.solver = solver;
  opt.launch_epochs = 0;  // the filter's own prediction, from the second epoch on
  EkfEstimator ekf(model, {}, opt);
  ekf.reset(nodes);
  std::mt19937_64 rng(3);
  const Points known = nodes.leftCols(2);
  Measurements z = measure(nodes, all_links(nodes, {}), model, rng);
  Received r;
  receive(z, r);
  EstimateInfo info;
  ekf.estimate({r, known, frame}, &info);
  // Next step: UAV 4 (node 4) is out of reach — no link mentions it.
  Points commands = Points::Zero(2, 4);
  commands.col(3) << 0.1, 0.0;
  const Points before = ekf.estimate({r, known, frame});  // a plain step
  const double var_before = ekf.node_covariance(4)(0, 0);
  Measurements cut;
  for (std::size_t l = 0; l < z.links.size(); ++l)
    if (z.links[l].i != 4 && z.links[l].j != 4) cut.links.push_back(z.links[l]);
  cut = measure(nodes, cut.links, model, rng);
  receive(cut, r);
  const Points after = ekf.estimate({r, known, frame, &commands}, &info);
  EXPECT_TRUE(info.unobservable);
  EXPECT_TRUE(after.allFinite());
  // Kept out of reach for 30 more steps (holding): its variance grows by Q each step once
  // the correlations with the measured UAVs are used up; the others' does not.
  const double var_cut = ekf.node_covariance(4)(0, 0);
  for (int k = 0; k < 30; ++k) {
    cut = measure(nodes, cut.links, model, rng);
    receive(cut, r);
    ekf.estimate({r, known, frame}, &info);
    EXPECT_TRUE(info.unobservable);
  }
  EXPECT_GT(ekf.node_covariance(4)(0, 0), var_cut + 10 * 0.5 * 0.5);
  EXPECT_LT(ekf.node_covariance(2)(0, 0), var_cut);
  // Carried by the prediction (moved by its command; the others' update reaches it only
  // through their correlation), and its variance grows by Q instead of shrinking.
  EXPECT_LT((after.col(4) - (before.col(4) + commands.col(3))).norm(), 3.0 * std::sqrt(var_before));
  EXPECT_EQ(ekf.sparse(), solver == LinearSolver::sparse);
  }
}

// ---------------------------------------------------------------------------------------
// The sparse information filter (range-limited swarms) against the exact dense one. A
// jittered 5 m grid measured within `range`; UAVs 2..N random-walk with σ_a (the filter's
// process model; UAV 1 holds, so the frame does not turn), or all contract toward the user by
// `shrink` per step, commanded (so the prediction knows it) — pairs close in and the pattern
// must be chosen again.
struct Tracked {
  double rmse = 0.0;        ///< over UAVs 2..N, trials, the last `tail` steps [m]
  double bound = 0.0;       ///< √(mean tr bound / unknown-UAVs) over the same
  double claimed = 0.0;     ///< √(mean tr of the filter's own node covariances)
  int choices = 0;          ///< pattern choices of the last trial (sparse)
};

Tracked track(LinearSolver solver, SensingModel m, int n, double range, int steps, int trials, double shrink = 0.0,
              int dim = 2) {
  Sensing sensing;
  sensing.model = m;
  sensing.max_range_m = range;
  const SensorModel model = SensorModel::from(sensing);
  const int tail = steps / 4;
  double err = 0.0, bound = 0.0, claimed = 0.0;
  int samples = 0;
  Tracked out;
  for (int t = 0; t < trials; ++t) {
    std::mt19937_64 g(100 + t), rng(7 + t), walk(9 + t);
    std::uniform_real_distribution<double> jitter(-1.5, 1.5);
    std::normal_distribution<double> w(0.0, 0.05);
    const int side = static_cast<int>(std::ceil(std::sqrt(n + 1.0)));
    Points p = Points::Zero(dim, n + 1);
    for (int k = 0; k <= n; ++k) {
      p(0, k) = 5.0 * (k % side) + (k ? jitter(g) : 0.0);
      p(1, k) = 5.0 * (k / side) + (k ? jitter(g) : 0.0);
      if (dim == 3) p(2, k) = k ? 2.0 * jitter(g) : 0.0;  // a layer ±3 m thick
    }
    p.colwise() -= Vec(p.col(0));
    Points truth = relative_frame(p)->to_relative(p);
    const RelativeFrame frame = *relative_frame(truth);
    EkfOptions o;
    o.solver = solver;
    o.launch_epochs = 0;  // the two filters' recursions, side by side from the snapshot
    EkfEstimator ekf(model, {}, o);
    ekf.reset(truth);
    // The bound beside it, on the same storage (the sparse one is the projected recursion).
    PosteriorCrlbOptions bo;
    bo.solver = solver == LinearSolver::sparse ? LinearSolver::sparse : LinearSolver::dense;
    PosteriorCrlb pcrlb(model, bo);
    Received r;
    Points commands = Points::Zero(dim, n);
    for (int k = 0; k < steps; ++k) {
      if (k > 0) {
        // Shrinking keeps UAV 1 on the x-axis (a radial move): the frame's heading is kept.
        commands = -shrink * truth.rightCols(n);
        truth.rightCols(n) += commands;
        for (int c = 2; c <= n; ++c)
          for (int d = 0; d < dim; ++d) truth(d, c) += w(walk);
      }
      const std::vector<Link> links = links_within(truth, {}, range);
      const Measurements z = measure(truth, links, model, rng);
      receive(z, r);
      const Points known = truth.leftCols(2);
      const Points est = ekf.estimate({r, known, frame, k > 0 ? &commands : nullptr});
      const double bound_trace = pcrlb.update(truth, links);
      if (k < steps - tail) continue;
      for (int c = 2; c <= n; ++c) {
        err += (est.col(c) - truth.col(c)).squaredNorm();
        claimed += ekf.node_covariance(c).trace();
      }
      bound += bound_trace;
      ++samples;
    }
    out.choices = ekf.pattern_choices();
    EXPECT_EQ(ekf.sparse(), solver == LinearSolver::sparse);
    EXPECT_EQ(pcrlb.sparse(), solver == LinearSolver::sparse);
  }
  out.rmse = std::sqrt(err / (samples * (n - 1)));
  out.bound = std::sqrt(bound / (samples * (n - 1)));
  out.claimed = std::sqrt(claimed / (samples * (n - 1)));
  return out;
}

// Each prediction of the sparse filter keeps the covariance exactly on the pattern and drops
// the conditional dependence off it; measured against the exact filter on the same draws:
// the error and the bound agree to a few per cent (the test records both RMSEs).
TEST(EkfSparseMonteCarlo, TracksAsTheExactFilterDoes) {
  for (SensingModel m : {SensingModel::hybrid, SensingModel::ranging}) {
    SCOPED_TRACE(to_string(m));
    const Tracked dense = track(LinearSolver::dense, m, 90, 15.0, 40, 3);
    const Tracked sparse = track(LinearSolver::sparse, m, 90, 15.0, 40, 3);
    EXPECT_NEAR(sparse.rmse / dense.rmse, 1.0, 0.1);
    EXPECT_NEAR(sparse.bound / dense.bound, 1.0, 0.03);
    EXPECT_EQ(sparse.choices, 1);  // a random walk of 5 cm never closes a pair in by 2 m
    RecordProperty(std::string("rmse_") + to_string(m), std::to_string(sparse.rmse) + " vs " + std::to_string(dense.rmse));
  }
}

// 3-D (azimuth and elevation with the ranges; UAV 2 in the xy-plane, the gauge's partly free
// node): the same agreement.
TEST(EkfSparseMonteCarlo, TracksAsTheExactFilterDoesIn3d) {
  const Tracked dense = track(LinearSolver::dense, SensingModel::hybrid, 90, 15.0, 30, 2, 0.0, 3);
  const Tracked sparse = track(LinearSolver::sparse, SensingModel::hybrid, 90, 15.0, 30, 2, 0.0, 3);
  EXPECT_NEAR(sparse.rmse / dense.rmse, 1.0, 0.1);
  EXPECT_NEAR(sparse.bound / dense.bound, 1.0, 0.03);
  RecordProperty("rmse", std::to_string(sparse.rmse) + " vs " + std::to_string(dense.rmse));
  RecordProperty("bound", std::to_string(sparse.bound) + " vs " + std::to_string(dense.bound));
}

// Hybrid sensing (the well-conditioned case): the covariance the sparse filter claims for its
// UAVs matches its actual error (consistency), and the error is near the bound.
TEST(EkfSparseMonteCarlo, ClaimsTheCovarianceItHas) {
  const Tracked sparse = track(LinearSolver::sparse, SensingModel::hybrid, 90, 15.0, 40, 3);
  EXPECT_NEAR(sparse.rmse / sparse.claimed, 1.0, 0.15);
  EXPECT_LT(sparse.rmse, 1.3 * sparse.bound);
  EXPECT_GT(sparse.rmse, 0.9 * sparse.bound);
}

// A contracting swarm: pairs come within range that were beyond it plus the margin, the
// pattern is chosen again (the information moved onto it through a factor holding both), and
// the filter tracks as the exact one does.
TEST(EkfSparseMonteCarlo, ChoosesItsPatternAgainWhenPairsCloseIn) {
  const Tracked dense = track(LinearSolver::dense, SensingModel::hybrid, 200, 8.0, 40, 2, 0.01);
  const Tracked sparse = track(LinearSolver::sparse, SensingModel::hybrid, 200, 8.0, 40, 2, 0.01);
  EXPECT_GT(sparse.choices, 1);
  RecordProperty("choices", sparse.choices);
  RecordProperty("rmse", std::to_string(sparse.rmse) + " vs " + std::to_string(dense.rmse));
  EXPECT_NEAR(sparse.rmse / dense.rmse, 1.0, 0.15);
  EXPECT_NEAR(sparse.bound / dense.bound, 1.0, 0.05);
}

// Bearings at the paper's noise: the snapshot ML in the loop has the error of the CRLB draw
// (the paper model). (Ranging at the paper's σ0 = 0.39 is another story: the snapshot ML is
// 1.7–2× the bound there and biased short — see the localizer's efficiency test and the notes.)
TEST(MlEstimatorMonteCarlo, InTheLoopTheEstimationErrorIsNearTheSnapshotBound) {
  Scenario s = test::load_shipped("paper-formation-los");
  s.sensing.model = SensingModel::bearing;
  s.simulation.estimator = EstimatorKind::ml;
  s.simulation.trials = 10;
  s.simulation.steps = 100;
  const SimulationResult r = simulate(s);
  for (double e : r.estimation_rmse_m) EXPECT_TRUE(std::isfinite(e));
  EXPECT_EQ(r.separation_violations, 0);
  // Same trials with the paper model: its estimation error is the CRLB draw itself.
  Scenario c = s;
  c.simulation.estimator = EstimatorKind::paper;
  const SimulationResult rc = simulate(c);
  const double ml = mean(r.estimation_rmse_m, 0, 100), crlb = mean(rc.estimation_rmse_m, 0, 100);
  EXPECT_LT(ml, 1.5 * crlb);
  EXPECT_GT(ml, 0.7 * crlb);
}

// Asked for, the ML estimator keeps κ at its estimate: each node's block is the anchor-free
// CRLB's κ_i evaluated at the estimate (with the links' predicted flags, all LOS here).
TEST(MlEstimator, CovarianceIsTheCrlbAtTheEstimate) {
  Points nodes(2, 6);
  nodes << 0, 20, 10, -10, 5, 15, 0, 0, 15, 12, -14, -9;
  const RelativeFrame frame = *relative_frame(nodes);
  Sensing sensing;
  sensing.model = SensingModel::hybrid;
  const SensorModel model = SensorModel::from(sensing);
  MlOptions o;
  o.covariance = true;
  MlEstimator ml(model, {}, o);
  ml.reset(nodes);
  EXPECT_EQ(ml.node_covariance(3).size(), 0);  // before any estimate
  std::mt19937_64 rng(5);
  const std::vector<Link> links = all_links(nodes, {});
  Received r;
  receive(measure(nodes, links, model, rng), r);
  const Points known = nodes.leftCols(2);
  const Points est = ml.estimate({r, known, frame});
  const CrlbResult at_estimate = anchor_free_crlb(est, links, model);
  for (const UavBound& b : at_estimate.uavs)
    EXPECT_TRUE(ml.node_covariance(b.id).isApprox(b.covariance, 1e-6)) << "UAV " << b.id;
  EXPECT_EQ(ml.node_covariance(0).norm(), 0.0);  // the user is known
  MlEstimator plain(model, {});
  plain.reset(nodes);
  plain.estimate({r, known, frame});
  EXPECT_EQ(plain.node_covariance(3).size(), 0);  // not asked for
}

}  // namespace
}  // namespace skein
