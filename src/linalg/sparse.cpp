// The supernodal Cholesky factor and its selected inverse (sparse.h).
#include "linalg/sparse.h"

#include <suitesparse/cholmod.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

namespace skein {

struct SupernodalCholesky::Impl {
  cholmod_common common{};
  cholmod_factor* factor = nullptr;
  std::vector<int> pattern_outer, pattern_inner;  ///< the analysed lower triangle's pattern
  std::vector<int> col_super;                      ///< pivot column → its supernode
  std::vector<int> iperm;                          ///< A's index → pivot index
  std::vector<long> load_pos;  ///< per stored entry of the analysed pattern: its place in L's storage (−1: upper)
  bool ok = false, reused = false, inverted = false;
  // The factor's pattern in A's order (built on demand): per stored lower entry of L, its
  // place in L's storage and in the pattern's values (the entry and its transpose).
  bool pattern_built = false;
  Eigen::SparseMatrix<double> fpattern;  // (product_matrix below is reset with it)
  std::vector<int> layout_pos, csc_lo, csc_hi;
  // Scratch of the supernodal sweeps.
  std::vector<int> where;  ///< pivot row → its position in the scattered supernode's rows
  int scattered = -1;
  std::vector<double> buf_a, buf_b, buf_c, product_values;
  Eigen::SparseMatrix<double> product_matrix;  ///< product()'s result, on fpattern's structure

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

  /// Place in L's storage of pivot row p ≥ pivot column q; −1 off the pattern.
  long place(int p, int q) const {
    const int t = col_super[static_cast<std::size_t>(q)];
    const int* first = rows() + pi()[t];
    const int* last = rows() + pi()[t + 1];
    const int* it = std::lower_bound(first, last, p);
    if (it == last || *it != p) return -1;
    const auto nr = static_cast<long>(last - first);
    return static_cast<long>(px()[t]) + static_cast<long>(q - super()[t]) * nr + static_cast<long>(it - first);
  }
  /// Z's entry at pivot row p ≥ pivot column q; 0 off the pattern.
  double z_at(int p, int q) const {
    const long k = place(p, q);
    return k < 0 ? 0.0 : x()[k];
  }

  /// Visits, for rows rr[0..count) of some supernode (ascending; a clique of the filled graph),
  /// every pair a ≥ b with the storage slot of entry (rr[a], rr[b]) in the later supernode
  /// owning column rr[b]: f(a, b, slot).
  template <class F>
  void walk(const int* rr, int count, double* v, F&& f) {
    for (int b = 0; b < count; ++b) {
      const int q = rr[b];
      const int t = col_super[static_cast<std::size_t>(q)];
      const int* trows = rows() + pi()[t];
      const int tn = pi()[t + 1] - pi()[t];
      if (t != scattered) {
        for (int k = 0; k < tn; ++k) where[static_cast<std::size_t>(trows[k])] = k;
        scattered = t;
      }
      double* vt = v + px()[t] + static_cast<std::size_t>(q - super()[t]) * static_cast<std::size_t>(tn);
      for (int a = b; a < count; ++a) {
        const int k = where[static_cast<std::size_t>(rr[a])];
        if (k < 0 || trows[k] != rr[a])  // rr is a clique of the filled graph: cannot happen
          throw std::logic_error("SupernodalCholesky: a row outside the factor's pattern");
        f(a, b, vt[k]);
      }
    }
  }

  /// Gathers the dense lower triangle of the block on supernode s's rows below its columns
  /// (R × R) from the storage `v` of the later supernodes that own R's columns.
  void gather(double* v, int s, Eigen::Ref<Eigen::MatrixXd> out) {
    const int c = super()[s + 1] - super()[s];
    walk(rows() + pi()[s] + c, pi()[s + 1] - pi()[s] - c, v, [&](int a, int b, double& slot) { out(a, b) = slot; });
  }
  void start_sweep() {
    where.assign(static_cast<std::size_t>(factor->n), -1);
    scattered = -1;
  }

