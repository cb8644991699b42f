// The central unit's parts of an epoch (sim/central_unit.h, EpochPart): predicted in parts
// without readings, a swarm lands where one whole prediction puts it, the frame's turn and the
// random walk's variance included.
#include "skein/sim/central_unit.h"

#include <gtest/gtest.h>

#include "skein/io/readings.h"
#include "skein/sim/simulator.h"
#include "test_util.h"

namespace skein {
namespace {

TEST(CentralUnit, PartsOfAnEpochComposeTheWholeStep) {
  for (EstimatorKind kind : {EstimatorKind::ekf, EstimatorKind::smoother}) {
    SCOPED_TRACE(to_string(kind));
    Scenario s = test::load_shipped("paper-formation-nlos");
    s.simulation.estimator = kind;
    s.control.policy = ControlPolicy::guarded;
    s.target.col(0) << 1.0, 3.0;  // UAV 1 flies across the user's line of sight: the frame turns
    const Points launch = s.with_user(s.start);
    const RelativeFrame frame = *relative_frame(launch);
    const Points start = frame.to_relative(launch);
    CentralUnit whole(s, make_estimator(s)), parts(s, make_estimator(s));
    whole.reset(start);
    parts.reset(start);
    const Received none;
    Points known = known_nodes(2, start(0, 1));
    whole.estimate(none, known, frame);
    parts.estimate(none, known, frame);
    const Points proximity = launch;
    whole.command(whole.estimate(none, known, frame), frame, proximity);
    parts.command(parts.estimate(none, known, frame), frame, proximity);
    const Eigen::Vector2d u1 = whole.commands()->col(0);
    ASSERT_GT(std::abs(u1.y()), 0.01);  // a turn of the frame worth testing
    const Eigen::Vector2d p1(start(0, 1), 0.0);
    const Points& a = whole.estimate(none, known_nodes(2, (p1 + u1).norm()), frame);
    parts.estimate(none, known_nodes(2, (p1 + 0.25 * u1).norm()), frame, nullptr, nullptr, {0.25, true});
    const Points& b = parts.estimate(none, known_nodes(2, (p1 + u1).norm()), frame, nullptr, nullptr, {0.75, false});
    // Without the frame's turn between the parts the positions differ by 1.3e-3 m.
    EXPECT_LT((a - b).cwiseAbs().maxCoeff(), 1e-6) << a << "\n\n" << b;
    // The covariances agree to the window's own approximations: two updates are two epochs of
    // its launch where the whole step is one.
    for (int n = 2; n <= s.uav_count(); ++n)
      EXPECT_LT(test::relative_error(parts.estimator()->node_covariance(n), whole.estimator()->node_covariance(n)), 1e-3)
          << "UAV " << n;
  }
}

}  // namespace
}  // namespace skein
