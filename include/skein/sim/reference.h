#pragma once
// The UAV numbered 1 of a scenario (`uavs.reference`, docs/scenario-format.md), judged by the
// bound on the frame's heading at the launch.
//
// σ_ψ(k): heading_bound_rad (bounds/crlb.h) of the frame UAV k defines, with the links at the
// start positions (sensing.max_range_m, the obstacles' LOS flags) and the scenario's sensing,
// for every UAV k at once (bounds/heading.h). `auto` numbers 1
//   k* = argmin σ_ψ(k) over the UAVs k that the scenario can number 1 (renumber_reference:
//        validate_navigation of the renumbered targets), the lists' first among equal bounds;
// the UAVs as listed when no bound is finite. A scenario whose UAV 1 has
//   σ_ψ(reference) ≥ kReferenceWarningRatio · σ_ψ(k*)
// gets a warning naming k* (reference_warning), which skein crlb, simulate, track, localize
// and serve print. Cost: one factorization of the launch's Fisher information and its
// selected inverse, the order of one skein crlb.
#include <limits>
#include <optional>
#include <string>

#include "skein/io/scenario.h"

namespace skein {

/// How many times `auto`'s heading bound the scenario's UAV 1 may have before a warning.
inline constexpr double kReferenceWarningRatio = 10.0;

/// The heading bounds of the scenario's UAV 1 and of `auto`'s choice, UAVs as listed.
struct ReferenceChoice {
  int reference = 1;  ///< the scenario's UAV 1, as listed
  double reference_rad = std::numeric_limits<double>::infinity();
  int best = 0;  ///< k*, as listed; 0 when no bound is finite
  double best_rad = std::numeric_limits<double>::infinity();
  /// Every UAV evaluated (false: 3-D bearings, where bounds/heading.h evaluates a few).
  bool exhaustive = true;
};

/// The bounds at the launch of `s` (an unresolved `auto`: its UAVs as listed). `file` names the
/// scenario in errors.
ReferenceChoice compare_reference(const Scenario& s, const std::string& file);

/// Resolves an unresolved `uavs.reference: auto`: numbers k* 1 (renumber_reference) and marks
/// it automatic; any other scenario is left as it is. Returns compare_reference's result for
/// the scenario as it then is. Throws InputError naming `file` when no UAV can be numbered 1.
ReferenceChoice resolve_reference(Scenario& s, const std::string& file);

/// The warning of a scenario whose UAV 1 bounds the heading at least kReferenceWarningRatio
/// times worse than k* (or not at all where k* does); empty otherwise.
std::optional<std::string> reference_warning(const ReferenceChoice& c);

/// Throws std::logic_error naming `who` when `s` has an unresolved `auto`.
void require_resolved_reference(const Scenario& s, const char* who);

}  // namespace skein
