// The snapshot localizer's bearing start (step 1 of skein/estimation/localizer.h, which has
// the mathematics): reweighted linear least squares on the bearings' projectors, scaled by
// inverse iteration, then robust sweeps over ray-intersection hypotheses.
#include "estimation/localizer_internal.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <vector>

#include "skein/sensing/observation.h"

namespace skein {
namespace localizer {
namespace {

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

/// The projectors P = I − u uᵀ of the usable bearings u_ij (empty on the other links).
std::vector<SmallMat> bearing_projectors(const Problem& p) {
  const Eigen::Index dim = p.gauge.dimension;
  std::vector<SmallMat> projector(p.z.links.size());
  for (std::size_t l = 0; l < p.z.links.size(); ++l) {
    if (!p.usable.bearing[l]) continue;
    const SmallVec u = bearing_direction(p.z, static_cast<Eigen::Index>(l), dim);
    projector[l] = SmallMat::Identity(dim, dim) - u * u.transpose();
  }
  return projector;
}

/// L = Σ w Sᵀ P S over the usable bearings, into lap (y: the coordinates of nodes 1..M−1).
void bearing_laplacian(const Problem& p, const std::vector<SmallMat>& projector, const std::vector<double>& weight,
                       Eigen::MatrixXd& lap) {
  const Eigen::Index dim = p.gauge.dimension;
  lap.setZero();
  for (std::size_t l = 0; l < p.z.links.size(); ++l) {
    if (!p.usable.bearing[l]) continue;
    const Link& link = p.z.links[l];
    const SmallMat& pr = projector[l];
    const double w = weight[l];
    const Eigen::Index a = dim * (link.i - 1), b = dim * (link.j - 1);  // −dim: the user
    for (Eigen::Index c = 0; c < dim; ++c)
      for (Eigen::Index r = 0; r < dim; ++r) {
        const double v = w * pr(r, c);
        lap(b + r, b + c) += v;
        if (link.i > 0) {
          lap(a + r, a + c) += v;
          lap(a + r, b + c) -= v;
          lap(b + r, a + c) -= v;
        }
      }
  }
}

/// The anchored least squares L θ = b: y's UAV 1 block held at uav1 (and UAV 2's z at 0 in
/// 3-D). Its buffers are reused by every round (the n × n matrices are the allocation churn
/// of a large swarm otherwise).
class AnchoredSystem {
 public:
  explicit AnchoredSystem(const Problem& p)
      : p_(p), free_index_(unknowns_in_y(p.gauge)),
        fixed_(Eigen::VectorXd::Zero(p.gauge.dimension * (p.gauge.node_count() - 1))), a_(size(), size()),
        rhs_(size()), factor_(size()) {
    fixed_.head(p.gauge.dimension) = p.u1;
  }

  /// The known nodes and the anchored solution of lap, the known nodes alone when it is not finite.
  Points solve(const Eigen::MatrixXd& lap) {
    const Eigen::Index dim = p_.gauge.dimension;
    const Eigen::Index f = size();
    Points x = p_.known;
    const Eigen::VectorXd rhs_full = -(lap * fixed_);
    for (Eigen::Index c = 0; c < f; ++c) {
      rhs_[c] = rhs_full[free_index_[static_cast<std::size_t>(c)]];
      for (Eigen::Index r = 0; r < f; ++r)
        a_(r, c) = lap(free_index_[static_cast<std::size_t>(r)], free_index_[static_cast<std::size_t>(c)]);
    }
    const double scale = f > 0 ? a_.diagonal().cwiseAbs().maxCoeff() : 0.0;
    a_.diagonal().array() += 1e-10 * scale + 1e-300;  // keeps a UAV without enough bearings finite
    factor_.compute(a_);
    const Eigen::VectorXd theta = factor_.solve(rhs_);
    if (!theta.allFinite()) return x;
    for (Eigen::Index r = 0; r < f; ++r) {
      const Eigen::Index k = free_index_[static_cast<std::size_t>(r)];
      x(k % dim, k / dim + 1) = theta[r];
    }
    return x;
  }

 private:
  /// The index in y of each unknown of θ but UAV 1's (UAVs 2..N, their free coordinates).
  static std::vector<Eigen::Index> unknowns_in_y(const Gauge& gauge) {
    std::vector<Eigen::Index> index;
    for (int node = 2; node < gauge.node_count(); ++node)
      for (int c = 0; c < gauge.free[node]; ++c) index.push_back(gauge.dimension * (node - 1) + c);
    return index;
  }
  Eigen::Index size() const { return static_cast<Eigen::Index>(free_index_.size()); }

