// The snapshot localizer's residuals (step 2 of skein/estimation/localizer.h, which has the
// mathematics): link residuals, robust losses and each link's residual block.
//
// - One residual block per link holding every residual of that link (range: 2 for the
//   gaussian law, 1 for the lognormal law; bearing: D − 1 angles), with analytic Jacobians.
//   The robust losses are folded into the residuals, r̃ = sign(r) √ρ(r²),
//   dr̃/dr = ρ'(r²) r / √ρ(r²): the gradient of ½ r̃² is exactly that of ½ ρ(r²), and the
//   Gauss–Newton matrix is that of least squares in r̃.
//   Huber on the range residual r (not on the log-determinant term r'), Cauchy on each angle.
// - The range residuals are each law's least-squares form (skein/sensing/range_law.h: the
//   gaussian law's (z − d)/(σ0 d) and its log-determinant term, the lognormal law's log-range
//   residual).
#include "estimation/localizer_internal.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <memory>
#include <numbers>
#include <stdexcept>

#include "skein/sensing/observation.h"

namespace skein {
namespace localizer {
namespace {

/// Huber, ρ(s) = s for s ≤ a², 2a√s − a² above: returns r̃ and k = dr̃/dr.
inline double huber(double r, double a, double& k) {
  const double ar = std::abs(r);
  if (a <= 0.0 || ar <= a) {
    k = 1.0;
    return r;
  }
  const double root = std::sqrt(2.0 * a * ar - a * a);
  k = a / root;
  return std::copysign(root, r);
}

/// Cauchy, ρ(s) = b ln(1 + s/b): returns r̃ and k = dr̃/dr = r / ((1 + s/b) √ρ).
inline double cauchy(double r, double b, double& k) {
  const double s = r * r;
  if (b <= 0.0 || s < 1e-10 * b) {
    k = 1.0;
    return r;
  }
  const double root = std::sqrt(b * std::log1p(s / b));
  k = std::abs(r) / ((1.0 + s / b) * root);
  return std::copysign(root, r);
}

/// A link without a usable range.
struct NoRange {
  static constexpr int kLeastSquares = 0;
};

/// One link's residual block: the least-squares range residuals of the law L (range_law.h,
/// or NoRange), then B angles (0 or D − 1), over the parameter blocks p_i and p_j.
template <int D, class L, int B>
class LinkCost final : public LinkResidualBlock {
  static constexpr int R = L::kLeastSquares;
  using V = Eigen::Matrix<double, D, 1>;
  using J = Eigen::Matrix<double, 1, D>;
  using G = Eigen::Matrix<double, R + B, D, Eigen::RowMajor>;

 public:
  explicit LinkCost(const LinkData& data) : LinkResidualBlock(R + B), data_(data) {}

  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    const Eigen::Map<const V> pi(parameters[0]);
    const Eigen::Map<const V> pj(parameters[1]);
    const V delta = pi - pj;
    J u;  // ∂d/∂Δ (observation.h), zero on a coincident link
    const double d_raw = range(delta, &u);
    const double d = std::max(d_raw, kCoincident);
    if (!(d_raw > kCoincident)) u.setZero();
    G g;  // ∂r/∂Δ, Δ = p_i − p_j
    if constexpr (R > 0) range_part(d, u, residuals, g);
    if constexpr (B > 0) bearing_part(delta, residuals, g);
    if (jacobians) {
      if (jacobians[0]) {
        Eigen::Map<G> ji(jacobians[0]);
        ji = g;
      }
      if (jacobians[1]) {
        Eigen::Map<G> jj(jacobians[1]);
        jj = -g;
      }
    }
    return true;
  }

 private:
  /// The range residuals at distance d (u = ∂d/∂Δ) and their rows of g, Huber on the first.
  void range_part(double d, const J& u, double* residuals, G& g) const {
    std::array<double, R> dr{};
    range_law::Spread s = data_.spread;
    if (data_.range_widening && *data_.range_widening != 1.0) {
      s.sigma_m *= *data_.range_widening;
      s.relative *= *data_.range_widening;
    }
    L::least_squares(data_.z, data_.log_scale, d, s,
                     [this](double r, double& k) { return huber(r, data_.huber, k); }, residuals, dr.data());
    for (int k = 0; k < R; ++k) g.row(k) = dr[static_cast<std::size_t>(k)] * u;
  }

