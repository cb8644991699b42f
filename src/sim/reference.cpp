// The UAV numbered 1 judged by the heading bound at the launch (skein/sim/reference.h).
#include "skein/sim/reference.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <numeric>
#include <stdexcept>
#include <vector>

#include "skein/bounds/heading.h"
#include "skein/sensing/measurement.h"

namespace skein {
namespace {

/// UAVs tried, in order of bound, before `auto` gives up on numbering one 1.
constexpr int kReferenceTries = 16;

double degrees(double rad) { return rad * 180.0 / std::numbers::pi; }

/// compare_reference, and the first refusal of renumber_reference where every UAV tried was
/// refused (empty otherwise).
ReferenceChoice ranked(const Scenario& s, const std::string& file, std::optional<InputError>& refused) {
  Points start = s.start;  // in the lists' order
  if (s.reference != 1) start.col(0).swap(start.col(s.reference - 1));
  const Points world = s.with_user(start);
  const ReferenceHeadings h = heading_bounds_by_reference(world, links_within(world, s.obstacles, s.sensing.max_range_m),
                                                          SensorModel::from(s.sensing));
  const auto bound = [&](int k) { return h.heading_rad[static_cast<std::size_t>(k - 1)]; };
  ReferenceChoice c;
  c.reference = s.reference;
  c.reference_rad = bound(s.reference);
  c.exhaustive = h.exhaustive;
  const int first = h.best();
  if (first == 0) return c;
  std::vector<int> order;
  for (int k = 1; k <= s.uav_count(); ++k)
    if (k != first && std::isfinite(bound(k))) order.push_back(k);
  const std::size_t keep = std::min<std::size_t>(order.size(), kReferenceTries - 1);
  std::partial_sort(order.begin(), order.begin() + static_cast<std::ptrdiff_t>(keep), order.end(),
                    [&](int a, int b) { return bound(a) < bound(b) || (bound(a) == bound(b) && a < b); });
  order.resize(keep);
  order.insert(order.begin(), first);
  for (int k : order) {
    if (k != s.reference) {
      try {
        Scenario renumbered = s;
        renumber_reference(renumbered, k, file);
      } catch (const InputError& e) {
        if (!refused) refused = e;
        continue;
      }
    }
    c.best = k;
    c.best_rad = bound(k);
    refused.reset();
    return c;
  }
  return c;
}

}  // namespace

ReferenceChoice compare_reference(const Scenario& s, const std::string& file) {
  std::optional<InputError> refused;
  return ranked(s, file, refused);
}

ReferenceChoice resolve_reference(Scenario& s, const std::string& file) {
  if (s.reference_rule != ReferenceRule::unresolved) return compare_reference(s, file);
  std::optional<InputError> refused;
  ReferenceChoice c = ranked(s, file, refused);
  if (refused)
    throw InputError(file, "uavs.reference",
                     fmt::format("auto: none of the {} UAVs of least heading bound can be numbered 1; the first: {}: {}",
                                 std::min(kReferenceTries, s.uav_count()), refused->key(), refused->message()));
  if (c.best != 0 && c.best != s.reference) {
    renumber_reference(s, c.best, file);
    c.reference = c.best;
    c.reference_rad = c.best_rad;
  }
  s.reference_rule = ReferenceRule::automatic;
  return c;
}

std::optional<std::string> reference_warning(const ReferenceChoice& c) {
  if (c.best == 0 || c.best == c.reference || !(c.reference_rad >= kReferenceWarningRatio * c.best_rad))
    return std::nullopt;
  const std::string own = std::isfinite(c.reference_rad)
                              ? fmt::format("bounds the frame's heading at the launch to {:.3g}° (1σ), {:.0f}× the "
                                            "{:.3g}° of UAV {}",
                                            degrees(c.reference_rad), c.reference_rad / c.best_rad,
                                            degrees(c.best_rad), c.best)
                              : fmt::format("leaves the frame's heading at the launch unbounded, which UAV {} bounds "
                                            "to {:.3g}° (1σ)",
                                            c.best, degrees(c.best_rad));
  return fmt::format("uavs.reference: UAV 1 (UAV {} of the lists) {} of the lists; `uavs.reference: auto` numbers "
                     "it 1 (docs/scenario-format.md, \"Which UAV is UAV 1\")",
                     c.reference, own);
}

void require_resolved_reference(const Scenario& s, const char* who) {
  if (s.reference_rule == ReferenceRule::unresolved)
    throw std::logic_error(fmt::format("{}: uavs.reference: auto is unresolved; resolve_reference "
                                       "(skein/sim/reference.h) first",
                                       who));
}

}  // namespace skein
