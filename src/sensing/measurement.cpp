#include "skein/sensing/measurement.h"

#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>

#include "skein/sensing/observation.h"

namespace skein {

const char* to_string(SensingModel m) {
  switch (m) {
    case SensingModel::ranging: return "ranging";
    case SensingModel::bearing: return "bearing";
    case SensingModel::hybrid: return "hybrid";
  }
  return "?";
}

const char* to_string(RangingLaw law) {
  switch (law) {
    case RangingLaw::rss: return "rss";
    case RangingLaw::additive: return "additive";
  }
  return "?";
}

const char* to_string(RangingNoise n) {
  switch (n) {
    case RangingNoise::gaussian: return "gaussian";
    case RangingNoise::lognormal: return "lognormal";
    case RangingNoise::student_t: return "student_t";
    case RangingNoise::excess: return "excess";
  }
  return "?";
}
namespace {

constexpr double kCoincident = 1e-12;

double ln_sqrt_two_pi() { return 0.5 * std::log(kTwoPi); }  // the angles' normalization

}  // namespace

SensorModel SensorModel::from(const Sensing& s) {
  SensorModel m;
  m.model = s.model;
  m.noise = s.ranging.noise;
  m.range_los = ranging_spread(s.ranging, true);
  m.range_nlos = ranging_spread(s.ranging, false);
  m.range_offset_m = s.ranging.offsets_m;
  m.sigma_bearing_rad = s.bearing.sigma_deg * std::numbers::pi / 180.0;
  m.xi = s.xi;
  m.max_range_m = s.max_range_m;
  return m;
}

double ranging_sigma0(const RangingParams& p, bool los) {
  return std::log(10.0) / (10.0 * p.path_loss_exponent) * (p.sigma_sh_db + (los ? 0.0 : p.nlos_bias_db));
}

range_law::Spread ranging_spread(const RangingParams& p, bool los) {
  const double dof = p.noise == RangingNoise::student_t ? p.dof : std::numeric_limits<double>::infinity();
  if (p.law == RangingLaw::rss) return {0.0, ranging_sigma0(p, los), dof};
  range_law::Spread s{los ? p.sigma_m : p.nlos_sigma_m.value_or(p.sigma_m), p.sigma_per_m, dof};
  if (p.noise == RangingNoise::excess) {
    s.excess_probability = p.excess_probability;
    s.excess_mean_m = p.excess_mean_m;
  }
  return s;
}

std::vector<Link> all_links(const Points& nodes, const std::vector<Box>& obstacles) {
  const int m = static_cast<int>(nodes.cols());
  std::vector<Link> links;
  links.reserve(static_cast<std::size_t>(m) * (m - 1) / 2);
  for (int i = 0; i < m; ++i)
    for (int j = i + 1; j < m; ++j)
      links.push_back({i, j, obstacles.empty() || line_of_sight(nodes.col(i), nodes.col(j), obstacles)});
  return links;
}

std::vector<Link> links_within(const Points& nodes, const std::vector<Box>& obstacles, double max_range_m) {
  std::vector<Link> links;
  links_within(nodes, obstacles, max_range_m, links);
  return links;
}

void links_within(const Points& nodes, const std::vector<Box>& obstacles, double max_range_m,
                  std::vector<Link>& links) {
  links.clear();
  auto add = [&](int i, int j) {
    links.push_back({i, j, obstacles.empty() || line_of_sight(nodes.col(i), nodes.col(j), obstacles)});
  };
  if (!(max_range_m < std::numeric_limits<double>::infinity())) {
    const int m = static_cast<int>(nodes.cols());
    for (int i = 0; i < m; ++i)
      for (int j = i + 1; j < m; ++j) add(i, j);
    return;
  }
  for (const auto& [i, j] : pairs_within(nodes, max_range_m)) add(i, j);
}

std::vector<int> link_components(int node_count, const std::vector<Link>& links) {
  std::vector<int> parent(static_cast<std::size_t>(std::max(0, node_count)));
  for (int n = 0; n < node_count; ++n) parent[static_cast<std::size_t>(n)] = n;
  auto root = [&](int n) {
    while (parent[static_cast<std::size_t>(n)] != n) {
      parent[static_cast<std::size_t>(n)] = parent[static_cast<std::size_t>(parent[static_cast<std::size_t>(n)])];
      n = parent[static_cast<std::size_t>(n)];
    }
    return n;
  };
  for (const Link& l : links) {
    if (l.i < 0 || l.j < 0 || l.i >= node_count || l.j >= node_count) continue;
    const int a = root(l.i), b = root(l.j);
    if (a != b) parent[static_cast<std::size_t>(std::max(a, b))] = std::min(a, b);  // the smaller node is the root
  }
  std::vector<int> label(parent.size(), -1), component(parent.size(), 0);
  int next = 0;
  for (int n = 0; n < node_count; ++n) {
    const int r = root(n);
    if (label[static_cast<std::size_t>(r)] < 0) label[static_cast<std::size_t>(r)] = next++;
    component[static_cast<std::size_t>(n)] = label[static_cast<std::size_t>(r)];
  }
  return component;
}

namespace {

template <int D>
void measure_d(const Points& nodes, const SensorModel& model, std::mt19937_64& rng, Measurements& z) {
  using V = Eigen::Matrix<double, D, 1>;
  std::normal_distribution<double> normal(0.0, 1.0);
  std::uniform_real_distribution<double> uniform(0.0, kTwoPi);
  for (std::size_t l = 0; l < z.links.size(); ++l) {
    const Link& link = z.links[l];
    const auto e = static_cast<Eigen::Index>(l);
    // Δ as the dynamic-size column difference: Eigen rounds the norm of a dynamic-size vector
    // unlike that of a fixed-size one, and seeded runs (`skein reproduce`) depend on the drawn
    // ranges to the last bit.
    const auto delta = nodes.col(link.i) - nodes.col(link.j);
    if (model.ranging()) {
      const double d = range(delta);
      const range_law::Spread s = model.spread(link);
      const double n = normal(rng);
      z.range[e] = range_law::visit(model.noise, [&](auto law) { return law.draw(d, s, n, rng); }) + model.offset(link);
    }
    if (model.bearing()) {
      const Eigen::Matrix<double, D - 1, 1> phi = bearing(V(delta));
      for (int a = 0; a < D - 1; ++a)
        z.bearing(a, e) = link.los ? wrap_angle(phi[a] + model.sigma_bearing_rad * normal(rng))
                                   : wrap_angle(uniform(rng));
    }
  }
}

template <int D>
double log_likelihood_d(const Measurements& z, const Points& nodes, const SensorModel& model, Points* gradient_out) {
  using V = Eigen::Matrix<double, D, 1>;
  using A = Eigen::Matrix<double, D - 1, 1>;
  constexpr int angles = D - 1;
  const double sb2 = model.sigma_bearing_rad * model.sigma_bearing_rad;
  double total = 0.0;
  auto add_gradient = [&](const Link& link, const Eigen::Matrix<double, 1, D>& g) {
    gradient_out->col(link.i).template head<D>() += g.transpose();
    gradient_out->col(link.j).template head<D>() -= g.transpose();
  };
  for (std::size_t l = 0; l < z.links.size(); ++l) {
    const Link& link = z.links[l];
    const auto e = static_cast<Eigen::Index>(l);
    const V delta = nodes.col(link.i).template head<D>() - nodes.col(link.j).template head<D>();
    Eigen::Matrix<double, 1, D> range_jacobian;
    const double d = range(delta, gradient_out ? &range_jacobian : nullptr);
    if (d < kCoincident) continue;
    if (model.ranging() && z.range.size() > 0) {
      double dlnf_dd = 0.0;
      const range_law::Spread s = model.spread(link);
      const double zr = z.range[e] - model.offset(link);
      total += range_law::visit(model.noise, [&](auto law) { return law.log_density(zr, d, s, dlnf_dd); });
      if (gradient_out) add_gradient(link, dlnf_dd * range_jacobian);
    }
    if (model.bearing() && z.bearing.size() > 0) {
      if (!link.los) {
        total -= static_cast<double>(angles) * std::log(kTwoPi);
        continue;
      }
      if (!bearing_defined(delta, kCoincident)) continue;  // azimuth undefined (3-D pole)
      Eigen::Matrix<double, D - 1, D> jacobian;
      const A phi = bearing(delta, gradient_out ? &jacobian : nullptr);
      A residual;
      for (int a = 0; a < angles; ++a) residual[a] = wrap_angle(z.bearing(a, e) - phi[a]);
      total += -static_cast<double>(angles) * (ln_sqrt_two_pi() + std::log(model.sigma_bearing_rad)) -
               residual.squaredNorm() / (2.0 * sb2);
      if (gradient_out) add_gradient(link, residual.transpose() * jacobian / sb2);
    }
  }
  return total;
}

}  // namespace

Measurements without_offsets(const Measurements& z, const SensorModel& model) {
  Measurements out = z;
  if (model.range_offset_m.empty() || z.range.size() == 0) return out;
  for (std::size_t l = 0; l < z.links.size(); ++l) out.range[static_cast<Eigen::Index>(l)] -= model.offset(z.links[l]);
  return out;
}

Measurements measure(const Points& nodes, const std::vector<Link>& links, const SensorModel& model,
                     std::mt19937_64& rng) {
  if (!model.range_offset_m.empty() && model.range_offset_m.size() != static_cast<std::size_t>(nodes.cols()))
    throw std::invalid_argument("measure: the ranging offsets must give one per node");
  Measurements z;
  z.links = links;
  if (model.ranging()) z.range.resize(static_cast<Eigen::Index>(links.size()));
  if (model.bearing()) z.bearing.resize(nodes.rows() - 1, static_cast<Eigen::Index>(links.size()));
  if (nodes.rows() == 2) {
    measure_d<2>(nodes, model, rng, z);
  } else {
    measure_d<3>(nodes, model, rng, z);
  }
  return z;
}

double log_likelihood(const Measurements& z, const Points& nodes, const SensorModel& model,
                      Points* gradient_out) {
  if (gradient_out) *gradient_out = Points::Zero(nodes.rows(), nodes.cols());
  return nodes.rows() == 2 ? log_likelihood_d<2>(z, nodes, model, gradient_out)
                           : log_likelihood_d<3>(z, nodes, model, gradient_out);
}

}  // namespace skein
