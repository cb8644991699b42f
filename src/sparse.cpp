// The supernodal Cholesky factor and its selected inverse (sparse.h).
#include "skein/sparse.h"

#include <suitesparse/cholmod.h>

#include <Eigen/Dense>
#include <algorithm>
#include <stdexcept>
#include <vector>

namespace skein {

struct SupernodalCholesky::Impl {
  cholmod_common common{};
  cholmod_factor* factor = nullptr;
  std::vector<int> pattern_outer, pattern_inner;  ///< the analysed lower triangle's pattern
  std::vector<int> col_super;                      ///< pivot column → its supernode
  std::vector<int> iperm;                          ///< A's index → pivot index
  bool ok = false, reused = false, inverted = false;

  Impl() {
    cholmod_start(&common);
    common.supernodal = CHOLMOD_SUPERNODAL;
    common.nmethods = 1;
    common.method[0].ordering = CHOLMOD_METIS;
    common.print = 0;
    common.error_handler = nullptr;
  }
  ~Impl() {
    if (factor) cholmod_free_factor(&factor, &common);
    cholmod_finish(&common);
  }
  Impl(const Impl&) = delete;
  Impl& operator=(const Impl&) = delete;

  int nsuper() const { return static_cast<int>(factor->nsuper); }
  const int* super() const { return static_cast<const int*>(factor->super); }
  const int* pi() const { return static_cast<const int*>(factor->pi); }
  const int* px() const { return static_cast<const int*>(factor->px); }
  const int* rows() const { return static_cast<const int*>(factor->s); }
  const double* x() const { return static_cast<const double*>(factor->x); }

  /// After an analysis: the column → supernode map, the inverse permutation, and a check of
  /// the layout the recursion relies on (each supernode's rows ascending, its own columns
  /// first).
  bool index() {
    const auto n = static_cast<int>(factor->n);
    if (!factor->is_super) return false;
    col_super.assign(static_cast<std::size_t>(n), -1);
    for (int s = 0; s < nsuper(); ++s) {
      const int k1 = super()[s], k2 = super()[s + 1];
      for (int k = k1; k < k2; ++k) col_super[static_cast<std::size_t>(k)] = s;
      const int* r = rows() + pi()[s];
      const int nr = pi()[s + 1] - pi()[s];
      if (nr < k2 - k1) return false;
      for (int k = 0; k < k2 - k1; ++k)
        if (r[k] != k1 + k) return false;
      for (int k = 1; k < nr; ++k)
        if (r[k] <= r[k - 1]) return false;
    }
    const int* perm = static_cast<const int*>(factor->Perm);
    iperm.assign(static_cast<std::size_t>(n), 0);
    for (int k = 0; k < n; ++k) iperm[static_cast<std::size_t>(perm[k])] = k;
    return true;
  }

