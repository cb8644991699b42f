// The residuals shared by the estimators (residuals.h).
#include "estimation/residuals.h"

#include <Eigen/LU>
#include <type_traits>

#include "bounds/fisher.h"

namespace skein {

int normal_equations(const Points& nodes, const Points& reference, const Measurements& z, const SensorModel& model,
                     const Gauge& gauge, double gate, const Eigen::MatrixXd* p_pred, Eigen::MatrixXd& a,
                     Eigen::VectorXd& b, std::vector<Eigen::MatrixXd>& info, const ResidualForm& form) {
  if (form.verdicts_only) a.resize(0, 0);
  else a.setZero(gauge.size, gauge.size);
  b.setZero(gauge.size);
  info.assign(static_cast<std::size_t>(gauge.node_count()), Eigen::MatrixXd::Zero(nodes.rows(), nodes.rows()));
  auto run = [&]<int D>(std::integral_constant<int, D>) {
    using V = Eigen::Matrix<double, D, 1>;
    using M = Eigen::Matrix<double, D, D>;
    auto spread = [&](std::size_t, int i, int j, const V& g) {
      double s = 1.0;
      if (!p_pred) return s;
      const int oi = gauge.offset[i], fi = gauge.free[i], oj = gauge.offset[j], fj = gauge.free[j];
      if (fi > 0) s += g.head(fi).dot(p_pred->block(oi, oi, fi, fi) * g.head(fi));
      if (fj > 0) s += g.head(fj).dot(p_pred->block(oj, oj, fj, fj) * g.head(fj));
      if (fi > 0 && fj > 0) s -= 2.0 * g.head(fi).dot(p_pred->block(oi, oj, fi, fj) * g.head(fj));
      return s;
    };
    auto sink = [&](int i, int j, const M& gg) {
      if (form.verdicts_only) return;
      const int oi = gauge.offset[i], fi = gauge.free[i], oj = gauge.offset[j], fj = gauge.free[j];
      if (fi > 0) a.block(oi, oi, fi, fi) += gg.topLeftCorner(fi, fi);
      if (fj > 0) a.block(oj, oj, fj, fj) += gg.topLeftCorner(fj, fj);
      if (fi > 0 && fj > 0) {
        a.block(oi, oj, fi, fj) -= gg.topLeftCorner(fi, fj);
        a.block(oj, oi, fj, fi) -= gg.topLeftCorner(fj, fi);
      }
    };
    return accumulate_residuals<D>(nodes, reference, z, model, gauge, gate, spread, sink, b, info, form);
  };
  return nodes.rows() == 2 ? run(std::integral_constant<int, 2>{}) : run(std::integral_constant<int, 3>{});
}

int sparse_normal_equations(const Points& nodes, const Points& reference, const Measurements& z,
                            const SensorModel& model, const Gauge& gauge, double gate, const PredictedBlocks* p_pred,
                            Eigen::SparseMatrix<double>& a, Eigen::VectorXd& b, std::vector<Eigen::MatrixXd>& info,
                            const ResidualForm& form) {
  b.setZero(gauge.size);
  info.assign(static_cast<std::size_t>(gauge.node_count()), Eigen::MatrixXd::Zero(nodes.rows(), nodes.rows()));
  auto run = [&]<int D>(std::integral_constant<int, D>) {
    using V = Eigen::Matrix<double, D, 1>;
    using M = Eigen::Matrix<double, D, D>;
    std::vector<LinkInformation<D>> blocks;
    blocks.reserve(z.links.size() * (model.ranging() && model.bearing() ? 2 : 1));
    auto spread = [&](std::size_t l, int i, int j, const V& g) {
      double s = 1.0;
      if (!p_pred) return s;
      const int fi = gauge.free[i], fj = gauge.free[j];
      if (fi > 0) s += g.head(fi).dot(p_pred->node[i].topLeftCorner(fi, fi) * g.head(fi));
      if (fj > 0) s += g.head(fj).dot(p_pred->node[j].topLeftCorner(fj, fj) * g.head(fj));
      if (fi > 0 && fj > 0) s -= 2.0 * g.head(fi).dot(p_pred->cross[l].topLeftCorner(fi, fj) * g.head(fj));
      return s;
    };
    auto sink = [&](int i, int j, const M& gg) {
      if (!form.verdicts_only) blocks.push_back({i, j, gg});
    };
    const int gated = accumulate_residuals<D>(nodes, reference, z, model, gauge, gate, spread, sink, b, info, form);
    if (form.verdicts_only) a = Eigen::SparseMatrix<double>(gauge.size, gauge.size);
    else a = assemble_link_information<D>(blocks, gauge);
    return gated;
  };
  return nodes.rows() == 2 ? run(std::integral_constant<int, 2>{}) : run(std::integral_constant<int, 3>{});
}

Eigen::VectorXd pack(const Points& nodes, const Gauge& g) {
  Eigen::VectorXd t(g.size);
  for (int n = 0; n < g.node_count(); ++n)
    for (int c = 0; c < g.free[n]; ++c) t[g.offset[n] + c] = nodes(c, n);
  return t;
}

void unpack(const Eigen::VectorXd& t, const Gauge& g, Points& nodes) {
  for (int n = 0; n < g.node_count(); ++n)
    for (int c = 0; c < g.free[n]; ++c) nodes(c, n) = t[g.offset[n] + c];
}

bool any_weak(const std::vector<Eigen::MatrixXd>& own, const Gauge& gauge, double sigma_max_m) {
  for (int n = 0; n < gauge.node_count(); ++n) {
    const int f = gauge.free[n];
    if (f == 0) continue;
    const Eigen::MatrixXd& block = own[n];
    const bool weak = f == 1   ? unobservable(Eigen::Matrix<double, 1, 1>(1.0 / block(0, 0)), sigma_max_m)
                      : f == 2 ? unobservable(Eigen::Matrix2d(block.topLeftCorner<2, 2>().inverse()), sigma_max_m)
                               : unobservable(Eigen::Matrix3d(block.topLeftCorner<3, 3>().inverse()), sigma_max_m);
    if (weak) return true;
  }
  return false;
}

}  // namespace skein