  const Problem& p_;
  std::vector<Eigen::Index> free_index_;  ///< the index in y of each unknown of θ
  Eigen::VectorXd fixed_;                 ///< y with UAV 1 at uav1, zero elsewhere
  Eigen::MatrixXd a_;
  Eigen::VectorXd rhs_;
  PsdFactor factor_;
};

/// Cauchy weights of the angle residuals at x for round `round` ≥ 1, the scale annealed from
/// 8 `robust_scale` σ_b down to `robust_scale` σ_b.
void cauchy_weights(const Problem& p, const Points& x, int round, std::vector<double>& weight) {
  constexpr double kWidest = 8.0;  // the first round's scale, in units of robust_scale
  const double sb = p.model.sigma_bearing_rad;
  const double cauchy_scale = p.options.robust_scale * std::max(1.0, kWidest / static_cast<double>(1 << (round - 1)));
  for (std::size_t l = 0; l < p.z.links.size(); ++l) {
    if (!p.usable.bearing[l]) continue;
    const Link& link = p.z.links[l];
    const Vec phi = bearing_angles(x.col(link.i), x.col(link.j));
    double e2 = 0.0;
    for (Eigen::Index k = 0; k < phi.size(); ++k) {
      const double r = wrap_angle(p.z.bearing(k, static_cast<Eigen::Index>(l)) - phi[k]) / sb;
      e2 += r * r;
    }
    weight[l] = 1.0 / (1.0 + e2 / (cauchy_scale * cauchy_scale));
  }
}

/// Inverse iteration for lap's least eigenvector from the anchored solution x (lap gets a
/// ridge), scaled (and signed) to put UAV 1 at uav1: into x, unless UAV 1 hardly takes part
/// in it (x keeps the anchored solution).
void scale_by_least_eigenvector(const Problem& p, Eigen::MatrixXd& lap, PsdFactor& lap_factor, Points& x) {
  constexpr int kInverseIterations = 8;
  const Eigen::Index dim = p.gauge.dimension;
  const Eigen::Index n = lap.rows();
  const double ridge = 1e-12 * std::max(1e-300, lap.diagonal().maxCoeff());
  lap.diagonal().array() += ridge;
  lap_factor.compute(lap);
  Eigen::VectorXd y = Eigen::Map<const Eigen::VectorXd>(x.data() + dim, n);
  bool ok = lap_factor.ok() && y.norm() > 0.0;
  for (int it = 0; it < kInverseIterations && ok; ++it) {
    Eigen::VectorXd next = lap_factor.solve(y);
    ok = next.allFinite() && next.norm() > 0.0;
    if (ok) y = next / next.norm();
  }
  const double along = ok ? y.head(dim).squaredNorm() : 0.0;
  if (!(along > 1e-6)) return;
  y *= y.head(dim).dot(p.u1) / along;
  Points scaled = x;
  for (int node = 1; node < p.gauge.node_count(); ++node) scaled.col(node) = y.segment(dim * (node - 1), dim);
  pin_known(scaled, p.u1, p.gauge);
  if (scaled.allFinite()) x = std::move(scaled);
}

/// A ray toward a node: cast by one of its bearings from the neighbour at its other end.
struct Ray {
  int other;  ///< the neighbour the ray starts from
  std::size_t link;
  SmallVec dir;  ///< unit direction from the neighbour toward this node
};

/// Each node's rays.
std::vector<std::vector<Ray>> bearing_rays(const Problem& p) {
  std::vector<std::vector<Ray>> rays(static_cast<std::size_t>(p.gauge.node_count()));
  for (std::size_t l = 0; l < p.z.links.size(); ++l) {
    if (!p.usable.bearing[l]) continue;
    const Link& link = p.z.links[l];
    const SmallVec u = bearing_direction(p.z, static_cast<Eigen::Index>(l), p.gauge.dimension);  // of p_i − p_j
    rays[static_cast<std::size_t>(link.i)].push_back({link.j, l, u});
    rays[static_cast<std::size_t>(link.j)].push_back({link.i, l, SmallVec(-u)});
  }
  return rays;
}

/// The sweeps of robust_bearing_sweeps over x.
class BearingSweeps {
 public:
  BearingSweeps(const Problem& p, Points& x)
      : p_(p), x_(x), rays_(bearing_rays(p)), scale2_(p.options.robust_scale * p.options.robust_scale),
        inv_sb2_(1.0 / (p.model.sigma_bearing_rad * p.model.sigma_bearing_rad)) {
    // Hypotheses stay within twice the start's extent (nearly parallel rays meet far away).
    double extent = 0.0;
    for (Eigen::Index n = 0; n < x.cols(); ++n) extent = std::max(extent, x.col(n).norm());
    reach_ = 2.0 * extent;
  }

  /// One sweep over the UAVs; returns whether one moved.
  bool sweep() {
    bool moved = false;
    for (int n = 0; n < p_.gauge.node_count(); ++n) moved = move(n) || moved;
    return moved;
  }

 private:
  static constexpr std::size_t kRays = 8;  // hypotheses from at most C(8, 2) ray pairs per UAV

