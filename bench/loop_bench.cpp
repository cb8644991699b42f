// Benchmarks of one closed-loop step (paper estimation model + projected-gradient control +
// world update; docs/model.md): ClosedLoop::step() for N UAVs with all pairs, one core.
// Range-limited: N UAVs on a 5 m grid (jittered ±1.5 m) with a 20 m sensing range flying to
// the grid scaled by 1.1, with the paper's model and the `ekf` estimator.
// Figures and targets: docs/benchmarks.md.
#include <benchmark/benchmark.h>

#include <cmath>
#include <random>
#include <vector>

#include "skein/estimation/ekf.h"
#include "skein/estimation/smoother.h"
#include "skein/io/scenario.h"
#include "skein/sim/simulator.h"

namespace {

/// N UAVs from a circle of radius 2N/π m (≈ 2 m apart) out to one of 45 + 2N/π m.
skein::Scenario swarm(int n, bool obstacles, skein::SensingModel model) {
  skein::Scenario s;
  s.name = "bench";
  s.dimension = 2;
  s.user = Eigen::Vector2d::Zero();
  const double r0 = std::max(3.0, 2.0 * n / 3.14159);
  s.start = skein::circle_formation(s.user, r0, n);
  s.target = skein::circle_formation(s.user, r0 + 45.0, n);
  if (obstacles) {
    s.obstacles.push_back({Eigen::Vector2d(-26, 4), Eigen::Vector2d(-20, 12)});
    s.obstacles.push_back({Eigen::Vector2d(12, 6), Eigen::Vector2d(18, 12)});
  }
  s.sensing.model = model;
  s.simulation.steps = 1 << 30;  // never done within a benchmark
  return s;
}

void BM_ClosedLoopStep(benchmark::State& state, bool obstacles, skein::SensingModel model) {
  const skein::Scenario s = obstacles ? [] {
    // The paper's NLOS scenario: 3×3 grid → 45 m circle, two boxes.
    skein::Scenario p = swarm(9, true, skein::SensingModel::ranging);
    p.start.resize(2, 9);
    p.start << 2, 2, 2, 4, 4, 4, 6, 6, 6, 0, -2, 2, 0, -2, 2, 0, -2, 2;
    p.target = skein::circle_formation(p.user, 45.0, 9);
    return p;
  }() : swarm(static_cast<int>(state.range(0)), false, model);
  skein::Scenario sm = s;
  sm.sensing.model = model;
  skein::ClosedLoop loop(sm, 0);
  int k = 0;
  for (auto _ : state) {
    loop.step();
    if (++k == 1000) {  // restart before the swarm settles: keep the constraints busy
      state.PauseTiming();
      loop = skein::ClosedLoop(sm, 0);
      k = 0;
      state.ResumeTiming();
    }
  }
}

/// One step and the per-step bookkeeping of simulate() (RMSE terms, separation, clearance).
void BM_ClosedLoopStepWithMetrics(benchmark::State& state) {
  const skein::Scenario s = swarm(static_cast<int>(state.range(0)), false, skein::SensingModel::ranging);
  skein::ClosedLoop loop(s, 0);
  std::vector<double> err2(static_cast<std::size_t>(s.uav_count()));
  int k = 0;
  for (auto _ : state) {
    loop.step();
    benchmark::DoNotOptimize(skein::step_metrics(loop, err2.data()));
    if (++k == 1000) {
      state.PauseTiming();
      loop = skein::ClosedLoop(s, 0);
      k = 0;
      state.ResumeTiming();
    }
  }
}

/// One closed-loop step of a jittered 5 m grid of N UAVs measured within 20 m; the loop starts
/// again every 200 steps. `warm_up` steps after each start are run untimed (past the launch).
void closed_loop_range_limited(benchmark::State& state, skein::EstimatorKind estimator, bool bound, int warm_up) {
  const int n = static_cast<int>(state.range(0));
  skein::Scenario s;
  s.name = "bench-range-limited";
  s.dimension = 2;
  s.user = Eigen::Vector2d::Zero();
  const int side = static_cast<int>(std::ceil(std::sqrt(n + 1.0)));
  std::mt19937_64 g(3);
  std::uniform_real_distribution<double> jitter(-1.5, 1.5);
  s.start.resize(2, n);
  for (int k = 1; k <= n; ++k)
    s.start.col(k - 1) << 5.0 * (k % side) + (k == 1 ? 0.0 : jitter(g)), 5.0 * (k / side) + (k == 1 ? 0.0 : jitter(g));
  s.target = 1.1 * s.start;
  s.sensing.max_range_m = 20.0;
  s.simulation.steps = 1 << 30;
  s.simulation.estimator = estimator;
  s.simulation.bound = bound;
  skein::ClosedLoop loop(s, 0);
  for (int k = 0; k < warm_up; ++k) loop.step();
  int k = warm_up;
  for (auto _ : state) {
    loop.step();
    if (++k == 200) {
      state.PauseTiming();
      loop = skein::ClosedLoop(s, 0);
      for (k = 0; k < warm_up; ++k) loop.step();
      state.ResumeTiming();
    }
  }
}

void BM_ClosedLoopStepRangeLimited(benchmark::State& state, skein::EstimatorKind estimator, bool bound) {
  closed_loop_range_limited(state, estimator, bound, 0);
}
/// Past the launch: its first launch_epochs steps (the estimator's default) untimed.
void BM_ClosedLoopStepRangeLimitedPastLaunch(benchmark::State& state, skein::EstimatorKind estimator) {
  const int launch = estimator == skein::EstimatorKind::smoother ? skein::SmootherOptions{}.launch_epochs
                                                                 : skein::EkfOptions{}.launch_epochs;
  closed_loop_range_limited(state, estimator, false, launch);
}

BENCHMARK_CAPTURE(BM_ClosedLoopStepRangeLimited, paper, skein::EstimatorKind::paper, false)
    ->Arg(100)->Arg(1000)->Arg(10000)->Unit(benchmark::kMillisecond);
// The EKF (its first step, the snapshot ML start, is in the untimed set-up), without and with
// the posterior CRLB beside it (scenario key simulation.bound).
// At least 3 s each, so that N = 1000 averages over tens of steps, not the first few.
BENCHMARK_CAPTURE(BM_ClosedLoopStepRangeLimited, ekf, skein::EstimatorKind::ekf, false)
    ->Arg(100)->Arg(1000)->MinTime(3.0)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_ClosedLoopStepRangeLimited, ekf_bound, skein::EstimatorKind::ekf, true)
    ->Arg(100)->Arg(1000)->MinTime(3.0)->Unit(benchmark::kMillisecond);
