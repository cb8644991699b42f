// Benchmarks of one tracker step: the iterated EKF (skein/estimation/ekf.h: predict + at most 3
// Gauss–Newton updates over all pairs + covariance) and the fixed-lag smoother
// (skein/estimation/smoother.h: Gauss–Newton over its window), one core; the posterior CRLB is a
// separate component (skein/bounds/posterior_crlb.h). Figures and targets: docs/benchmarks.md.
#include <benchmark/benchmark.h>

#include <cstdint>
#include <type_traits>
#include <vector>

#include "skein/estimation/ekf.h"
#include "skein/estimation/smoother.h"
#include "skein/core/frame.h"
#include "skein/io/scenario.h"

namespace {

/// Steps run before the timing: twice the smoother's default lag.
constexpr int kWarmUp = 2 * skein::SmootherOptions{}.lag;

/// A held circle of N UAVs around the user, all pairs measured.
struct Circle {
  skein::Points nodes;
  skein::RelativeFrame frame;
  skein::SensorModel model;
  std::vector<skein::Link> links;
  skein::Points known, commands;

  Circle(int n, skein::SensingModel m) : nodes(skein::Points::Zero(2, n + 1)) {
    nodes.rightCols(n) = skein::circle_formation(Eigen::Vector2d::Zero(), std::max(20.0, 2.0 * n / 3.14159), n);
    frame = *skein::relative_frame(nodes);
    skein::Sensing sensing;
    sensing.model = m;
    model = skein::SensorModel::from(sensing);
    links = skein::all_links(nodes, {});
    known = nodes.leftCols(2);
    commands = skein::Points::Zero(2, n);
  }
  skein::Received draw(std::mt19937_64& rng) const {
    skein::Received r;
    skein::receive(skein::measure(nodes, links, model, rng), r);
    return r;
  }
};

/// One step of a tracker (measure, then estimate) on the circle, after the launch (kWarmUp
/// steps: the smoother's window has left it).
template <class Tracker>
void tracker_step(benchmark::State& state, skein::SensingModel m) {
  const Circle c(static_cast<int>(state.range(0)), m);
  Tracker tracker(c.model, {});
  tracker.reset(c.nodes);
  std::mt19937_64 rng(1);
  skein::Received received = c.draw(rng);
  tracker.estimate({received, c.known, c.frame});  // initialization (snapshot ML), not timed
  for (int k = 0; k < kWarmUp; ++k) {
    received = c.draw(rng);
    tracker.estimate({received, c.known, c.frame, &c.commands});
  }
  for (auto _ : state) {
    state.PauseTiming();
    received = c.draw(rng);
    state.ResumeTiming();
    benchmark::DoNotOptimize(tracker.estimate({received, c.known, c.frame, &c.commands}).data());
  }
  if constexpr (std::is_same_v<Tracker, skein::SmootherEstimator>) state.counters["window"] = tracker.window();
}

/// The launch: a tracker's first kWarmUp / 2 steps from reset on the circle, per iteration
/// (while the launch is in the smoother's window it optimizes the whole window at every step
/// and tries the restart from dead reckoning; so does the EKF's launch). items_per_second: steps.
template <class Tracker, class... Options>
void tracker_launch(benchmark::State& state, skein::SensingModel m, const Options&... options) {
  const Circle c(static_cast<int>(state.range(0)), m);
  std::mt19937_64 rng(1);
  std::vector<skein::Received> received(kWarmUp / 2);
  for (auto& r : received) r = c.draw(rng);
  for (auto _ : state) {
    Tracker tracker(c.model, {}, options...);
    tracker.reset(c.nodes);
    for (std::size_t k = 0; k < received.size(); ++k)
      benchmark::DoNotOptimize(
          tracker.estimate({received[k], c.known, c.frame, k > 0 ? &c.commands : nullptr}).data());
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(received.size()));
}

void BM_EkfStep(benchmark::State& state, skein::SensingModel m) { tracker_step<skein::EkfEstimator>(state, m); }
/// The smoother at its default lag, past the launch.
void BM_SmootherStep(benchmark::State& state, skein::SensingModel m) {
  tracker_step<skein::SmootherEstimator>(state, m);
}
void BM_EkfLaunch(benchmark::State& state, skein::SensingModel m) { tracker_launch<skein::EkfEstimator>(state, m); }
void BM_SmootherLaunch(benchmark::State& state, skein::SensingModel m) {
  tracker_launch<skein::SmootherEstimator>(state, m);
}
/// The plain filter's launch: from the snapshot, no launch window (launch_epochs = 0).
void BM_FilterLaunch(benchmark::State& state, skein::SensingModel m) {
  skein::EkfOptions o;
  o.launch_epochs = 0;
  tracker_launch<skein::EkfEstimator>(state, m, o);
}

BENCHMARK_CAPTURE(BM_EkfStep, ranging, skein::SensingModel::ranging)->Arg(9)->Arg(100)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_EkfStep, bearing, skein::SensingModel::bearing)->Arg(9)->Arg(100)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_SmootherStep, ranging, skein::SensingModel::ranging)->Arg(9)->Arg(100)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_SmootherStep, bearing, skein::SensingModel::bearing)->Arg(9)->Arg(100)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_EkfLaunch, ranging, skein::SensingModel::ranging)->Arg(9)->Arg(100)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_SmootherLaunch, ranging, skein::SensingModel::ranging)->Arg(9)->Arg(100)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_FilterLaunch, ranging, skein::SensingModel::ranging)->Arg(9)->Arg(100)->Unit(benchmark::kMillisecond);

}  // namespace
