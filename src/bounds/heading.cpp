// The heading bound of every choice of UAV 1 (skein/bounds/heading.h, whose header holds the
// mathematics): W = (J + α F Fᵀ)⁻¹ in the parts the per-UAV formula reads, then the formula.
#include "skein/bounds/heading.h"

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <Eigen/SparseCore>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include "bounds/fisher.h"
#include "linalg/sparse.h"
#include "skein/core/frame.h"

namespace skein {
namespace {

constexpr double kInfinity = std::numeric_limits<double>::infinity();
/// A UAV this close to the user (or, in 3-D, UAV 2 this close to the user–UAV 1 line) leaves
/// the frame undefined (relative_frame's tolerance).
constexpr double kFrameTolerance = 1e-9;
/// Bounds within this relative difference are equal (a symmetric formation's, up to rounding).
constexpr double kHeadingTie = 1e-9;

/// Every UAV's D coordinates unknown, in node order; the user (node 0) known.
Gauge all_free(int dim, int nodes) {
  Gauge g;
  g.dimension = dim;
  g.offset.assign(static_cast<std::size_t>(nodes), -1);
  g.free.assign(static_cast<std::size_t>(nodes), 0);
  for (int n = 1; n < nodes; ++n) {
    g.offset[static_cast<std::size_t>(n)] = g.size;
    g.free[static_cast<std::size_t>(n)] = dim;
    g.size += dim;
  }
  return g;
}

/// ẑ × p (2-D: z (−y, x), ẑ = z the plane's normal).
Vec turned(const Eigen::Ref<const Vec>& p, const Eigen::VectorXd& z) {
  if (p.size() == 2) return Eigen::Vector2d(-p[1], p[0]) * z[0];
  return Eigen::Vector3d(z[0], z[1], z[2]).cross(Eigen::Vector3d(p[0], p[1], p[2]));
}

/// R: the D·N × r turns about the user (2-D: about the normal; 3-D: about x, y and z) at the
/// D × N positions `p` relative to the user.
Eigen::MatrixXd turns(const Points& p) {
  const int d = static_cast<int>(p.rows());
  const int r = d == 2 ? 1 : 3;
  Eigen::MatrixXd out(d * p.cols(), r);
  for (int a = 0; a < r; ++a) {
    Eigen::VectorXd axis = Eigen::VectorXd::Unit(r, a);
    for (Eigen::Index i = 0; i < p.cols(); ++i) out.block(d * i, a, d, 1) = turned(p.col(i), axis);
  }
  return out;
}

/// The UAVs (1-based) whose unit columns F fix the turns in M: the farthest from the user and,
/// in 3-D, the farthest from its line. Empty when no frame is defined at all.
std::vector<int> fixing_uavs(const Points& p) {
  Eigen::Index far = 0;
  const double reach = p.colwise().norm().maxCoeff(&far);
  if (!(reach > kFrameTolerance)) return {};
  if (p.rows() == 2) return {static_cast<int>(far) + 1};
  const Eigen::Vector3d axis = p.col(far).normalized();
  Eigen::Index off = 0;
  double offset = 0.0;
  for (Eigen::Index i = 0; i < p.cols(); ++i) {
    const double o = axis.cross(Eigen::Vector3d(p.col(i))).norm();
    if (o > offset) offset = o, off = i;
  }
  if (!(offset > kFrameTolerance)) return {};
  return {static_cast<int>(far) + 1, static_cast<int>(off) + 1};
}

/// What the per-UAV formula reads of W = M⁻¹, M = J + α F Fᵀ.
struct InverseParts {
  int dim = 2;
  double alpha = 0.0;
  std::vector<int> fixers;                // F's UAVs
  std::vector<int> slot;                  // per UAV (index k − 1): its block in `columns`, or −1
  Eigen::MatrixXd columns;                // W E_b for the UAVs b with a slot
  std::vector<Eigen::MatrixXd> diagonal;  // W_kk, index k − 1
  Eigen::MatrixXd y;                      // W R

