// The EKF's two storages of its information (src/estimation/ekf_information.h) against each
// other where both are exact: the first epoch's information Hᵀ W H lies on the measured
// pairs, which the chordal pattern holds, so its step, its δᵀ b, each node's own block and
// the covariance on the pattern are the dense ones.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <random>

#include "estimation/ekf_information.h"
#include "test_util.h"
#include "skein/core/frame.h"
#include "skein/sensing/measurement.h"

namespace skein {
namespace {

/// `n` UAVs on a jittered 5 m grid with the user at a corner, in the relative frame.
Points grid(int n, std::uint64_t seed) {
  std::mt19937_64 g(seed);
  return test::jittered_grid(n, g, 1.5);
}

TEST(EkfInformation, BothStoragesStartAtALaunchFormationAlike) {
  for (SensingModel m : {SensingModel::ranging, SensingModel::hybrid}) {
    SCOPED_TRACE(to_string(m));
    Sensing sensing;
    sensing.model = m;
    sensing.max_range_m = 12.0;
    const SensorModel model = SensorModel::from(sensing);
    const Points truth = grid(60, 5);
    std::mt19937_64 rng(11);
    const Measurements z = measure(truth, links_within(truth, {}, sensing.max_range_m), model, rng);
    // The launch formation: the UAVs the frame does not fix moved by 0.3 m per coordinate.
    Points launch = truth;
    std::normal_distribution<double> off(0.0, 0.3);
    for (int c = 2; c < launch.cols(); ++c)
      for (int d = 0; d < 2; ++d) launch(d, c) += off(rng);

    const Gauge gauge = Gauge::anchor_free(2, static_cast<int>(truth.cols()));
    const EkfOptions options;
    std::unique_ptr<EkfInformation> dense = make_dense_information(model, gauge, options);
    std::unique_ptr<EkfInformation> chordal = make_chordal_information(model, gauge, options);
    Eigen::VectorXd step_dense, step_chordal;
    std::vector<Eigen::MatrixXd> own_dense, own_chordal;
    const double moved_dense = dense->start_at(launch, z, step_dense, own_dense);
    const double moved_chordal = chordal->start_at(launch, z, step_chordal, own_chordal);

    EXPECT_GT(moved_dense, 0.0);
    EXPECT_NEAR(moved_chordal / moved_dense, 1.0, 1e-9);
    EXPECT_LT((step_chordal - step_dense).norm(), 1e-9 * step_dense.norm());
    ASSERT_EQ(own_chordal.size(), own_dense.size());
    for (std::size_t c = 0; c < own_dense.size(); ++c)
      EXPECT_LT((own_chordal[c] - own_dense[c]).norm(), 1e-9 * (1.0 + own_dense[c].norm())) << "node " << c;
    for (int c = 1; c < truth.cols(); ++c) {
      const int o = gauge.offset[c], f = gauge.free[c];
      if (f == 0) continue;  // known in the frame
      const Eigen::MatrixXd a = dense->covariance_block(o, f), b = chordal->covariance_block(o, f);
      EXPECT_LT((b - a).norm(), 1e-7 * a.norm()) << "UAV " << c;
    }
  }
}

}  // namespace
}  // namespace skein
