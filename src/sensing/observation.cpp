#include "skein/sensing/observation.h"

#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

namespace skein {
namespace {

template <int D>
Vec bearing_angles_d(const Vec& pi, const Vec& pj, Eigen::MatrixXd* jacobian) {
  const Eigen::Matrix<double, D, 1> delta = pi.head<D>() - pj.head<D>();
  if (!jacobian) return bearing(delta);
  Eigen::Matrix<double, D - 1, D> jac;
  const Vec angles = bearing(delta, &jac);
  *jacobian = jac;
  return angles;
}

}  // namespace

Vec bearing_angles(const Vec& pi, const Vec& pj, Eigen::MatrixXd* jacobian) {
  if (pi.size() != pj.size() || (pi.size() != 2 && pi.size() != 3))
    throw std::invalid_argument("bearing_angles: positions of " + std::to_string(pi.size()) + " and " +
                                std::to_string(pj.size()) + " coordinates, expected both 2 or both 3");
  return pi.size() == 2 ? bearing_angles_d<2>(pi, pj, jacobian) : bearing_angles_d<3>(pi, pj, jacobian);
}

double wrap_angle(double a) {
  // Fast path: the difference of two angles in (−π, π] lies in (−2π, 2π); one shift wraps it
  // (std::remainder is the slowest call of a bearing solve).
  if (a > -std::numbers::pi && a <= std::numbers::pi) return a;
  if (a > -3.0 * std::numbers::pi && a <= 3.0 * std::numbers::pi) {
    const double w = a > 0.0 ? a - kTwoPi : a + kTwoPi;
    if (w > -std::numbers::pi && w <= std::numbers::pi) return w;
  }
  double w = std::remainder(a, kTwoPi);  // in [−π, π]
  if (w <= -std::numbers::pi) w += kTwoPi;
  return w;
}

}  // namespace skein