  /// Z's entry at pivot row p ≥ pivot column q; 0 off the pattern.
  double z_at(int p, int q) const {
    const int t = col_super[static_cast<std::size_t>(q)];
    const int* first = rows() + pi()[t];
    const int* last = rows() + pi()[t + 1];
    const int* it = std::lower_bound(first, last, p);
    if (it == last || *it != p) return 0.0;
    const auto nr = static_cast<std::size_t>(last - first);
    return x()[static_cast<std::size_t>(px()[t]) + static_cast<std::size_t>(q - super()[t]) * nr +
             static_cast<std::size_t>(it - first)];
  }
};

SupernodalCholesky::SupernodalCholesky() : impl_(std::make_unique<Impl>()) {}
SupernodalCholesky::~SupernodalCholesky() = default;
SupernodalCholesky::SupernodalCholesky(SupernodalCholesky&&) noexcept = default;
SupernodalCholesky& SupernodalCholesky::operator=(SupernodalCholesky&&) noexcept = default;

bool SupernodalCholesky::ok() const { return impl_->ok; }
bool SupernodalCholesky::reused_analysis() const { return impl_->reused; }
Eigen::Index SupernodalCholesky::size() const {
  return impl_->factor ? static_cast<Eigen::Index>(impl_->factor->n) : 0;
}

bool SupernodalCholesky::factorize(const Eigen::SparseMatrix<double>& a_in, double pivot_floor) {
  Impl& m = *impl_;
  m.ok = m.inverted = m.reused = false;
  if (a_in.rows() != a_in.cols()) throw std::invalid_argument("SupernodalCholesky: the matrix is not square");
  // A as a CHOLMOD matrix with stype −1: CHOLMOD reads the lower triangle and ignores the
  // upper one, so both triangles can be passed as they are (no copy).
  const Eigen::SparseMatrix<double>* source = &a_in;
  Eigen::SparseMatrix<double> compressed;
  if (!a_in.isCompressed()) {
    compressed = a_in;
    compressed.makeCompressed();
    source = &compressed;
  }
  cholmod_sparse a{};
  a.nrow = a.ncol = static_cast<std::size_t>(source->rows());
  a.nzmax = static_cast<std::size_t>(source->nonZeros());
  a.p = const_cast<int*>(source->outerIndexPtr());
  a.i = const_cast<int*>(source->innerIndexPtr());
  a.x = const_cast<double*>(source->valuePtr());
  a.stype = -1;
  a.itype = CHOLMOD_INT;
  a.xtype = CHOLMOD_REAL;
  a.dtype = CHOLMOD_DOUBLE;
  a.sorted = 1;
  a.packed = 1;
  const int* outer = source->outerIndexPtr();
  const int* inner = source->innerIndexPtr();
  const auto& lower = *source;
  m.reused = m.factor && m.pattern_outer.size() == static_cast<std::size_t>(lower.cols() + 1) &&
             m.pattern_inner.size() == static_cast<std::size_t>(lower.nonZeros()) &&
             std::equal(m.pattern_outer.begin(), m.pattern_outer.end(), outer) &&
             std::equal(m.pattern_inner.begin(), m.pattern_inner.end(), inner);
  if (!m.reused) {
    if (m.factor) cholmod_free_factor(&m.factor, &m.common);
    m.pattern_outer.clear();
    m.pattern_inner.clear();
    m.factor = cholmod_analyze(&a, &m.common);
    if (!m.factor) return false;
    if (!cholmod_factorize(&a, m.factor, &m.common) || !m.index()) {  // the first numeric pass fixes the layout
      cholmod_free_factor(&m.factor, &m.common);
      return false;
    }
    m.pattern_outer.assign(outer, outer + lower.cols() + 1);
    m.pattern_inner.assign(inner, inner + lower.nonZeros());
  } else if (!cholmod_factorize(&a, m.factor, &m.common)) {
    return false;
  }
  if (m.common.status != CHOLMOD_OK || m.factor->minor < m.factor->n) return false;
  // Every pivot L_kk² against the floor (as SparseCovariance: max(floor, 1e-13 max A_kk)).
  const double max_diagonal = lower.rows() > 0 ? a_in.diagonal().cwiseAbs().maxCoeff() : 0.0;
  const double pivot_min = std::max(pivot_floor, 1e-13 * max_diagonal);
  for (int s = 0; s < m.nsuper(); ++s) {
    const int c = m.super()[s + 1] - m.super()[s];
    const int nr = m.pi()[s + 1] - m.pi()[s];
    const double* l = m.x() + m.px()[s];
    for (int k = 0; k < c; ++k) {
      const double pivot = l[static_cast<std::size_t>(k) * static_cast<std::size_t>(nr) + static_cast<std::size_t>(k)];
      if (!(pivot * pivot >= pivot_min)) return false;
    }
  }
  m.ok = true;
  return true;
}

namespace {
/// A dense CHOLMOD view of a vector (no copy).
cholmod_dense dense_view(const Eigen::VectorXd& v) {
  cholmod_dense b{};
  b.nrow = static_cast<std::size_t>(v.size());
  b.ncol = 1;
  b.d = b.nzmax = b.nrow;
  b.x = const_cast<double*>(v.data());
  b.xtype = CHOLMOD_REAL;
  b.dtype = CHOLMOD_DOUBLE;
  return b;
}
}  // namespace

Eigen::VectorXd SupernodalCholesky::solve(const Eigen::VectorXd& b_in) const {
  Impl& m = *impl_;
  if (!m.ok || m.inverted) throw std::logic_error("SupernodalCholesky::solve: no valid factor");
  cholmod_dense b = dense_view(b_in);
  cholmod_dense* x = cholmod_solve(CHOLMOD_A, m.factor, &b, &m.common);
  if (!x) throw std::runtime_error("SupernodalCholesky::solve: CHOLMOD failed");
  Eigen::VectorXd out = Eigen::Map<const Eigen::VectorXd>(static_cast<const double*>(x->x), b_in.size());
  cholmod_free_dense(&x, &m.common);
  return out;
}

Eigen::VectorXd SupernodalCholesky::sample(const Eigen::VectorXd& n) const {
  Impl& m = *impl_;
  if (!m.ok || m.inverted) throw std::logic_error("SupernodalCholesky::sample: no valid factor");
  cholmod_dense b = dense_view(n);
  cholmod_dense* x = cholmod_solve(CHOLMOD_Lt, m.factor, &b, &m.common);
  if (!x) throw std::runtime_error("SupernodalCholesky::sample: CHOLMOD failed");
  cholmod_dense* w = cholmod_solve(CHOLMOD_Pt, m.factor, x, &m.common);
  cholmod_free_dense(&x, &m.common);
  if (!w) throw std::runtime_error("SupernodalCholesky::sample: CHOLMOD failed");
  Eigen::VectorXd omega = Eigen::Map<const Eigen::VectorXd>(static_cast<const double*>(w->x), n.size());
  cholmod_free_dense(&w, &m.common);
  return omega;
}

void SupernodalCholesky::selected_inverse() {
  Impl& m = *impl_;
  if (!m.ok || m.inverted) throw std::logic_error("SupernodalCholesky::selected_inverse: no valid factor");
  using Stride = Eigen::OuterStride<>;
  using ConstBlock = Eigen::Map<const Eigen::MatrixXd, 0, Stride>;
  using Block = Eigen::Map<Eigen::MatrixXd, 0, Stride>;
  const auto n = static_cast<std::size_t>(m.factor->n);
  double* z = static_cast<double*>(m.factor->x);  // Z overwrites L, supernode by supernode
  std::vector<int> where(n, -1);  // pivot row → its position in the scattered supernode's rows
  int scattered = -1;
  std::vector<double> linv_buf, u_buf, zrr_buf;
  for (int s = m.nsuper() - 1; s >= 0; --s) {
    const int c = m.super()[s + 1] - m.super()[s];
    const int nr = m.pi()[s + 1] - m.pi()[s];
    const int r = nr - c;
    // L_s is read into U and L_SS⁻¹ before Z_s is written over it; the later supernodes'
    // storage already holds Z.
    Block zs(z + m.px()[s], nr, c, Stride(nr));
    const ConstBlock ls(z + m.px()[s], nr, c, Stride(nr));
    linv_buf.resize(static_cast<std::size_t>(c) * static_cast<std::size_t>(c));
    Eigen::Map<Eigen::MatrixXd> linv(linv_buf.data(), c, c);
    linv.setIdentity();
    ls.topRows(c).triangularView<Eigen::Lower>().solveInPlace(linv);  // L_SS⁻¹
    if (r == 0) {
      zs.topRows(c).noalias() = linv.transpose() * linv.triangularView<Eigen::Lower>();
      continue;
    }
    u_buf.resize(static_cast<std::size_t>(r) * static_cast<std::size_t>(c));
    Eigen::Map<Eigen::MatrixXd> u(u_buf.data(), r, c);
    u.noalias() = ls.bottomRows(r) * linv.triangularView<Eigen::Lower>();  // U = L_RS L_SS⁻¹
    // Gather Z_RR (lower triangle) from the later supernodes that own R's columns.
    zrr_buf.resize(static_cast<std::size_t>(r) * static_cast<std::size_t>(r));
    Eigen::Map<Eigen::MatrixXd> zrr(zrr_buf.data(), r, r);
    const int* rr = m.rows() + m.pi()[s] + c;
    for (int b = 0; b < r; ++b) {
      const int q = rr[b];
      const int t = m.col_super[static_cast<std::size_t>(q)];
      const int* trows = m.rows() + m.pi()[t];
      const int tn = m.pi()[t + 1] - m.pi()[t];
      if (t != scattered) {
        for (int k = 0; k < tn; ++k) where[static_cast<std::size_t>(trows[k])] = k;
        scattered = t;
      }
      const double* zt = z + m.px()[t] + static_cast<std::size_t>(q - m.super()[t]) * static_cast<std::size_t>(tn);
      for (int a = b; a < r; ++a) {
        const int k = where[static_cast<std::size_t>(rr[a])];
        if (k < 0 || trows[k] != rr[a])  // R is a clique of the filled graph: cannot happen
          throw std::logic_error("SupernodalCholesky::selected_inverse: row outside the factor's pattern");
        zrr(a, b) = zt[k];
      }
    }
    auto zrs = zs.bottomRows(r);
    zrs.noalias() = -(zrr.selfadjointView<Eigen::Lower>() * u);  // Z_RS = −Z_RR U
    auto zss = zs.topRows(c);
    zss.noalias() = linv.transpose() * linv.triangularView<Eigen::Lower>();
    zss.noalias() -= u.transpose() * zrs;  // Z_SS = L_SS⁻ᵀ L_SS⁻¹ − Uᵀ Z_RS
  }
  m.inverted = true;
}

double SupernodalCholesky::inverse(Eigen::Index r, Eigen::Index c) const {
  const Impl& m = *impl_;
  if (!m.inverted) throw std::logic_error("SupernodalCholesky::inverse: call selected_inverse() first");
  int p = m.iperm[static_cast<std::size_t>(r)], q = m.iperm[static_cast<std::size_t>(c)];
  if (p < q) std::swap(p, q);
  return m.z_at(p, q);
}

Eigen::MatrixXd SupernodalCholesky::inverse_block(Eigen::Index first, Eigen::Index size) const {
  Eigen::MatrixXd out(size, size);
  for (Eigen::Index i = 0; i < size; ++i)
    for (Eigen::Index j = 0; j <= i; ++j) out(i, j) = out(j, i) = inverse(first + i, first + j);
  return out;
}

double SupernodalCholesky::factor_nonzeros() const {
  const Impl& m = *impl_;
  if (!m.factor) return 0.0;
  double nnz = 0.0;
  for (int s = 0; s < m.nsuper(); ++s) {
    const double c = m.super()[s + 1] - m.super()[s];
    const double nr = m.pi()[s + 1] - m.pi()[s];
    nnz += c * nr - c * (c - 1.0) / 2.0;
  }
  return nnz;
}

}  // namespace skein
