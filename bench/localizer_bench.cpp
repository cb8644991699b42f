// Benchmarks of the snapshot ML localizer (skein/estimation/localizer.h): initialization (MDS
// or bearing least squares) + Levenberg–Marquardt (dense normal equations; the `Sparse` variant
// runs the same pipeline on sparse ones), no covariance, all pairs in LOS, one core.
// Figures and targets: docs/benchmarks.md.
// The measurement vector is drawn once per (geometry, seed) outside the timed loop;
// a set of 16 draws is cycled so that the iteration counts are typical, not one lucky draw.
#include <benchmark/benchmark.h>

#include <random>
#include <vector>

#include "skein/estimation/localizer.h"
#include "estimation/localizer_internal.h"
#include "skein/io/scenario.h"
#include "bench_nodes.h"

namespace {

using skein_bench::circle_nodes;

/// User at the origin, N UAVs uniform in a square of side ≈ 10 √N m (constant density),
/// at least 2 m apart, put in the relative frame by rotating UAV 1 onto +x.
skein::Points square_nodes(int n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  const double half = 5.0 * std::sqrt(static_cast<double>(n));
  std::uniform_real_distribution<double> u(-half, half);
  skein::Points p = skein::Points::Zero(2, n + 1);
  for (int c = 1; c <= n; ++c) {
    for (;;) {
      p.col(c) << u(rng), u(rng);
      bool ok = true;
      for (int o = 0; o < c && ok; ++o) ok = (p.col(c) - p.col(o)).norm() >= 2.0;
      if (ok) break;
    }
  }
  const double a = std::atan2(p(1, 1), p(0, 1));
  Eigen::Matrix2d r;
  r << std::cos(a), std::sin(a), -std::sin(a), std::cos(a);
  p = r * p;
  p(1, 1) = 0.0;
  return p;
}

/// The paper's sensing (σ_sh = 3.4 dB, α = 2, σ0_b = 10°), every σ divided by `divisor`.
skein::SensorModel model(skein::SensingModel m, skein::RangingNoise noise = skein::RangingNoise::gaussian,
                         double divisor = 1.0) {
  skein::Sensing s;
  s.model = m;
  s.ranging.noise = noise;
  s.ranging.sigma_sh_db /= divisor;
  s.bearing.sigma_deg /= divisor;
  return skein::SensorModel::from(s);
}

void run(benchmark::State& state, const skein::Points& nodes, const skein::SensorModel& sm,
         skein::LinearSolver solver = skein::LinearSolver::automatic) {
  const auto links = skein::all_links(nodes, {});
  std::mt19937_64 rng(7);
  std::vector<skein::Measurements> draws;
  for (int k = 0; k < 16; ++k) draws.push_back(skein::measure(nodes, links, sm, rng));
  skein::LocalizerOptions opt;
  opt.dimension = 2;
  opt.node_count = static_cast<int>(nodes.cols());
  opt.uav1 = nodes.col(1);
  opt.compute_covariance = false;
  opt.solver = solver;
  std::size_t k = 0;
  double iterations = 0.0, converged = 0.0, runs = 0.0;
  for (auto _ : state) {
    const skein::LocalizerResult r = skein::localize_ml(draws[k], sm, opt);
    benchmark::DoNotOptimize(r.positions.data());
    iterations += r.iterations;
    converged += r.converged ? 1.0 : 0.0;
    runs += 1.0;
    k = (k + 1) % draws.size();
  }
  state.counters["links"] = static_cast<double>(links.size());
  state.counters["lm_iters"] = iterations / runs;
  state.counters["converged"] = converged / runs;
}

// state.range(0): N UAVs; state.range(1): noise divisor (1: the paper's noise, 3: a third).
double divisor(const benchmark::State& state) { return static_cast<double>(state.range(1)); }

void BM_MlRangingCircle(benchmark::State& state) {
  run(state, circle_nodes(static_cast<int>(state.range(0))),
      model(skein::SensingModel::ranging, skein::RangingNoise::gaussian, divisor(state)));
}
void BM_MlRangingCircleSparse(benchmark::State& state) {
  run(state, circle_nodes(static_cast<int>(state.range(0))),
      model(skein::SensingModel::ranging, skein::RangingNoise::gaussian, divisor(state)),
      skein::LinearSolver::sparse);
}
void BM_MlRangingSquare(benchmark::State& state) {
  run(state, square_nodes(static_cast<int>(state.range(0)), 3),
      model(skein::SensingModel::ranging, skein::RangingNoise::gaussian, divisor(state)));
}
void BM_MlLognormalCircle(benchmark::State& state) {
  run(state, circle_nodes(static_cast<int>(state.range(0))),
      model(skein::SensingModel::ranging, skein::RangingNoise::lognormal, divisor(state)));
}
void BM_MlBearingCircle(benchmark::State& state) {
  run(state, circle_nodes(static_cast<int>(state.range(0))),
      model(skein::SensingModel::bearing, skein::RangingNoise::gaussian, divisor(state)));
}
void BM_MlHybridCircle(benchmark::State& state) {
  run(state, circle_nodes(static_cast<int>(state.range(0))),
      model(skein::SensingModel::hybrid, skein::RangingNoise::gaussian, divisor(state)));
}

/// The initialization alone (classical MDS of all pairs) for scale.
void BM_MlMdsOnly(benchmark::State& state) {
  const skein::Points nodes = circle_nodes(static_cast<int>(state.range(0)));
  const Eigen::Index m = nodes.cols();
  Eigen::MatrixXd d(m, m);
  for (Eigen::Index i = 0; i < m; ++i)
    for (Eigen::Index j = 0; j < m; ++j) d(i, j) = (nodes.col(i) - nodes.col(j)).norm();
  for (auto _ : state) benchmark::DoNotOptimize(skein::classical_mds(d, 2).data());
}

}  // namespace

#define SKEIN_ML_ARGS ArgsProduct({{9, 100}, {1, 3}})->ArgNames({"N", "noise_div"})->Unit(benchmark::kMicrosecond)
BENCHMARK(BM_MlRangingCircle)->SKEIN_ML_ARGS;
BENCHMARK(BM_MlRangingCircleSparse)->SKEIN_ML_ARGS;
BENCHMARK(BM_MlRangingSquare)->SKEIN_ML_ARGS;
BENCHMARK(BM_MlLognormalCircle)->SKEIN_ML_ARGS;
BENCHMARK(BM_MlBearingCircle)->SKEIN_ML_ARGS;
BENCHMARK(BM_MlHybridCircle)->SKEIN_ML_ARGS;
BENCHMARK(BM_MlMdsOnly)->Arg(9)->Arg(100)->Unit(benchmark::kMicrosecond);
