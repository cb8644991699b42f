// One closed-loop step inside the flight of a shipped scenario, as `skein simulate` flies it
// (scenarios/*.yaml, the scenario's own sensing, control and estimator settings), past the
// estimator's launch: the first `warm_up` steps run untimed. Beside the step's time, the
// counters split it by part (ClosedLoop::times(), per step): measure_ms (links, LOS,
// measurements), estimate_ms (the estimator), bound_ms (the posterior CRLB) and control_ms
// (the controller and the move). The flight starts again after `restart` steps, untimed.
//   BM_FlightStep/<scenario>/<estimator>
#include <benchmark/benchmark.h>

#include <string>

#include "skein/estimation/ekf.h"
#include "skein/estimation/smoother.h"
#include "skein/io/scenario.h"
#include "skein/sim/reference.h"
#include "skein/sim/simulator.h"

namespace {

int launch_of(skein::EstimatorKind e) {
  if (e == skein::EstimatorKind::smoother) return skein::SmootherOptions{}.launch_epochs;
  if (e == skein::EstimatorKind::ekf) return skein::EkfOptions{}.launch_epochs;
  return 0;
}

void BM_FlightStep(benchmark::State& state, const std::string& name, skein::EstimatorKind estimator) {
  const std::string file = std::string(SKEIN_SOURCE_DIR) + "/scenarios/" + name + ".yaml";
  skein::Scenario s = skein::load_scenario(file);
  skein::resolve_reference(s, file);
  s.simulation.estimator = estimator;
  const int warm_up = launch_of(estimator) + 10, restart = warm_up + 40;
  s.simulation.steps = restart + 1;
  skein::ClosedLoop loop(s, 0);
  auto fly_past_launch = [&] {
    loop = skein::ClosedLoop(s, 0);
    for (int k = 0; k < warm_up; ++k) loop.step();
  };
  fly_past_launch();
  skein::LoopTimes spent;
  skein::LoopTimes before = loop.times();
  auto add_since = [&](const skein::LoopTimes& now) {
    spent.measure_s += now.measure_s - before.measure_s;
    spent.estimate_s += now.estimate_s - before.estimate_s;
    spent.bound_s += now.bound_s - before.bound_s;
    spent.control_s += now.control_s - before.control_s;
  };
  for (auto _ : state) {
    loop.step();
    if (loop.k() == restart) {
      state.PauseTiming();
      add_since(loop.times());
      fly_past_launch();
      before = loop.times();
      state.ResumeTiming();
    }
  }
  add_since(loop.times());
  const double per_step_ms = 1e3 / static_cast<double>(state.iterations());
  state.counters["measure_ms"] = spent.measure_s * per_step_ms;
  state.counters["estimate_ms"] = spent.estimate_s * per_step_ms;
  state.counters["bound_ms"] = spent.bound_s * per_step_ms;
  state.counters["control_ms"] = spent.control_s * per_step_ms;
}

BENCHMARK_CAPTURE(BM_FlightStep, paper-formation-los/ekf, "paper-formation-los", skein::EstimatorKind::ekf)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_FlightStep, swarm-1000/paper, "swarm-1000", skein::EstimatorKind::paper)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_FlightStep, swarm-1000/ekf, "swarm-1000", skein::EstimatorKind::ekf)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_FlightStep, swarm-1000/smoother, "swarm-1000", skein::EstimatorKind::smoother)
    ->Unit(benchmark::kMillisecond);

}  // namespace