  /// In-place lower Cholesky of a supernode's diagonal block b (its first pivot k1), column by
  /// column: ρ is added to pivot k while L_kk² would fall below it (sparse.h, the pivot floor),
  /// recorded in `ridges`. False on a non-finite pivot or one that n additions do not lift.
  bool floored_llt(Eigen::Ref<Eigen::MatrixXd, 0, Eigen::OuterStride<>> b, int k1, double rho,
                   std::vector<Ridge>& ridges) const {
    const int* perm = static_cast<const int*>(factor->Perm);
    for (Eigen::Index k = 0; k < b.rows(); ++k) {
      double d = b(k, k) - b.row(k).head(k).squaredNorm();
      double added = 0.0;
      for (std::size_t t = 0; std::isfinite(d) && !(d >= rho); ++t) {
        if (t == factor->n) return false;
        d += rho;
        added += rho;
      }
      if (!std::isfinite(d)) return false;
      if (added > 0.0) ridges.push_back({perm[k1 + k], added});
      b(k, k) = std::sqrt(d);
      const Eigen::Index below = b.rows() - k - 1;
      if (below == 0) continue;
      b.col(k).tail(below).noalias() -= b.bottomLeftCorner(below, k) * b.row(k).head(k).transpose();
      b.col(k).tail(below) /= b(k, k);
    }
    return true;
  }

  /// Each stored entry of `a` (the analysed pattern): its place in L's storage, permuted;
  /// −1 above the diagonal.
  void map_load(const Eigen::SparseMatrix<double>& a) {
    load_pos.assign(static_cast<std::size_t>(a.nonZeros()), -1);
    for (int j = 0; j < a.outerSize(); ++j)
      for (int e = a.outerIndexPtr()[j]; e < a.outerIndexPtr()[j + 1]; ++e) {
        const int row = a.innerIndexPtr()[e];
        if (row < j) continue;
        int p = iperm[static_cast<std::size_t>(row)], q = iperm[static_cast<std::size_t>(j)];
        if (p < q) std::swap(p, q);
        load_pos[static_cast<std::size_t>(e)] = place(p, q);
        if (load_pos[static_cast<std::size_t>(e)] < 0)
          throw std::logic_error("SupernodalCholesky: an entry of A outside the factor's pattern");
      }
  }

  /// A (its lower triangle) into L's storage, permuted; zero elsewhere on the pattern. On the
  /// factor's own pattern every stored entry of L is one of A's (no zeroing); on the analysed
  /// pattern A's entries are scattered by load_pos. Precondition: A has one of the two.
  void load(const Eigen::SparseMatrix<double>& a, bool on_factor_pattern) {
    double* l = static_cast<double*>(factor->x);
    const double* values = a.valuePtr();
    if (on_factor_pattern) {
      for (std::size_t k = 0; k < layout_pos.size(); ++k) l[layout_pos[k]] = values[csc_lo[k]];
      return;
    }
    if (load_pos.size() != static_cast<std::size_t>(a.nonZeros())) map_load(a);
    std::fill(l, l + factor->xsize, 0.0);
    for (std::size_t e = 0; e < load_pos.size(); ++e)
      if (load_pos[e] >= 0) l[load_pos[e]] = values[e];
  }

