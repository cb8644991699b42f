// Benchmarks of one tracker step: the iterated EKF (skein/estimation/ekf.h: predict + at most 3
// Gauss–Newton updates over all pairs + covariance) and the fixed-lag smoother
// (skein/estimation/smoother.h: Gauss–Newton over its window), one core; the posterior CRLB is a
// separate component (skein/bounds/posterior_crlb.h). Figures and targets: docs/benchmarks.md.
#include <benchmark/benchmark.h>

#include <type_traits>

#include "skein/estimation/ekf.h"
#include "skein/estimation/smoother.h"
#include "skein/core/frame.h"
#include "skein/io/scenario.h"

namespace {

/// One step of a tracker (measure, then estimate) on a held circle of N UAVs, all pairs.
template <class Tracker>
void tracker_step(benchmark::State& state, skein::SensingModel m) {
  const int n = static_cast<int>(state.range(0));
  skein::Points nodes = skein::Points::Zero(2, n + 1);
  nodes.rightCols(n) = skein::circle_formation(Eigen::Vector2d::Zero(), std::max(20.0, 2.0 * n / 3.14159), n);
  const skein::RelativeFrame frame = *skein::relative_frame(nodes);
  skein::Sensing sensing;
  sensing.model = m;
  const skein::SensorModel model = skein::SensorModel::from(sensing);
  Tracker ekf(model, {});
  ekf.reset(nodes);
  std::mt19937_64 rng(1);
  const auto links = skein::all_links(nodes, {});
  skein::Measurements z = skein::measure(nodes, links, model, rng);
  skein::Received received;
  skein::receive(z, received);
  const skein::Points known = nodes.leftCols(2);
  ekf.estimate({received, known, frame});  // initialization (snapshot ML), not timed
  const skein::Points commands = skein::Points::Zero(2, n);
  for (auto _ : state) {
    state.PauseTiming();
    z = skein::measure(nodes, links, model, rng);
    skein::receive(z, received);
    state.ResumeTiming();
    benchmark::DoNotOptimize(ekf.estimate({received, known, frame, &commands}).data());
  }
  if constexpr (std::is_same_v<Tracker, skein::SmootherEstimator>) state.counters["window"] = ekf.window();
}

void BM_EkfStep(benchmark::State& state, skein::SensingModel m) { tracker_step<skein::EkfEstimator>(state, m); }
/// The smoother at its default lag: the window is full after the first `lag` iterations.
void BM_SmootherStep(benchmark::State& state, skein::SensingModel m) {
  tracker_step<skein::SmootherEstimator>(state, m);
}

BENCHMARK_CAPTURE(BM_EkfStep, ranging, skein::SensingModel::ranging)->Arg(9)->Arg(100)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_EkfStep, bearing, skein::SensingModel::bearing)->Arg(9)->Arg(100)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_SmootherStep, ranging, skein::SensingModel::ranging)->Arg(9)->Arg(100)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_SmootherStep, bearing, skein::SensingModel::bearing)->Arg(9)->Arg(100)->Unit(benchmark::kMicrosecond);

}  // namespace