  /// The angle residuals at Δ and their rows of g: r = wrap(z − φ)/σ_b,
  /// ∂r/∂Δ = −(∂φ/∂Δ)/σ_b; the same for ε in 3-D. At the pole (ρ ≈ 0) the angles keep their
  /// residuals with a zero Jacobian.
  void bearing_part(const V& delta, double* residuals, G& g) const {
    const double cauchy_b = data_.cauchy_b * (data_.cauchy_widening ? *data_.cauchy_widening : 1.0);
    const bool defined = bearing_defined(delta, kCoincident);
    J ga;
    double k = 1.0;
    residuals[R] = cauchy(wrap_angle(data_.angle[0] - azimuth(delta, &ga)) * data_.inv_sigma_b, cauchy_b, k);
    g.row(R) = defined ? J((-k * data_.inv_sigma_b) * ga) : J::Zero();
    if constexpr (D == 3) {
      Eigen::RowVector3d ge;
      residuals[R + 1] = cauchy(wrap_angle(data_.angle[1] - elevation(delta, &ge)) * data_.inv_sigma_b, cauchy_b, k);
      g.row(R + 1) = defined ? J((-k * data_.inv_sigma_b) * ge) : J::Zero();
    }
  }

  LinkData data_;
};

template <int D, class L>
std::unique_ptr<LinkResidualBlock> make_cost_law(const LinkData& data) {
  if (data.bearing) return std::make_unique<LinkCost<D, L, D - 1>>(data);
  if constexpr (L::kLeastSquares == 0) return nullptr;
  else return std::make_unique<LinkCost<D, L, 0>>(data);
}

template <int D>
std::unique_ptr<LinkResidualBlock> make_cost_d(const LinkData& data) {
  if (!data.range_law) return make_cost_law<D, NoRange>(data);
  return range_law::visit(*data.range_law, [&](auto law) { return make_cost_law<D, decltype(law)>(data); });
}

}  // namespace

std::unique_ptr<LinkResidualBlock> make_cost(int dimension, const LinkData& data) {
  return dimension == 2 ? make_cost_d<2>(data) : make_cost_d<3>(data);
}

LinkData link_data(const Measurements& z, std::size_t l, const SensorModel& model, const Usable& usable,
                   const LocalizerOptions& options) {
  LinkData data;
  const Link& link = z.links[l];
  const auto e = static_cast<Eigen::Index>(l);
  if (model.ranging() && usable.range[l]) {
    data.range_law = model.noise;
    data.z = z.range[e];
    data.spread = model.spread(link);
    data.log_scale = range_law::visit(model.noise, [&](auto law) { return law.log_scale(data.z, data.spread); });
    data.huber = options.robust ? options.robust_scale : 0.0;
  }
  if (model.bearing() && usable.bearing[l]) {
    data.bearing = true;
    for (Eigen::Index a = 0; a < z.bearing.rows(); ++a) data.angle[static_cast<std::size_t>(a)] = z.bearing(a, e);
    data.inv_sigma_b = 1.0 / model.sigma_bearing_rad;
    data.cauchy_b = options.robust ? options.robust_scale * options.robust_scale : 0.0;
  }
  return data;
}

void add_cost(const Term& term, const Points& x, double& total) {
  std::array<double, kMaxResiduals> r{};
  const std::array<const double*, 2> params{x.col(term.i).data(), x.col(term.j).data()};
  term.cost->Evaluate(params.data(), r.data(), nullptr);
  for (int k = 0; k < term.cost->num_residuals(); ++k)
    total += 0.5 * r[static_cast<std::size_t>(k)] * r[static_cast<std::size_t>(k)];
}

double total_cost(const std::vector<Term>& terms, const Points& x) {
  double total = 0.0;
  for (const Term& t : terms) add_cost(t, x, total);
  return std::isfinite(total) ? total : std::numeric_limits<double>::infinity();
}

}  // namespace localizer

LinkResiduals link_residuals(const Measurements& z, std::size_t link, const SensorModel& model, const Vec& pi,
                             const Vec& pj, const LocalizerOptions& options) {
  const int dim = static_cast<int>(pi.size());
  if (link >= z.links.size() || pj.size() != pi.size() || (dim != 2 && dim != 3))
    throw std::invalid_argument("link_residuals: bad link index or positions");
  localizer::check_model(model);
  int nodes = 3;
  for (const Link& l : z.links) nodes = std::max({nodes, l.i + 1, l.j + 1});
  const Measurements corrected = without_offsets(z, model);  // as localize_ml reads it
  const localizer::Usable usable = localizer::validate(corrected, model, dim, nodes);
  LinkResiduals out;
  const std::unique_ptr<localizer::LinkResidualBlock> cost =
      localizer::make_cost(dim, localizer::link_data(corrected, link, model, usable, options));
  if (!cost) return out;
  const int n = cost->num_residuals();
  out.r.resize(n);
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> ji(n, dim), jj(n, dim);
  const std::array<const double*, 2> params{pi.data(), pj.data()};
  std::array<double*, 2> jac{ji.data(), jj.data()};
  cost->Evaluate(params.data(), out.r.data(), jac.data());
  out.jacobian_i = ji;
  out.jacobian_j = jj;
  return out;
}

}  // namespace skein
