#pragma once
// One numerical-derivative check for every analytic Jacobian of the suite (GTSAM's
// EXPECT_CORRECT_FACTOR_JACOBIANS idea): central differences of any callable f: Rⁿ → Rᵐ
//
//   N(:, k) = (f(x + h_k e_k) − f(x − h_k e_k)) / (2 h_k),   h_k = step · max(1, |x_k|)
//
// (truncation error O(h²), rounding O(ε/h)), compared with the analytic m × n Jacobian A:
//
//   ‖A − N‖_F ≤ max(absolute, relative · ‖N‖_F).
//
// A failure names the worst entry (row, column, both values) and prints x and both matrices.
// f may return a double (m = 1) or any Eigen vector; x is an Eigen vector.
//
//   EXPECT_TRUE(test::jacobian_matches(f, x, analytic, {.absolute = 1e-6})) << "at " << ...;
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <sstream>
#include <type_traits>

namespace skein::test {

/// The tolerance and step of a Jacobian check.
struct JacobianCheck {
  double absolute = 1e-6;  ///< bound on ‖A − N‖_F when relative · ‖N‖_F is smaller
  double relative = 0.0;   ///< bound on ‖A − N‖_F / ‖N‖_F
  double step = 1e-6;      ///< h of the central differences, relative to max(1, |x_k|)
};

/// f at x as a column vector (m = 1 for a scalar f).
template <class F>
Eigen::VectorXd evaluate(const F& f, const Eigen::VectorXd& x) {
  using Result = std::decay_t<decltype(f(x))>;
  if constexpr (std::is_arithmetic_v<Result>) {
    return Eigen::VectorXd::Constant(1, static_cast<double>(f(x)));
  } else {
    return Eigen::VectorXd(f(x));
  }
}

/// Central-difference Jacobian of f at x (m × n), steps h_k = step · max(1, |x_k|).
template <class F>
Eigen::MatrixXd numerical_jacobian(const F& f, const Eigen::VectorXd& x, double step = 1e-6) {
  Eigen::MatrixXd jac;
  for (Eigen::Index k = 0; k < x.size(); ++k) {
    const double h = step * std::max(1.0, std::abs(x[k]));
    Eigen::VectorXd plus = x, minus = x;
    plus[k] += h;
    minus[k] -= h;
    const Eigen::VectorXd column = (evaluate(f, plus) - evaluate(f, minus)) / (2.0 * h);
    if (k == 0) jac.resize(column.size(), x.size());
    jac.col(k) = column;
  }
  return jac;
}

/// Whether `analytic` is f's Jacobian at x within `check`; the message of a failure names
/// the worst entry.
template <class F, class Derived>
::testing::AssertionResult jacobian_matches(const F& f, const Eigen::VectorXd& x,
                                            const Eigen::MatrixBase<Derived>& analytic,
                                            const JacobianCheck& check = {}) {
  const Eigen::MatrixXd a = analytic;
  const Eigen::MatrixXd numeric = numerical_jacobian(f, x, check.step);
  if (a.rows() != numeric.rows() || a.cols() != numeric.cols())
    return ::testing::AssertionFailure() << "analytic Jacobian is " << a.rows() << " x " << a.cols()
                                         << ", f: R^" << x.size() << " -> R^" << numeric.rows();
  if (!a.allFinite()) return ::testing::AssertionFailure() << "analytic Jacobian not finite:\n" << a;
  const double error = (a - numeric).norm();
  const double tolerance = std::max(check.absolute, check.relative * numeric.norm());
  if (error <= tolerance) return ::testing::AssertionSuccess();
  Eigen::Index row = 0, col = 0;
  (a - numeric).cwiseAbs().maxCoeff(&row, &col);
  std::ostringstream out;
  out.precision(10);
  out << "Jacobian mismatch: ||analytic - numeric|| = " << error << " > " << tolerance << " (absolute "
      << check.absolute << ", relative " << check.relative << " of ||numeric|| = " << numeric.norm() << ", step "
      << check.step << ")\n  worst entry (" << row << ", " << col << "): analytic " << a(row, col) << ", numeric "
      << numeric(row, col) << "\n  at x = " << x.transpose() << "\n  analytic:\n"
      << a << "\n  numeric:\n"
      << numeric;
  return ::testing::AssertionFailure() << out.str();
}

}  // namespace skein::test