// The smoother: its dense window at N = 100, its sparse window at N = 1000; from the start
// (the launch), and past the launch, with the EKF beside it.
BENCHMARK_CAPTURE(BM_ClosedLoopStepRangeLimited, smoother, skein::EstimatorKind::smoother, false)
    ->Arg(100)->Arg(1000)->MinTime(3.0)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_ClosedLoopStepRangeLimitedPastLaunch, smoother, skein::EstimatorKind::smoother)
    ->Arg(100)->Arg(1000)->MinTime(3.0)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_ClosedLoopStepRangeLimitedPastLaunch, ekf, skein::EstimatorKind::ekf)
    ->Arg(100)->Arg(1000)->MinTime(3.0)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_ClosedLoopStep, ranging, false, skein::SensingModel::ranging)
    ->Arg(9)->Arg(100)->Arg(1000)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_ClosedLoopStepWithMetrics)->Arg(9)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_ClosedLoopStep, bearing, false, skein::SensingModel::bearing)->Arg(9)->Arg(100)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_ClosedLoopStep, paper_nlos_ranging, true, skein::SensingModel::ranging)->Arg(9)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_ClosedLoopStep, paper_nlos_bearing, true, skein::SensingModel::bearing)->Arg(9)->Unit(benchmark::kMicrosecond);

}  // namespace
