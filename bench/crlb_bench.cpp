// Benchmarks of the anchor-free CRLB (docs/model.md, paper eq. (13)–(17)): the Fisher
// information of all pairs, its Cholesky factor, the κ_i blocks and ellipses and the RMSE,
// for N UAVs on a circle (ranging, LOS). Range-limited swarms: N UAVs on a jittered 5 m grid
// (constant density), 20 m sensing range (≈ 50 neighbours each), the dense and sparse paths,
// and the sparse path on a singular J (one UAV cut off: its pivots floored). The numeric
// sparse factorization alone, skein's against CHOLMOD's on the same analysis.
// Figures and targets: docs/benchmarks.md.
#include <benchmark/benchmark.h>

#include <cmath>
#include <numbers>
#include <random>

#include "skein/bounds/crlb.h"
#include "bounds/fisher.h"
#include "skein/core/frame.h"
#include "skein/sensing/measurement.h"
#include "skein/io/scenario.h"
#include "bench_nodes.h"
#include "linalg/sparse.h"

#include <suitesparse/cholmod.h>

namespace {

using skein_bench::circle_nodes;

skein::SensorModel model(skein::SensingModel m) {
  skein::Sensing s;
  s.model = m;
  return skein::SensorModel::from(s);
}

/// User at the origin, N UAVs on a jittered square grid of 5 m spacing, relative frame.
skein::Points grid_nodes(int n) {
  std::mt19937_64 g(5);
  std::uniform_real_distribution<double> jitter(-1.5, 1.5);
  const int side = static_cast<int>(std::ceil(std::sqrt(n + 1.0)));
  skein::Points p(2, n + 1);
  for (int k = 0; k <= n; ++k) p.col(k) << 5.0 * (k % side) + (k ? jitter(g) : 0.0), 5.0 * (k / side) + (k ? jitter(g) : 0.0);
  p.colwise() -= skein::Vec(p.col(0));
  return skein::relative_frame(p)->to_relative(p);
}

void BM_CrlbRangeLimited(benchmark::State& state, skein::SensingModel m, skein::LinearSolver solver) {
  const int n = static_cast<int>(state.range(0));
  const skein::Points nodes = grid_nodes(n);
  const auto links = skein::links_within(nodes, {}, 20.0);
  const skein::SensorModel sm = model(m);
  skein::CrlbOptions options;
  options.solver = solver;
  for (auto _ : state) benchmark::DoNotOptimize(skein::anchor_free_crlb(nodes, links, sm, options).rmse_m);
  state.counters["links"] = static_cast<double>(links.size());
}

/// The sparse path where J is singular: the last UAV moved beyond everybody's range (a
/// second component), so its pivots fall below the floor and the pivot-floor path serves the
/// bound.
void BM_CrlbRangeLimitedFloored(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  skein::Points nodes = grid_nodes(n);
  nodes.col(n).array() += 1000.0;
  const auto links = skein::links_within(nodes, {}, 20.0);
  const skein::SensorModel sm = model(skein::SensingModel::ranging);
  skein::CrlbOptions options;
  options.solver = skein::LinearSolver::sparse;
  for (auto _ : state) benchmark::DoNotOptimize(skein::anchor_free_crlb(nodes, links, sm, options).rmse_m);
  state.counters["links"] = static_cast<double>(links.size());
}

/// The neighbour search and LOS flags of the range-limited links alone.
void BM_LinksWithin(benchmark::State& state) {
  const skein::Points nodes = grid_nodes(static_cast<int>(state.range(0)));
  for (auto _ : state) benchmark::DoNotOptimize(skein::links_within(nodes, {}, 20.0).size());
}

void BM_Crlb(benchmark::State& state, skein::SensingModel m) {
  const int n = static_cast<int>(state.range(0));
  const skein::Points nodes = circle_nodes(n);
  const auto links = skein::all_links(nodes, {});
  const skein::SensorModel sm = model(m);
  for (auto _ : state) {
    const skein::CrlbResult r = skein::anchor_free_crlb(nodes, links, sm);
    benchmark::DoNotOptimize(r.rmse_m);
  }
  state.counters["links"] = static_cast<double>(links.size());
}

void BM_FisherOnly(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const skein::Points nodes = circle_nodes(n);
  const auto links = skein::all_links(nodes, {});
  const skein::SensorModel sm = model(skein::SensingModel::ranging);
  const skein::Gauge gauge = skein::Gauge::anchor_free(2, n + 1);
  for (auto _ : state) benchmark::DoNotOptimize(skein::fisher_information(nodes, links, sm, gauge).data());
}

void BM_FactorAndSample(benchmark::State& state) {
  // What the paper's estimation model needs per step: J, its Cholesky factor, one ω = L⁻ᵀ n.
  const int n = static_cast<int>(state.range(0));
  const skein::Points nodes = circle_nodes(n);
  const auto links = skein::all_links(nodes, {});
  const skein::SensorModel sm = model(skein::SensingModel::ranging);
  const skein::Gauge gauge = skein::Gauge::anchor_free(2, n + 1);
  const Eigen::VectorXd noise = Eigen::VectorXd::Ones(gauge.size);
  for (auto _ : state) {
    const skein::FisherFactor f(skein::fisher_information(nodes, links, sm, gauge), 100.0);
    benchmark::DoNotOptimize(f.sample(noise).data());
  }
}

/// The range-limited J of `epochs` epochs of a random walk, as the smoother's window holds it:
/// J + I/σ² on each epoch's diagonal block, −I/σ² between consecutive epochs (σ = 0.05 m).
Eigen::SparseMatrix<double> window_information(int n, int epochs) {
  const skein::Points nodes = grid_nodes(n);
  const skein::Gauge gauge = skein::Gauge::anchor_free(2, n + 1);
  const Eigen::SparseMatrix<double> j =
      skein::sparse_fisher_information(nodes, skein::links_within(nodes, {}, 20.0), model(skein::SensingModel::ranging), gauge);
  const double q = 1.0 / (0.05 * 0.05);
  std::vector<Eigen::Triplet<double>> t;
  for (int e = 0; e < epochs; ++e) {
    const int o = e * gauge.size;
    for (int c = 0; c < j.outerSize(); ++c)
      for (Eigen::SparseMatrix<double>::InnerIterator it(j, c); it; ++it) t.emplace_back(o + it.row(), o + c, it.value());
    for (int k = 0; k < gauge.size; ++k) {
      t.emplace_back(o + k, o + k, q * ((e > 0) + (e + 1 < epochs)) + 1e-4);
      if (e > 0) t.emplace_back(o + k, o - gauge.size + k, -q), t.emplace_back(o - gauge.size + k, o + k, -q);
    }
  }
  Eigen::SparseMatrix<double> m(gauge.size * epochs, gauge.size * epochs);
  m.setFromTriplets(t.begin(), t.end());
  return m;
}

/// One numeric factorization, the analysis kept: skein's SupernodalCholesky::factorize
/// against cholmod_factorize (CHOLMOD's own, on its own analysis of the same matrix) — why
/// skein keeps its own numeric factor (linalg/sparse.h).
void BM_SparseFactorize(benchmark::State& state, bool cholmod) {
  const Eigen::SparseMatrix<double> m = window_information(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
  if (!cholmod) {
    skein::SupernodalCholesky f;
    if (!f.analyze(m)) state.SkipWithError("analysis failed");
    for (auto _ : state) benchmark::DoNotOptimize(f.factorize(m));
    return;
  }
  cholmod_common c;
  cholmod_start(&c);
  c.supernodal = CHOLMOD_SUPERNODAL;
  c.nmethods = 1;
  c.method[0].ordering = CHOLMOD_METIS;
  cholmod_sparse a{};
  a.nrow = a.ncol = static_cast<std::size_t>(m.rows());
  a.nzmax = static_cast<std::size_t>(m.nonZeros());
  a.p = const_cast<int*>(m.outerIndexPtr());
  a.i = const_cast<int*>(m.innerIndexPtr());
  a.x = const_cast<double*>(m.valuePtr());
  a.stype = -1;
  a.itype = CHOLMOD_INT;
  a.xtype = CHOLMOD_REAL;
  a.dtype = CHOLMOD_DOUBLE;
  a.sorted = a.packed = 1;
  cholmod_factor* l = cholmod_analyze(&a, &c);
  for (auto _ : state) benchmark::DoNotOptimize(cholmod_factorize(&a, l, &c));
  if (c.status != CHOLMOD_OK) state.SkipWithError("CHOLMOD failed");
  cholmod_free_factor(&l, &c);
  cholmod_finish(&c);
}

BENCHMARK_CAPTURE(BM_Crlb, ranging, skein::SensingModel::ranging)->Arg(9)->Arg(10)->Arg(100)->Arg(1000)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Crlb, bearing, skein::SensingModel::bearing)->Arg(10)->Arg(100)->Arg(1000)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Crlb, hybrid, skein::SensingModel::hybrid)->Arg(100)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_CrlbRangeLimited, ranging, skein::SensingModel::ranging, skein::LinearSolver::automatic)
    ->Arg(100)->Arg(1000)->Arg(10000)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_CrlbRangeLimited, ranging_sparse, skein::SensingModel::ranging, skein::LinearSolver::sparse)
    ->Arg(100)->Arg(200)->Arg(400)->Arg(1000)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_CrlbRangeLimited, ranging_dense, skein::SensingModel::ranging, skein::LinearSolver::dense)
    ->Arg(100)->Arg(200)->Arg(400)->Arg(1000)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_CrlbRangeLimited, bearing, skein::SensingModel::bearing, skein::LinearSolver::automatic)
    ->Arg(1000)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_CrlbRangeLimitedFloored)->Arg(1000)->Arg(10000)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_LinksWithin)->Arg(1000)->Arg(10000)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FisherOnly)->Arg(100)->Arg(1000)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_SparseFactorize, skein, false)->Args({1000, 1})->Args({1000, 2})->Args({10000, 1})->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_SparseFactorize, cholmod, true)->Args({1000, 1})->Args({1000, 2})->Args({10000, 1})->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FactorAndSample)->Arg(100)->Arg(1000)->Unit(benchmark::kMillisecond);

}  // namespace