  /// W_ab for a UAV b with a slot.
  Eigen::MatrixXd at(int a, int b) const {
    return columns.block(dim * (a - 1), dim * slot[static_cast<std::size_t>(b - 1)], dim, dim);
  }
};

/// The right-hand sides of the solves: the slotted UAVs' unit columns, then R.
Eigen::MatrixXd right_hand_sides(const InverseParts& w, int n, const Eigen::MatrixXd& r) {
  const int slots = static_cast<int>(std::count_if(w.slot.begin(), w.slot.end(), [](int s) { return s >= 0; }));
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(n, w.dim * slots + r.cols());
  for (std::size_t k = 0; k < w.slot.size(); ++k)
    if (w.slot[k] >= 0)
      rhs.block(w.dim * static_cast<Eigen::Index>(k), w.dim * w.slot[k], w.dim, w.dim).setIdentity();
  rhs.rightCols(r.cols()) = r;
  return rhs;
}

/// W's parts from the dense or the sparse factor of M; false when M is not positive definite.
bool invert(const Points& nodes, const std::vector<Link>& links, const SensorModel& model, const CrlbOptions& options,
            const Eigen::MatrixXd& r, InverseParts& w) {
  const int count = static_cast<int>(nodes.cols());
  const Gauge gauge = all_free(w.dim, count);
  const int n = gauge.size;
  const Eigen::MatrixXd rhs = right_hand_sides(w, n, r);
  Eigen::MatrixXd solved;
  w.diagonal.resize(static_cast<std::size_t>(count - 1));
  if (takes_sparse_path(options.solver, n, options.sparse_min_parameters, links.size(), count)) {
    Eigen::SparseMatrix<double> m =
        sparse_fisher_information(nodes, links, model, gauge, options.coincident_tolerance_m);
    w.alpha = Eigen::VectorXd(m.diagonal()).maxCoeff();
    if (!(w.alpha > 0.0)) return false;
    for (int f : w.fixers)
      for (int c = 0; c < w.dim; ++c) m.coeffRef(w.dim * (f - 1) + c, w.dim * (f - 1) + c) += w.alpha;
    SupernodalCholesky factor;
    if (!factor.factorize(m)) return false;
    solved.resize(n, rhs.cols());
    for (Eigen::Index c = 0; c < rhs.cols(); ++c) solved.col(c) = factor.solve(rhs.col(c));
    factor.selected_inverse();
    for (int k = 1; k < count; ++k) w.diagonal[static_cast<std::size_t>(k - 1)] = factor.inverse_block(w.dim * (k - 1), w.dim);
  } else {
    Eigen::MatrixXd m = fisher_information(nodes, links, model, gauge, options.coincident_tolerance_m);
    w.alpha = n > 0 ? m.diagonal().maxCoeff() : 0.0;
    if (!(w.alpha > 0.0)) return false;
    for (int f : w.fixers) m.diagonal().segment(w.dim * (f - 1), w.dim).array() += w.alpha;
    const Eigen::LLT<Eigen::MatrixXd> llt(m);
    if (llt.info() != Eigen::Success) return false;
    const Eigen::MatrixXd inverse = llt.solve(Eigen::MatrixXd::Identity(n, n));
    solved = inverse * rhs;
    for (int k = 1; k < count; ++k)
      w.diagonal[static_cast<std::size_t>(k - 1)] = inverse.block(w.dim * (k - 1), w.dim * (k - 1), w.dim, w.dim);
  }
  if (!solved.allFinite()) return false;
  w.columns = solved.leftCols(rhs.cols() - r.cols());
  w.y = solved.rightCols(r.cols());
  return true;
}

/// σ_ψ(k) by the header's formula: wᵀ K w + pᵀ (I/α − P)⁻¹ p over ‖w‖⁴, with p = Fᵀ K w and
/// P = Fᵀ K F. `rr` = Rᵀ R, `rwr` = Rᵀ W R.
double candidate_bound(const InverseParts& w, const Points& p, const Eigen::MatrixXd& rr, const Eigen::MatrixXd& rwr,
                       int k) {
  const int d = w.dim;
  const bool three = d == 3;
  const int s = k == 2 ? 1 : 2;  // 3-D: the UAV then numbered 2
  Eigen::VectorXd z = Eigen::VectorXd::Ones(1);
  const double reach = p.col(k - 1).norm();
  if (!(reach > kFrameTolerance)) return kInfinity;
  if (three) {
    const Eigen::Vector3d normal = Eigen::Vector3d(p.col(k - 1)).cross(Eigen::Vector3d(p.col(s - 1)));
    if (!(normal.norm() > kFrameTolerance * reach)) return kInfinity;
    z = normal.normalized();
  }
  const Vec uk = turned(p.col(k - 1), z);
  const Eigen::MatrixXd& wkk = w.diagonal[static_cast<std::size_t>(k - 1)];
  auto with_k = [&](int a) -> Eigen::MatrixXd { return a == k ? wkk : Eigen::MatrixXd(w.at(k, a).transpose()); };
  auto ww = [&](int a) -> Vec { return w.y.middleRows(d * (a - 1), d) * z - with_k(a) * uk; };  // (W w)_a

  const int m = three ? d + 1 : d;
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(m, m);  // Zᵀ W Z
  Eigen::VectorXd b(m);                             // Zᵀ W w
  a.topLeftCorner(d, d) = wkk;
  b.head(d) = ww(k);
  if (three) {
    a.block(0, d, d, 1) = w.at(k, s) * z;
    a.block(d, 0, 1, d) = a.block(0, d, d, 1).transpose();
    a(d, d) = z.dot(w.diagonal[static_cast<std::size_t>(s - 1)] * z);
    b[d] = z.dot(ww(s));
  }
  const int g = d * static_cast<int>(w.fixers.size());
  Eigen::MatrixXd x(g, m), big_p(g, g);  // Fᵀ W Z, Fᵀ W F
  Eigen::VectorXd small_p(g);            // Fᵀ W w
  for (std::size_t i = 0; i < w.fixers.size(); ++i) {
    const int f = w.fixers[i], row = d * static_cast<int>(i);
    x.block(row, 0, d, d) = with_k(f);
    if (three) x.block(row, d, d, 1) = w.at(f, s) * z;
    small_p.segment(row, d) = ww(f);
    for (std::size_t j = 0; j < w.fixers.size(); ++j) big_p.block(row, d * static_cast<int>(j), d, d) = w.at(f, w.fixers[j]);
  }
  const Eigen::LLT<Eigen::MatrixXd> a_llt(a);
  if (a_llt.info() != Eigen::Success) return kInfinity;
  const Eigen::VectorXd a_b = a_llt.solve(b);
  const double wkw = z.dot(rwr * z) - 2.0 * uk.dot(w.y.middleRows(d * (k - 1), d) * z) + uk.dot(wkk * uk) - b.dot(a_b);
  small_p -= x * a_b;
  big_p -= x * a_llt.solve(x.transpose());
  Eigen::MatrixXd n = Eigen::MatrixXd::Identity(g, g) / w.alpha - 0.5 * (big_p + big_p.transpose());
  const Eigen::LLT<Eigen::MatrixXd> n_llt(n);
  if (n_llt.info() != Eigen::Success) return kInfinity;
  const double norm2 = z.dot(rr * z) - uk.squaredNorm();  // ‖w‖²
  const double variance = (wkw + small_p.dot(n_llt.solve(small_p))) / (norm2 * norm2);
  return variance > 0.0 && std::isfinite(variance) ? std::sqrt(variance) : kInfinity;
}

/// 3-D with bearings: heading_bound_rad itself, UAV k numbered 1 as uavs.reference numbers it,
/// for UAV 1 and the kHeadingCandidates UAVs farthest from the user.
ReferenceHeadings exact_candidates(const Points& nodes, const std::vector<Link>& links, const SensorModel& model,
                                   const CrlbOptions& options) {
  const int uavs = static_cast<int>(nodes.cols()) - 1;
  ReferenceHeadings out;
  out.heading_rad.assign(static_cast<std::size_t>(uavs), kInfinity);
  out.exhaustive = uavs <= kHeadingCandidates + 1;
  std::vector<int> order(static_cast<std::size_t>(std::max(0, uavs - 1)));
  std::iota(order.begin(), order.end(), 2);
  const auto reach = [&](int k) { return (nodes.col(k) - nodes.col(0)).squaredNorm(); };
  const std::size_t keep = std::min<std::size_t>(order.size(), kHeadingCandidates);
  std::partial_sort(order.begin(), order.begin() + static_cast<std::ptrdiff_t>(keep), order.end(),
                    [&](int a, int b) { return reach(a) > reach(b); });
  order.resize(keep);
  if (uavs >= 1) order.insert(order.begin(), 1);
  for (int k : order)
    out.heading_rad[static_cast<std::size_t>(k - 1)] = heading_bound_with_reference(nodes, links, model, k, options);
  return out;
}

}  // namespace

double heading_bound_with_reference(const Points& nodes, const std::vector<Link>& links, const SensorModel& model,
                                    int k, const CrlbOptions& options) {
  Points q = nodes;
  q.col(1).swap(q.col(k));
  std::vector<Link> renumbered = links;
  for (Link& l : renumbered) {
    l.i = l.i == k ? 1 : l.i == 1 ? k : l.i;
    l.j = l.j == k ? 1 : l.j == 1 ? k : l.j;
  }
  const auto frame = relative_frame(q, kFrameTolerance);
  return frame ? heading_bound_rad(frame->to_relative(q), renumbered, model, options) : kInfinity;
}

int ReferenceHeadings::best() const {
  double least = kInfinity;
  for (double h : heading_rad) least = std::min(least, h);
  if (!std::isfinite(least)) return 0;
  for (std::size_t k = 0; k < heading_rad.size(); ++k)
    if (heading_rad[k] <= least * (1.0 + kHeadingTie)) return static_cast<int>(k) + 1;
  return 0;
}

ReferenceHeadings heading_bounds_by_reference(const Points& nodes, const std::vector<Link>& links,
                                              const SensorModel& model, const CrlbOptions& options) {
  const int dim = static_cast<int>(nodes.rows());
  const int uavs = static_cast<int>(nodes.cols()) - 1;
  if (dim == 3 && model.bearing()) return exact_candidates(nodes, links, model, options);
  ReferenceHeadings out;
  out.heading_rad.assign(static_cast<std::size_t>(std::max(0, uavs)), kInfinity);
  if (uavs < 2) return out;
  const Points p = nodes.rightCols(uavs).colwise() - nodes.col(0);
  InverseParts w;
  w.dim = dim;
  w.fixers = fixing_uavs(p);
  if (w.fixers.empty()) return out;
  w.slot.assign(static_cast<std::size_t>(uavs), -1);
  int slots = 0;
  std::vector<int> slotted = w.fixers;
  if (dim == 3) slotted.insert(slotted.end(), {1, 2});
  for (int b : slotted)
    if (w.slot[static_cast<std::size_t>(b - 1)] < 0) w.slot[static_cast<std::size_t>(b - 1)] = slots++;
  const Eigen::MatrixXd r = turns(p);
  if (!invert(nodes, links, model, options, r, w)) return out;
  const Eigen::MatrixXd rr = r.transpose() * r;
  const Eigen::MatrixXd rwr = r.transpose() * w.y;
  const Eigen::MatrixXd rwr_sym = 0.5 * (rwr + rwr.transpose());
  for (int k = 1; k <= uavs; ++k) out.heading_rad[static_cast<std::size_t>(k - 1)] = candidate_bound(w, p, rr, rwr_sym, k);
  return out;
}

}  // namespace skein
