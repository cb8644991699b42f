#include "skein/estimation/localizer.h"
#include "estimation/localizer_internal.h"
#include "bounds/fisher.h"

#include <ceres/ceres.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <memory>
#include <numbers>
#include <optional>
#include <random>
#include <sstream>
#include <string>

#include "skein/core/frame.h"

// Design notes (see the header for the mathematics).
// - One residual block per link holding every residual of that link (range: 2 for the
//   gaussian law, 1 for the lognormal law; bearing: D − 1 angles), with analytic Jacobians
//   (SizedCostFunction). The robust losses are folded into the residuals,
//   r̃ = sign(r) √ρ(r²), dr̃/dr = ρ'(r²) r / √ρ(r²): the gradient of ½ r̃² is exactly that of
//   ½ ρ(r²), and one block per link (instead of one per loss) halves Ceres' per-block cost.
//   Huber on the range residual r (not on the log-determinant term r'), Cauchy on each angle.
// - The log-determinant term of the gaussian law: r'² = 2 ln(d/z) + c with c = 2 ln 10, real
//   for d > z/10; below r'² = a0 it continues linearly in ln d (a region of no statistical
//   weight: there (z − d)/(σ0 d) > 9/σ0 already dominates), so it is defined for every d > 0.
// - The known nodes (user, UAV 1) are constant parameter blocks; in 3-D UAV 2's z is held at
//   0 by a SubsetManifold (the frame's gauge). Links between two known nodes are left out.
// - MDS is aligned by the gauge itself (user at the origin, UAV 1 on +x, UAV 2 in the
//   xy-plane at y ≥ 0, UAV 3 at z ≥ 0); its scale is left as measured and UAV 1 is then
//   replaced by its known position: Levenberg–Marquardt absorbs the rest in a few steps.

