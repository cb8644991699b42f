#include "skein/sensing/received.h"

#include <cmath>
#include <limits>

namespace skein {

void receive(const Measurements& z, Received& out) {
  out.links.resize(z.links.size());
  for (std::size_t l = 0; l < z.links.size(); ++l) {
    const Link& k = z.links[l];
    out.links[l] = {k.i, k.j, std::nullopt, std::isnan(k.sigma_m) ? std::nullopt : std::optional<double>(k.sigma_m)};
  }
  out.range = z.range;
  out.bearing = z.bearing;
}

Measurements with_predicted_los(const Received& z, const Points& predicted, const RelativeFrame& frame,
                                const std::vector<Box>& obstacles) {
  Measurements m;
  m.links.resize(z.links.size());
  m.range = z.range;
  m.bearing = z.bearing;
  const bool map = !obstacles.empty();
  const Points world = map ? frame.to_world(predicted) : Points();
  for (std::size_t l = 0; l < z.links.size(); ++l) {
    const ReceivedLink& r = z.links[l];
    bool los = true;
    if (r.reported_los) los = *r.reported_los;
    else if (map) los = line_of_sight(world.col(r.i), world.col(r.j), obstacles);
    m.links[l] = {r.i, r.j, los, r.sigma_m.value_or(std::numeric_limits<double>::quiet_NaN())};
  }
  return m;
}

}  // namespace skein
