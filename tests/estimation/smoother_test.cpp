// The fixed-lag smoother (estimation/smoother.h) and the residuals it shares with the EKF
// (src/estimation/residuals.h).
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "estimation/bound_ratio.h"
#include "estimation/residuals.h"
#include "skein/bounds/crlb.h"
#include "skein/estimation/ekf.h"
#include "skein/estimation/smoother.h"
#include "skein/sim/simulator.h"
#include "test_util.h"

namespace skein {
namespace {

/// A 2-D swarm of 6 nodes (user at the origin, UAV 1 on +x) and one draw of all its pairs.
struct Snapshot {
  Points nodes;
  Measurements z;
  Gauge gauge;
};

Snapshot snapshot(const SensorModel& model, std::uint64_t seed) {
  Snapshot s;
  s.nodes.resize(2, 6);
  s.nodes << 0, 4, 1, 6, -3, 2,  //
      0, 0, 5, 4, 2, -4;
  std::mt19937_64 rng(seed);
  s.z = measure(s.nodes, all_links(s.nodes, {}), model, rng);
  s.gauge = Gauge::anchor_free(2, 6);
  return s;
}

/// The residuals' cost at `nodes`, σ of the reference form at `reference`.
double cost_at(const Snapshot& s, const Points& nodes, const Points& reference, const SensorModel& model,
               bool likelihood) {
  double cost = 0.0;
  ResidualForm form;
  form.likelihood = likelihood;
  form.cost = &cost;
  Eigen::MatrixXd a;
  Eigen::VectorXd b;
  std::vector<Eigen::MatrixXd> own;
  normal_equations(nodes, reference, s.z, model, s.gauge, 1e300, nullptr, a, b, own, form);
  return cost;
}

// b = −∇cost (central differences) in both forms; in the likelihood form Hᵀ H is the Fisher
// information of the bound (crlb.h, ξ = 1), and the cost is −Λ of measurement.h up to a constant.
TEST(Residuals, LikelihoodFormIsTheGradientAndFisherOfTheGaussianLaw) {
  for (SensingModel m : {SensingModel::ranging, SensingModel::hybrid}) {
    Sensing sensing;
    sensing.model = m;
    const SensorModel model = SensorModel::from(sensing);
    const Snapshot s = snapshot(model, 3);
    Points at = s.nodes;
    at(0, 3) += 0.4;  // away from the truth: a non-zero gradient
    at(1, 5) -= 0.3;
    for (bool likelihood : {false, true}) {
      SCOPED_TRACE(std::string(to_string(m)) + (likelihood ? " likelihood" : " reference"));
      ResidualForm form;
      form.likelihood = likelihood;
      Eigen::MatrixXd a;
      Eigen::VectorXd b;
      std::vector<Eigen::MatrixXd> own;
      normal_equations(at, at, s.z, model, s.gauge, 1e300, nullptr, a, b, own, form);
      const Eigen::VectorXd theta = pack(at, s.gauge);
      for (int k = 0; k < s.gauge.size; ++k) {
        const double h = 1e-6;
        Points plus = at, minus = at;
        Eigen::VectorXd t = theta;
        t[k] += h;
        unpack(t, s.gauge, plus);
        t[k] -= 2 * h;
        unpack(t, s.gauge, minus);
        // The reference form holds σ at `reference`: differentiate with it fixed.
        const double numeric =
            -(cost_at(s, plus, at, model, likelihood) - cost_at(s, minus, at, model, likelihood)) / (2 * h);
        EXPECT_NEAR(b[k], numeric, 1e-5 * std::max(1.0, std::abs(numeric))) << "coordinate " << k;
      }
      if (likelihood) {
        const Eigen::MatrixXd fisher = fisher_information(at, s.z.links, model, s.gauge);
        EXPECT_LT((a - fisher).norm(), 1e-9 * fisher.norm());
        // The cost differs from −Λ by a constant: compare two positions.
        const double d_cost = cost_at(s, at, at, model, true) - cost_at(s, s.nodes, s.nodes, model, true);
        const double d_loglik = log_likelihood(s.z, s.nodes, model) - log_likelihood(s.z, at, model);
        EXPECT_NEAR(d_cost, d_loglik, 1e-9 * std::max(1.0, std::abs(d_loglik)));
      }
    }
  }
}

// The likelihood form's cost is −Λ up to a constant also where a link's −ln f (up to that
// constant, (z − d)²/(2σ0²d²) + ln d) is negative: links shorter than 1 m that fit their
// ranges. A swarm a tenth of the snapshot's size, its ranges the exact distances.
TEST(Residuals, LikelihoodCostIsMinusTheLogLikelihoodOnShortLinks) {
  const SensorModel model = SensorModel::from(Sensing{});
  Snapshot s = snapshot(model, 3);
  s.nodes *= 0.1;
  for (std::size_t l = 0; l < s.z.links.size(); ++l)
    s.z.range[static_cast<Eigen::Index>(l)] = (s.nodes.col(s.z.links[l].i) - s.nodes.col(s.z.links[l].j)).norm();
  Points at = s.nodes;
  at(0, 3) += 0.02;
  at(1, 5) -= 0.03;
  const double d_cost = cost_at(s, at, at, model, true) - cost_at(s, s.nodes, s.nodes, model, true);
  const double d_loglik = log_likelihood(s.z, s.nodes, model) - log_likelihood(s.z, at, model);
  EXPECT_NEAR(d_cost, d_loglik, 1e-9 * std::max(1.0, std::abs(d_loglik)));
}

// The gaussian law draws ranges z ≤ 0 at times, and they are its readings: the normal
// equations keep them (Hᵀ H is the whole Fisher information). ln z leaves no room for them
// under the lognormal law, which never draws one: there such a range is left out.
TEST(Residuals, ReadEveryRangeTheGaussianLawDraws) {
  for (RangingNoise noise : {RangingNoise::gaussian, RangingNoise::lognormal}) {
    SCOPED_TRACE(to_string(noise));
    Sensing sensing;
    sensing.model = SensingModel::ranging;
    sensing.ranging.noise = noise;
    const SensorModel model = SensorModel::from(sensing);
    Snapshot s = snapshot(model, 3);
    // The information with one range at −0.5 m, and with that range missing (NaN).
    auto information = [&](double range) {
      s.z.range[4] = range;
      ResidualForm form;
      form.likelihood = true;
      Eigen::MatrixXd a;
      Eigen::VectorXd b;
      std::vector<Eigen::MatrixXd> own;
      normal_equations(s.nodes, s.nodes, s.z, model, s.gauge, kNoGate, nullptr, a, b, own, form);
      EXPECT_TRUE(b.allFinite());
      return a;
    };
    const Eigen::MatrixXd negative = information(-0.5);
    const Eigen::MatrixXd missing = information(std::numeric_limits<double>::quiet_NaN());
    if (noise == RangingNoise::gaussian) {
      const Eigen::MatrixXd fisher = fisher_information(s.nodes, s.z.links, model, s.gauge);
      EXPECT_LT((negative - fisher).norm(), 1e-9 * fisher.norm());
      EXPECT_GT((negative - missing).norm(), 1e-3 * fisher.norm());
    } else {
      EXPECT_EQ(negative, missing);
    }
  }
}

// The Fisher information is the expected Hessian of the cost: a Monte Carlo over draws of z of
// the numerical Hessian of the likelihood form's cost at the truth.
TEST(ResidualsMonteCarlo, FisherIsTheExpectedHessianOfTheLikelihoodForm) {
  Sensing sensing;
  const SensorModel model = SensorModel::from(sensing);
  const Snapshot base = snapshot(model, 1);
  const Eigen::VectorXd theta = pack(base.nodes, base.gauge);
  const int n = base.gauge.size;
  Eigen::MatrixXd mean = Eigen::MatrixXd::Zero(n, n);
  constexpr int kDraws = 4000;
  for (int draw = 0; draw < kDraws; ++draw) {
    const Snapshot s = snapshot(model, 100 + draw);
    auto gradient = [&](const Eigen::VectorXd& t) {
      Points p = s.nodes;
      unpack(t, s.gauge, p);
      ResidualForm form;
      form.likelihood = true;
      Eigen::MatrixXd a;
      Eigen::VectorXd b;
      std::vector<Eigen::MatrixXd> own;
      normal_equations(p, p, s.z, model, s.gauge, 1e300, nullptr, a, b, own, form);
      return Eigen::VectorXd(-b);
    };
    for (int k = 0; k < n; ++k) {
      Eigen::VectorXd plus = theta, minus = theta;
      plus[k] += 1e-5;
      minus[k] -= 1e-5;
      mean.col(k) += (gradient(plus) - gradient(minus)) / 2e-5;
    }
  }
  mean /= kDraws;
  const Eigen::MatrixXd fisher = fisher_information(base.nodes, base.z.links, model, base.gauge);
  EXPECT_LT((mean - fisher).norm(), 0.05 * fisher.norm()) << "mean Hessian\n" << mean << "\nFisher\n" << fisher;
}

/// Fisher scoring on one range d between the user and UAV 2 on the x axis (its x alone
/// moved) from M draws z = d_true (1 + σ ε), every link flagged `los`; `reference` keeps all
/// links in the reference form (at d_true). Returns the fitted d.
double fit_one_range(const SensorModel& model, double sigma_true, bool los, bool reference) {
  constexpr int kDraws = 20000;
  constexpr double kTrue = 20.0;
  std::mt19937_64 rng(11);
  std::normal_distribution<double> eps;
  Measurements z;
  z.links.assign(kDraws, Link{0, 2, los});
  z.range.resize(kDraws);
  for (int k = 0; k < kDraws; ++k) z.range[k] = kTrue * (1.0 + sigma_true * eps(rng));
  const std::vector<char> all(kDraws, 1);
  const Gauge gauge = Gauge::anchor_free(2, 3);
  Points nodes = Points::Zero(2, 3);
  nodes(0, 1) = 5.0;  // UAV 1, known
  Points at = nodes;
  nodes(0, 2) = 15.0;
  at(0, 2) = kTrue;
  ResidualForm form;
  form.likelihood = true;
  if (reference) form.reference_links = &all;
  const int x = gauge.offset[2];
  for (int it = 0; it < 50; ++it) {
    Eigen::MatrixXd a;
    Eigen::VectorXd b;
    std::vector<Eigen::MatrixXd> own;
    normal_equations(nodes, at, z, model, gauge, 1e300, nullptr, a, b, own, form);
    nodes(0, 2) += b[x] / a(x, x);
  }
  return nodes(0, 2);
}

// The exact likelihood is biased by a wrong σ0 (a NLOS range taken as LOS, and the reverse) as
// residuals.h states: its stationary point x = d/d_true solves s² x² + x − 1 − σ² = 0; the
// reference form is not. (σ0 = 0.18 / 0.32: few draws z ≤ 0, which every estimator drops —
// at σ0 = 0.64 they are 6 % and lengthen the mean of the rest by 8 %, in either form.)
TEST(ResidualsMonteCarlo, ExactLikelihoodIsBiasedByAWrongSigmaAndTheReferenceFormIsNot) {
  Sensing sensing;
  sensing.ranging.sigma_sh_db = 2.0;
  sensing.ranging.nlos_bias_db = 1.5;
  sensing.ranging.path_loss_exponent = 2.5;
  const SensorModel model = SensorModel::from(sensing);
  for (bool truly_los : {true, false}) {
    const double sigma = model.spread(truly_los).relative, s = model.spread(!truly_los).relative;  // flagged the other way
    const double expected = (-1.0 + std::sqrt(1.0 + 4.0 * s * s * (1.0 + sigma * sigma))) / (2.0 * s * s);
    SCOPED_TRACE(truly_los ? "LOS taken as NLOS" : "NLOS taken as LOS");
    const double se = 20.0 * sigma / std::sqrt(20000.0);  // the mean's standard error [m]
    EXPECT_NEAR(fit_one_range(model, sigma, truly_los, false), 20.0, 4 * se);  // flagged right
    EXPECT_NEAR(fit_one_range(model, sigma, !truly_los, false), 20.0 * expected, 4 * se);
    EXPECT_GT(std::abs(expected - 1.0), 0.05);
    EXPECT_NEAR(fit_one_range(model, sigma, !truly_los, true), 20.0, 4 * se);
  }
}

TEST(Smoother, RejectsBadOptions) {
  const SensorModel model = SensorModel::from(Sensing{});
  SmootherOptions o;
  o.lag = 0;
  EXPECT_THROW(SmootherEstimator(model, {}, o), std::invalid_argument);
  o = {};
  o.iterations = 0;
  EXPECT_THROW(SmootherEstimator(model, {}, o), std::invalid_argument);
  o = {};
  o.actuation_noise_m = -1;
  EXPECT_THROW(SmootherEstimator(model, {}, o), std::invalid_argument);
  o = {};
  o.relinearize = -1;
  EXPECT_THROW(SmootherEstimator(model, {}, o), std::invalid_argument);
  o = {};
  o.settled = std::nan("");
  EXPECT_THROW(SmootherEstimator(model, {}, o), std::invalid_argument);
  EXPECT_NO_THROW(SmootherEstimator(model, {}, SmootherOptions{}));
}

TEST(Smoother, ScenarioNamesIt) {
  Scenario s = test::load_shipped("paper-formation-los");
  EXPECT_EQ(parse_estimator("smoother", "f", "k"), EstimatorKind::smoother);
  EXPECT_STREQ(to_string(EstimatorKind::smoother), "smoother");
  EXPECT_TRUE(tracks(EstimatorKind::smoother));
  s.simulation.estimator = EstimatorKind::smoother;
  EXPECT_NE(dynamic_cast<SmootherEstimator*>(make_estimator(s).get()), nullptr);
}

// The window holds at most `lag` epochs, the covariance is the newest epoch's and finite.
TEST(Smoother, WindowAndCovariance) {
  Scenario s = test::load_shipped("paper-formation-los");
  s.simulation.estimator = EstimatorKind::smoother;
  SmootherOptions o;
  o.lag = 5;
  auto smoother = std::make_unique<SmootherEstimator>(SensorModel::from(s.sensing), s.obstacles, o);
  SmootherEstimator* raw = smoother.get();
  ClosedLoop loop(s, 0, std::move(smoother));
  EXPECT_EQ(raw->window(), 1);
  for (int k = 0; k < 12; ++k) loop.step();
  EXPECT_EQ(raw->window(), 5);
  const Eigen::MatrixXd& p = raw->covariance();
  ASSERT_EQ(p.rows(), 2 * (s.uav_count() - 1));
  EXPECT_TRUE(p.allFinite());
  EXPECT_GT(p.diagonal().minCoeff(), 0.0);
  EXPECT_TRUE(raw->node_covariance(1).isZero());  // UAV 1 is known
  EXPECT_GT(raw->node_covariance(3).trace(), 0.0);
}

// The EKF's launch is the smoother's window: over the first `launch_epochs` epochs the two
// estimators give the same estimates and covariance on the same trial; then the filter runs
// on from the window's newest epoch (and the smoother, its window full, goes its own way).
TEST(EkfLaunch, IsTheSmoothersWindowThenTheFilterTakesOver) {
  for (SensingModel m : {SensingModel::ranging, SensingModel::bearing}) {
    SCOPED_TRACE(to_string(m));
    Scenario s = test::load_shipped("paper-formation-los");
    s.sensing.model = m;
    const SensorModel model = SensorModel::from(s.sensing);
    constexpr int kLaunch = 6;
    EkfOptions eo;
    eo.launch_epochs = kLaunch;
    eo.actuation_noise_m = s.control.actuation_noise_m;
    SmootherOptions so;
    so.lag = kLaunch;
    so.iterations = eo.iterations;
    so.actuation_noise_m = s.control.actuation_noise_m;
    auto ekf = std::make_unique<EkfEstimator>(model, s.obstacles, eo);
    auto smoother = std::make_unique<SmootherEstimator>(model, s.obstacles, so);
    EkfEstimator* e = ekf.get();
    SmootherEstimator* w = smoother.get();
    ClosedLoop a(s, 0, std::move(ekf)), b(s, 0, std::move(smoother));
    for (int k = 1; k < kLaunch; ++k) {  // the loop estimated epoch 0 on construction
      a.step();
      b.step();
    }
    EXPECT_EQ((a.estimate() - b.estimate()).cwiseAbs().maxCoeff(), 0.0);
    ASSERT_EQ(e->covariance().rows(), w->covariance().rows());
    EXPECT_EQ((e->covariance() - w->covariance()).cwiseAbs().maxCoeff(), 0.0);
    EXPECT_FALSE(e->sparse());
    a.step();
    b.step();
    EXPECT_GT((a.estimate() - b.estimate()).cwiseAbs().maxCoeff(), 0.0);
    EXPECT_TRUE(a.estimate().allFinite());
    EXPECT_TRUE(e->covariance().allFinite());
    EXPECT_GT(e->node_covariance(3).trace(), 0.0);
  }
}

// simulation.launch_epochs reaches the scenario's EKF: unset, the EKF's own default; 0 flies
// the plain filter.
TEST(EkfLaunch, TheScenarioSetsIt) {
  Scenario s = test::load_shipped("paper-formation-los");
  s.simulation.estimator = EstimatorKind::ekf;
  EXPECT_FALSE(s.simulation.launch_epochs.has_value());
  const Scenario plain = parse_scenario("uavs:\n  start: [[2, 0], [2, -2], [2, 2]]\nsimulation: {estimator: ekf, launch_epochs: 0}\n", "s");
  EXPECT_EQ(plain.simulation.launch_epochs, 0);
  EkfOptions o;
  o.launch_epochs = 0;
  o.actuation_noise_m = s.control.actuation_noise_m;
  EkfOptions defaults;
  defaults.actuation_noise_m = s.control.actuation_noise_m;
  ClosedLoop by_default(s, 0), explicit_default(s, 0, std::make_unique<EkfEstimator>(SensorModel::from(s.sensing), s.obstacles, defaults));
  s.simulation.launch_epochs = 0;
  ClosedLoop from_scenario(s, 0), explicit_plain(s, 0, std::make_unique<EkfEstimator>(SensorModel::from(s.sensing), s.obstacles, o));
  for (int k = 0; k < 5; ++k) {
    by_default.step();
    explicit_default.step();
    from_scenario.step();
    explicit_plain.step();
  }
  EXPECT_EQ((by_default.estimate() - explicit_default.estimate()).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ((from_scenario.estimate() - explicit_plain.estimate()).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_GT((from_scenario.estimate() - by_default.estimate()).cwiseAbs().maxCoeff(), 0.0);
}

TEST(EkfLaunch, RejectsANegativeLength) {
  EkfOptions o;
  o.launch_epochs = -1;
  EXPECT_THROW(EkfEstimator(SensorModel::from(Sensing{}), {}, o), std::invalid_argument);
  o = {};
  o.iterations = 0;
  EXPECT_THROW(EkfEstimator(SensorModel::from(Sensing{}), {}, o), std::invalid_argument);
}

// The smoother's Monte Carlo RMSE between its posterior CRLB (less 3 standard errors) and
// 1.3× it from step 20 on, on the paper's LOS formation with and without actuation noise.
TEST(SmootherMonteCarlo, RmseWithinOnePointThreeOfThePosteriorCrlb) {
  for (double sigma_a : {0.0, 0.05}) {
    for (SensingModel m : {SensingModel::ranging, SensingModel::bearing}) {
      SCOPED_TRACE(std::string(to_string(m)) + " σ_a = " + std::to_string(sigma_a));
      Scenario s = test::load_shipped("paper-formation-los");
      s.sensing.model = m;
      s.control.actuation_noise_m = sigma_a;
      s.simulation.estimator = EstimatorKind::smoother;
      s.simulation.trials = 40;
      s.simulation.steps = 300;
      const SimulationResult r = simulate(s);
      const double worst = test::expect_near_the_bound(r, 20, 1.3).high;
      RecordProperty("worst_ratio_" + std::string(to_string(m)) + "_" + std::to_string(sigma_a), std::to_string(worst));
      EXPECT_EQ(r.separation_violations, 0);
    }
  }
}

// Time-of-flight ranging (docs/model.md, test::paper_time_of_flight), gaussian, heavy-tailed
// (Student-t) and with a positive excess: the same bound, and a NEES per coordinate within 10 % of 1.
TEST(SmootherMonteCarlo, TimeOfFlightRmseWithinOnePointThreeOfThePosteriorCrlb) {
  for (RangingNoise noise : {RangingNoise::gaussian, RangingNoise::student_t, RangingNoise::excess}) {
    SCOPED_TRACE(to_string(noise));
    const SimulationResult r = simulate(test::paper_time_of_flight(EstimatorKind::smoother, 300, noise));
    EXPECT_NEAR(test::mean_nees(r, 20), 1.0, 0.1);  // the covariance it claims is its error's
    RecordProperty(std::string("worst_ratio_") + to_string(noise),
                   std::to_string(test::expect_near_the_bound(r, 20, 1.3).high));
    EXPECT_EQ(r.separation_violations, 0);
  }
}

}  // namespace
}  // namespace skein
