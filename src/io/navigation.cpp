// validate_navigation: the rules a scenario's start and targets obey so that the closed loop
// (paper §IV) can fly it safely. See skein/io/scenario.h for the contract.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "io/proximity.h"
#include "skein/core/frame.h"
#include "skein/io/scenario.h"

namespace skein {
namespace {

std::string vec_text(const Vec& v) {
  std::string s = "(";
  for (Eigen::Index k = 0; k < v.size(); ++k) s += fmt::format("{}{:g}", k ? ", " : "", v[k]);
  return s + ")";
}

/// Positions must be safe: every UAV ≥ d_S from the user and from every other UAV, ≥ d_O from
/// every obstacle. Reports the first UAV (in order) breaking a rule, the user before another UAV
/// before an obstacle. Throws InputError naming UAV i as listed(i).
template <class Listed>
void check_safe(const Points& uavs, const Vec& user, const std::vector<Box>& obstacles, const ControlParams& c,
                const std::string& file, const std::string& key, const char* what, Listed listed) {
  const Eigen::Index n = uavs.cols();
  Eigen::Index near_user = n;
  for (Eigen::Index i = 0; i < n && near_user == n; ++i)
    if ((uavs.col(i) - user).norm() < c.safety_distance) near_user = i;
  const auto pair = io::first_close_pair(uavs, c.safety_distance, io::kCoincidenceTolerance);
  const auto box = io::first_box_hit(uavs, obstacles, c.obstacle_distance,
                                     [&](const Vec& p, const Box& b) { return clearance(p, b) < c.obstacle_distance; });
  const Eigen::Index i = std::min({near_user, pair ? pair->first : n, box ? box->first : n});
  if (i == n) return;
  const std::string k = fmt::format("{}[{}]", key, listed(i));
  if (i == near_user) {
    throw InputError(file, k, fmt::format("UAV {}'s {} {} is {:.3g} m from the user; expected at least "
                                          "control.safety_distance = {:g} m",
                                          listed(i) + 1, what, vec_text(uavs.col(i)), (uavs.col(i) - user).norm(),
                                          c.safety_distance));
  }
  if (pair && pair->first == i) {
    const Eigen::Index j = pair->second;
    throw InputError(file, k, fmt::format("UAV {}'s {} is {:.3g} m from UAV {}'s; expected at least "
                                          "control.safety_distance = {:g} m",
                                          listed(i) + 1, what, (uavs.col(i) - uavs.col(j)).norm(), listed(j) + 1,
                                          c.safety_distance));
  }
  const std::size_t o = box->second;
  throw InputError(file, k, fmt::format("UAV {}'s {} {} is {:.3g} m from obstacle {} (obstacles[{}]); expected "
                                        "at least control.obstacle_distance = {:g} m",
                                        listed(i) + 1, what, vec_text(uavs.col(i)), clearance(uavs.col(i), obstacles[o]),
                                        o + 1, o, c.obstacle_distance));
}

}  // namespace

void validate_navigation(const Scenario& s, const std::string& file) {
  // UAV i of the scenario is UAV listed(i) of the file (uavs.reference swaps 1 and K).
  const Eigen::Index k = std::clamp<Eigen::Index>(s.reference - 1, 0, std::max<Eigen::Index>(0, s.start.cols() - 1));
  const auto listed = [k](Eigen::Index i) { return i == 0 ? k : i == k ? 0 : i; };
  // The searches below sort positions: they need finite ones (the reader guarantees them; a
  // Scenario built in code may not).
  auto require_finite = [&](bool finite, const char* key) {
    if (!finite) throw InputError(file, key, "expected finite coordinates");
  };
  require_finite(s.user.allFinite(), "user");
  require_finite(s.start.allFinite(), "uavs.start");
  require_finite(s.target.allFinite(), "uavs.target");
  for (const Box& b : s.obstacles) require_finite(b.min.allFinite() && b.max.allFinite(), "obstacles");
  const Points world = s.with_user(s.start);
  const auto frame = relative_frame(world);
  if (!frame)
    throw InputError(file, "uavs.start",
                     "the relative frame is undefined at the start (UAV 1 on the user, or in 3-D UAV 2 on the "
                     "user–UAV 1 line)");
  check_safe(s.start, s.user, s.obstacles, s.control, file, "uavs.start", "start", listed);
  // Targets are a formation in the relative frame; fly-ability is checked in the world
  // through the start frame.
  const Points tw = frame->to_world(s.target);
  check_safe(tw, s.user, s.obstacles, s.control, file, "uavs.target", "target", listed);
  const Vec t1 = s.target.col(0);
  const double scale = std::max(1.0, t1.norm());
  if (!(t1[0] > 0.0) || t1.tail(t1.size() - 1).norm() > 1e-9 * scale)
    throw InputError(file, "uavs.target[0]",
                     fmt::format("UAV 1 defines the relative frame's +x axis, so its target must lie on it "
                                 "(y = 0{}, x > 0); got {}",
                                 s.dimension == 3 ? ", z = 0" : "", vec_text(t1)));
  if (s.dimension == 3 && s.uav_count() >= 2 && std::abs(s.target(2, 1)) > 1e-9 * std::max(1.0, s.target.col(1).norm()))
    throw InputError(file, "uavs.target[1]",
                     fmt::format("in 3-D UAV 2 lies in the frame's xy-plane, so its target needs z = 0; got {}",
                                 vec_text(s.target.col(1))));
}

}  // namespace skein
