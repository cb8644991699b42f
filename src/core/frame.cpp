#include "skein/core/frame.h"

#include <Eigen/Geometry>

namespace skein {

Points RelativeFrame::to_relative(const Points& world) const {
  return rotation * (world.colwise() - origin);
}

Points RelativeFrame::to_world(const Points& relative) const {
  return (rotation.transpose() * relative).colwise() + origin;
}

std::optional<RelativeFrame> relative_frame(const Points& nodes, double tolerance_m) {
  const Eigen::Index dim = nodes.rows();
  if (nodes.cols() < 2) return std::nullopt;
  RelativeFrame frame;
  frame.origin = nodes.col(0);
  const Vec ex = nodes.col(1) - frame.origin;
  const double d1 = ex.norm();
  if (d1 < tolerance_m) return std::nullopt;
  frame.rotation = Eigen::MatrixXd::Zero(dim, dim);
  frame.rotation.row(0) = ex.transpose() / d1;
  if (dim == 2) {
    frame.rotation(1, 0) = -frame.rotation(0, 1);
    frame.rotation(1, 1) = frame.rotation(0, 0);
    return frame;
  }
  if (nodes.cols() < 3) return std::nullopt;
  Vec ey = nodes.col(2) - frame.origin;
  ey -= ey.dot(frame.rotation.row(0).transpose()) * frame.rotation.row(0).transpose();
  const double h = ey.norm();
  if (h < tolerance_m) return std::nullopt;
  ey /= h;
  const Eigen::Vector3d x3 = frame.rotation.row(0).transpose();
  const Eigen::Vector3d y3 = ey;
  frame.rotation.row(1) = y3.transpose();
  frame.rotation.row(2) = x3.cross(y3).transpose();
  return frame;
}

Gauge Gauge::anchor_free(int dimension, int nodes) {
  Gauge g;
  g.dimension = dimension;
  g.offset.assign(static_cast<std::size_t>(nodes), -1);
  g.free.assign(static_cast<std::size_t>(nodes), 0);
  for (int n = 2; n < nodes; ++n) {
    const int f = (dimension == 3 && n == 2) ? 2 : dimension;  // 3-D: UAV 2 fixed in z = 0
    g.offset[n] = g.size;
    g.free[n] = f;
    g.size += f;
  }
  return g;
}

}  // namespace skein
