// The snapshot localizer's pipeline (skein/estimation/localizer.h has the mathematics):
// validation, the gauge, the problem, steps 3 (reflection) and 4 (covariance) and
// localize_ml. The other stages: localizer_internal.h lists their files.
#include "skein/estimation/localizer.h"
#include "estimation/localizer_internal.h"
#include "bounds/fisher.h"


#include <cmath>
#include <limits>
#include <numbers>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>

#include "skein/core/frame.h"

namespace skein {
namespace localizer {
namespace {

constexpr double kPi = std::numbers::pi;

// The flips of reflection(): bits of flipped()'s k.
constexpr int kFlipY = 1;  ///< negates y
constexpr int kFlipZ = 2;  ///< negates z (3-D)

std::string link_name(std::size_t l, const Link& link) {
  std::ostringstream s;
  s << "link " << l << " (" << link.i << ", " << link.j << ")";
  return s.str();
}

[[noreturn]] void fail(const std::string& message) { throw MeasurementError("localize_ml: " + message); }

void check_shape(int dimension, int node_count, const Vec& uav1) {
  if (dimension != 2 && dimension != 3) fail("dimension must be 2 or 3, got " + std::to_string(dimension));
  if (node_count < 3)
    fail("node_count must be at least 3 (user, UAV 1, UAV 2), got " + std::to_string(node_count));
  if (uav1.size() != dimension)
    fail("uav1 has " + std::to_string(uav1.size()) + " coordinates, expected " + std::to_string(dimension));
  if (!uav1.allFinite() || !(uav1[0] > 0.0) ||
      uav1.tail(dimension - 1).cwiseAbs().maxCoeff() > 1e-6 * uav1[0])
    fail("uav1 must lie on the +x axis of the relative frame, (d1, 0[, 0]) with d1 > 0");
}

void check_sizes(const Measurements& z, const SensorModel& model, int dimension) {
  const std::size_t links = z.links.size();
  const auto n = static_cast<Eigen::Index>(links);
  if (model.ranging() && z.range.size() != n)
    fail("z.range has " + std::to_string(z.range.size()) + " values for " + std::to_string(links) + " links");
  if (model.bearing() && (z.bearing.cols() != n || z.bearing.rows() != dimension - 1))
    fail("z.bearing is " + std::to_string(z.bearing.rows()) + " x " + std::to_string(z.bearing.cols()) +
         ", expected " + std::to_string(dimension - 1) + " x " + std::to_string(links) + " (angles x links)");
}

/// Whether link l's bearing value is valid: azimuth in [−π, π] (−π: the direction of π),
/// elevation in [−π/2, π/2].
bool valid_bearing(const Measurements& z, std::size_t l, int dimension) {
  const auto e = static_cast<Eigen::Index>(l);
  const double az = z.bearing(0, e);
  bool ok = std::isfinite(az) && std::abs(az) <= kPi;
  if (dimension == 3) {
    const double el = z.bearing(1, e);
    ok = ok && std::isfinite(el) && std::abs(el) <= 0.5 * kPi;
  }
  return ok;
}

void check_points(const std::optional<Points>& p, int dimension, int node_count, const char* name) {
  if (p && (p->rows() != dimension || p->cols() != node_count))
    throw std::invalid_argument(std::string("localize_ml: ") + name + " must be " + std::to_string(dimension) +
                                " x " + std::to_string(node_count) + ", got " + std::to_string(p->rows()) + " x " +
                                std::to_string(p->cols()));
}

/// Σ ‖x_n − ref_n‖² over the unknown nodes whose reference is finite.
double distance_to(const Points& x, const Points& ref) {
  double total = 0.0;
  for (Eigen::Index n = 2; n < x.cols(); ++n)
    if (ref.col(n).allFinite()) total += (x.col(n) - ref.col(n)).squaredNorm();
  return total;
}

/// Stage "start": the caller's `initial` (its known nodes pinned) when it is the start, else
/// initialize().
Points start_stage(const Problem& p, bool have_initial) {
  if (!have_initial) return initialize(p);
  Points init = *p.options.initial;
  pin_known(init, p.u1, p.gauge);
  return init;
}

/// Stage "reflection" of range-only data: the mirror of `estimate` closest to `ref` (the
/// prior, or the caller's start), else the gauge convention (UAV 2 at y ≥ 0; 3-D: and UAV 3
/// at z ≥ 0). Returns the flip (flipped()); 0 for other models.
int reflection(const Problem& p, const Points& estimate, const Points* ref) {
  int flip = 0;
  if (p.model.model != SensingModel::ranging) return flip;
  const int dimension = p.gauge.dimension;
  if (ref) {
    double best = std::numeric_limits<double>::infinity();
    for (int k = 0; k < flip_count(dimension); ++k) {
      const double dist = distance_to(flipped(estimate, k), *ref);
      if (dist < best) {
        best = dist;
        flip = k;
      }
    }
  } else {
    if (estimate(1, 2) < 0.0) flip |= kFlipY;
    if (dimension == 3 && p.gauge.node_count() > 3 && estimate(2, 3) < 0.0) flip |= kFlipZ;
  }
  return flip;
}

/// The Fisher information of the usable measurements at `estimate`, ranges and bearings.
Eigen::MatrixXd fisher_at(const Problem& p, const Points& estimate) {
  std::vector<Link> range_links, bearing_links;
  for (std::size_t l = 0; l < p.z.links.size(); ++l) {
    if (p.model.ranging() && p.usable.range[l]) range_links.push_back(p.z.links[l]);
    if (p.model.bearing() && p.usable.bearing[l]) bearing_links.push_back(p.z.links[l]);
  }
  Eigen::MatrixXd fisher = Eigen::MatrixXd::Zero(p.gauge.size, p.gauge.size);
  if (!range_links.empty()) {
    SensorModel m = p.model;
    m.model = SensingModel::ranging;
    fisher += fisher_information(estimate, range_links, m, p.gauge);
  }
  if (!bearing_links.empty()) {
    SensorModel m = p.model;
    m.model = SensingModel::bearing;
    fisher += fisher_information(estimate, bearing_links, m, p.gauge);
  }
  return fisher;
}

/// Stage "covariance": the Fisher information of the usable measurements at θ̂ (κ = J⁻¹, the
/// anchor-free CRLB at the estimate) into result.covariance (when asked), and the UAVs it
/// does not fix to within σ_max (the rule of bounds/fisher.h, unobservable()) into
/// result.unobservable.
void covariance_stage(const Problem& p, const Points& estimate, LocalizerResult& result) {
  const LocalizerOptions& o = p.options;
  FisherFactor factor(fisher_at(p, estimate), o.sigma_max_m);
  const FlooredDirections directions = factor.floored_directions();
  const Eigen::MatrixXd r = std::move(factor).covariance_factor();
  for (int n = 2; n < p.gauge.node_count(); ++n) {
    const int off = p.gauge.offset[n], f = p.gauge.free[n];
    if (unobservable(directions.unfloored_block(r, off, f), o.sigma_max_m)) result.unobservable.push_back(n);
  }
  Eigen::MatrixXd kappa;
  if (o.compute_covariance) kappa = r.transpose() * r;
  result.covariance = std::move(kappa);
}

/// Steps 3 and 4 on the chosen run: the reflection against `ref`, the covariance, and the
/// start's positions for the unobservable UAVs (on the kept side of the reflection).
LocalizerResult result_of(const Problem& p, const Run& chosen, const Points* ref) {
  LocalizerResult result;
  result.skipped_measurements = p.usable.skipped;
  result.cost = std::isfinite(chosen.cost) ? chosen.cost : 0.0;
  result.converged = chosen.converged;
  result.iterations = chosen.iterations;
  Points unflipped = chosen.estimate;
  pin_known(unflipped, p.u1, p.gauge);
  const int flip = reflection(p, unflipped, ref);
  result.mirrored = flip != 0;
  result.positions = flipped(unflipped, flip);
  covariance_stage(p, result.positions, result);
  if (!result.unobservable.empty()) {
    for (int n : result.unobservable) unflipped.col(n) = chosen.start.col(n);
    result.positions = flipped(unflipped, flip);
    const double cost = total_cost(p.terms, unflipped);
    if (std::isfinite(cost)) result.cost = cost;
  }
  return result;
}

}  // namespace

Usable validate(const Measurements& z, const SensorModel& model, int dimension, int node_count) {
  check_sizes(z, model, dimension);
  const std::size_t links = z.links.size();
  std::vector<char> seen(static_cast<std::size_t>(node_count) * static_cast<std::size_t>(node_count), 0);
  Usable u;
  u.range.assign(links, 0);
  u.bearing.assign(links, 0);
  for (std::size_t l = 0; l < links; ++l) {
    const Link& link = z.links[l];
    if (link.i < 0 || link.j < 0 || link.i >= node_count || link.j >= node_count)
      fail(link_name(l, link) + ": names a node outside 0.." + std::to_string(node_count - 1));
    if (link.i >= link.j) fail(link_name(l, link) + ": needs i < j");
    char& s = seen[pair_index(link.i, link.j, node_count)];
    if (s) fail(link_name(l, link) + ": repeats an earlier link of the same pair");
    s = 1;
    if (model.ranging()) {
      const double r = z.range[static_cast<Eigen::Index>(l)];
      if (std::isfinite(r) && r > 0.0)
        u.range[l] = 1;
      else
        ++u.skipped;
    }
    if (model.bearing()) {
      if (!valid_bearing(z, l, dimension))
        ++u.skipped;
      else if (link.los)
        u.bearing[l] = 1;
    }
  }
  return u;
}

void check_model(const SensorModel& model) {
  auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  if (model.ranging() && !(range_law::valid(model.range_los, model.noise) && range_law::valid(model.range_nlos, model.noise)))
    throw std::invalid_argument(
        "localize_ml: the ranging spread σ(d) = σ_m + σ_r d (LOS and NLOS) must have finite σ_m, σ_r ≥ 0, not both 0 "
        "(σ_m = 0 under the lognormal law)");
  if (model.bearing() && !positive(model.sigma_bearing_rad))
    throw std::invalid_argument("localize_ml: the bearing σ0_b must be finite and > 0");
}

Points flipped(const Points& x, int k) {
  Points y = x;
  for (Eigen::Index c = 1; c < x.rows(); ++c)
    if (k & (1 << (c - 1))) y.row(c) *= -1.0;
  return y;
}

void pin_known(Points& x, const Vec& uav1, const Gauge& gauge) {
  for (int n = 0; n < gauge.node_count(); ++n)
    for (int c = gauge.free[n]; c < gauge.dimension; ++c) x(c, n) = n == 1 ? uav1[c] : 0.0;
}

Problem::Problem(const Measurements& z_, const SensorModel& model_, const LocalizerOptions& options_)
    : z(z_), model(model_), options(options_),
      usable(validate(z_, model_, options_.dimension, options_.node_count)),
      gauge(Gauge::anchor_free(options_.dimension, options_.node_count)), u1(Vec::Zero(options_.dimension)),
      known(Points::Zero(options_.dimension, options_.node_count)) {
  u1[0] = options.uav1[0];
  known.col(1) = u1;
  terms.reserve(z.links.size());
  for (std::size_t l = 0; l < z.links.size(); ++l) {
    const Link& link = z.links[l];
    if (gauge.free[link.i] == 0 && gauge.free[link.j] == 0) continue;
    LinkData data = link_data(z, l, model, usable, options);
    data.cauchy_widening = &widening;
    data.range_widening = &range_widening;
    std::unique_ptr<LinkResidualBlock> cost = make_cost(options.dimension, data);
    const bool ranged = model.ranging() && usable.range[l];
    if (cost) terms.push_back({std::move(cost), link.i, link.j, ranged, l});
  }
}

Problem::~Problem() = default;

}  // namespace localizer

LocalizerOptions LocalizerOptions::starting_at(const Points& initial, const Vec& uav1) {
  LocalizerOptions o;
  o.dimension = static_cast<int>(initial.rows());
  o.node_count = static_cast<int>(initial.cols());
  o.uav1 = uav1;
  o.initial = initial;
  return o;
}

LocalizerResult localize_ml(const Measurements& z, const SensorModel& model, const LocalizerOptions& options) {
  using namespace localizer;
  check_shape(options.dimension, options.node_count, options.uav1);
  check_model(model);
  check_points(options.prior, options.dimension, options.node_count, "prior");
  check_points(options.initial, options.dimension, options.node_count, "initial");
  if (!model.range_offset_m.empty() && model.range_offset_m.size() != static_cast<std::size_t>(options.node_count))
    throw std::invalid_argument("localize_ml: the ranging offsets must give one per node");
  Measurements corrected;  // every stage reads d + v: the ranges less their known offsets
  if (!model.range_offset_m.empty()) corrected = without_offsets(z, model);
  Problem p(model.range_offset_m.empty() ? z : corrected, model, options);
  const bool have_initial = options.initial && options.initial->allFinite();

  const Points init = start_stage(p, have_initial);
  Solve solve(p, init);
  const Run chosen = repair(p, solve, solve(init), init, have_initial);
  const std::optional<Points>& ref = options.prior ? options.prior : options.initial;
  return result_of(p, chosen, ref ? &*ref : nullptr);
}

}  // namespace skein
