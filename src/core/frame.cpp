#include "skein/core/frame.h"

#include <Eigen/Geometry>

namespace skein {

Points RelativeFrame::to_relative(const Points& world) const {
  Points out;
  to_relative(world, out);
  return out;
}

Points RelativeFrame::to_world(const Points& relative) const {
  Points out;
  to_world(relative, out);
  return out;
}

void RelativeFrame::to_relative(const Points& world, Points& out) const {
  // rotation · (world − origin), summed over k in order as Eigen's small product does.
  const Eigen::Index dim = rotation.rows();
  out.resize(dim, world.cols());
  for (Eigen::Index c = 0; c < world.cols(); ++c)
    for (Eigen::Index r = 0; r < dim; ++r) {
      double acc = rotation(r, 0) * (world(0, c) - origin[0]);
      for (Eigen::Index k = 1; k < dim; ++k) acc += rotation(r, k) * (world(k, c) - origin[k]);
      out(r, c) = acc;
    }
}

void RelativeFrame::to_world(const Points& relative, Points& out) const {
  out.noalias() = rotation.transpose() * relative;
  out.colwise() += origin;
}

Eigen::MatrixXd RelativeFrame::covariance_to_world(const Eigen::MatrixXd& relative) const {
  return rotation.transpose() * relative * rotation;
}

std::optional<RelativeFrame> relative_frame(const Points& nodes, double tolerance_m) {
  RelativeFrame frame;
  if (!relative_frame(nodes, frame, tolerance_m)) return std::nullopt;
  return frame;
}

bool relative_frame(const Points& nodes, RelativeFrame& frame, double tolerance_m) {
  const Eigen::Index dim = nodes.rows();
  if (nodes.cols() < 2) return false;
  frame.origin = nodes.col(0);
  const double d1 = (nodes.col(1) - frame.origin).norm();
  if (d1 < tolerance_m) return false;
  frame.rotation.setZero(dim, dim);
  frame.rotation.row(0) = (nodes.col(1) - frame.origin).transpose() / d1;
  if (dim == 2) {
    complete_rotation(frame.rotation);
    return true;
  }
  if (nodes.cols() < 3) return false;
  Eigen::Vector3d ey = nodes.col(2) - frame.origin;
  const Eigen::Vector3d x3 = frame.rotation.row(0).transpose();
  ey -= ey.dot(x3) * x3;
  const double h = ey.norm();
  if (h < tolerance_m) return false;
  ey /= h;
  frame.rotation.row(1) = ey.transpose();
  complete_rotation(frame.rotation);
  return true;
}

void complete_rotation(Eigen::MatrixXd& rotation) {
  if (rotation.rows() == 2) {
    rotation(1, 0) = -rotation(0, 1);
    rotation(1, 1) = rotation(0, 0);
    return;
  }
  const Eigen::Vector3d x3 = rotation.row(0).transpose();
  const Eigen::Vector3d y3 = rotation.row(1).transpose();
  rotation.row(2) = x3.cross(y3).transpose();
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