  /// Right-looking supernodal Cholesky in L's storage, which holds A (load()): per supernode
  /// L_SS = chol(A_SS), L_RS = A_RS L_SS⁻ᵀ, then A_RR −= L_RS L_RSᵀ scattered into the later
  /// supernodes. `ridges` given: the pivot floor ρ = `pivot_min` (floored_llt).
  bool numeric(double pivot_min = 0.0, std::vector<Ridge>* ridges = nullptr) {
    // The diagonal blocks' upper parts are never read before they are zeroed below.
    double* l = static_cast<double*>(factor->x);
    start_sweep();
    using Stride = Eigen::OuterStride<>;
    for (int s = 0; s < nsuper(); ++s) {
      const int c = super()[s + 1] - super()[s];
      const int nr = pi()[s + 1] - pi()[s];
      const int r = nr - c;
      Eigen::Map<Eigen::MatrixXd, 0, Stride> ls(l + px()[s], nr, c, Stride(nr));
      Eigen::Ref<Eigen::MatrixXd, 0, Stride> top = ls.topRows(c);
      if (ridges) {
        if (!floored_llt(top, super()[s], pivot_min, *ridges)) return false;
      } else {
        Eigen::LLT<Eigen::Ref<Eigen::MatrixXd, 0, Stride>> llt(top);  // in place
        if (llt.info() != Eigen::Success) return false;
      }
      ls.topRows(c).triangularView<Eigen::StrictlyUpper>().setZero();
      if (r == 0) continue;
      ls.topRows(c).triangularView<Eigen::Lower>().transpose().solveInPlace<Eigen::OnTheRight>(ls.bottomRows(r));
      buf_c.resize(static_cast<std::size_t>(r) * static_cast<std::size_t>(r));
      Eigen::Map<Eigen::MatrixXd> w(buf_c.data(), r, r);
      w.triangularView<Eigen::Lower>().setZero();
      w.selfadjointView<Eigen::Lower>().rankUpdate(ls.bottomRows(r));
      walk(rows() + pi()[s] + c, r, l, [&](int a, int b, double& slot) { slot -= w(a, b); });
    }
    return true;
  }

