#pragma once
// The C++ world side of a served flight in the tests: a simulated Swarm (sim/swarm.h) whose
// epochs become protocol messages (io/protocol.h) and whose UAVs execute the replies' steps.
#include <nlohmann/json.hpp>
#include <string>

#include "skein/io/protocol.h"
#include "skein/io/readings.h"
#include "skein/sim/swarm.h"

namespace skein::test {

/// Epoch k of `swarm` as a client sends it: the measurements in the log's rows, the baseline
/// and the pose, a walking user's step, and the true positions as proximity sensing.
inline std::string swarm_epoch_message(Swarm& swarm, double dt_s) {
  swarm.link();
  swarm.measure();
  EpochMessage m;
  m.k = swarm.k();
  m.t_s = swarm.k() * dt_s;
  epoch_readings(swarm.received(), swarm.known()(0, 1), swarm.frame(), m.readings);
  m.reading_rows = m.readings.size();
  if (swarm.user_motion()) m.user_motion = *swarm.user_motion();
  for (Eigen::Index c = 0; c < swarm.world().cols(); ++c)
    m.proximity.push_back({static_cast<int>(c), swarm.world().col(c)});
  return write_epoch_message(m);
}

/// The D × cols matrix of a reply's per-UAV arrays `key` ("position", "step", "step_world").
inline Points reply_columns(const nlohmann::json& reply, const char* key, int dimension) {
  const nlohmann::json& uavs = reply.at("uavs");
  Points p(dimension, static_cast<Eigen::Index>(uavs.size()));
  for (std::size_t i = 0; i < uavs.size(); ++i)
    for (int d = 0; d < dimension; ++d) p(d, static_cast<Eigen::Index>(i)) = uavs[i].at(key).at(d).get<double>();
  return p;
}

}  // namespace skein::test
