#pragma once
// Sequential two-way ranging (TWR), as UWB radios schedule it: one exchange at a time, never
// a whole epoch at once. The pairs i < j of the nodes 0..N (0 the user) are ranged in a fixed
// round, each `pair_rate_hz` times a second:
//   exchange m at t_m = m / (P · rate)  ranges pair m mod P  (P = N (N + 1) / 2),
// at the truth of that instant, its LOS from the truth against the obstacles, drawn through
// the scenario's ranging law (measure(), sensing/measurement.h, paper eq. (8)); a pair beyond
// sensing.max_range_m at t_m gives no reading. The readings are those of an asynchronous
// measurement log (io/measurement_log.h, version 3): range_m on (i, j) = (b, a), a < b, and
// with `exact_baseline` the true d₁ beside each (0, 1) range.
#include <functional>
#include <random>
#include <vector>

#include "skein/core/geometry.h"
#include "skein/io/readings.h"
#include "skein/sensing/measurement.h"

namespace skein {

struct TwrOptions {
  double pair_rate_hz = 25.0;  ///< exchanges per pair and second, > 0
  double duration_s = 1.0;     ///< readings at t_m < duration_s
  /// At each (0, 1) exchange also a baseline_m reading of the true distance, as the closed
  /// loop knows UAV 1 (sim/swarm.h: the frame's known node at its true d₁).
  bool exact_baseline = true;
};

/// Calls `reading(t_m, r)` for each exchange in time order (see the header); `truth(t)` gives
/// the D × (N+1) node positions at t, in the frame of `obstacles`. Deterministic for a given
/// rng state. Throws std::invalid_argument for a rate ≤ 0 or fewer than two nodes.
void simulate_twr(const SensorModel& model, const std::vector<Box>& obstacles,
                  const std::function<Points(double)>& truth, int node_count, const TwrOptions& options,
                  std::mt19937_64& rng, const std::function<void(double, const Reading&)>& reading);

}  // namespace skein
