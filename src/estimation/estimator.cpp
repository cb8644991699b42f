#include "skein/estimation/estimator.h"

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

Points predict_positions(const Points& previous, const Points& commands, const Points& known,
                         const Vec* user_motion, Eigen::MatrixXd* rotation) {
  Points p = previous;
  p.rightCols(commands.cols()) += commands;
  if (user_motion) p.col(0) += *user_motion;  // the new frame is centred on the user's new place
  // The new frame: origin the user, +x toward UAV 1's commanded position (and UAV 2 in 3-D).
  const auto frame = relative_frame(p);
  if (frame) p = frame->to_relative(p);
  if (rotation) *rotation = frame ? frame->rotation : Eigen::MatrixXd::Identity(p.rows(), p.rows());
  p.col(0) = known.col(0);
  p.col(1) = known.col(1);
  return p;
}

}  // namespace skein
