// `uavs.reference: auto` and the warning of a poor UAV 1 (sim/reference.h), against the
// reader's own `uavs.reference: K` and heading_bound_rad.
#include "skein/sim/reference.h"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "skein/bounds/crlb.h"
#include "skein/bounds/heading.h"
#include "skein/core/frame.h"
#include "skein/io/scenario.h"
#include "skein/sim/simulator.h"

namespace skein {
namespace {

/// A 36-UAV grid of 4 m launching next to the user (the first listed 4 m from it), 9 m range.
std::string grid_scenario(const std::string& reference) {
  return "sensing: {max_range_m: 9}\nuavs:\n  start: {shape: grid, spacing: 4, count: 36, columns: 6}\n"
         "  target: {shape: grid, spacing: 5, columns: 6}\n" +
         (reference.empty() ? std::string() : "  reference: " + reference + "\n");
}

/// heading_bound_rad at the launch of the scenario as read.
double launch_heading(const Scenario& s) {
  const Points world = s.with_user(s.start);
  const auto frame = relative_frame(world);
  return heading_bound_rad(frame->to_relative(world), links_within(world, s.obstacles, s.sensing.max_range_m),
                           SensorModel::from(s.sensing));
}

// auto numbers 1 the UAV K whose `uavs.reference: K` gives the least heading bound, and the
// scenario is then the one that key reads.
TEST(Reference, AutoNumbersTheArgminOfTheHeadingBound) {
  std::vector<double> bound(37);
  int argmin = 1;
  for (int k = 1; k <= 36; ++k) {
    bound[static_cast<std::size_t>(k)] = launch_heading(parse_scenario(grid_scenario(std::to_string(k)), "<string>"));
    if (bound[static_cast<std::size_t>(k)] < bound[static_cast<std::size_t>(argmin)]) argmin = k;
  }
  ASSERT_NE(argmin, 1);
  Scenario s = parse_scenario(grid_scenario("auto"), "<string>");
  const ReferenceChoice c = resolve_reference(s, "<string>");
  EXPECT_EQ(c.best, argmin);
  EXPECT_EQ(c.reference, argmin);
  EXPECT_NEAR(c.best_rad, bound[static_cast<std::size_t>(argmin)], 1e-9 * c.best_rad);
  EXPECT_TRUE(c.exhaustive);
  EXPECT_EQ(s.reference, argmin);
  EXPECT_EQ(s.reference_rule, ReferenceRule::automatic);
  const Scenario keyed = parse_scenario(grid_scenario(std::to_string(argmin)), "<string>");
  EXPECT_EQ(s.start, keyed.start);
  EXPECT_TRUE(s.target.isApprox(keyed.target, 1e-12));
  EXPECT_FALSE(reference_warning(c));
  EXPECT_NE(renumbering_caveat(s)->find("uavs.reference: auto numbers the UAV at position " + std::to_string(argmin)),
            std::string::npos);
  // Resolved once: a second call changes nothing.
  const ReferenceChoice again = resolve_reference(s, "<string>");
  EXPECT_EQ(s.reference, argmin);
  EXPECT_EQ(again.reference, argmin);
  EXPECT_EQ(again.best, argmin);

  // The listed UAV 1, next to the user, bounds the heading many times worse: warned, naming auto's UAV.
  Scenario listed = parse_scenario(grid_scenario(""), "<string>");
  const ReferenceChoice w = resolve_reference(listed, "<string>");
  EXPECT_EQ(listed.reference, 1);
  EXPECT_EQ(w.reference, 1);
  EXPECT_NEAR(w.reference_rad, bound[1], 1e-9 * bound[1]);
  EXPECT_EQ(w.best, argmin);
  ASSERT_GE(bound[1], kReferenceWarningRatio * bound[static_cast<std::size_t>(argmin)]);
  const auto warning = reference_warning(w);
  ASSERT_TRUE(warning);
  EXPECT_NE(warning->find("UAV 1 (UAV 1 of the lists)"), std::string::npos) << *warning;
  EXPECT_NE(warning->find("UAV " + std::to_string(argmin) + " of the lists"), std::string::npos) << *warning;
  // A scenario renumbered by its key is judged in the lists' numbering too.
  const ReferenceChoice from_keyed = compare_reference(keyed, "<string>");
  EXPECT_EQ(from_keyed.reference, argmin);
  EXPECT_EQ(from_keyed.best, argmin);
}

// A UAV that the scenario cannot number 1 (in 3-D its target on one line through the origin with
// UAV 2's) is passed over for the next best.
TEST(Reference, AutoPassesOverAUavThatCannotBeNumberedOne) {
  const std::string text =
      "dimension: 3\nsensing: {max_range_m: 9}\nuavs:\n  start: {shape: grid, spacing: 4, count: 36, columns: 4, "
      "rows: 3}\n  target: {shape: grid, spacing: 5, columns: 4, rows: 3}\n";
  Scenario s = parse_scenario(text, "<string>");
  const Points world = s.with_user(s.start);
  const ReferenceHeadings h = heading_bounds_by_reference(
      world, links_within(world, s.obstacles, s.sensing.max_range_m), SensorModel::from(s.sensing));
  const int first = h.best();
  ASSERT_GT(first, 2);
  int second = 0;
  for (int k = 1; k <= 36; ++k)
    if (k != first && (second == 0 || h.heading_rad[static_cast<std::size_t>(k - 1)] <
                                          h.heading_rad[static_cast<std::size_t>(second - 1)]))
      second = k;
  s.target.col(first - 1) = 3.3 * s.target.col(1);
  ASSERT_NO_THROW(validate_navigation(s, "<string>"));
  s.reference_rule = ReferenceRule::unresolved;
  const ReferenceChoice c = resolve_reference(s, "<string>");
  EXPECT_EQ(c.best, second);
  EXPECT_EQ(s.reference, second);
}

// Nothing flies an unresolved auto as if it were UAV 1 as listed.
TEST(Reference, AnUnresolvedAutoIsNotFlown) {
  const Scenario s = parse_scenario(grid_scenario("auto"), "<string>");
  EXPECT_THROW(ClosedLoop(s, 0), std::logic_error);
  EXPECT_THROW(make_estimator(s), std::logic_error);
}

}  // namespace
}  // namespace skein
