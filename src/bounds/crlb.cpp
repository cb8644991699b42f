#include "skein/bounds/crlb.h"
#include "bounds/fisher.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <numbers>
#include <optional>
#include <stdexcept>

#include "bounds/information_chain.h"
#include "linalg/sparse.h"
#include "skein/sensing/observation.h"
#include "skein/sensing/range_law.h"

namespace skein {
namespace {

/// Adds the per-link information M (w.r.t. p_i; p_j enters with −g) to the free
/// coordinates of nodes i and j.
template <int D>
void scatter(const Eigen::Matrix<double, D, D>& m, int i, int j, const Gauge& gauge, Eigen::MatrixXd& fisher) {
  const int oi = gauge.offset[i], fi = gauge.free[i];
  const int oj = gauge.offset[j], fj = gauge.free[j];
  if (fi == D && fj == D) {  // the common case, with fixed-size blocks: the same sums
    fisher.template block<D, D>(oi, oi) += m;
    fisher.template block<D, D>(oj, oj) += m;
    fisher.template block<D, D>(oi, oj) -= m;
    fisher.template block<D, D>(oj, oi) -= m;
    return;
  }
  if (fi > 0) fisher.block(oi, oi, fi, fi) += m.topLeftCorner(fi, fi);
  if (fj > 0) fisher.block(oj, oj, fj, fj) += m.topLeftCorner(fj, fj);
  if (fi > 0 && fj > 0) {
    fisher.block(oi, oj, fi, fj) -= m.topLeftCorner(fi, fj);
    fisher.block(oj, oi, fj, fi) -= m.topLeftCorner(fj, fi);
  }
}

template <int D>
void scatter(const Eigen::Matrix<double, D, D>& m, int i, int j, const Gauge& /*gauge*/,
             std::vector<LinkInformation<D>>& out) {
  out.push_back({i, j, m});
}

}  // namespace

namespace {

bool free_node(const Gauge& gauge, int n) { return gauge.free[static_cast<std::size_t>(n)] > 0; }

void check_node_order(const Gauge& gauge) {
  for (int n = 0, next = 0; n < gauge.node_count(); ++n) {  // the columns are written node by node
    if (gauge.free[static_cast<std::size_t>(n)] == 0) continue;
    if (gauge.offset[static_cast<std::size_t>(n)] != next)
      throw std::logic_error("sparse_fisher_information: the gauge's unknowns are not in node order");
    next += gauge.free[static_cast<std::size_t>(n)];
  }
}

/// One block incident to a node: the link's other node and the block's index.
struct Incidence {
  int other, block;
};

/// The blocks incident to each free node, node n's at inc[start[n] … start[n + 1]).
template <int D>
void incidence(const std::vector<LinkInformation<D>>& blocks, const Gauge& gauge, std::vector<int>& start,
               std::vector<Incidence>& inc) {
  const int count = gauge.node_count();
  start.assign(static_cast<std::size_t>(count) + 1, 0);
  for (const auto& b : blocks) {
    if (free_node(gauge, b.i)) ++start[static_cast<std::size_t>(b.i) + 1];
    if (free_node(gauge, b.j)) ++start[static_cast<std::size_t>(b.j) + 1];
  }
  for (int n = 0; n < count; ++n) start[static_cast<std::size_t>(n) + 1] += start[static_cast<std::size_t>(n)];
  inc.resize(static_cast<std::size_t>(start.back()));
  std::vector<int> fill(start.begin(), start.end() - 1);
  for (int k = 0; k < static_cast<int>(blocks.size()); ++k) {
    const auto& b = blocks[static_cast<std::size_t>(k)];
    if (free_node(gauge, b.i)) inc[static_cast<std::size_t>(fill[static_cast<std::size_t>(b.i)]++)] = {b.j, k};
    if (free_node(gauge, b.j)) inc[static_cast<std::size_t>(fill[static_cast<std::size_t>(b.j)]++)] = {b.i, k};
  }
}

/// The row structure of each free node's columns — its distinct free neighbours and the node
/// itself, ascending (each node's incidences sorted so on the way) — and the nonzero count.
Eigen::Index row_structure(const Gauge& gauge, const std::vector<int>& start, std::vector<Incidence>& inc,
                           std::vector<std::vector<int>>& rows_of) {
  const int count = gauge.node_count();
  rows_of.assign(static_cast<std::size_t>(count), {});
  Eigen::Index nnz = 0;
  for (int n = 0; n < count; ++n) {
    if (!free_node(gauge, n)) continue;
    auto first = inc.begin() + start[static_cast<std::size_t>(n)];
    auto last = inc.begin() + start[static_cast<std::size_t>(n) + 1];
    std::sort(first, last, [&](const Incidence& a, const Incidence& b) {
      return gauge.offset[static_cast<std::size_t>(a.other)] < gauge.offset[static_cast<std::size_t>(b.other)];
    });
    std::vector<int>& r = rows_of[static_cast<std::size_t>(n)];
    bool self = false;
    for (auto it = first; it != last; ++it) {
      if (!free_node(gauge, it->other)) continue;
      if (!self && gauge.offset[static_cast<std::size_t>(it->other)] > gauge.offset[static_cast<std::size_t>(n)]) {
        r.push_back(n);
        self = true;
      }
      if (r.empty() || r.back() != it->other) r.push_back(it->other);
    }
    if (!self) r.push_back(n);
    int height = 0;
    for (int k : r) height += gauge.free[static_cast<std::size_t>(k)];
    nnz += static_cast<Eigen::Index>(height) * gauge.free[static_cast<std::size_t>(n)];
  }
  return nnz;
}

/// Node n's columns of the information: their row indices, then each incident block added
/// to the node's own diagonal block and subtracted from the neighbour's. `place` maps a
/// neighbour to its first row within the column (scratch, count entries).
template <int D>
void fill_node_columns(int n, const std::vector<LinkInformation<D>>& blocks, const Gauge& gauge,
                       const std::vector<int>& start, const std::vector<Incidence>& inc, const std::vector<int>& rows,
                       std::vector<int>& place, Eigen::SparseMatrix<double>& fisher) {
  int* outer = fisher.outerIndexPtr();
  int* inner = fisher.innerIndexPtr();
  double* value = fisher.valuePtr();
  const int on = gauge.offset[static_cast<std::size_t>(n)], fn = gauge.free[static_cast<std::size_t>(n)];
  int height = 0;
  for (int k : rows) {
    place[static_cast<std::size_t>(k)] = height;
    height += gauge.free[static_cast<std::size_t>(k)];
  }
  const int base = outer[on];
  for (int c = 0; c < fn; ++c) {
    outer[on + c + 1] = base + (c + 1) * height;
    int row = base + c * height;
    for (int k : rows)
      for (int e = 0; e < gauge.free[static_cast<std::size_t>(k)]; ++e) inner[row++] = gauge.offset[static_cast<std::size_t>(k)] + e;
  }
  // Column c of node n, row block of node k: value[base + c·height + place[k] + e].
  for (int q = start[static_cast<std::size_t>(n)]; q < start[static_cast<std::size_t>(n) + 1]; ++q) {
    const Incidence& in = inc[static_cast<std::size_t>(q)];
    const auto& m = blocks[static_cast<std::size_t>(in.block)].m;
    const int self_at = place[static_cast<std::size_t>(n)];
    for (int c = 0; c < fn; ++c)
      for (int e = 0; e < fn; ++e) value[base + c * height + self_at + e] += m(e, c);
    if (!free_node(gauge, in.other)) continue;
    const int other_at = place[static_cast<std::size_t>(in.other)];
    const int fk = gauge.free[static_cast<std::size_t>(in.other)];
    for (int c = 0; c < fn; ++c)
      for (int e = 0; e < fk; ++e) value[base + c * height + other_at + e] -= m(e, c);
  }
}

}  // namespace

// Node n's columns share one row structure — n and its measured neighbours, ascending — so
// each block lands at a known place; no triplet sort. Repeated pairs are summed.
template <int D>
Eigen::SparseMatrix<double> assemble_link_information(const std::vector<LinkInformation<D>>& blocks, const Gauge& gauge) {
  check_node_order(gauge);
  std::vector<int> start;
  std::vector<Incidence> inc;
  incidence<D>(blocks, gauge, start, inc);
  std::vector<std::vector<int>> rows_of;
  const Eigen::Index nnz = row_structure(gauge, start, inc, rows_of);
  Eigen::SparseMatrix<double> fisher(gauge.size, gauge.size);
  fisher.resizeNonZeros(nnz);
  std::fill(fisher.valuePtr(), fisher.valuePtr() + nnz, 0.0);
  fisher.outerIndexPtr()[0] = 0;
  std::vector<int> place(static_cast<std::size_t>(gauge.node_count()), -1);
  for (int n = 0; n < gauge.node_count(); ++n)
    if (free_node(gauge, n)) fill_node_columns<D>(n, blocks, gauge, start, inc, rows_of[static_cast<std::size_t>(n)], place, fisher);
  return fisher;
}

template Eigen::SparseMatrix<double> assemble_link_information<2>(const std::vector<LinkInformation<2>>&, const Gauge&);
template Eigen::SparseMatrix<double> assemble_link_information<3>(const std::vector<LinkInformation<3>>&, const Gauge&);

namespace {

/// Σ over `links` of each link's information M = Σ_measurements A gᵀ g (g = ∂h/∂p_i, the rows
/// of observation.h), scattered as [M −M; −M M] onto nodes i and j.
template <int D, class Sink>
void accumulate(const Points& nodes, const std::vector<Link>& links, const SensorModel& model, const Gauge& gauge,
                double tolerance, Sink& fisher, int& skipped) {
  using V = Eigen::Matrix<double, D, 1>;
  using G = Eigen::Matrix<double, 1, D>;
  using M = Eigen::Matrix<double, D, D>;
  const double inv_sb2 = model.bearing() ? 1.0 / (model.sigma_bearing_rad * model.sigma_bearing_rad) : 0.0;
  for (const Link& link : links) {
    if (gauge.free[link.i] == 0 && gauge.free[link.j] == 0) continue;  // both known: no information on θ
    const V delta = nodes.col(link.i).template head<D>() - nodes.col(link.j).template head<D>();
    const double d2 = delta.squaredNorm();
    if (d2 < tolerance * tolerance) {
      ++skipped;
      continue;
    }
    M info = M::Zero();
    if (model.ranging()) {
      // A gᵀg with g = ∂d/∂p_i = Δᵀ/d (observation.h's range) and A = (1 + 2ξσ_r²)/σ(d)²
      // (erratum 1, range_law.h), evaluated as (A/d²) ΔΔᵀ: one division per link.
      const double a = range_law::information(d2, model.spread(link), model.xi);
      info.noalias() += (a / d2) * delta * delta.transpose();
    }
    if (model.bearing() && link.los && bearing_defined(delta, tolerance)) {
      const G g_az = azimuth_jacobian(delta);
      info.noalias() += inv_sb2 * g_az.transpose() * g_az;
      if constexpr (D == 3) {
        const G g_el = elevation_jacobian(delta);
        info.noalias() += inv_sb2 * g_el.transpose() * g_el;
      }
    }
    scatter<D>(info, link.i, link.j, gauge, fisher);
  }
}

constexpr Eigen::Index kInverseBlock = 64;

/// UAV n's bound from its D × D block κ_n (zero rows for gauge-fixed coordinates); the caller
/// decides `observable`.
UavBound uav_bound(const Points& nodes, int n, Eigen::MatrixXd covariance, double confidence_scale) {
  UavBound b;
  b.id = n;
  b.position = nodes.col(n);
  b.covariance = std::move(covariance);
  b.ellipse = error_ellipse(b.covariance, confidence_scale);
  return b;
}

/// anchor_free_crlb's sparse path: the supernodal factor's selected inverse (sparse.h) — of J
/// where it is positive definite above the floor, else of J with its failing pivots ridged
/// (factorize_floored), the unfloored blocks recovered by RidgedCoordinates.
CrlbResult sparse_crlb(const Points& nodes, const std::vector<Link>& links, const SensorModel& model,
                       const Gauge& gauge, const CrlbOptions& options, CrlbResult result) {
  const int dim = static_cast<int>(nodes.rows());
  const int count = static_cast<int>(nodes.cols());
  result.sparse = true;
  const Eigen::SparseMatrix<double> fisher =
      sparse_fisher_information(nodes, links, model, gauge, options.coincident_tolerance_m, &result.skipped_links);
  const double max_variance = options.sigma_max_m * options.sigma_max_m;
  SupernodalCholesky factor;
  std::vector<SupernodalCholesky::Ridge> ridges;
  std::optional<RidgedCoordinates> ridged;
  bool ok = factor.factorize(fisher, 1.0 / max_variance);
  if (!ok && (ok = factor.factorize_floored(fisher, 1.0 / max_variance, ridges))) ridged.emplace(factor, ridges);
  if (ok) factor.selected_inverse();
  result.positive_definite = ok && ridges.empty();
  result.floored_eigenvalues = ok ? static_cast<int>(ridges.size()) : gauge.size;
  double trace = 0.0;
  for (int n = 2; n < count; ++n) {
    const int o = gauge.offset[n], f = gauge.free[n];
    Eigen::MatrixXd cov = Eigen::MatrixXd::Zero(dim, dim);
    if (ok) {
      for (int r = 0; r < f; ++r)
        for (int c = 0; c <= r; ++c) cov(r, c) = cov(c, r) = factor.inverse(o + r, o + c);
    } else {
      cov.topLeftCorner(f, f).diagonal().setConstant(max_variance);
    }
    const bool observable =
        ok && !unobservable(ridged ? ridged->unfloored_block(cov.topLeftCorner(f, f), o, f)
                                   : Eigen::MatrixXd(cov.topLeftCorner(f, f)),
                            options.sigma_max_m);
    UavBound b = uav_bound(nodes, n, std::move(cov), options.confidence_scale);
    b.observable = observable;
    if (!b.observable) result.unobservable.push_back(n);
    trace += b.covariance.trace();
    result.uavs.push_back(std::move(b));
  }
  if (!result.unobservable.empty()) result.positive_definite = false;
  result.rmse_m = std::sqrt(trace / std::max(1, count - 2));
  return result;
}

}  // namespace

ErrorEllipse error_ellipse(const Eigen::MatrixXd& cov, double scale) {
  const Eigen::Index dim = cov.rows();
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(cov);
  ErrorEllipse e;
  e.semi_axes_m.resize(dim);
  e.axes.resize(dim, dim);
  for (Eigen::Index k = 0; k < dim; ++k) {  // eigenvalues ascending → largest first
    const Eigen::Index src = dim - 1 - k;
    e.semi_axes_m[k] = scale * std::sqrt(std::max(0.0, eig.eigenvalues()[src]));
    e.axes.col(k) = eig.eigenvectors().col(src);
  }
  e.semi_major_m = e.semi_axes_m[0];
  e.semi_minor_m = e.semi_axes_m[dim - 1];
  // Major axis of the xy-projection (the whole ellipse in 2-D), angle in (−90°, 90°].
  Eigen::Vector2d major;
  if (dim == 2) {
    major = e.axes.col(0);
  } else {
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> xy(cov.topLeftCorner<2, 2>());
    major = xy.eigenvectors().col(1);
  }
  double angle = std::atan2(major[1], major[0]) * 180.0 / std::numbers::pi;
  if (angle > 90.0) angle -= 180.0;
  if (angle <= -90.0) angle += 180.0;
  e.angle_deg = std::abs(angle) < 1e-9 ? 0.0 : angle;  // no "−0.0" in tables
  return e;
}

Eigen::MatrixXd fisher_information(const Points& nodes, const std::vector<Link>& links, const SensorModel& model,
                                   const Gauge& gauge, double coincident_tolerance_m, int* skipped_out) {
  Eigen::MatrixXd fisher;
  fisher_information(nodes, links, model, gauge, coincident_tolerance_m, fisher, skipped_out);
  return fisher;
}

void fisher_information(const Points& nodes, const std::vector<Link>& links, const SensorModel& model,
                        const Gauge& gauge, double coincident_tolerance_m, Eigen::MatrixXd& fisher,
                        int* skipped_out) {
  fisher.setZero(gauge.size, gauge.size);
  int skipped = 0;
  if (nodes.rows() == 2)
    accumulate<2>(nodes, links, model, gauge, coincident_tolerance_m, fisher, skipped);
  else
    accumulate<3>(nodes, links, model, gauge, coincident_tolerance_m, fisher, skipped);
  if (skipped_out) *skipped_out = skipped;
}

namespace {

/// At most a quarter of the pairs measure.
bool sparse_links(std::size_t links, int node_count) {
  const double pairs = 0.5 * static_cast<double>(node_count) * static_cast<double>(node_count - 1);
  return static_cast<double>(links) <= 0.25 * pairs;
}

}  // namespace

bool takes_sparse_path(LinearSolver solver, int parameters, int sparse_min_parameters, std::size_t links,
                       int node_count) {
  return solver == LinearSolver::sparse || (solver == LinearSolver::automatic && parameters >= sparse_min_parameters &&
                                          sparse_links(links, node_count));
}

Eigen::SparseMatrix<double> sparse_fisher_information(const Points& nodes, const std::vector<Link>& links,
                                                      const SensorModel& model, const Gauge& gauge,
                                                      double coincident_tolerance_m, int* skipped_out) {
  int skipped = 0;
  auto build = [&]<int D>(std::integral_constant<int, D>) {
    std::vector<LinkInformation<D>> blocks;
    blocks.reserve(links.size());
    accumulate<D>(nodes, links, model, gauge, coincident_tolerance_m, blocks, skipped);
    return assemble_link_information<D>(blocks, gauge);
  };
  Eigen::SparseMatrix<double> fisher =
      nodes.rows() == 2 ? build(std::integral_constant<int, 2>{}) : build(std::integral_constant<int, 3>{});
  if (skipped_out) *skipped_out = skipped;
  return fisher;
}

RidgedCoordinates::RidgedCoordinates(const SupernodalCholesky& floored,
                                     const std::vector<SupernodalCholesky::Ridge>& ridges) {
  const Eigen::Index m = static_cast<Eigen::Index>(ridges.size());
  if (m == 0) return;
  const Eigen::Index n = floored.size();
  Eigen::MatrixXd x(n, m);
  Eigen::VectorXd inverse_rho(m);
  std::vector<int> ridged(static_cast<std::size_t>(m));
  for (Eigen::Index c = 0; c < m; ++c) {
    const SupernodalCholesky::Ridge& r = ridges[static_cast<std::size_t>(c)];
    ridged[static_cast<std::size_t>(c)] = r.index;
    inverse_rho[c] = 1.0 / r.amount;
    x.col(c) = floored.solve(Eigen::VectorXd::Unit(n, r.index));  // X = κ E_K
  }
  Eigen::MatrixXd mm = -Eigen::MatrixXd(x(ridged, Eigen::all));
  mm = 0.5 * (mm + mm.transpose()).eval();
  mm.diagonal() += inverse_rho;  // M = diag(1/ρ) − X_K
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(mm);
  const double tiny = 1e-10 * inverse_rho.maxCoeff();
  x_ = x * eig.eigenvectors();
  inverse_mu_ = eig.eigenvalues().unaryExpr([tiny](double mu) { return 1.0 / (mu >= tiny ? mu : tiny); });
}

Eigen::MatrixXd RidgedCoordinates::unfloored_block(const Eigen::MatrixXd& floored_block, int first, int size) const {
  if (x_.cols() == 0) return floored_block;
  const auto xs = x_.middleRows(first, size);
  return floored_block + xs * inverse_mu_.asDiagonal() * xs.transpose();
}

void invert_lower_triangular(Eigen::Ref<Eigen::MatrixXd> lower) {
  const Eigen::Index n = lower.rows();
  if (n <= kInverseBlock) {
    Eigen::MatrixXd inv = Eigen::MatrixXd::Identity(n, n);
    lower.triangularView<Eigen::Lower>().solveInPlace(inv);
    lower = inv.triangularView<Eigen::Lower>();
    return;
  }
  // [A 0; B C]⁻¹ = [A⁻¹ 0; −C⁻¹ B A⁻¹  C⁻¹]
  const Eigen::Index n1 = n / 2, n2 = n - n1;
  invert_lower_triangular(lower.topLeftCorner(n1, n1));
  invert_lower_triangular(lower.bottomRightCorner(n2, n2));
  Eigen::MatrixXd t = lower.bottomRightCorner(n2, n2).triangularView<Eigen::Lower>() * lower.bottomLeftCorner(n2, n1);
  lower.bottomLeftCorner(n2, n1).noalias() = -(t * lower.topLeftCorner(n1, n1).triangularView<Eigen::Lower>());
  lower.topRightCorner(n1, n2).setZero();
}

/// The eigen-decomposition of the floor path for J of at most kInlineSize parameters, its
/// storage inline (kept by a reused factor: no allocation step after step). The sizes stay
/// dynamic at compile time, so Eigen runs the same kernels as on MatrixXd, to the bit.
struct FisherFactor::EigenWorkspace {
  static constexpr int kInlineSize = 64;
  using Matrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kInlineSize, kInlineSize>;
  Eigen::SelfAdjointEigenSolver<Matrix> solver;
};

namespace {

/// J (full, in `storage`) → R = Λ^{-1/2} Vᵀ with J's eigenvalues Λ raised to `floor`; the
/// floored eigenpairs into `floored` (λ held above min(1e-13 `scale`, 1e-10 `floor`): a
/// direction J leaves free gets a variance of at least 1e10 σ_max²). Returns how many were floored.
template <class Solver>
int floor_eigenvalues(Solver& eig, double floor, double scale, Eigen::MatrixXd& storage, FlooredDirections& floored) {
  eig.compute(storage);
  typename Solver::RealVectorType lambda = eig.eigenvalues();
  const double tiny = std::min(1e-13 * scale, 1e-10 * floor);
  for (Eigen::Index k = 0; k < lambda.size(); ++k) {
    if (!(lambda[k] >= floor)) {  // also catches a NaN eigenvalue
      floored.rows.push_back(static_cast<int>(k));
      floored.excess.push_back(1.0 / (lambda[k] >= tiny ? lambda[k] : tiny) - 1.0 / floor);
      lambda[k] = floor;
    }
  }
  // R = Λ^{-1/2} Vᵀ, κ = Rᵀ R = V Λ⁻¹ Vᵀ.
  storage = lambda.cwiseSqrt().cwiseInverse().asDiagonal() * eig.eigenvectors().transpose();
  return static_cast<int>(floored.rows.size());
}

}  // namespace

FisherFactor::FisherFactor(Eigen::MatrixXd fisher, double sigma_max_m, bool force_floor)
    : storage_(std::move(fisher)) {
  factor(sigma_max_m, force_floor);
}

FisherFactor::FisherFactor() = default;
FisherFactor::~FisherFactor() = default;
FisherFactor::FisherFactor(FisherFactor&&) noexcept = default;
FisherFactor& FisherFactor::operator=(FisherFactor&&) noexcept = default;
FisherFactor::FisherFactor(const FisherFactor& other)
    : floor_(other.floor_),
      floored_(other.floored_),
      floored_count_(other.floored_count_),
      storage_(other.storage_),
      diagonal_(other.diagonal_),
      directions_(other.directions_) {}

void FisherFactor::factorize(double sigma_max_m, bool force_floor) {
  if (!eigen_ && storage_.rows() <= EigenWorkspace::kInlineSize) eigen_ = std::make_unique<EigenWorkspace>();
  directions_.rows.reserve(static_cast<std::size_t>(storage_.rows()));  // a floored step later allocates nothing
  directions_.excess.reserve(static_cast<std::size_t>(storage_.rows()));
  factor(sigma_max_m, force_floor);
}

void FisherFactor::factor(double sigma_max_m, bool force_floor) {
  floor_ = 1.0 / (sigma_max_m * sigma_max_m);
  floored_ = false;
  floored_count_ = 0;
  diagonal_ = storage_.diagonal();
  directions_.rows.clear();  // capacity kept: no allocation step after step
  directions_.excess.clear();
  directions_.sigma_max_m = sigma_max_m;
  if (storage_.rows() == 0) return;
  if (!force_floor) {
    // In place: only the lower triangle is read and overwritten with L. Eigen's own kernel of
    // LLT::compute, without the L1 norm LLT computes for rcond() (never asked here).
    if (Eigen::internal::llt_inplace<double, Eigen::Lower>::blocked(storage_) == -1) {
      // A pivot L_kk² bounds λ_min(J) from above: a small one means J is (numerically) singular.
      const double scale = diagonal_.maxCoeff();
      const double min_pivot = storage_.diagonal().array().square().minCoeff();
      if (min_pivot >= std::max(floor_, 1e-12 * scale)) return;
    }
    restore_fisher();
  }
  floored_ = true;
  const double scale = diagonal_.cwiseAbs().maxCoeff();
  if (eigen_ && storage_.rows() <= EigenWorkspace::kInlineSize) {
    floored_count_ = floor_eigenvalues(eigen_->solver, floor_, scale, storage_, directions_);
  } else {
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> solver;
    floored_count_ = floor_eigenvalues(solver, floor_, scale, storage_, directions_);
  }
}

Eigen::VectorXd FisherFactor::unobservable_weight() const {
  Eigen::VectorXd w = Eigen::VectorXd::Zero(size());
  const double v = 1.0 / directions_.sigma_max_m;  // row k of R is σ_max v_kᵀ
  for (int k : directions_.rows) w += (v * storage_.row(k).transpose()).cwiseAbs2();
  return w;
}

Eigen::MatrixXd FlooredDirections::unfloored_block(const Eigen::MatrixXd& r, int first, int size) const {
  Eigen::MatrixXd block = r.middleCols(first, size).transpose() * r.middleCols(first, size);
  for (std::size_t c = 0; c < rows.size(); ++c) {
    const Eigen::VectorXd v = r.row(rows[c]).segment(first, size).transpose() / sigma_max_m;
    block.noalias() += excess[c] * v * v.transpose();
  }
  return block;
}

bool unobservable(const Eigen::Ref<const Eigen::MatrixXd>& kappa_n, double sigma_max_m) {
  if (kappa_n.size() == 0) return false;
  if (!kappa_n.allFinite()) return true;
  const double widest = [&] {  // a UAV's block in closed form: this runs per UAV and step
    if (kappa_n.rows() == 1) return kappa_n(0, 0);
    if (kappa_n.rows() == 2) {
      const double half_gap = 0.5 * (kappa_n(0, 0) - kappa_n(1, 1));
      return 0.5 * (kappa_n(0, 0) + kappa_n(1, 1)) + std::hypot(half_gap, kappa_n(0, 1));
    }
    if (kappa_n.rows() == 3) {
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig;
      eig.computeDirect(Eigen::Matrix3d(kappa_n), Eigen::EigenvaluesOnly);
      return eig.eigenvalues().maxCoeff();
    }
    return Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(kappa_n, Eigen::EigenvaluesOnly).eigenvalues().maxCoeff();
  }();
  return !(widest <= (1.0 + 1e-9) * sigma_max_m * sigma_max_m);
}

void FisherFactor::restore_fisher() {
  // J's strict upper triangle is intact: mirror it down and put diag(J) back.
  const Eigen::Index n = storage_.rows();
  for (Eigen::Index c = 0; c < n; ++c)
    for (Eigen::Index r = c + 1; r < n; ++r) storage_(r, c) = storage_(c, r);
  storage_.diagonal() = diagonal_;
}

Eigen::VectorXd FisherFactor::sample(const Eigen::VectorXd& standard_normal) const {
  Eigen::VectorXd omega;
  sample(standard_normal, omega);
  return omega;
}

void FisherFactor::sample(const Eigen::VectorXd& standard_normal, Eigen::VectorXd& omega) const {
  if (floored_) {
    omega.noalias() = storage_.transpose() * standard_normal;
    return;
  }
  // Lᵀ ω = n  ⇒  ω = L⁻ᵀ n
  omega = standard_normal;
  storage_.triangularView<Eigen::Lower>().transpose().solveInPlace(omega);
}

Eigen::MatrixXd FisherFactor::covariance_factor() const& { return FisherFactor(*this).covariance_factor(); }

Eigen::MatrixXd FisherFactor::covariance_factor() && {
  if (!floored_) invert_lower_triangular(storage_);  // also zeroes the strict upper triangle
  return std::move(storage_);
}

CrlbResult anchor_free_crlb(const Points& nodes, const std::vector<Link>& links, const SensorModel& model,
                            const CrlbOptions& options) {
  const int dim = static_cast<int>(nodes.rows());
  const int count = static_cast<int>(nodes.cols());
  const Gauge gauge = Gauge::anchor_free(dim, count);
  CrlbResult result;
  result.parameters = gauge.size;
  {
    const std::vector<int> component = link_components(count, links);
    result.components = component.empty() ? 0 : 1 + *std::max_element(component.begin(), component.end());
  }
  const bool sparse =
      takes_sparse_path(options.solver, gauge.size, options.sparse_min_parameters, links.size(), count);
  if (sparse) return sparse_crlb(nodes, links, model, gauge, options, std::move(result));
  Eigen::MatrixXd fisher =
      fisher_information(nodes, links, model, gauge, options.coincident_tolerance_m, &result.skipped_links);
  const double max_variance = options.sigma_max_m * options.sigma_max_m;

  // Fills result from the factor (consumed); true when some UAV's bound exceeds σ_max.
  auto evaluate = [&](FisherFactor&& factor) {
    const bool pd = factor.positive_definite();
    const int floored = factor.floored_eigenvalues();
    const FlooredDirections directions = factor.floored_directions();
    const Eigen::MatrixXd r = std::move(factor).covariance_factor();
    result.uavs.clear();
    result.unobservable.clear();
    bool too_wide = false;
    for (int n = 2; n < count; ++n) {
      const int o = gauge.offset[n], f = gauge.free[n];
      const auto cols = r.middleCols(o, f);
      Eigen::MatrixXd cov = Eigen::MatrixXd::Zero(dim, dim);
      cov.topLeftCorner(f, f).noalias() = cols.transpose() * cols;
      UavBound b = uav_bound(nodes, n, std::move(cov), options.confidence_scale);
      const double widest = b.ellipse.semi_axes_m[0] / options.confidence_scale;
      too_wide = too_wide || widest * widest > max_variance;
      b.observable = !unobservable(directions.unfloored_block(r, o, f), options.sigma_max_m);
      if (!b.observable) result.unobservable.push_back(n);
      result.uavs.push_back(std::move(b));
    }
    result.positive_definite = pd;
    result.floored_eigenvalues = floored;
    const int unknown_uavs = std::max(1, count - 2);
    result.rmse_m = std::sqrt(r.squaredNorm() / unknown_uavs);
    return too_wide;
  };

  FisherFactor factor(std::move(fisher), options.sigma_max_m);
  const bool was_definite = factor.positive_definite();
  if (evaluate(std::move(factor)) && was_definite) {
    // Numerically definite, yet a UAV's bound exceeds σ_max: floor J after all (rare; J
    // is rebuilt rather than kept, so the common path holds one n × n matrix).
    evaluate(FisherFactor(fisher_information(nodes, links, model, gauge, options.coincident_tolerance_m),
                          options.sigma_max_m, true));
  }
  return result;
}

double heading_bound_rad(const Points& nodes, const std::vector<Link>& links, const SensorModel& model,
                         const CrlbOptions& options) {
  const int count = static_cast<int>(nodes.cols());
  const Gauge gauge = Gauge::anchor_free(static_cast<int>(nodes.rows()), count);
  const Eigen::VectorXd v = rotation_direction(nodes, gauge);
  const double vv = v.squaredNorm();
  if (!(vv > 0.0)) return std::numeric_limits<double>::infinity();
  const bool sparse =
      takes_sparse_path(options.solver, gauge.size, options.sparse_min_parameters, links.size(), count);
  Eigen::VectorXd x;
  if (sparse) {
    SupernodalCholesky factor;
    if (!factor.factorize(sparse_fisher_information(nodes, links, model, gauge, options.coincident_tolerance_m)))
      return std::numeric_limits<double>::infinity();
    x = factor.solve(v);
  } else {
    Eigen::LLT<Eigen::MatrixXd> llt(fisher_information(nodes, links, model, gauge, options.coincident_tolerance_m));
    if (llt.info() != Eigen::Success) return std::numeric_limits<double>::infinity();
    x = llt.solve(v);
  }
  const double variance = v.dot(x) / (vv * vv);
  return variance > 0.0 && std::isfinite(variance) ? std::sqrt(variance) : std::numeric_limits<double>::infinity();
}

}  // namespace skein
