#include "skein/sim/twr.h"

#include <cmath>
#include <stdexcept>

namespace skein {

void simulate_twr(const SensorModel& model, const std::vector<Box>& obstacles,
                  const std::function<Points(double)>& truth, int node_count, const TwrOptions& options,
                  std::mt19937_64& rng, const std::function<void(double, const Reading&)>& reading) {
  if (!(options.pair_rate_hz > 0.0)) throw std::invalid_argument("simulate_twr: pair_rate_hz must be > 0");
  if (node_count < 2) throw std::invalid_argument("simulate_twr: at least two nodes");
  std::vector<Link> pairs;
  for (int a = 0; a < node_count; ++a)
    for (int b = a + 1; b < node_count; ++b) pairs.push_back({a, b});
  const double period = 1.0 / (static_cast<double>(pairs.size()) * options.pair_rate_hz);
  std::vector<Link> one(1);
  Reading r;
  for (long long m = 0;; ++m) {
    const double t = static_cast<double>(m) * period;
    if (!(t < options.duration_s)) return;
    const Link& pair = pairs[static_cast<std::size_t>(m % static_cast<long long>(pairs.size()))];
    const Points nodes = truth(t);
    if ((nodes.col(pair.i) - nodes.col(pair.j)).norm() > model.max_range_m) continue;
    one[0] = pair;
    one[0].los = line_of_sight(nodes.col(pair.i), nodes.col(pair.j), obstacles);
    r.kind = ReadingKind::range_m;
    r.value = measure(nodes, one, model, rng).range[0];
    r.i = pair.j;
    r.j = pair.i;
    reading(t, r);
    if (options.exact_baseline && pair.i == 0 && pair.j == 1) {
      Reading b = r;
      b.kind = ReadingKind::baseline_m;
      b.value = (nodes.col(1) - nodes.col(0)).norm();
      reading(t, b);
    }
  }
}

}  // namespace skein