  /// Geman–McClure of the angle between each measured ray and the hypothesis' direction,
  /// e² = 2 (1 − cos θ)/σ_b² (≈ θ²/σ_b²; an antiparallel fit counts as an outlier): robust, and
  /// no atan2 or log in this innermost loop.
  double score(int n, const SmallVec& at) const {
    double total = 0.0;
    for (const Ray& r : rays_[static_cast<std::size_t>(n)]) {
      const SmallVec w = at - x_.col(r.other);
      const double len = w.norm();
      const double cosine = len > kCoincident ? r.dir.dot(w) / len : -1.0;
      const double e2 = 2.0 * (1.0 - cosine) * inv_sb2_;
      total += e2 / (e2 + scale2_);
    }
    return total;
  }

  /// Node n to the best of its hypotheses when that beats its place; returns whether it moved.
  bool move(int n) {
    const auto& mine = rays_[static_cast<std::size_t>(n)];
    if (p_.gauge.free[n] == 0 || mine.size() < 2) return false;
    const std::size_t k = std::min(kRays, mine.size());
    const SmallVec current = x_.col(n);
    double best = score(n, current);
    SmallVec best_p = current;
    for (std::size_t a = 0; a < k; ++a)
      for (std::size_t b = a + 1; b < k; ++b) {
        // Closest points of o_a + s d_a and o_b + t d_b, both in front (s, t > 0).
        const SmallVec oa = x_.col(mine[a].other), ob = x_.col(mine[b].other);
        const SmallVec& da = mine[a].dir;
        const SmallVec& db = mine[b].dir;
        const double c = da.dot(db), det = 1.0 - c * c;
        if (det < 0.05) continue;  // rays within 13° of parallel: a poor hypothesis
        const SmallVec w = oa - ob;
        const double sa = (c * db.dot(w) - da.dot(w)) / det;
        const double tb = (db.dot(w) - c * da.dot(w)) / det;
        if (!(sa > 0.0 && tb > 0.0)) continue;
        SmallVec q = 0.5 * ((oa + sa * da) + (ob + tb * db));
        for (Eigen::Index cc = p_.gauge.free[n]; cc < p_.gauge.dimension; ++cc) q[cc] = current[cc];  // gauge-fixed stay
        if (!(q.norm() <= reach_)) continue;
        const double sc = score(n, q);
        if (sc < best) {
          best = sc;
          best_p = q;
        }
      }
    if (!((best_p - current).norm() > 0.0)) return false;
    x_.col(n) = best_p;
    return true;
  }

  const Problem& p_;
  Points& x_;
  const std::vector<std::vector<Ray>> rays_;
  const double scale2_;
  const double inv_sb2_;
  double reach_ = 0.0;
};

}  // namespace

/// Bearing initialization, dimension-generic through the projectors P = I − u uᵀ of the LOS
/// bearings u_ij: each gives P (p_i − p_j) = 0, so the positions y of UAVs 1..N (the user at
/// the origin) span the null space of L = Σ w Sᵀ P S. Anchoring UAV 1 and solving L θ = b
/// (the textbook linear least squares) shrinks the swarm toward the user at the paper's
/// noise (residuals ∝ distance: a smaller swarm fits the noisy directions better, only UAV 1's
/// links resist: several times the ML's error at the paper's noise). So the anchored solution
/// only starts an inverse iteration for L's least eigenvector — every link on an equal footing —
/// which is then scaled (and signed) to put UAV 1 at uav1. Reweighted (IRLS) with Cauchy weights
/// of the wrapped angle residuals, scale annealed down to `robust_scale` σ_b: the projector
/// cannot tell u from −u, the angle can, and NLOS outliers lose their pull.
Points bearing_initialization(const Problem& p) {
  constexpr int kRounds = 5;
  const Eigen::Index n = p.gauge.dimension * (p.gauge.node_count() - 1);  // y: nodes 1..M−1, every coordinate
  std::vector<double> weight(p.z.links.size(), 1.0);
  const std::vector<SmallMat> projector = bearing_projectors(p);
  Eigen::MatrixXd lap(n, n);
  AnchoredSystem anchored(p);
  PsdFactor lap_factor(n);
  Points x;
  for (int round = 0; round < kRounds; ++round) {
    if (round > 0) cauchy_weights(p, x, round, weight);
    bearing_laplacian(p, projector, weight, lap);
    x = anchored.solve(lap);
    scale_by_least_eigenvector(p, lap, lap_factor, x);
  }
  return x;
}

/// Robust sweeps over the UAVs for bearing starts (NLOS outliers): each UAV in turn is moved
/// to the best of its ray-intersection hypotheses — the intersections (3-D: closest points)
/// of pairs of the rays its neighbours' bearings cast at it — by a robust (Geman–McClure)
/// cost of all its bearings, the others held. A consensus in the spirit of RANSAC: one outlier
/// spoils only the hypotheses it takes part in, while least squares lets it pull on every solution.
void robust_bearing_sweeps(Points& x, const Problem& p) {
  constexpr int kSweeps = 3;
  BearingSweeps sweeps(p, x);
  for (int sweep = 0; sweep < kSweeps; ++sweep)
    if (!sweeps.sweep()) break;
}

}  // namespace localizer
}  // namespace skein