namespace skein {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kCoincident = 1e-12;
constexpr double kLogOffset = 2.0 * std::numbers::ln10;  // c of r'² = 2 ln(d/z) + c
constexpr double kLogFloor = 0.25;                        // a0: r' continues linearly below

// ---------------------------------------------------------------------------------------
// Residuals.

/// What one link's cost function needs.
struct LinkData {
  int range_kind = 0;  ///< 0 none, 2 gaussian (r, r'), 1 lognormal
  double z = 1.0;      ///< range [m]
  double log_z = 0.0;
  double sigma0 = 1.0;
  double huber = 0.0;  ///< Huber scale in σ units, 0 = off
  bool bearing = false;
  std::array<double, 2> angle{};  ///< azimuth (, elevation) [rad]
  double inv_sigma_b = 1.0;
  double cauchy_b = 0.0;  ///< Cauchy b = scale², 0 = off
  /// Optional multiplier of the Cauchy b, shared by all links of a solve (graduated
  /// non-convexity: wide first, then the nominal scale); null = 1.
  const double* cauchy_widening = nullptr;
};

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

template <int D, int R, int B>
class LinkCost final : public ceres::SizedCostFunction<R + B, D, D> {
 public:
  explicit LinkCost(const LinkData& data) : data_(data) {}

  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    using V = Eigen::Matrix<double, D, 1>;
    using J = Eigen::Matrix<double, 1, D>;
    using G = Eigen::Matrix<double, R + B, D, Eigen::RowMajor>;
    const Eigen::Map<const V> pi(parameters[0]);
    const Eigen::Map<const V> pj(parameters[1]);
    const V delta = pi - pj;
    J u;  // ∂d/∂Δ (observation.h), zero on a coincident link
    const double d_raw = range(delta, &u);
    const double d = std::max(d_raw, kCoincident);
    if (!(d_raw > kCoincident)) u.setZero();
    G g;  // ∂r/∂Δ, Δ = p_i − p_j
    if constexpr (R == 2) {
      // r = (z − d)/(σ0 d), r' = √(2 ln(d/z) + c): ½r² + ½r'² = −ln f + const.
      double k = 1.0;
      residuals[0] = huber((data_.z - d) / (data_.sigma0 * d), data_.huber, k);
      g.row(0) = (-k * data_.z / (data_.sigma0 * d * d)) * u;
      const double a = 2.0 * (std::log(d) - data_.log_z) + kLogOffset;
      double dr = 0.0;
      if (a >= kLogFloor) {
        residuals[1] = std::sqrt(a);
        dr = 1.0 / (d * residuals[1]);
      } else {
        const double root = std::sqrt(kLogFloor);
        residuals[1] = root + (a - kLogFloor) / (2.0 * root);
        dr = 1.0 / (d * root);
      }
      g.row(1) = dr * u;
    } else if constexpr (R == 1) {
      // r = (ln z − ln d)/σ0.
      double k = 1.0;
      residuals[0] = huber((data_.log_z - std::log(d)) / data_.sigma0, data_.huber, k);
      g.row(0) = (-k / (data_.sigma0 * d)) * u;
    }
    if constexpr (B > 0) {
      // r = wrap(z − φ)/σ_b, ∂r/∂Δ = −(∂φ/∂Δ)/σ_b; the same for ε in 3-D. At the pole (ρ ≈ 0)
      // the angles keep their residuals with a zero Jacobian.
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
  LinkData data_;
};

template <int D>
std::unique_ptr<ceres::CostFunction> make_cost_d(const LinkData& data) {
  constexpr int kB = D - 1;
  switch (data.range_kind) {
    case 2:
      if (data.bearing) return std::make_unique<LinkCost<D, 2, kB>>(data);
      return std::make_unique<LinkCost<D, 2, 0>>(data);
    case 1:
      if (data.bearing) return std::make_unique<LinkCost<D, 1, kB>>(data);
      return std::make_unique<LinkCost<D, 1, 0>>(data);
    default:
      if (data.bearing) return std::make_unique<LinkCost<D, 0, kB>>(data);
      return nullptr;
  }
}

std::unique_ptr<ceres::CostFunction> make_cost(int dimension, const LinkData& data) {
  return dimension == 2 ? make_cost_d<2>(data) : make_cost_d<3>(data);
}

// ---------------------------------------------------------------------------------------
// Validation.

/// Which measurement of each link is usable.
struct Usable {
  std::vector<char> range;    ///< valid range value
  std::vector<char> bearing;  ///< valid bearing value on a LOS link (NLOS bearings carry nothing)
  int skipped = 0;
};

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

Usable validate(const Measurements& z, const SensorModel& model, int dimension, int node_count) {
  const std::size_t links = z.links.size();
  const auto n = static_cast<Eigen::Index>(links);
  if (model.ranging() && z.range.size() != n)
    fail("z.range has " + std::to_string(z.range.size()) + " values for " + std::to_string(links) + " links");
  if (model.bearing() && (z.bearing.cols() != n || z.bearing.rows() != dimension - 1))
    fail("z.bearing is " + std::to_string(z.bearing.rows()) + " x " + std::to_string(z.bearing.cols()) +
         ", expected " + std::to_string(dimension - 1) + " x " + std::to_string(links) + " (angles x links)");
  std::vector<char> seen(static_cast<std::size_t>(node_count) * static_cast<std::size_t>(node_count), 0);
  Usable u;
  u.range.assign(links, 0);
  u.bearing.assign(links, 0);
  for (std::size_t l = 0; l < links; ++l) {
    const Link& link = z.links[l];
    if (link.i < 0 || link.j < 0 || link.i >= node_count || link.j >= node_count)
      fail(link_name(l, link) + ": names a node outside 0.." + std::to_string(node_count - 1));
    if (link.i >= link.j) fail(link_name(l, link) + ": needs i < j");
    char& s = seen[static_cast<std::size_t>(link.i) * static_cast<std::size_t>(node_count) +
                   static_cast<std::size_t>(link.j)];
    if (s) fail(link_name(l, link) + ": repeats an earlier link of the same pair");
    s = 1;
    const auto e = static_cast<Eigen::Index>(l);
    if (model.ranging()) {
      const double r = z.range[e];
      if (std::isfinite(r) && r > 0.0)
        u.range[l] = 1;
      else
        ++u.skipped;
    }
    if (model.bearing()) {
      const double az = z.bearing(0, e);
      bool ok = std::isfinite(az) && std::abs(az) <= kPi;  // −π: the direction of π
      if (dimension == 3) {
        const double el = z.bearing(1, e);
        ok = ok && std::isfinite(el) && std::abs(el) <= 0.5 * kPi;
      }
      if (!ok)
        ++u.skipped;
      else if (link.los)
        u.bearing[l] = 1;
    }
  }
  return u;
}

void check_model(const SensorModel& model) {
  auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  if (model.ranging() && !(positive(model.sigma0_los) && positive(model.sigma0_nlos)))
    throw std::invalid_argument("localize_ml: the ranging σ0 (LOS and NLOS) must be finite and > 0");
  if (model.bearing() && !positive(model.sigma_bearing_rad))
    throw std::invalid_argument("localize_ml: the bearing σ0_b must be finite and > 0");
}

void check_points(const Points* p, int dimension, int node_count, const char* name) {
  if (p && (p->rows() != dimension || p->cols() != node_count))
    throw std::invalid_argument(std::string("localize_ml: ") + name + " must be " + std::to_string(dimension) +
                                " x " + std::to_string(node_count) + ", got " + std::to_string(p->rows()) + " x " +
                                std::to_string(p->cols()));
}

LinkData link_data(const Measurements& z, std::size_t l, const SensorModel& model, const Usable& usable,
                   const LocalizerOptions& options) {
  LinkData data;
  const Link& link = z.links[l];
  const auto e = static_cast<Eigen::Index>(l);
  if (model.ranging() && usable.range[l]) {
    data.range_kind = model.noise == RangingNoise::gaussian ? 2 : 1;
    data.z = z.range[e];
    data.log_z = std::log(data.z);
    data.sigma0 = model.sigma0(link.los);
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

// ---------------------------------------------------------------------------------------
// Initialization.

void pin_known(Points& x, const Vec& uav1, const Gauge& gauge);

/// Small vectors and matrices without heap allocation (D ≤ 3).
using SmallVec = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 3, 1>;
using SmallMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 3, 3>;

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

/// The `d` algebraically largest eigenpairs of the symmetric b (eigenvalues descending), by
/// orthogonal (subspace) iteration on a block of d + 3 vectors with Rayleigh–Ritz (the whole
/// spectrum is not needed, and the full eigensolver was a fifth of the localizer at N = 100). Falls back
/// to the full eigensolver when the iteration has not converged (‖B v − λ v‖ ≤ 1e-10 ‖B‖)
/// within its budget or the block cannot hold the top d (tiny or rank-deficient b).
std::pair<Eigen::VectorXd, Eigen::MatrixXd> top_eigenpairs(const Eigen::MatrixXd& b, int d) {
  const Eigen::Index m = b.rows();
  const Eigen::Index p = std::min<Eigen::Index>(m, d + 3);
  auto full = [&] {
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(b);
    Eigen::VectorXd values(d);
    Eigen::MatrixXd vectors = Eigen::MatrixXd::Zero(m, d);
    for (Eigen::Index k = 0; k < std::min<Eigen::Index>(d, m); ++k) {
      values[k] = eig.eigenvalues()[m - 1 - k];
      vectors.col(k) = eig.eigenvectors().col(m - 1 - k);
    }
    for (Eigen::Index k = m; k < d; ++k) values[k] = 0.0;
    return std::pair{values, vectors};
  };
  if (m <= 4 * p) return full();
  const double norm = b.cwiseAbs().rowwise().sum().maxCoeff();  // ‖B‖∞ ≥ spectral radius
  if (!(norm > 0.0)) return full();
  // The block converges to the p eigenvalues of largest |λ|; Rayleigh–Ritz then takes the
  // algebraically largest d among them (an MDS matrix has few, small negative eigenvalues;
  // should more than p − d of them outweigh λ_d, the residual test fails and the full solver runs).
  std::mt19937_64 rng(0x3d5u);
  std::normal_distribution<double> normal;
  Eigen::MatrixXd q(m, p);
  for (Eigen::Index k = 0; k < q.size(); ++k) q.data()[k] = normal(rng);
  Eigen::MatrixXd y(m, p);
  constexpr int kIterations = 300;
  for (int it = 0; it < kIterations; ++it) {
    y.noalias() = b * q;
    q = Eigen::HouseholderQR<Eigen::MatrixXd>(y).householderQ() * Eigen::MatrixXd::Identity(m, p);
    if (it % 5 != 4) continue;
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
  return full();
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
  const std::vector<char> measured = [&] {
    std::vector<char> seen(static_cast<std::size_t>(node_count) * static_cast<std::size_t>(node_count), 0);
    for (std::size_t l = 0; l < z.links.size(); ++l)
      if (usable.range[l])
        seen[static_cast<std::size_t>(z.links[l].i) * static_cast<std::size_t>(node_count) +
             static_cast<std::size_t>(z.links[l].j)] = 1;
    return seen;
  }();
  Eigen::MatrixXd d = complete_distances(z, usable, node_count);
  Points x = mds_configuration(d, dimension);
  bool missing = false;
  for (int i = 0; i < node_count && !missing; ++i)
    for (int j = i + 1; j < node_count && !missing; ++j)
      missing = !measured[static_cast<std::size_t>(i) * static_cast<std::size_t>(node_count) + static_cast<std::size_t>(j)];
  if (!missing) return x;
  constexpr int kRounds = 20;
  for (int round = 0; round < kRounds; ++round) {
    double change = 0.0, total = 0.0;
    for (int i = 0; i < node_count; ++i)
      for (int j = i + 1; j < node_count; ++j) {
        if (measured[static_cast<std::size_t>(i) * static_cast<std::size_t>(node_count) + static_cast<std::size_t>(j)])
          continue;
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

/// SMACOF (stress majorization, de Leeuw 1977) of the measured ranges, min Σ (z − d_ij)²,
/// every node free (the gauge is set afterwards). Each step is the Guttman transform
/// X ← V⁺ B(X) X with V the Laplacian of the measured pairs and B_ij = −z / d_ij(X); the
/// stress never increases. Missing pairs carry no weight. Unweighted on purpose: the
/// relative weights 1/z² of −Λ's small-noise form lock local folds in at the paper's noise
/// (tests/localizer_test.cpp), while the plain stress repairs the embedding's
/// internal distortions that classical MDS leaves (its strain weighs long links as d⁴).
Points smacof(Points x, const Measurements& z, const Usable& usable, int iterations, double tolerance) {
  const Eigen::Index dim = x.rows();
  const int m = static_cast<int>(x.cols());
  struct Pair {
    int i, j;
    double delta;
  };
  std::vector<Pair> pairs;
  pairs.reserve(z.links.size());
  std::vector<int> index(static_cast<std::size_t>(m), -1);  // node → row of the free set
  for (std::size_t l = 0; l < z.links.size(); ++l) {
    if (!usable.range[l]) continue;
    pairs.push_back({z.links[l].i, z.links[l].j, z.range[static_cast<Eigen::Index>(l)]});
  }
  if (pairs.empty() || iterations <= 0) return x;
  std::vector<int> free;
  for (const Pair& p : pairs)
    for (int n : {p.i, p.j})
      if (index[static_cast<std::size_t>(n)] < 0) {
        index[static_cast<std::size_t>(n)] = static_cast<int>(free.size());
        free.push_back(n);
      }
  const auto f = static_cast<Eigen::Index>(free.size());
  // V + 11ᵀ/f: B X ⊥ 1, so (V + 11ᵀ/f)⁻¹ B X = V⁺ B X (the centroid stays put); a tiny ridge
  // keeps a graph of several components finite.
  Eigen::MatrixXd v = Eigen::MatrixXd::Constant(f, f, 1.0 / static_cast<double>(f));
  for (const Pair& p : pairs) {
    const int a = index[static_cast<std::size_t>(p.i)], b = index[static_cast<std::size_t>(p.j)];
    v(a, a) += 1.0;
    v(b, b) += 1.0;
    v(a, b) -= 1.0;
    v(b, a) -= 1.0;
  }
  v.diagonal().array() += 1e-9;
  const Eigen::LLT<Eigen::MatrixXd> factor(v);
  if (factor.info() != Eigen::Success) return x;
  Eigen::MatrixXd y(dim, f), by(dim, f);  // a column per free node
  for (Eigen::Index k = 0; k < f; ++k) y.col(k) = x.col(free[static_cast<std::size_t>(k)]);
  double previous = std::numeric_limits<double>::infinity();
  for (int it = 0; it < iterations; ++it) {
    by.setZero();
    double stress = 0.0;
    for (const Pair& p : pairs) {
      const int a = index[static_cast<std::size_t>(p.i)], b = index[static_cast<std::size_t>(p.j)];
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
    if (previous - stress <= tolerance * stress) break;
    previous = stress;
    const Eigen::MatrixXd next = factor.solve(by.transpose()).transpose();
    if (!next.allFinite()) break;
    y = next;
  }
  for (Eigen::Index k = 0; k < f; ++k) x.col(free[static_cast<std::size_t>(k)]) = y.col(k);
  return x;
}

/// Unit direction of a bearing (azimuth, elevation).
SmallVec bearing_direction(const Measurements& z, Eigen::Index e, Eigen::Index dimension) {
  SmallVec u(dimension);
  const double az = z.bearing(0, e);
  if (dimension == 2) {
    u << std::cos(az), std::sin(az);
  } else {
    const double el = z.bearing(1, e);
    u << std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el);
  }
  return u;
}

/// A factorization of a symmetric positive (semi-)definite matrix with a ridge: Cholesky
/// (blocked, the fast one), LDLᵀ with pivoting (unblocked) only when Cholesky breaks down.
class PsdFactor {
 public:
  explicit PsdFactor(Eigen::Index size) : llt_(size) {}
  void compute(const Eigen::MatrixXd& a) {
    llt_.compute(a);
    use_ldlt_ = llt_.info() != Eigen::Success;
    if (use_ldlt_) ldlt_.compute(a);
  }
  bool ok() const { return use_ldlt_ ? ldlt_.info() == Eigen::Success : true; }
  Eigen::VectorXd solve(const Eigen::VectorXd& b) const {
    if (use_ldlt_) return ldlt_.solve(b);
    return llt_.solve(b);
  }

 private:
  Eigen::LLT<Eigen::MatrixXd> llt_;
  Eigen::LDLT<Eigen::MatrixXd> ldlt_;
  bool use_ldlt_ = false;
};

/// Bearing initialization, dimension-generic through the projectors P = I − u uᵀ of the LOS
/// bearings u_ij: each gives P (p_i − p_j) = 0, so the positions y of UAVs 1..N (the user at
/// the origin) span the null space of L = Σ w Sᵀ P S. Anchoring UAV 1 and solving L θ = b
/// (the textbook linear least squares) shrinks the swarm toward the user at the paper's
/// noise (residuals ∝ distance: a smaller swarm fits the noisy directions better, only UAV 1's
/// links resist: several times the ML's error at the paper's noise). So the anchored solution only starts
/// an inverse iteration for L's least eigenvector — every link on an equal footing — which is
/// then scaled (and signed) to put UAV 1 at uav1. Reweighted (IRLS) with Cauchy weights of the
/// wrapped angle residuals, scale annealed down to `robust_scale` σ_b: the projector cannot
/// tell u from −u, the angle can, and NLOS outliers lose their pull.
Points bearing_initialization(const Measurements& z, const Usable& usable, const SensorModel& model,
                              const Gauge& gauge, const Points& known, const Vec& uav1,
                              const LocalizerOptions& options) {
  const Eigen::Index dim = gauge.dimension;
  const int m = gauge.node_count();
  const double sb = model.sigma_bearing_rad;
  const Eigen::Index n = dim * (m - 1);  // y: nodes 1..M−1, every coordinate
  std::vector<double> weight(z.links.size(), 1.0);
  std::vector<SmallMat> projector(z.links.size());
  for (std::size_t l = 0; l < z.links.size(); ++l) {
    if (!usable.bearing[l]) continue;
    const SmallVec u = bearing_direction(z, static_cast<Eigen::Index>(l), dim);
    projector[l] = SmallMat::Identity(dim, dim) - u * u.transpose();
  }
  // Buffers reused by every round (the n × n matrices are the allocation churn of a large
  // swarm otherwise).
  Eigen::MatrixXd lap(n, n);
  auto laplacian = [&] {
    lap.setZero();
    for (std::size_t l = 0; l < z.links.size(); ++l) {
      if (!usable.bearing[l]) continue;
      const Link& link = z.links[l];
      const SmallMat& p = projector[l];
      const double w = weight[l];
      const Eigen::Index a = dim * (link.i - 1), b = dim * (link.j - 1);  // −dim: the user
      for (Eigen::Index c = 0; c < dim; ++c)
        for (Eigen::Index r = 0; r < dim; ++r) {
          const double v = w * p(r, c);
          lap(b + r, b + c) += v;
          if (link.i > 0) {
            lap(a + r, a + c) += v;
            lap(a + r, b + c) -= v;
            lap(b + r, a + c) -= v;
          }
        }
    }
  };
  // The anchored least squares: y's UAV 1 block held at uav1 (and UAV 2's z at 0 in 3-D).
  std::vector<Eigen::Index> free_index;
  for (int node = 2; node < m; ++node)
    for (int c = 0; c < gauge.free[node]; ++c) free_index.push_back(dim * (node - 1) + c);
  const auto f = static_cast<Eigen::Index>(free_index.size());
  Eigen::VectorXd fixed = Eigen::VectorXd::Zero(n);
  fixed.head(dim) = uav1;
  Eigen::MatrixXd a(f, f);
  Eigen::VectorXd rhs(f);
  PsdFactor anchored_factor(f), lap_factor(n);
  auto anchored = [&] {
    Points x = known;
    const Eigen::VectorXd rhs_full = -(lap * fixed);
    for (Eigen::Index c = 0; c < f; ++c) {
      rhs[c] = rhs_full[free_index[static_cast<std::size_t>(c)]];
      for (Eigen::Index r = 0; r < f; ++r)
        a(r, c) = lap(free_index[static_cast<std::size_t>(r)], free_index[static_cast<std::size_t>(c)]);
    }
    const double scale = f > 0 ? a.diagonal().cwiseAbs().maxCoeff() : 0.0;
    a.diagonal().array() += 1e-10 * scale + 1e-300;  // keeps a UAV without enough bearings finite
    anchored_factor.compute(a);
    const Eigen::VectorXd theta = anchored_factor.solve(rhs);
    if (!theta.allFinite()) return x;
    for (Eigen::Index r = 0; r < f; ++r) {
      const Eigen::Index k = free_index[static_cast<std::size_t>(r)];
      x(k % dim, k / dim + 1) = theta[r];
    }
    return x;
  };
  Points x;
  constexpr int kRounds = 5;
  for (int round = 0; round < kRounds; ++round) {
    if (round > 0) {  // Cauchy weights of the current angle residuals
      const double cauchy_scale = options.robust_scale * std::max(1.0, 8.0 / static_cast<double>(1 << (round - 1)));
      for (std::size_t l = 0; l < z.links.size(); ++l) {
        if (!usable.bearing[l]) continue;
        const Link& link = z.links[l];
        const Vec phi = bearing_angles(x.col(link.i), x.col(link.j));
        double e2 = 0.0;
        for (Eigen::Index k = 0; k < phi.size(); ++k) {
          const double r = wrap_angle(z.bearing(k, static_cast<Eigen::Index>(l)) - phi[k]) / sb;
          e2 += r * r;
        }
        weight[l] = 1.0 / (1.0 + e2 / (cauchy_scale * cauchy_scale));
      }
    }
    laplacian();
    x = anchored();
    // Inverse iteration for the least eigenvector, from the anchored solution.
    const double ridge = 1e-12 * std::max(1e-300, lap.diagonal().maxCoeff());
    lap.diagonal().array() += ridge;
    lap_factor.compute(lap);
    Eigen::VectorXd y = Eigen::Map<const Eigen::VectorXd>(x.data() + dim, n);
    bool ok = lap_factor.ok() && y.norm() > 0.0;
    for (int it = 0; it < 8 && ok; ++it) {
      Eigen::VectorXd next = lap_factor.solve(y);
      ok = next.allFinite() && next.norm() > 0.0;
      if (ok) y = next / next.norm();
    }
    const double along = ok ? y.head(dim).squaredNorm() : 0.0;
    if (!(along > 1e-6)) continue;  // UAV 1 hardly in it: keep the anchored solution
    y *= y.head(dim).dot(uav1) / along;
    Points scaled = x;
    for (int node = 1; node < m; ++node) scaled.col(node) = y.segment(dim * (node - 1), dim);
    pin_known(scaled, uav1, gauge);
    if (scaled.allFinite()) x = std::move(scaled);
  }
  return x;
}

/// Robust sweeps over the UAVs for bearing starts (NLOS outliers): each UAV in turn is moved
/// to the best of its ray-intersection hypotheses — the intersections (3-D: closest points)
/// of pairs of the rays its neighbours' bearings cast at it — by a robust (Geman–McClure)
/// cost of all its bearings, the others held. A consensus in the spirit of RANSAC: one outlier spoils only
/// the hypotheses it takes part in, while least squares lets it pull on every solution.
void robust_bearing_sweeps(Points& x, const Measurements& z, const Usable& usable, const SensorModel& model,
                           const Gauge& gauge, const LocalizerOptions& options) {
  constexpr std::size_t kRays = 8;  // hypotheses from at most C(8, 2) ray pairs per UAV
  constexpr int kSweeps = 3;
  const int m = gauge.node_count();
  const Eigen::Index dim = gauge.dimension;
  const double scale2 = options.robust_scale * options.robust_scale;
  struct Ray {
    int other;        ///< the neighbour the ray starts from
    std::size_t link;
    SmallVec dir;     ///< unit direction from the neighbour toward this node
  };
  std::vector<std::vector<Ray>> rays(static_cast<std::size_t>(m));
  for (std::size_t l = 0; l < z.links.size(); ++l) {
    if (!usable.bearing[l]) continue;
    const SmallVec u = bearing_direction(z, static_cast<Eigen::Index>(l), dim);  // of p_i − p_j
    rays[static_cast<std::size_t>(z.links[l].i)].push_back({z.links[l].j, l, u});
    rays[static_cast<std::size_t>(z.links[l].j)].push_back({z.links[l].i, l, SmallVec(-u)});
  }
  // Geman–McClure of the angle between each measured ray and the hypothesis' direction,
  // e² = 2 (1 − cos θ)/σ_b² (≈ θ²/σ_b²; an antiparallel fit counts as an outlier): robust, and
  // no atan2 or log in this innermost loop.
  const double inv_sb2 = 1.0 / (model.sigma_bearing_rad * model.sigma_bearing_rad);
  auto score = [&](int n, const SmallVec& p) {
    double total = 0.0;
    for (const Ray& r : rays[static_cast<std::size_t>(n)]) {
      const SmallVec w = p - x.col(r.other);
      const double len = w.norm();
      const double cosine = len > kCoincident ? r.dir.dot(w) / len : -1.0;
      const double e2 = 2.0 * (1.0 - cosine) * inv_sb2;
      total += e2 / (e2 + scale2);
    }
    return total;
  };
  // Hypotheses stay within twice the start's extent (nearly parallel rays meet far away).
  double extent = 0.0;
  for (Eigen::Index n = 0; n < x.cols(); ++n) extent = std::max(extent, x.col(n).norm());
  const double reach = 2.0 * extent;
  for (int sweep = 0; sweep < kSweeps; ++sweep) {
    bool moved = false;
    for (int n = 0; n < m; ++n) {
      const auto& mine = rays[static_cast<std::size_t>(n)];
      if (gauge.free[n] == 0 || mine.size() < 2) continue;
      const std::size_t k = std::min(kRays, mine.size());
      const SmallVec current = x.col(n);
      double best = score(n, current);
      SmallVec best_p = current;
      for (std::size_t a = 0; a < k; ++a)
        for (std::size_t b = a + 1; b < k; ++b) {
          // Closest points of o_a + s d_a and o_b + t d_b, both in front (s, t > 0).
          const SmallVec oa = x.col(mine[a].other), ob = x.col(mine[b].other);
          const SmallVec& da = mine[a].dir;
          const SmallVec& db = mine[b].dir;
          const double c = da.dot(db), det = 1.0 - c * c;
          if (det < 0.05) continue;  // rays within 13° of parallel: a poor hypothesis
          const SmallVec w = oa - ob;
          const double sa = (c * db.dot(w) - da.dot(w)) / det;
          const double tb = (db.dot(w) - c * da.dot(w)) / det;
          if (!(sa > 0.0 && tb > 0.0)) continue;
          SmallVec p = 0.5 * ((oa + sa * da) + (ob + tb * db));
          for (Eigen::Index cc = gauge.free[n]; cc < dim; ++cc) p[cc] = current[cc];  // gauge-fixed stay
          if (!(p.norm() <= reach)) continue;
          const double sc = score(n, p);
          if (sc < best) {
            best = sc;
            best_p = p;
          }
        }
      if ((best_p - current).norm() > 0.0) {
        x.col(n) = best_p;
        moved = true;
      }
    }
    if (!moved) break;
  }
}

/// The sign flips of the coordinates 1..D−1 (the reflections that keep the user at the
/// origin and UAV 1 on +x): flip k negates coordinate c + 1 when bit c of k is set.
Points flipped(const Points& x, int k) {
  Points y = x;
  for (Eigen::Index c = 1; c < x.rows(); ++c)
    if (k & (1 << (c - 1))) y.row(c) *= -1.0;
  return y;
}

/// Known coordinates in place: user at the origin, UAV 1 at uav1, (3-D) UAV 2 at z = 0.
void pin_known(Points& x, const Vec& uav1, const Gauge& gauge) {
  for (int n = 0; n < gauge.node_count(); ++n)
    for (int c = gauge.free[n]; c < gauge.dimension; ++c) x(c, n) = n == 1 ? uav1[c] : 0.0;
}

/// Σ ‖x_n − ref_n‖² over the unknown nodes whose reference is finite.
double distance_to(const Points& x, const Points& ref) {
  double total = 0.0;
  for (Eigen::Index n = 2; n < x.cols(); ++n)
    if (ref.col(n).allFinite()) total += (x.col(n) - ref.col(n)).squaredNorm();
  return total;
}

/// One residual block: its cost function and the nodes it links.
struct Term {
  std::unique_ptr<ceres::CostFunction> cost;
  int i = 0, j = 0;
  bool ranged = false;  ///< carries a range residual
};

/// ½ Σ ‖r‖² of the terms at D × M positions (the LM cost), +∞ when not finite.
double total_cost(const std::vector<Term>& terms, const Points& x) {
  double total = 0.0;
  std::array<double, 4> r{};
  for (const Term& t : terms) {
    const std::array<const double*, 2> params{x.col(t.i).data(), x.col(t.j).data()};
    t.cost->Evaluate(params.data(), r.data(), nullptr);
    for (int k = 0; k < t.cost->num_residuals(); ++k) total += 0.5 * r[static_cast<std::size_t>(k)] * r[static_cast<std::size_t>(k)];
  }
  return std::isfinite(total) ? total : std::numeric_limits<double>::infinity();
}

/// JᵀJ += and Jᵀr += of every term at y (see dense_lm); returns ½ Σ ‖r‖².
template <int D>
double assemble_normal_equations(const std::vector<Term>& terms, const Gauge& gauge, const Points& y,
                                 Eigen::MatrixXd& h, Eigen::VectorXd& g) {
  using Jac = Eigen::Matrix<double, Eigen::Dynamic, D, Eigen::RowMajor, 4, D>;
  using Sq = Eigen::Matrix<double, D, D>;
  using V = Eigen::Matrix<double, D, 1>;
  double total = 0.0;
  std::array<double, 4> r{};
  Jac ji(4, D), jj(4, D);
  for (const Term& t : terms) {
    const int nr = t.cost->num_residuals();
    ji.resize(nr, D);
    jj.resize(nr, D);
    const std::array<const double*, 2> params{y.col(t.i).data(), y.col(t.j).data()};
    std::array<double*, 2> jac{ji.data(), jj.data()};
    t.cost->Evaluate(params.data(), r.data(), jac.data());
    const Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 4, 1>> rv(r.data(), nr);
    total += 0.5 * rv.squaredNorm();
    const int fi = gauge.free[t.i], fj = gauge.free[t.j];
    if (fi == 0 && fj == 0) continue;
    const int oi = gauge.offset[t.i], oj = gauge.offset[t.j];
    const Sq a = ji.transpose() * ji;  // ∂r/∂p_j = −∂r/∂p_i
    const V b = ji.transpose() * rv;
    if (fi == D) {
      h.template block<D, D>(oi, oi) += a;
      g.template segment<D>(oi) += b;
    } else if (fi > 0) {
      h.block(oi, oi, fi, fi) += a.topLeftCorner(fi, fi);
      g.segment(oi, fi) += b.head(fi);
    }
    if (fj == D) {
      h.template block<D, D>(oj, oj) += a;
      g.template segment<D>(oj) -= b;
    } else if (fj > 0) {
      h.block(oj, oj, fj, fj) += a.topLeftCorner(fj, fj);
      g.segment(oj, fj) -= b.head(fj);
    }
    if (fi == D && fj == D) {
      h.template block<D, D>(oi, oj) -= a;
      h.template block<D, D>(oj, oi) -= a.transpose();
    } else if (fi > 0 && fj > 0) {
      h.block(oi, oj, fi, fj) -= a.topLeftCorner(fi, fj);
      h.block(oj, oi, fj, fi) -= a.topLeftCorner(fj, fi);
    }
  }
  return total;
}

/// What one Levenberg–Marquardt run reports.
struct LmSummary {
  bool ok = false;         ///< finite start and result
  bool converged = false;  ///< a convergence test held (not the iteration limit)
  int iterations = 0;      ///< steps tried, successful or not
  double cost = 0.0;       ///< final ½ Σ ‖r‖²
};

/// Levenberg–Marquardt on the normal equations, dense, for problems of up to a few hundred
/// unknowns: JᵀJ and Jᵀr are assembled term by term (a term's residuals depend on
/// Δ = p_i − p_j only, so ∂r/∂p_j = −∂r/∂p_i and its three D×D blocks of JᵀJ share one
/// product A = J_iᵀ J_i: +A at (i,i) and (j,j), −A at (i,j)); no Jacobian matrix is stored.
/// Step control as Ceres' LM (so both solvers stop alike): (JᵀJ + μ diag(JᵀJ)) δ = −Jᵀr with
/// diag clamped to [1e-6, 1e32], μ = 1/radius, initial radius 1e4; a step with gain ratio
/// ρ > 1e-3 is taken and radius /= max(1/3, 1 − (2ρ − 1)³), else radius /= ν, ν ← 2ν.
/// Stops at |ΔF| ≤ function_tolerance · F, ‖Jᵀr‖∞ ≤ 1e-10 or ‖δ‖ ≤ 1e-8 (‖θ‖ + 1e-8).
/// The known coordinates of x (gauge.free) are never touched.
LmSummary dense_lm(const std::vector<Term>& terms, const Gauge& gauge, Points& x, int max_iterations,
                   double function_tolerance) {
  const Eigen::Index n = gauge.size;
  const int m = gauge.node_count();
  const Eigen::Index dim = gauge.dimension;
  Eigen::MatrixXd h(n, n);
  Eigen::VectorXd g(n);
  // ½ Σ ‖r‖² at y, JᵀJ into h and Jᵀr into g.
  auto linearize = [&](const Points& y) {
    h.setZero();
    g.setZero();
    const double total = dim == 2 ? assemble_normal_equations<2>(terms, gauge, y, h, g)
                                  : assemble_normal_equations<3>(terms, gauge, y, h, g);
    return std::isfinite(total) ? total : std::numeric_limits<double>::infinity();
  };
  auto theta_norm = [&](const Points& y) {
    double s = 0.0;
    for (int k = 0; k < m; ++k) s += y.col(k).head(gauge.free[k]).squaredNorm();
    return std::sqrt(s);
  };

  LmSummary out;
  double cost = linearize(x);
  if (!std::isfinite(cost) || !g.allFinite() || !h.allFinite()) return out;
  out.ok = true;
  out.cost = cost;
  if (n == 0 || terms.empty()) {
    out.converged = true;
    return out;
  }
  double radius = 1e4, nu = 2.0;
  Eigen::MatrixXd a(n, n);
  Eigen::LLT<Eigen::MatrixXd> llt(n);
  Points trial = x;
  for (int it = 0; it < max_iterations; ++it) {
    if (g.lpNorm<Eigen::Infinity>() <= 1e-10) {
      out.converged = true;
      break;
    }
    ++out.iterations;
    a = h;
    a.diagonal() += (1.0 / radius) * h.diagonal().cwiseMax(1e-6).cwiseMin(1e32);
    llt.compute(a);
    bool taken = false;
    if (llt.info() == Eigen::Success) {
      const Eigen::VectorXd delta = -llt.solve(g);
      if (delta.allFinite()) {
        if (delta.norm() <= 1e-8 * (theta_norm(x) + 1e-8)) {
          out.converged = true;
          break;
        }
        for (int k = 0; k < m; ++k)
          if (gauge.free[k] > 0)
            trial.col(k).head(gauge.free[k]) = x.col(k).head(gauge.free[k]) + delta.segment(gauge.offset[k], gauge.free[k]);
        const double model_decrease = -(g.dot(delta) + 0.5 * delta.dot(h * delta));
        const double trial_cost = total_cost(terms, trial);
        const double rho = (cost - trial_cost) / model_decrease;
        if (std::isfinite(trial_cost) && model_decrease > 0.0 && rho > 1e-3) {
          taken = true;
          const double change = cost - trial_cost;
          x.swap(trial);
          trial = x;
          cost = linearize(x);
          radius = std::min(1e16, radius / std::max(1.0 / 3.0, 1.0 - std::pow(2.0 * rho - 1.0, 3)));
          nu = 2.0;
          if (!std::isfinite(cost) || !g.allFinite()) {  // cannot happen after a finite trial; be safe
            cost = trial_cost;
            break;
          }
          if (std::abs(change) <= function_tolerance * (cost + change)) {
            out.converged = true;
            break;
          }
        }
      }
    }
    if (!taken) {
      radius /= nu;
      nu *= 2.0;
      if (radius < 1e-32) {
        out.converged = true;  // Ceres: min_trust_region_radius
        break;
      }
    }
  }
  out.cost = cost;
  return out;
}

/// The start of least LM cost among `candidates` (and, with bearings, their reflections;
/// range-only mirrors cost the same), known coordinates pinned.
Points best_start(std::vector<Points> candidates, const SensorModel& model, const Gauge& gauge, const Vec& uav1,
                  const std::vector<Term>& terms) {
  const int flips = model.ranging() && model.bearing() ? 1 << (gauge.dimension - 1) : 1;
  Points best;
  double best_cost = std::numeric_limits<double>::infinity();
  for (Points& c : candidates) {
    if (!c.allFinite()) continue;
    pin_known(c, uav1, gauge);
    for (int k = 0; k < flips; ++k) {
      Points y = flipped(c, k);
      const double cost = total_cost(terms, y);
      if (best.size() == 0 || cost < best_cost) {
        best_cost = cost;
        best = std::move(y);
      }
    }
  }
  if (best.size() == 0) {
    best = Points::Zero(gauge.dimension, gauge.node_count());
    pin_known(best, uav1, gauge);
  }
  return best;
}

/// Fold repair of range data: each UAV, alone and with its nearest neighbour, is tried at its
/// mirror images across the lines (2-D) or planes (3-D) through pairs (triples) of its
/// `kNeighbours` nearest other ranged neighbours — the flip ambiguities that trap
/// Levenberg–Marquardt in a local minimum — and (2-D) the pair turned by 90°, 180°, 270°
/// about its midpoint (a pair twisted against its surroundings, the other local minimum
/// seen in the Monte Carlo); it is moved to the best one when that lowers the
/// cost of the moved nodes' links by more than `gain`. Returns whether a node moved (the
/// caller then runs LM again and keeps the result only if its cost is lower).
bool repair_folds(Points& x, const std::vector<Term>& terms, const Gauge& gauge, double gain) {
  constexpr std::size_t kNeighbours = 4;
  const int m = gauge.node_count();
  const Eigen::Index dim = gauge.dimension;
  std::vector<std::vector<std::size_t>> touching(static_cast<std::size_t>(m));
  for (std::size_t t = 0; t < terms.size(); ++t) {
    if (!terms[t].ranged) continue;
    touching[static_cast<std::size_t>(terms[t].i)].push_back(t);
    touching[static_cast<std::size_t>(terms[t].j)].push_back(t);
  }
  // Cost of the links touching the nodes of the group (each link once), at x.
  auto group_cost = [&](int a, int b) {
    double total = 0.0;
    std::array<double, 4> r{};
    for (int g = 0; g < (b < 0 ? 1 : 2); ++g)
      for (std::size_t t : touching[static_cast<std::size_t>(g == 0 ? a : b)]) {
        const Term& term = terms[t];
        if (g == 1 && (term.i == a || term.j == a)) continue;  // counted with the first
        const std::array<const double*, 2> params{x.col(term.i).data(), x.col(term.j).data()};
        term.cost->Evaluate(params.data(), r.data(), nullptr);
        for (int k = 0; k < term.cost->num_residuals(); ++k)
          total += 0.5 * r[static_cast<std::size_t>(k)] * r[static_cast<std::size_t>(k)];
      }
    return std::isfinite(total) ? total : std::numeric_limits<double>::infinity();
  };
  bool moved = false;
  std::vector<std::pair<double, int>> near;
  for (int n = 0; n < m; ++n) {
    if (gauge.free[n] == 0 || touching[static_cast<std::size_t>(n)].size() < static_cast<std::size_t>(dim)) continue;
    near.clear();
    for (std::size_t t : touching[static_cast<std::size_t>(n)]) {
      const int o = terms[t].i == n ? terms[t].j : terms[t].i;
      near.emplace_back((x.col(o) - x.col(n)).squaredNorm(), o);
    }
    std::sort(near.begin(), near.end());
    for (int size : {1, 2}) {
      if (size == 2 && (near.empty() || gauge.free[near[0].second] == 0)) continue;
      const int a = n, b = size == 2 ? near[0].second : -1;
      const std::size_t first = size == 2 ? 1 : 0;  // the partner is not a mirror anchor
      const std::size_t k = std::min(near.size(), first + kNeighbours);
      if (k < first + static_cast<std::size_t>(dim)) continue;
      const SmallVec original_a = x.col(a);
      const SmallVec original_b = b >= 0 ? SmallVec(x.col(b)) : SmallVec();
      const double current = group_cost(a, b);
      double best = current;
      SmallVec best_a = original_a, best_b = original_b;
      // Evaluates the group at the images of the original positions under p ↦ f(p).
      auto try_map = [&](const auto& f) {
        for (int g = 0; g < (b < 0 ? 1 : 2); ++g) {
          const int node = g == 0 ? a : b;
          const SmallVec& p = g == 0 ? original_a : original_b;
          SmallVec q = f(p);
          for (Eigen::Index c = gauge.free[node]; c < dim; ++c) q[c] = p[c];  // gauge-fixed stay
          x.col(node) = q;
        }
        const double cost = group_cost(a, b);
        if (cost < best) {
          best = cost;
          best_a = x.col(a);
          if (b >= 0) best_b = x.col(b);
        }
      };
      auto try_mirror = [&](const SmallVec& anchor_point, SmallVec normal) {
        const double len = normal.norm();
        if (!(len > 1e-9)) return;
        normal /= len;
        try_map([&](const SmallVec& p) -> SmallVec { return p - 2.0 * (p - anchor_point).dot(normal) * normal; });
      };
      for (std::size_t i = first; i < k; ++i)
        for (std::size_t j = i + 1; j < k; ++j) {
          const SmallVec pa = x.col(near[i].second), pb = x.col(near[j].second);
          if (dim == 2) {
            SmallVec normal(2);
            normal << pa[1] - pb[1], pb[0] - pa[0];
            try_mirror(pa, normal);
          } else {
            for (std::size_t l = j + 1; l < k; ++l) {
              const Eigen::Vector3d u = pb - pa, v = x.col(near[l].second) - pa;
              try_mirror(pa, SmallVec(u.cross(v)));
            }
          }
        }
      if (b >= 0 && dim == 2) {  // the pair turned about its midpoint (a swap at 180°)
        const SmallVec mid = 0.5 * (original_a + original_b);
        for (int quarter = 1; quarter <= 3; ++quarter) {
          const double c = quarter == 2 ? -1.0 : 0.0, sn = quarter == 1 ? 1.0 : (quarter == 3 ? -1.0 : 0.0);
          try_map([&](const SmallVec& p) -> SmallVec {
            SmallVec q(2);
            q << mid[0] + c * (p[0] - mid[0]) - sn * (p[1] - mid[1]), mid[1] + sn * (p[0] - mid[0]) + c * (p[1] - mid[1]);
            return q;
          });
        }
      }
      x.col(a) = best < current - gain ? best_a : original_a;
      if (b >= 0) x.col(b) = best < current - gain ? best_b : original_b;
      if (best < current - gain) {
        moved = true;
        break;
      }
    }
  }
  return moved;
}

/// Step 1 without a caller's start. Ranges: classical MDS, the same refined by SMACOF and,
/// with bearings, the bearing start; the one of least −Λ is kept. Bearings only: the
/// reweighted linear least squares.
Points initialize(const Measurements& z, const Usable& usable, const SensorModel& model, const Gauge& gauge,
                  const Points& known, const Vec& uav1, const std::vector<Term>& terms,
                  const LocalizerOptions& options) {
  auto bearing_start = [&] {
    Points x = bearing_initialization(z, usable, model, gauge, known, uav1, options);
    if (options.robust && x.allFinite()) robust_bearing_sweeps(x, z, usable, model, gauge, options);
    return x;
  };
  if (!model.ranging()) return best_start({bearing_start()}, model, gauge, uav1, terms);
  const Points raw = mds_with_missing_pairs(z, usable, gauge.node_count(), gauge.dimension);
  std::vector<Points> candidates{to_gauge(raw)};
  if (options.smacof_iterations > 0)
    candidates.push_back(to_gauge(smacof(raw, z, usable, options.smacof_iterations, 1e-6)));
  // Hybrid: the bearings' own start too. A range-only start can hold a node folded across its
  // neighbours, a place its bearings contradict but robust (Cauchy) losses then ignore.
  if (model.bearing()) candidates.push_back(bearing_start());
  return best_start(std::move(candidates), model, gauge, uav1, terms);
}

/// A restart for sparse range graphs: SMACOF from random positions (deterministic: the
/// restart number seeds it) spread like the measured ranges.
Points random_start(const Measurements& z, const Usable& usable, const SensorModel& model, const Gauge& gauge,
                    const Vec& uav1, const std::vector<Term>& terms, int restart) {
  std::vector<double> ranges;
  for (std::size_t l = 0; l < z.links.size(); ++l)
    if (usable.range[l]) ranges.push_back(z.range[static_cast<Eigen::Index>(l)]);
  const double spread = ranges.empty() ? 1.0 : [&] {
    std::nth_element(ranges.begin(), ranges.begin() + static_cast<std::ptrdiff_t>(ranges.size() / 2), ranges.end());
    return ranges[ranges.size() / 2];
  }();
  std::mt19937_64 rng(0x5eed0000u + static_cast<std::uint64_t>(restart));
  std::uniform_real_distribution<double> u(-spread, spread);
  Points x(gauge.dimension, gauge.node_count());
  for (Eigen::Index k = 0; k < x.size(); ++k) x.data()[k] = u(rng);
  return best_start({to_gauge(smacof(std::move(x), z, usable, 200, 1e-7))}, model, gauge, uav1, terms);
}


// ---------------------------------------------------------------------------------------
// localize_ml's stages: start, solve, repair, reflection, covariance.

/// What localize_ml solves: the usable measurements, the gauge and the residual blocks (they
/// do not depend on the positions). Links between two known nodes carry nothing on θ and are
/// left out. Every block's Cauchy scale is multiplied by `widening` (the graduated
/// non-convexity of repair()), so a Problem stays where it was built.
struct Problem {
  Problem(const Measurements& z_, const SensorModel& model_, int dimension, int node_count, const Vec& uav1,
          const LocalizerOptions& options_)
      : z(z_), model(model_), options(options_), usable(validate(z_, model_, dimension, node_count)),
        gauge(Gauge::anchor_free(dimension, node_count)), u1(Vec::Zero(dimension)),
        known(Points::Zero(dimension, node_count)) {
    u1[0] = uav1[0];
    known.col(1) = u1;
    terms.reserve(z.links.size());
    for (std::size_t l = 0; l < z.links.size(); ++l) {
      const Link& link = z.links[l];
      if (gauge.free[link.i] == 0 && gauge.free[link.j] == 0) continue;
      LinkData data = link_data(z, l, model, usable, options);
      data.cauchy_widening = &widening;
      std::unique_ptr<ceres::CostFunction> cost = make_cost(dimension, data);
      const bool ranged = model.ranging() && usable.range[l];
      if (cost) terms.push_back({std::move(cost), link.i, link.j, ranged});
    }
  }
  Problem(const Problem&) = delete;
  Problem& operator=(const Problem&) = delete;

  const Measurements& z;
  const SensorModel& model;
  const LocalizerOptions& options;
  Usable usable;
  Gauge gauge;
  Vec u1;        ///< UAV 1's position (on the x axis)
  Points known;  ///< the known nodes' positions, zero elsewhere
  double widening = 1.0;
  std::vector<Term> terms;
};

/// Stage "start": the caller's `initial` (its known nodes pinned), else initialize().
Points start_stage(const Problem& p, const Points* initial) {
  if (!initial) return initialize(p.z, p.usable, p.model, p.gauge, p.known, p.u1, p.terms, p.options);
  Points init = *initial;
  pin_known(init, p.u1, p.gauge);
  return init;
}

/// One Levenberg–Marquardt run: its start, its estimate (the start itself when LM fails —
/// never a NaN) and cost.
struct Run {
  Points start, estimate;
  double cost = 0.0;
  bool converged = false;
  int iterations = 0;
};

/// The acceptance test of every repair: `run` replaces `chosen` when its cost is lower (by
/// more than 1e-9 relative); with `keep_start` chosen's start stays (an unobservable UAV
/// falls back to it). Returns whether `run` was kept.
bool keep_better(Run& chosen, Run&& run, bool keep_start) {
  if (!(run.cost < chosen.cost - 1e-9 * std::abs(chosen.cost))) return false;
  if (keep_start) run.start = chosen.start;
  chosen = std::move(run);
  return true;
}

/// Stage "solve": LM with skein's dense normal equations or Ceres (one parameter block per
/// node, the known ones constant, sparse normal Cholesky for large problems). Ceres' parameter
/// blocks live in x_'s columns, so a Solve stays where it was built.
class Solve {
 public:
  Solve(const Problem& p, const Points& init)
      : p_(p), x_(init),
        ceres_(p.options.solver == LocalizerOptions::Solver::ceres ||
               (p.options.solver == LocalizerOptions::Solver::automatic && p.gauge.size > p.options.dense_max_unknowns)) {
    if (ceres_) build_ceres();
  }
  Solve(const Solve&) = delete;
  Solve& operator=(const Solve&) = delete;

  Run operator()(Points start) {
    Run run;
    run.start = std::move(start);
    run.estimate = run.start;
    if (p_.terms.empty()) return run;
    x_ = run.start;
    if (ceres_) {
      ceres::Solver::Summary summary;
      ceres::Solve(so_, problem_.get(), &summary);
      run.iterations = std::max(0, summary.num_successful_steps) + std::max(0, summary.num_unsuccessful_steps);
      if (x_.allFinite() && std::isfinite(summary.final_cost) && summary.termination_type != ceres::FAILURE) {
        run.estimate = x_;
        run.converged = summary.termination_type == ceres::CONVERGENCE;
        run.cost = summary.final_cost;
      } else {
        run.cost = total_cost(p_.terms, run.start);
      }
    } else {
      const LmSummary summary =
          dense_lm(p_.terms, p_.gauge, x_, std::max(0, p_.options.max_iterations), p_.options.function_tolerance);
      run.iterations = summary.iterations;
      if (summary.ok && x_.allFinite()) {
        run.estimate = x_;
        run.converged = summary.converged;
        run.cost = summary.cost;
      } else {
        run.cost = total_cost(p_.terms, run.start);
      }
    }
    pin_known(run.estimate, p_.u1, p_.gauge);
    return run;
  }

 private:
  void build_ceres() {
    ceres::Problem::Options problem_options;
    problem_options.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    problem_options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    problem_options.disable_all_safety_checks = true;
    problem_ = std::make_unique<ceres::Problem>(problem_options);
    for (const Term& t : p_.terms)
      problem_->AddResidualBlock(t.cost.get(), nullptr, x_.col(t.i).data(), x_.col(t.j).data());
    for (int n = 0; n < p_.gauge.node_count(); ++n) {
      double* block = x_.col(n).data();
      if (!problem_->HasParameterBlock(block)) continue;
      if (p_.gauge.free[n] == 0)
        problem_->SetParameterBlockConstant(block);
      else if (p_.gauge.free[n] < p_.gauge.dimension)
        problem_->SetManifold(block, &z_fixed_);
    }
    so_.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
    constexpr int kCeresDenseMax = 64;  // Ceres' own dense/sparse crossover (bench/localizer_bench)
    if (p_.gauge.size <= kCeresDenseMax) {
      so_.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
    } else if (ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::SUITE_SPARSE)) {
      so_.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
      so_.sparse_linear_algebra_library_type = ceres::SUITE_SPARSE;
    } else if (ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::EIGEN_SPARSE)) {
      so_.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
      so_.sparse_linear_algebra_library_type = ceres::EIGEN_SPARSE;
    } else {
      so_.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
    }
    so_.num_threads = 1;
    so_.max_num_iterations = std::max(0, p_.options.max_iterations);
    so_.function_tolerance = p_.options.function_tolerance;
    so_.logging_type = ceres::SILENT;
    so_.minimizer_progress_to_stdout = false;
  }

  const Problem& p_;
  Points x_;
  bool ceres_;
  ceres::SubsetManifold z_fixed_{3, {2}};
  std::unique_ptr<ceres::Problem> problem_;
  ceres::Solver::Options so_;
};

/// Whether `at` leaves more bearings beyond the robust loss's scale than gaussian noise would:
/// three times the expected count L·erfc(s/√2), at least one. (Any one beyond the scale would
/// trigger it for every large swarm: 14 of 5050 angles lie beyond 3σ by chance.)
bool has_bearing_outlier(const Problem& p, const Points& at) {
  int beyond = 0, angles = 0;
  for (std::size_t l = 0; l < p.z.links.size(); ++l) {
    if (!p.usable.bearing[l]) continue;
    const Vec phi = bearing_angles(at.col(p.z.links[l].i), at.col(p.z.links[l].j));
    for (Eigen::Index a = 0; a < phi.size(); ++a) {
      ++angles;
      if (std::abs(wrap_angle(p.z.bearing(a, static_cast<Eigen::Index>(l)) - phi[a])) >
          p.options.robust_scale * p.model.sigma_bearing_rad)
        ++beyond;
    }
  }
  const double expected = angles * std::erfc(p.options.robust_scale / std::numbers::sqrt2);
  return beyond > 0 && beyond > 3.0 * expected;
}

/// Stage "repair" of the first run `chosen` (from the start `init`), each candidate kept only
/// when keep_better():
/// - robust bearings, graduated non-convexity: from a start far from the truth the Cauchy
///   loss at its nominal scale can lock onto a wrong basin (inlier links treated as
///   outliers); on has_bearing_outlier(), LM again with an 8× wider scale, then at the
///   nominal one from there;
/// - sparse range graphs fold easily (a ring with missing chords): restarts from SMACOF of
///   random positions (without a caller's start). A few skipped ranges (negative z of the
///   gaussian law at the paper's noise) do not make a graph sparse;
/// - folds (ranging only): single UAVs moved to their flip images where that pays, then LM.
Run repair(Problem& p, Solve& solve, Run chosen, const Points& init, bool have_initial) {
  const LocalizerOptions& o = p.options;
  if (p.model.bearing() && o.robust && o.graduated_robust && !p.terms.empty() && has_bearing_outlier(p, chosen.estimate)) {
    p.widening = 64.0;
    Points wide = solve(init).estimate;
    p.widening = 1.0;
    Run run = solve(std::move(wide));
    run.iterations += chosen.iterations;
    keep_better(chosen, std::move(run), true);
  }
  if (!have_initial && p.model.ranging() && o.restarts > 0) {
    std::size_t ranges = 0;
    for (char c : p.usable.range) ranges += c ? 1u : 0u;
    const int count = p.gauge.node_count();
    const std::size_t pairs = static_cast<std::size_t>(count) * static_cast<std::size_t>(count - 1) / 2;
    if (10 * ranges < 9 * pairs)  // more than a tenth of the pairs missing
      for (int k = 0; k < o.restarts; ++k)
        keep_better(chosen, solve(random_start(p.z, p.usable, p.model, p.gauge, p.u1, p.terms, k)), false);
  }
  if (p.model.model == SensingModel::ranging && o.fold_repair_rounds > 0 &&
      p.gauge.node_count() <= o.fold_repair_max_nodes) {
    for (int round = 0; round < o.fold_repair_rounds; ++round) {
      Points y = chosen.estimate;
      if (!repair_folds(y, p.terms, p.gauge, 0.5)) break;
      if (!keep_better(chosen, solve(std::move(y)), true)) break;
    }
  }
  return chosen;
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
    for (int k = 0; k < (1 << (dimension - 1)); ++k) {
      const double dist = distance_to(flipped(estimate, k), *ref);
      if (dist < best) {
        best = dist;
        flip = k;
      }
    }
  } else {
    if (estimate(1, 2) < 0.0) flip |= 1;
    if (dimension == 3 && p.gauge.node_count() > 3 && estimate(2, 3) < 0.0) flip |= 2;
  }
  return flip;
}

/// Stage "covariance": the Fisher information of the usable measurements at θ̂ (κ = J⁻¹, the
/// anchor-free CRLB at the estimate) into result.covariance (when asked), and the UAVs it
/// does not fix to within σ_max (the rule of bounds/fisher.h, unobservable()) into
/// result.unobservable.
void covariance_stage(const Problem& p, const Points& estimate, LocalizerResult& result) {
  const LocalizerOptions& o = p.options;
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
  FisherFactor factor(std::move(fisher), o.sigma_max_m);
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
}  // namespace

// ---------------------------------------------------------------------------------------

Points classical_mds(const Eigen::MatrixXd& distances, int dimension) {
  if (dimension != 2 && dimension != 3)
    throw std::invalid_argument("classical_mds: dimension must be 2 or 3, got " + std::to_string(dimension));
  if (distances.cols() != distances.rows() || distances.rows() < 2)
    throw std::invalid_argument("classical_mds: needs a square distance matrix of at least 2 nodes");
  if (!distances.allFinite() || (distances.array() < 0.0).any())
    throw std::invalid_argument("classical_mds: distances must be finite and non-negative");
  return to_gauge(mds_configuration(distances, dimension));
}

LinkResiduals link_residuals(const Measurements& z, std::size_t link, const SensorModel& model, const Vec& pi,
                             const Vec& pj, const LocalizerOptions& options) {
  const int dim = static_cast<int>(pi.size());
  if (link >= z.links.size() || pj.size() != pi.size() || (dim != 2 && dim != 3))
    throw std::invalid_argument("link_residuals: bad link index or positions");
  check_model(model);
  int nodes = 3;
  for (const Link& l : z.links) nodes = std::max({nodes, l.i + 1, l.j + 1});
  const Usable usable = validate(z, model, dim, nodes);
  LinkResiduals out;
  const std::unique_ptr<ceres::CostFunction> cost = make_cost(dim, link_data(z, link, model, usable, options));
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

LocalizerResult localize_ml(const Measurements& z, const SensorModel& model, int dimension, int node_count,
                            const Vec& uav1, const Points* prior, const Points* initial,
                            const LocalizerOptions& options) {
  check_shape(dimension, node_count, uav1);
  check_model(model);
  check_points(prior, dimension, node_count, "prior");
  check_points(initial, dimension, node_count, "initial");
  Problem p(z, model, dimension, node_count, uav1, options);
  const bool have_initial = initial && initial->allFinite();

  const Points init = start_stage(p, have_initial ? initial : nullptr);
  Solve solve(p, init);
  const Run chosen = repair(p, solve, solve(init), init, have_initial);

  LocalizerResult result;
  result.skipped_measurements = p.usable.skipped;
  result.cost = std::isfinite(chosen.cost) ? chosen.cost : 0.0;
  result.converged = chosen.converged;
  result.iterations = chosen.iterations;
  Points unflipped = chosen.estimate;
  pin_known(unflipped, p.u1, p.gauge);
  const int flip = reflection(p, unflipped, prior ? prior : (have_initial ? initial : nullptr));
  result.mirrored = flip != 0;
  result.positions = flipped(unflipped, flip);
  covariance_stage(p, result.positions, result);

  // An unobservable UAV keeps its start's position (on the kept side of the reflection).
  if (!result.unobservable.empty()) {
    for (int n : result.unobservable) unflipped.col(n) = chosen.start.col(n);
    result.positions = flipped(unflipped, flip);
    const double cost = total_cost(p.terms, unflipped);
    if (std::isfinite(cost)) result.cost = cost;
  }
  return result;
}

}  // namespace skein