  void build_pattern() {
    if (pattern_built) return;
    const int* perm = static_cast<const int*>(factor->Perm);
    struct Entry {
      int row, col, lo;  // lo: index into layout_pos
      bool upper;
    };
    std::vector<Entry> entries;
    layout_pos.clear();
    for (int s = 0; s < nsuper(); ++s) {
      const int k1 = super()[s], c = super()[s + 1] - k1, nr = pi()[s + 1] - pi()[s];
      const int* rs = rows() + pi()[s];
      for (int jj = 0; jj < c; ++jj)
        for (int a = jj; a < nr; ++a) {
          const int k = static_cast<int>(layout_pos.size());
          layout_pos.push_back(px()[s] + jj * nr + a);
          const int r = perm[rs[a]], cc = perm[k1 + jj];
          entries.push_back({r, cc, k, false});
          if (r != cc) entries.push_back({cc, r, k, true});
        }
    }
    std::sort(entries.begin(), entries.end(),
              [](const Entry& a, const Entry& b) { return a.col != b.col ? a.col < b.col : a.row < b.row; });
    const auto n = static_cast<Eigen::Index>(factor->n);
    fpattern = Eigen::SparseMatrix<double>(n, n);
    fpattern.resizeNonZeros(static_cast<Eigen::Index>(entries.size()));
    csc_lo.assign(layout_pos.size(), -1);
    csc_hi.assign(layout_pos.size(), -1);
    int* outer = fpattern.outerIndexPtr();
    std::fill(outer, outer + n + 1, 0);
    for (std::size_t e = 0; e < entries.size(); ++e) {
      const Entry& en = entries[e];
      ++outer[en.col + 1];
      fpattern.innerIndexPtr()[e] = en.row;
      fpattern.valuePtr()[e] = 0.0;
      (en.upper ? csc_hi : csc_lo)[static_cast<std::size_t>(en.lo)] = static_cast<int>(e);
    }
    for (Eigen::Index k = 0; k < n; ++k) outer[k + 1] += outer[k];
    for (std::size_t k = 0; k < csc_hi.size(); ++k)
      if (csc_hi[k] < 0) csc_hi[k] = csc_lo[k];
    product_matrix = Eigen::SparseMatrix<double>();
    pattern_built = true;
  }
};

namespace {
/// `a` itself if compressed, else its compressed copy in `copy`.
const Eigen::SparseMatrix<double>& compressed(const Eigen::SparseMatrix<double>& a, Eigen::SparseMatrix<double>& copy) {
  if (a.isCompressed()) return a;
  copy = a;
  copy.makeCompressed();
  return copy;
}

/// The pivot floor: max(`pivot_floor`, 1e-13 max |A_kk|).
double pivot_minimum(const Eigen::SparseMatrix<double>& a, double pivot_floor) {
  const double max_diagonal = a.rows() > 0 ? a.diagonal().cwiseAbs().maxCoeff() : 0.0;
  return std::max(pivot_floor, 1e-13 * max_diagonal);
}

/// A as a CHOLMOD matrix with stype −1: CHOLMOD reads the lower triangle and ignores the
/// upper one, so both triangles can be passed as they are (no copy). `a` must be compressed.
cholmod_sparse sparse_view(const Eigen::SparseMatrix<double>& a) {
  cholmod_sparse v{};
  v.nrow = v.ncol = static_cast<std::size_t>(a.rows());
  v.nzmax = static_cast<std::size_t>(a.nonZeros());
  v.p = const_cast<int*>(a.outerIndexPtr());
  v.i = const_cast<int*>(a.innerIndexPtr());
  v.x = const_cast<double*>(a.valuePtr());
  v.stype = -1;
  v.itype = CHOLMOD_INT;
  v.xtype = CHOLMOD_REAL;
  v.dtype = CHOLMOD_DOUBLE;
  v.sorted = 1;
  v.packed = 1;
  return v;
}

bool same_pattern(const Eigen::SparseMatrix<double>& a, const std::vector<int>& outer, const std::vector<int>& inner) {
  return outer.size() == static_cast<std::size_t>(a.cols() + 1) &&
         inner.size() == static_cast<std::size_t>(a.nonZeros()) &&
         std::equal(outer.begin(), outer.end(), a.outerIndexPtr()) &&
         std::equal(inner.begin(), inner.end(), a.innerIndexPtr());
}

bool same_pattern(const Eigen::SparseMatrix<double>& a, const Eigen::SparseMatrix<double>& b) {
  return a.rows() == b.rows() && a.nonZeros() == b.nonZeros() &&
         std::equal(a.outerIndexPtr(), a.outerIndexPtr() + a.cols() + 1, b.outerIndexPtr()) &&
         std::equal(a.innerIndexPtr(), a.innerIndexPtr() + a.nonZeros(), b.innerIndexPtr());
}
}  // namespace

SupernodalCholesky::SupernodalCholesky() : impl_(std::make_unique<Impl>()) {}
SupernodalCholesky::~SupernodalCholesky() = default;
SupernodalCholesky::SupernodalCholesky(SupernodalCholesky&&) noexcept = default;
SupernodalCholesky& SupernodalCholesky::operator=(SupernodalCholesky&&) noexcept = default;

bool SupernodalCholesky::ok() const { return impl_->ok; }
Eigen::Index SupernodalCholesky::size() const {
  return impl_->factor ? static_cast<Eigen::Index>(impl_->factor->n) : 0;
}
bool SupernodalCholesky::reused_analysis() const { return impl_->reused; }

bool SupernodalCholesky::analyze(const Eigen::SparseMatrix<double>& pattern_in, const std::vector<int>* ordering) {
  Impl& m = *impl_;
  m.ok = m.inverted = m.reused = false;
  m.pattern_built = false;
  if (pattern_in.rows() != pattern_in.cols()) throw std::invalid_argument("SupernodalCholesky: the matrix is not square");
  if (ordering && ordering->size() != static_cast<std::size_t>(pattern_in.rows()))
    throw std::invalid_argument("SupernodalCholesky::analyze: the ordering's length is not the matrix's");
  Eigen::SparseMatrix<double> copy;
  const Eigen::SparseMatrix<double>* source = &compressed(pattern_in, copy);
  if (m.factor) cholmod_free_factor(&m.factor, &m.common);
  m.pattern_outer.clear();
  m.pattern_inner.clear();
  m.load_pos.clear();
  cholmod_sparse a = sparse_view(*source);
  if (ordering) {
    m.common.method[0].ordering = CHOLMOD_GIVEN;
    m.common.postorder = 0;
    m.factor = cholmod_analyze_p(&a, const_cast<int*>(ordering->data()), nullptr, 0, &m.common);
    m.common.method[0].ordering = CHOLMOD_METIS;
    m.common.postorder = 1;
  } else {
    m.factor = cholmod_analyze(&a, &m.common);
  }
  if (!m.factor) return false;
  // Numeric storage for the supernodal layout, so that values can be written before (or
  // instead of) a numeric factorization.
  if (!cholmod_change_factor(CHOLMOD_REAL, 1, 1, 1, 1, m.factor, &m.common) || !m.factor->x || !m.index()) {
    cholmod_free_factor(&m.factor, &m.common);
    return false;
  }
  m.pattern_outer.assign(source->outerIndexPtr(), source->outerIndexPtr() + source->cols() + 1);
  m.pattern_inner.assign(source->innerIndexPtr(), source->innerIndexPtr() + source->nonZeros());
  return true;
}

std::vector<int> SupernodalCholesky::ordering() const {
  const Impl& m = *impl_;
  if (!m.factor) return {};
  const int* perm = static_cast<const int*>(m.factor->Perm);
  return std::vector<int>(perm, perm + m.factor->n);
}

const Eigen::SparseMatrix<double>& SupernodalCholesky::factor_pattern() const {
  Impl& m = *impl_;
  if (!m.factor) throw std::logic_error("SupernodalCholesky::factor_pattern: no analysis");
  m.build_pattern();
  return m.fpattern;
}

bool SupernodalCholesky::prepare(const Eigen::SparseMatrix<double>& a, bool& on_factor_pattern) {
  Impl& m = *impl_;
  if (a.rows() != a.cols()) throw std::invalid_argument("SupernodalCholesky: the matrix is not square");
  on_factor_pattern = m.factor && m.pattern_built && same_pattern(a, m.fpattern);
  const bool reuse = on_factor_pattern || (m.factor && same_pattern(a, m.pattern_outer, m.pattern_inner));
  if (!reuse && !analyze(a)) return false;
  m.ok = m.inverted = false;
  m.reused = reuse;
  return true;
}

bool SupernodalCholesky::factorize(const Eigen::SparseMatrix<double>& a_in, double pivot_floor) {
  Impl& m = *impl_;
  Eigen::SparseMatrix<double> copy;
  const Eigen::SparseMatrix<double>* source = &compressed(a_in, copy);
  bool on_factor_pattern = false;
  if (!prepare(*source, on_factor_pattern)) return false;
  m.load(*source, on_factor_pattern);
  if (!m.numeric()) return false;
  // Every pivot L_kk² against the floor.
  const double pivot_min = pivot_minimum(*source, pivot_floor);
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

bool SupernodalCholesky::factorize_floored(const Eigen::SparseMatrix<double>& a_in, double pivot_floor,
                                           std::vector<Ridge>& ridges) {
  Impl& m = *impl_;
  ridges.clear();
  Eigen::SparseMatrix<double> copy;
  const Eigen::SparseMatrix<double>& a = compressed(a_in, copy);
  bool on_factor_pattern = false;
  if (!prepare(a, on_factor_pattern)) return false;
  m.load(a, on_factor_pattern);
  if (!m.numeric(pivot_minimum(a, pivot_floor), &ridges)) return false;
  m.ok = true;
  return true;
}

namespace {
/// x = (system of `sys`) b through CHOLMOD's factor, as an Eigen vector (b is not copied).
Eigen::VectorXd cholmod_solve_vector(int sys, cholmod_factor* factor, const Eigen::VectorXd& b_in,
                                     cholmod_common& common, const char* who) {
  cholmod_dense b{};
  b.nrow = static_cast<std::size_t>(b_in.size());
  b.ncol = 1;
  b.d = b.nzmax = b.nrow;
  b.x = const_cast<double*>(b_in.data());
  b.xtype = CHOLMOD_REAL;
  b.dtype = CHOLMOD_DOUBLE;
  cholmod_dense* x = cholmod_solve(sys, factor, &b, &common);
  if (!x) throw std::runtime_error(std::string(who) + ": CHOLMOD failed");
  Eigen::VectorXd out = Eigen::Map<const Eigen::VectorXd>(static_cast<const double*>(x->x), b_in.size());
  cholmod_free_dense(&x, &common);
  return out;
}
}  // namespace

Eigen::VectorXd SupernodalCholesky::solve(const Eigen::VectorXd& b) const {
  Impl& m = *impl_;
  if (!m.ok || m.inverted) throw std::logic_error("SupernodalCholesky::solve: no valid factor");
  return cholmod_solve_vector(CHOLMOD_A, m.factor, b, m.common, "SupernodalCholesky::solve");
}

Eigen::VectorXd SupernodalCholesky::sample(const Eigen::VectorXd& n) const {
  Impl& m = *impl_;
  if (!m.ok || m.inverted) throw std::logic_error("SupernodalCholesky::sample: no valid factor");
  const Eigen::VectorXd y = cholmod_solve_vector(CHOLMOD_Lt, m.factor, n, m.common, "SupernodalCholesky::sample");
  return cholmod_solve_vector(CHOLMOD_Pt, m.factor, y, m.common, "SupernodalCholesky::sample");
}

void SupernodalCholesky::selected_inverse() {
  Impl& m = *impl_;
  if (!m.ok || m.inverted) throw std::logic_error("SupernodalCholesky::selected_inverse: no valid factor");
  using Stride = Eigen::OuterStride<>;
  using Block = Eigen::Map<Eigen::MatrixXd, 0, Stride>;
  double* z = static_cast<double*>(m.factor->x);  // Z overwrites L, supernode by supernode
  m.start_sweep();
  for (int s = m.nsuper() - 1; s >= 0; --s) {
    const int c = m.super()[s + 1] - m.super()[s];
    const int nr = m.pi()[s + 1] - m.pi()[s];
    const int r = nr - c;
    // L_s is read into U and L_SS⁻¹ before Z_s is written over it; the later supernodes'
    // storage already holds Z.
    Block zs(z + m.px()[s], nr, c, Stride(nr));
    m.buf_a.resize(static_cast<std::size_t>(c) * static_cast<std::size_t>(c));
    Eigen::Map<Eigen::MatrixXd> linv(m.buf_a.data(), c, c);
    linv.setIdentity();
    zs.topRows(c).triangularView<Eigen::Lower>().solveInPlace(linv);  // L_SS⁻¹
    if (r == 0) {
      zs.topRows(c).noalias() = linv.transpose() * linv.triangularView<Eigen::Lower>();
      continue;
    }
    m.buf_b.resize(static_cast<std::size_t>(r) * static_cast<std::size_t>(c));
    Eigen::Map<Eigen::MatrixXd> u(m.buf_b.data(), r, c);
    u.noalias() = zs.bottomRows(r) * linv.triangularView<Eigen::Lower>();  // U = L_RS L_SS⁻¹
    m.buf_c.resize(static_cast<std::size_t>(r) * static_cast<std::size_t>(r));
    Eigen::Map<Eigen::MatrixXd> zrr(m.buf_c.data(), r, r);
    m.gather(z, s, zrr);
    auto zrs = zs.bottomRows(r);
    zrs.noalias() = -(zrr.selfadjointView<Eigen::Lower>() * u);  // Z_RS = −Z_RR U
    auto zss = zs.topRows(c);
    zss.noalias() = linv.transpose() * linv.triangularView<Eigen::Lower>();
    zss.noalias() -= u.transpose() * zrs;  // Z_SS = L_SS⁻ᵀ L_SS⁻¹ − Uᵀ Z_RS
  }
  m.ok = false;
  m.inverted = true;
}

void SupernodalCholesky::add_to_inverse(double q, const Eigen::VectorXd& v, double c) {
  Impl& m = *impl_;
  if (!m.inverted) throw std::logic_error("SupernodalCholesky::add_to_inverse: no selected inverse");
  const bool rank_one = v.size() > 0 && c != 0.0;
  if (rank_one && v.size() != static_cast<Eigen::Index>(m.factor->n))
    throw std::invalid_argument("SupernodalCholesky::add_to_inverse: v has the wrong length");
  const int* perm = static_cast<const int*>(m.factor->Perm);
  double* z = static_cast<double*>(m.factor->x);
  for (int s = 0; s < m.nsuper(); ++s) {
    const int k1 = m.super()[s], cs = m.super()[s + 1] - k1, nr = m.pi()[s + 1] - m.pi()[s];
    const int* rs = m.rows() + m.pi()[s];
    double* zs = z + m.px()[s];
    for (int jj = 0; jj < cs; ++jj) {
      zs[static_cast<std::size_t>(jj) * static_cast<std::size_t>(nr) + static_cast<std::size_t>(jj)] += q;
      if (!rank_one) continue;
      const double vc = c * v[perm[k1 + jj]];
      for (int a = jj; a < nr; ++a)
        zs[static_cast<std::size_t>(jj) * static_cast<std::size_t>(nr) + static_cast<std::size_t>(a)] += vc * v[perm[rs[a]]];
    }
  }
}

bool SupernodalCholesky::copy_inverse_from(const SupernodalCholesky& other_cholesky) {
  Impl& m = *impl_;
  const Impl& o = *other_cholesky.impl_;
  if (!o.inverted) throw std::logic_error("SupernodalCholesky::copy_inverse_from: the other has no selected inverse");
  if (!m.factor || m.factor->n != o.factor->n)
    throw std::logic_error("SupernodalCholesky::copy_inverse_from: no analysis of the same size");
  m.ok = m.inverted = false;
  const int* perm = static_cast<const int*>(m.factor->Perm);
  double* z = static_cast<double*>(m.factor->x);
  for (int s = 0; s < m.nsuper(); ++s) {
    const int k1 = m.super()[s], cs = m.super()[s + 1] - k1, nr = m.pi()[s + 1] - m.pi()[s];
    const int* rs = m.rows() + m.pi()[s];
    double* zs = z + m.px()[s];
    for (int jj = 0; jj < cs; ++jj)
      for (int a = jj; a < nr; ++a) {
        int p = o.iperm[static_cast<std::size_t>(perm[rs[a]])], q = o.iperm[static_cast<std::size_t>(perm[k1 + jj])];
        if (p < q) std::swap(p, q);
        const long k = o.place(p, q);
        if (k < 0) return false;
        zs[static_cast<std::size_t>(jj) * static_cast<std::size_t>(nr) + static_cast<std::size_t>(a)] = o.x()[k];
      }
  }
  m.inverted = true;
  return true;
}

bool SupernodalCholesky::complete() {
  Impl& m = *impl_;
  if (!m.inverted) throw std::logic_error("SupernodalCholesky::complete: no covariance on the pattern");
  m.inverted = false;
  using Stride = Eigen::OuterStride<>;
  using Block = Eigen::Map<Eigen::MatrixXd, 0, Stride>;
  double* v = static_cast<double*>(m.factor->x);
  m.start_sweep();
  // First to last: supernode s reads C on its rows R from the later supernodes, which still
  // hold C; then s's own storage is overwritten by L_s.
  for (int s = 0; s < m.nsuper(); ++s) {
    const int c = m.super()[s + 1] - m.super()[s];
    const int nr = m.pi()[s + 1] - m.pi()[s];
    const int r = nr - c;
    Block vs(v + m.px()[s], nr, c, Stride(nr));
    m.buf_a.resize(static_cast<std::size_t>(c) * static_cast<std::size_t>(c));
    Eigen::Map<Eigen::MatrixXd> schur(m.buf_a.data(), c, c);  // C_SS − C_RSᵀ C_RR⁻¹ C_RS
    schur = vs.topRows(c).selfadjointView<Eigen::Lower>();
    m.buf_b.resize(static_cast<std::size_t>(r) * static_cast<std::size_t>(c));
    Eigen::Map<Eigen::MatrixXd> w(m.buf_b.data(), r, c);  // C_RR⁻¹ C_RS
    if (r > 0) {
      m.buf_c.resize(static_cast<std::size_t>(r) * static_cast<std::size_t>(r));
      Eigen::Map<Eigen::MatrixXd> crr(m.buf_c.data(), r, r);
      m.gather(v, s, crr);
      Eigen::LLT<Eigen::Ref<Eigen::MatrixXd>> llt(crr);  // in place
      if (llt.info() != Eigen::Success) return false;
      w = vs.bottomRows(r);
      llt.solveInPlace(w);
      schur.noalias() -= vs.bottomRows(r).transpose() * w;
    }
    // L_SS with L_SS L_SSᵀ = schur⁻¹: reversing the order (J the exchange matrix),
    // J schur J = K Kᵀ gives schur⁻¹ = (J K⁻ᵀ J)(J K⁻ᵀ J)ᵀ with J K⁻ᵀ J lower triangular.
    const Eigen::MatrixXd rev = schur.reverse();
    Eigen::LLT<Eigen::MatrixXd> k(rev);
    if (k.info() != Eigen::Success) return false;
    Eigen::MatrixXd kinvt = Eigen::MatrixXd::Identity(c, c);
    k.matrixU().solveInPlace(kinvt);  // K⁻ᵀ (upper)
    const Eigen::MatrixXd lss = kinvt.reverse();
    if (r > 0) vs.bottomRows(r).noalias() = -w * lss;  // L_RS = −C_RR⁻¹ C_RS L_SS
    vs.topRows(c) = lss.triangularView<Eigen::Lower>();
  }
  m.ok = true;
  return true;
}

const Eigen::SparseMatrix<double>& SupernodalCholesky::product() const {
  Impl& m = *impl_;
  if (!m.ok) throw std::logic_error("SupernodalCholesky::product: no valid factor");
  m.build_pattern();
  m.product_values.assign(m.factor->xsize, 0.0);
  double* y = m.product_values.data();
  m.start_sweep();
  for (int s = 0; s < m.nsuper(); ++s) {
    const int c = m.super()[s + 1] - m.super()[s];
    const int nr = m.pi()[s + 1] - m.pi()[s];
    const Eigen::Map<const Eigen::MatrixXd, 0, Eigen::OuterStride<>> l(m.x() + m.px()[s], nr, c, Eigen::OuterStride<>(nr));
    m.buf_c.resize(static_cast<std::size_t>(nr) * static_cast<std::size_t>(nr));
    Eigen::Map<Eigen::MatrixXd> w(m.buf_c.data(), nr, nr);
    w.setZero();
    w.selfadjointView<Eigen::Lower>().rankUpdate(l.triangularView<Eigen::Lower>().toDenseMatrix());
    // Scatter the lower triangle of L_s L_sᵀ (rows × rows of s) into the owners' storage.
    m.walk(m.rows() + m.pi()[s], nr, y, [&](int a, int b, double& slot) { slot += w(a, b); });
  }
  if (m.product_matrix.nonZeros() != m.fpattern.nonZeros()) m.product_matrix = m.fpattern;
  Eigen::SparseMatrix<double>& out = m.product_matrix;
  double* val = out.valuePtr();
  for (std::size_t k = 0; k < m.layout_pos.size(); ++k) {
    const double yk = y[m.layout_pos[k]];
    val[m.csc_lo[k]] = yk;
    val[m.csc_hi[k]] = yk;
  }
  return out;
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

}  // namespace skein
