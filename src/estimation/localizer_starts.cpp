// The snapshot localizer's starts (step 1 of skein/estimation/localizer.h, which has the
// mathematics): classical MDS with missing pairs, SMACOF, the random restarts of sparse graphs
// and the choice among the starts (the bearing start is localizer_bearing_start.cpp).
//
// MDS is aligned by the gauge itself (user at the origin, UAV 1 on +x, UAV 2 in the
// xy-plane at y ≥ 0, UAV 3 at z ≥ 0); its scale is left as measured and UAV 1 is then
// replaced by its known position: Levenberg–Marquardt absorbs the rest in a few steps.
#include "estimation/localizer_internal.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <Eigen/QR>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <utility>

namespace skein {
namespace localizer {
namespace {

constexpr double kSmacofTolerance = 1e-6;         ///< relative stress decrease that stops SMACOF
constexpr int kRestartSmacofIterations = 200;     ///< SMACOF of a random restart
constexpr double kRestartSmacofTolerance = 1e-7;

/// Puts D × M positions in the gauge: node 0 at the origin, node 1 on +x, node 2 in the
/// xy-plane at y ≥ 0 and (3-D) node 3 at z ≥ 0. Degenerate configurations keep a valid
/// rotation (any axis perpendicular to the ones already fixed).
Points to_gauge(Points x) {
  const Eigen::Index dim = x.rows();
  const Vec origin = x.col(0);
  x.colwise() -= origin;
  Eigen::MatrixXd axes = Eigen::MatrixXd::Identity(dim, dim);  // rows: the frame's axes
  const double scale = std::max(1.0, x.cwiseAbs().maxCoeff());
  Vec ex = x.col(1);
  if (ex.norm() > 1e-12 * scale)
    ex.normalize();
  else
    ex = Vec::Unit(dim, 0);
  if (dim == 2) {
    axes.row(0) = ex.transpose();
    axes(1, 0) = -ex[1];
    axes(1, 1) = ex[0];
  } else {
    Vec ey = x.col(2) - x.col(2).dot(ex) * ex;
    if (ey.norm() <= 1e-12 * scale) {  // any perpendicular: Gram–Schmidt on the least aligned axis
      Eigen::Index k = 0;
      ex.cwiseAbs().minCoeff(&k);
      ey = Vec::Unit(dim, k) - ex[k] * ex;
    }
    ey.normalize();
    const Eigen::Vector3d x3 = ex, y3 = ey;
    axes.row(0) = ex.transpose();
    axes.row(1) = ey.transpose();
    axes.row(2) = x3.cross(y3).transpose();
  }
  x = axes * x;
  if (x.cols() > 2 && x(1, 2) < 0.0) x.row(1) *= -1.0;
  if (dim == 3 && x.cols() > 3 && x(2, 3) < 0.0) x.row(2) *= -1.0;
  return x;
}

/// The `d` largest eigenpairs of the symmetric b (eigenvalues descending) by the full
/// eigensolver; eigenvalues beyond b's size are 0.
std::pair<Eigen::VectorXd, Eigen::MatrixXd> top_eigenpairs_full(const Eigen::MatrixXd& b, int d) {
  const Eigen::Index m = b.rows();
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(b);
  Eigen::VectorXd values(d);
  Eigen::MatrixXd vectors = Eigen::MatrixXd::Zero(m, d);
  for (Eigen::Index k = 0; k < std::min<Eigen::Index>(d, m); ++k) {
    values[k] = eig.eigenvalues()[m - 1 - k];
    vectors.col(k) = eig.eigenvectors().col(m - 1 - k);
  }
  for (Eigen::Index k = m; k < d; ++k) values[k] = 0.0;
  return std::pair{values, vectors};
}

/// The `d` algebraically largest eigenpairs of the symmetric b (eigenvalues descending), by
/// orthogonal (subspace) iteration on a block of d + 3 vectors with Rayleigh–Ritz (the whole
/// spectrum is not needed). Falls back to the full eigensolver when the iteration has not
/// converged (‖B v − λ v‖ ≤ 1e-10 ‖B‖) within its budget or the block cannot hold the top d
/// (tiny or rank-deficient b).
std::pair<Eigen::VectorXd, Eigen::MatrixXd> top_eigenpairs(const Eigen::MatrixXd& b, int d) {
  const Eigen::Index m = b.rows();
  const Eigen::Index p = std::min<Eigen::Index>(m, d + 3);
  if (m <= 4 * p) return top_eigenpairs_full(b, d);
  const double norm = b.cwiseAbs().rowwise().sum().maxCoeff();  // ‖B‖∞ ≥ spectral radius
  if (!(norm > 0.0)) return top_eigenpairs_full(b, d);
  // The block converges to the p eigenvalues of largest |λ|; Rayleigh–Ritz then takes the
  // algebraically largest d among them (an MDS matrix has few, small negative eigenvalues;
  // should more than p − d of them outweigh λ_d, the residual test fails and the full solver runs).
  std::mt19937_64 rng(0x3d5u);
  std::normal_distribution<double> normal;
  Eigen::MatrixXd q(m, p);
  for (Eigen::Index k = 0; k < q.size(); ++k) q.data()[k] = normal(rng);
  Eigen::MatrixXd y(m, p);
  constexpr int kIterations = 300;
  constexpr int kRitzEvery = 5;  // Rayleigh–Ritz after every 5th iteration
  for (int it = 0; it < kIterations; ++it) {
    y.noalias() = b * q;
    q = Eigen::HouseholderQR<Eigen::MatrixXd>(y).householderQ() * Eigen::MatrixXd::Identity(m, p);
    if (it % kRitzEvery != kRitzEvery - 1) continue;
    // Rayleigh–Ritz on the block; converged when the top d Ritz pairs' residuals are small.
    const Eigen::MatrixXd bq = b * q;
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> ritz(q.transpose() * bq);
    bool done = true;
    Eigen::VectorXd values(d);
    Eigen::MatrixXd vectors(m, d);
    for (int k = 0; k < d && done; ++k) {
      const Eigen::VectorXd w = ritz.eigenvectors().col(p - 1 - k);
      values[k] = ritz.eigenvalues()[p - 1 - k];
      vectors.col(k) = q * w;
      done = (bq * w - values[k] * vectors.col(k)).norm() <= 1e-10 * norm;
    }
    if (done) return std::pair{values, vectors};
  }
  return top_eigenpairs_full(b, d);
}

/// X = V_D Λ_D^{1/2} of B = −½ H D⁽²⁾ H, in the eigenvectors' (arbitrary) frame.
Points mds_configuration(const Eigen::MatrixXd& distances, int dimension) {
  const Eigen::Index m = distances.rows();
  Eigen::MatrixXd b = (0.5 * (distances + distances.transpose())).array().square().matrix();
  const Eigen::VectorXd mean = b.rowwise().mean();
  const double total = mean.mean();
  b = (-0.5 * ((b.colwise() - mean).rowwise() - mean.transpose()).array() - 0.5 * total).matrix();
  const auto [values, vectors] = top_eigenpairs(b, dimension);
  Points x = Points::Zero(dimension, m);
  for (Eigen::Index k = 0; k < std::min<Eigen::Index>(dimension, m); ++k)
    x.row(k) = std::sqrt(std::max(0.0, values[k])) * vectors.col(k).transpose();
  return x;
}

/// Complete distance matrix: measured ranges, missing pairs by shortest paths
/// (Floyd–Warshall), unreachable pairs at the largest finite distance.
Eigen::MatrixXd complete_distances(const Measurements& z, const Usable& usable, int node_count) {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  Eigen::MatrixXd d = Eigen::MatrixXd::Constant(node_count, node_count, kInf);
  d.diagonal().setZero();
  for (std::size_t l = 0; l < z.links.size(); ++l) {
    if (!usable.range[l]) continue;
    const Link& link = z.links[l];
    d(link.i, link.j) = d(link.j, link.i) = z.range[static_cast<Eigen::Index>(l)];
  }
  if (d.allFinite()) return d;
  for (Eigen::Index k = 0; k < node_count; ++k)
    for (Eigen::Index j = 0; j < node_count; ++j) {
      const double dkj = d(k, j);
      if (dkj < kInf) d.col(j) = d.col(j).cwiseMin((d.col(k).array() + dkj).matrix());
    }
  double largest = 0.0;
  for (Eigen::Index k = 0; k < d.size(); ++k)
    if (std::isfinite(d.data()[k])) largest = std::max(largest, d.data()[k]);
  if (largest <= 0.0) largest = 1.0;
  for (Eigen::Index k = 0; k < d.size(); ++k)
    if (!std::isfinite(d.data()[k])) d.data()[k] = largest;
  return d;
}

/// Classical MDS of the measured ranges. Missing pairs start at their shortest-path length
/// (which overestimates, badly around a ring) and are then re-imputed from the embedding's
/// own distances, MDS and imputation alternating (MDS-MAP style) until they settle.
Points mds_with_missing_pairs(const Measurements& z, const Usable& usable, int node_count, int dimension) {
  std::vector<char> measured(static_cast<std::size_t>(node_count) * static_cast<std::size_t>(node_count), 0);
  for (std::size_t l = 0; l < z.links.size(); ++l)
    if (usable.range[l]) measured[pair_index(z.links[l].i, z.links[l].j, node_count)] = 1;
  Eigen::MatrixXd d = complete_distances(z, usable, node_count);
  Points x = mds_configuration(d, dimension);
  bool missing = false;
  for (int i = 0; i < node_count && !missing; ++i)
    for (int j = i + 1; j < node_count && !missing; ++j) missing = !measured[pair_index(i, j, node_count)];
  if (!missing) return x;
  constexpr int kRounds = 20;
  for (int round = 0; round < kRounds; ++round) {
    double change = 0.0, total = 0.0;
    for (int i = 0; i < node_count; ++i)
      for (int j = i + 1; j < node_count; ++j) {
        if (measured[pair_index(i, j, node_count)]) continue;
        const double dij = (x.col(i) - x.col(j)).norm();
        change += std::abs(dij - d(i, j));
        total += dij;
        d(i, j) = d(j, i) = dij;
      }
    x = mds_configuration(d, dimension);
    if (change <= 1e-6 * total) break;
  }
  return x;
}

/// SMACOF's graph: the measured pairs and the nodes they touch (the free set, in order of
/// first appearance).
struct StressGraph {
  struct Pair {
    int i, j;
    double delta;
  };
  std::vector<Pair> pairs;
  std::vector<int> index;  ///< node → row of the free set, −1 outside it
  std::vector<int> free;   ///< row of the free set → node
};

StressGraph stress_graph(const Measurements& z, const Usable& usable, int node_count) {
  StressGraph g;
  g.pairs.reserve(z.links.size());
  g.index.assign(static_cast<std::size_t>(node_count), -1);
  for (std::size_t l = 0; l < z.links.size(); ++l) {
    if (!usable.range[l]) continue;
    g.pairs.push_back({z.links[l].i, z.links[l].j, z.range[static_cast<Eigen::Index>(l)]});
  }
  for (const StressGraph::Pair& p : g.pairs)
    for (int n : {p.i, p.j})
      if (g.index[static_cast<std::size_t>(n)] < 0) {
        g.index[static_cast<std::size_t>(n)] = static_cast<int>(g.free.size());
        g.free.push_back(n);
      }
  return g;
}

/// The factor of V + 11ᵀ/f, V the Laplacian of the pairs: B X ⊥ 1, so
/// (V + 11ᵀ/f)⁻¹ B X = V⁺ B X (the centroid stays put); a tiny ridge keeps a graph of
/// several components finite.
Eigen::LLT<Eigen::MatrixXd> guttman_factor(const StressGraph& g) {
  const auto f = static_cast<Eigen::Index>(g.free.size());
  Eigen::MatrixXd v = Eigen::MatrixXd::Constant(f, f, 1.0 / static_cast<double>(f));
  for (const StressGraph::Pair& p : g.pairs) {
    const int a = g.index[static_cast<std::size_t>(p.i)], b = g.index[static_cast<std::size_t>(p.j)];
    v(a, a) += 1.0;
    v(b, b) += 1.0;
    v(a, b) -= 1.0;
    v(b, a) -= 1.0;
  }
  v.diagonal().array() += 1e-9;
  return Eigen::LLT<Eigen::MatrixXd>(v);
}

/// by = B(Y) Y (a column per free node, B_ij = −z / d_ij(Y)); returns the stress at y.
double guttman_rhs(const StressGraph& g, const Eigen::MatrixXd& y, Eigen::MatrixXd& by) {
  const Eigen::Index dim = y.rows();
  by.setZero();
  double stress = 0.0;
  for (const StressGraph::Pair& p : g.pairs) {
    const int a = g.index[static_cast<std::size_t>(p.i)], b = g.index[static_cast<std::size_t>(p.j)];
    std::array<double, 3> diff{};
    double d2 = 0.0;
    for (Eigen::Index c = 0; c < dim; ++c) {
      diff[static_cast<std::size_t>(c)] = y(c, a) - y(c, b);
      d2 += diff[static_cast<std::size_t>(c)] * diff[static_cast<std::size_t>(c)];
    }
    const double d = std::sqrt(d2);
    stress += (p.delta - d) * (p.delta - d);
    if (d <= kCoincident) continue;
    const double coef = p.delta / d;
    for (Eigen::Index c = 0; c < dim; ++c) {
      by(c, a) += coef * diff[static_cast<std::size_t>(c)];
      by(c, b) -= coef * diff[static_cast<std::size_t>(c)];
    }
  }
  return stress;
}

/// SMACOF (stress majorization, de Leeuw 1977) of the measured ranges, min Σ (z − d_ij)²,
/// every node free (the gauge is set afterwards). Each step is the Guttman transform
/// X ← V⁺ B(X) X with V the Laplacian of the measured pairs and B_ij = −z / d_ij(X); the
/// stress never increases. Missing pairs carry no weight. Unweighted on purpose: the
/// relative weights 1/z² of −Λ's small-noise form lock local folds in at the paper's noise
/// (tests/localizer_test.cpp), while the plain stress repairs the embedding's
/// internal distortions that classical MDS leaves (its strain weighs long links as d⁴).
Points smacof(Points x, const Measurements& z, const Usable& usable, int iterations, double tolerance) {
  const StressGraph graph = stress_graph(z, usable, static_cast<int>(x.cols()));
  if (graph.pairs.empty() || iterations <= 0) return x;
  const auto f = static_cast<Eigen::Index>(graph.free.size());
  const Eigen::LLT<Eigen::MatrixXd> factor = guttman_factor(graph);
  if (factor.info() != Eigen::Success) return x;
  Eigen::MatrixXd y(x.rows(), f), by(x.rows(), f);  // a column per free node
  for (Eigen::Index k = 0; k < f; ++k) y.col(k) = x.col(graph.free[static_cast<std::size_t>(k)]);
  double previous = std::numeric_limits<double>::infinity();
  for (int it = 0; it < iterations; ++it) {
    const double stress = guttman_rhs(graph, y, by);
    if (previous - stress <= tolerance * stress) break;
    previous = stress;
    const Eigen::MatrixXd next = factor.solve(by.transpose()).transpose();
    if (!next.allFinite()) break;
    y = next;
  }
  for (Eigen::Index k = 0; k < f; ++k) x.col(graph.free[static_cast<std::size_t>(k)]) = y.col(k);
  return x;
}

/// The start of least LM cost among `candidates` (and, with bearings, their reflections;
/// range-only mirrors cost the same), known coordinates pinned.
Points best_start(std::vector<Points> candidates, const Problem& p) {
  const int flips = p.model.ranging() && p.model.bearing() ? flip_count(p.gauge.dimension) : 1;
  Points best;
  double best_cost = std::numeric_limits<double>::infinity();
  for (Points& c : candidates) {
    if (!c.allFinite()) continue;
    pin_known(c, p.u1, p.gauge);
    for (int k = 0; k < flips; ++k) {
      Points y = flipped(c, k);
      const double cost = total_cost(p.terms, y);
      if (best.size() == 0 || cost < best_cost) {
        best_cost = cost;
        best = std::move(y);
      }
    }
  }
  if (best.size() == 0) {
    best = Points::Zero(p.gauge.dimension, p.gauge.node_count());
    pin_known(best, p.u1, p.gauge);
  }
  return best;
}

/// The bearing start, swept for outliers when the losses are robust.
Points bearing_start(const Problem& p) {
  Points x = bearing_initialization(p);
  if (p.options.robust && x.allFinite()) robust_bearing_sweeps(x, p);
  return x;
}

}  // namespace

Points initialize(const Problem& p) {
  if (!p.model.ranging()) return best_start({bearing_start(p)}, p);
  const Points raw = mds_with_missing_pairs(p.z, p.usable, p.gauge.node_count(), p.gauge.dimension);
  std::vector<Points> candidates{to_gauge(raw)};
  if (p.options.smacof_iterations > 0)
    candidates.push_back(to_gauge(smacof(raw, p.z, p.usable, p.options.smacof_iterations, kSmacofTolerance)));
  // Hybrid: the bearings' own start too. A range-only start can hold a node folded across its
  // neighbours, a place its bearings contradict but robust (Cauchy) losses then ignore.
  if (p.model.bearing()) candidates.push_back(bearing_start(p));
  return best_start(std::move(candidates), p);
}

Points random_start(const Problem& p, int restart) {
  std::vector<double> ranges;
  for (std::size_t l = 0; l < p.z.links.size(); ++l)
    if (p.usable.range[l]) ranges.push_back(p.z.range[static_cast<Eigen::Index>(l)]);
  const double spread = ranges.empty() ? 1.0 : [&] {
    std::nth_element(ranges.begin(), ranges.begin() + static_cast<std::ptrdiff_t>(ranges.size() / 2), ranges.end());
    return ranges[ranges.size() / 2];
  }();
  std::mt19937_64 rng(0x5eed0000u + static_cast<std::uint64_t>(restart));
  std::uniform_real_distribution<double> u(-spread, spread);
  Points x(p.gauge.dimension, p.gauge.node_count());
  for (Eigen::Index k = 0; k < x.size(); ++k) x.data()[k] = u(rng);
  Points relaxed = smacof(std::move(x), p.z, p.usable, kRestartSmacofIterations, kRestartSmacofTolerance);
  return best_start({to_gauge(std::move(relaxed))}, p);
}

}  // namespace localizer

Points classical_mds(const Eigen::MatrixXd& distances, int dimension) {
  if (dimension != 2 && dimension != 3)
    throw std::invalid_argument("classical_mds: dimension must be 2 or 3, got " + std::to_string(dimension));
  if (distances.cols() != distances.rows() || distances.rows() < 2)
    throw std::invalid_argument("classical_mds: needs a square distance matrix of at least 2 nodes");
  if (!distances.allFinite() || (distances.array() < 0.0).any())
    throw std::invalid_argument("classical_mds: distances must be finite and non-negative");
  return localizer::to_gauge(localizer::mds_configuration(distances, dimension));
}

}  // namespace skein
