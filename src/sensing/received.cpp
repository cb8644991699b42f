#include "skein/sensing/received.h"

namespace skein {

void receive(const Measurements& z, Received& out) {
  out.links.resize(z.links.size());
  for (std::size_t l = 0; l < z.links.size(); ++l) out.links[l] = {z.links[l].i, z.links[l].j, std::nullopt};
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
    m.links[l] = {r.i, r.j, los};
  }
  return m;
}

}  // namespace skein
